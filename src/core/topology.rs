//! The faces and UVs shared by every body of a model.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Faces of a registered mesh, kept as they were in the input (triangles, quads or larger polygons),
/// with UVs indexed separately from positions so UV seams survive.
///
/// Face `f` has `face_arities[f]` corners; its corners are the next `face_arities[f]` entries of
/// `indices` (model vertex index per corner) and, when the mesh has UVs, of `uv_indices`
/// (index into `uvs` per corner). Polygons are triangulated as fans `a b c`, `a c d`, … wherever
/// triangles are needed (normals, volumes, rendering).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshTopology {
    /// Corner count of each face, `[faces]`, every entry ≥ 3.
    pub face_arities: Vec<u32>,
    /// Model vertex index of each corner, `[corners]`.
    pub indices: Vec<u32>,
    /// Texture coordinates, `[uv count]`; empty when the mesh has none.
    pub uvs: Vec<[f32; 2]>,
    /// UV index of each corner, `[corners]` when `uvs` is not empty, otherwise empty.
    pub uv_indices: Vec<u32>,
}

/// What is inconsistent in a [`MeshTopology`].
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum TopologyError {
    /// The mesh has no faces.
    #[error("the mesh has no faces")]
    NoFaces,
    /// A face has fewer than three corners.
    #[error("face {face} has {arity} corners (at least 3 needed)")]
    DegenerateFace {
        /// The face index.
        face: usize,
        /// Its corner count.
        arity: u32,
    },
    /// The face arities do not add up to the number of corner indices.
    #[error("the face arities add up to {expected} corners but {found} corner indices are stored")]
    CornerCount {
        /// What was expected.
        expected: u64,
        /// What was found.
        found: usize,
    },
    /// UV indices are present but not one per corner.
    #[error("{found} UV indices for {expected} corners")]
    UvCornerCount {
        /// What was expected.
        expected: usize,
        /// What was found.
        found: usize,
    },
    /// A corner names a vertex the model does not have.
    #[error("corner {corner} names vertex {index} but the mesh has {vertices} vertices")]
    VertexOutOfRange {
        /// The corner (index into the corner list).
        corner: usize,
        /// The index the corner names.
        index: u32,
        /// The vertex count of the mesh or model.
        vertices: usize,
    },
    /// A corner names a UV the model does not have.
    #[error("corner {corner} names UV {index} but the mesh has {uvs} UVs")]
    UvOutOfRange {
        /// The corner (index into the corner list).
        corner: usize,
        /// The index the corner names.
        index: u32,
        /// The UV count.
        uvs: usize,
    },
    /// A UV coordinate is NaN or infinite.
    #[error("UV {index} is not finite")]
    NonFiniteUv {
        /// The UV index.
        index: usize,
    },
    /// A vertex is used by no face.
    #[error("vertex {index} is used by no face")]
    UnusedVertex {
        /// The vertex index.
        index: usize,
    },
}

impl MeshTopology {
    /// Number of faces.
    #[must_use]
    pub fn face_count(&self) -> usize {
        self.face_arities.len()
    }

    /// Whether the mesh has texture coordinates.
    #[must_use]
    pub fn has_uvs(&self) -> bool {
        !self.uvs.is_empty()
    }

    /// Checks that every index is in range for a mesh of `vertex_count` vertices and that every
    /// vertex is used by some face.
    pub fn validate(&self, vertex_count: usize) -> Result<(), TopologyError> {
        if self.face_arities.is_empty() {
            return Err(TopologyError::NoFaces);
        }
        let mut corners: u64 = 0;
        for (face, &arity) in self.face_arities.iter().enumerate() {
            if arity < 3 {
                return Err(TopologyError::DegenerateFace { face, arity });
            }
            corners += u64::from(arity);
        }
        if corners != self.indices.len() as u64 {
            return Err(TopologyError::CornerCount {
                expected: corners,
                found: self.indices.len(),
            });
        }
        let mut used = vec![false; vertex_count];
        for (corner, &index) in self.indices.iter().enumerate() {
            match used.get_mut(index as usize) {
                Some(flag) => *flag = true,
                None => {
                    return Err(TopologyError::VertexOutOfRange {
                        corner,
                        index,
                        vertices: vertex_count,
                    });
                }
            }
        }
        if let Some(index) = used.iter().position(|&u| !u) {
            return Err(TopologyError::UnusedVertex { index });
        }
        if self.uvs.is_empty() {
            if !self.uv_indices.is_empty() {
                return Err(TopologyError::UvOutOfRange {
                    corner: 0,
                    index: self.uv_indices[0],
                    uvs: 0,
                });
            }
            return Ok(());
        }
        if self.uv_indices.len() != self.indices.len() {
            return Err(TopologyError::UvCornerCount {
                expected: self.indices.len(),
                found: self.uv_indices.len(),
            });
        }
        if let Some(index) = self
            .uvs
            .iter()
            .position(|uv| !uv.iter().all(|c| c.is_finite()))
        {
            return Err(TopologyError::NonFiniteUv { index });
        }
        let uvs = self.uvs.len();
        if let Some((corner, &index)) = self
            .uv_indices
            .iter()
            .enumerate()
            .find(|&(_, &i)| i as usize >= uvs)
        {
            return Err(TopologyError::UvOutOfRange { corner, index, uvs });
        }
        Ok(())
    }

    /// Iterates over the faces as slices of corner positions into `indices` / `uv_indices`:
    /// yields `(first_corner, arity)`.
    pub fn faces(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.face_arities.iter().scan(0usize, |start, &arity| {
            let first = *start;
            *start += arity as usize;
            Some((first, arity as usize))
        })
    }

    /// The same mesh with only the faces whose `keep` entry is true (`keep`: `[faces]`), UVs
    /// kept as they are.
    ///
    /// # Panics
    /// If `keep` is shorter than the face count.
    #[must_use]
    pub fn retain_faces(&self, keep: &[bool]) -> MeshTopology {
        let mut out = MeshTopology {
            uvs: self.uvs.clone(),
            ..MeshTopology::default()
        };
        for (face, (first, arity)) in self.faces().enumerate() {
            if keep[face] {
                out.face_arities.push(arity as u32);
                out.indices
                    .extend_from_slice(&self.indices[first..first + arity]);
                if self.has_uvs() {
                    out.uv_indices
                        .extend_from_slice(&self.uv_indices[first..first + arity]);
                }
            }
        }
        out
    }

    /// Fan triangulation in corner space: each triangle as three corner positions (indices into
    /// `indices` and `uv_indices`), `a b c`, `a c d`, … for every face.
    #[must_use]
    pub fn triangle_corners(&self) -> Vec<[u32; 3]> {
        let mut triangles = Vec::with_capacity(self.indices.len());
        for (first, arity) in self.faces() {
            for k in 1..arity - 1 {
                triangles.push([first as u32, (first + k) as u32, (first + k + 1) as u32]);
            }
        }
        triangles
    }

    /// The face each triangle of the fan triangulation belongs to, `[triangles]` (the order of
    /// [`Self::triangle_corners`] and [`Self::triangles`]).
    #[must_use]
    pub fn triangle_faces(&self) -> Vec<u32> {
        self.faces()
            .enumerate()
            .flat_map(|(face, (_, arity))| std::iter::repeat_n(face as u32, arity - 2))
            .collect()
    }

    /// Fan triangulation in model vertex indices, `[triangles]`.
    #[must_use]
    pub fn triangles(&self) -> Vec<[u32; 3]> {
        self.triangle_corners()
            .into_iter()
            .map(|t| t.map(|corner| self.indices[corner as usize]))
            .collect()
    }

    /// Undirected edges of the faces (each polygon's boundary), sorted and without duplicates.
    #[must_use]
    pub fn edges(&self) -> Vec<[u32; 2]> {
        let mut edges = Vec::with_capacity(self.indices.len());
        for (first, arity) in self.faces() {
            for k in 0..arity {
                let a = self.indices[first + k];
                let b = self.indices[first + (k + 1) % arity];
                edges.push([a.min(b), a.max(b)]);
            }
        }
        edges.sort_unstable();
        edges.dedup();
        edges
    }
}

/// Values grouped by a key in compressed rows (CSR): row `k` holds the values of the pairs with
/// key `k`, in their input order. The vertex adjacencies of the upsampling map, the
/// closest-point surface and the fitting refinement.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Rows<T> {
    offsets: Vec<usize>,
    values: Vec<T>,
}

impl<T> Rows<T> {
    /// Groups `(key, value)` pairs with `key < keys`.
    pub(crate) fn group(keys: usize, pairs: impl IntoIterator<Item = (usize, T)>) -> Self {
        let mut pairs: Vec<(usize, T)> = pairs.into_iter().collect();
        pairs.sort_by_key(|&(key, _)| key); // stable: input order within a row
        let mut offsets = vec![0usize; keys + 1];
        for &(key, _) in &pairs {
            offsets[key + 1] += 1;
        }
        for k in 0..keys {
            offsets[k + 1] += offsets[k];
        }
        Self {
            offsets,
            values: pairs.into_iter().map(|(_, value)| value).collect(),
        }
    }

    /// Row `k`.
    pub(crate) fn row(&self, k: usize) -> &[T] {
        &self.values[self.offsets[k]..self.offsets[k + 1]]
    }

    /// Values in all rows.
    #[cfg(feature = "fit")]
    pub(crate) fn total(&self) -> usize {
        self.values.len()
    }
}

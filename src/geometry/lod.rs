//! Levels of detail: meshoptimizer's simplifier over the render layout, so that every level's
//! vertices are a subset of the model's vertices (any body evaluates at them exactly), UV seams
//! stay where they are (split render vertices are seams to the simplifier) and each level is
//! simplified from the one before (so the levels' vertex sets are nested).

use std::collections::HashMap;

use thiserror::Error;

use crate::core::MeshTopology;

use super::normals::NormalSolver;
use super::render_layout::RenderLayout;
use super::surface::Surface;

/// Weight of the (welded, area-weighted) normal against position in the simplifier's error:
/// enough to keep the silhouette's creases, small enough to let flat parts go.
const NORMAL_WEIGHT: f32 = 0.5;

/// The default levels: a quarter, 8 % and 2.5 % of the full triangle count.
pub const DEFAULT_LOD_RATIOS: [f32; 3] = [0.25, 0.08, 0.025];

/// One level of detail of a model's mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct LodMesh {
    /// The model vertices the level uses, ascending, `[level vertices]`.
    pub model_vertices: Vec<u32>,
    /// The level's render layout: `render_to_model` indexes [`Self::model_vertices`], the UVs
    /// are the full layout's, the triangles index the level's render vertices.
    pub render: RenderLayout,
    /// The full layout's render vertex behind each of the level's (for skin weights and any
    /// other per-render-vertex data), `[level render vertices]`.
    pub full_render_vertices: Vec<u32>,
    /// Normals over the level's welded triangles, in level vertex indices.
    pub normals: NormalSolver,
    /// The simplifier's error, relative to the mesh extent.
    pub relative_error: f32,
}

/// Why levels of detail could not be made.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum LodError {
    /// A triangle ratio is not in (0, 1) or not below the one before it.
    #[error("level {level}: triangle ratio {ratio} must lie in (0, 1) and below the level before")]
    BadRatio {
        /// The level (1 = the first simplified one).
        level: usize,
        /// The ratio given.
        ratio: f32,
    },
    /// Positions or normals do not match the layout's model vertices.
    #[error("{found} positions or normals for a layout of {expected} model vertices")]
    VertexCount {
        /// Values given.
        found: usize,
        /// Model vertices the layout names.
        expected: usize,
    },
}

impl LodMesh {
    /// Simplifies `layout` (positions and normals at the model vertices, e.g. the mean body)
    /// to each of `ratios` (fractions of the full triangle count, decreasing; e.g.
    /// `[0.25, 0.08, 0.025]`), each level from the one before. The simplifier may stop above a
    /// ratio where the topology (seams) does not let it go further.
    ///
    /// # Errors
    /// [`LodError`] for a ratio outside (0, 1) or not decreasing, or a length mismatch.
    ///
    /// # Panics
    /// Never: the vertex buffer handed to meshoptimizer is made here with the stride it names.
    pub fn simplify(
        layout: &RenderLayout,
        positions: &[[f32; 3]],
        normals: &[[f32; 3]],
        ratios: &[f32],
    ) -> Result<Vec<LodMesh>, LodError> {
        let expected = layout
            .render_to_model
            .iter()
            .max()
            .map_or(0, |&v| v as usize + 1);
        for found in [positions.len(), normals.len()] {
            if found < expected {
                return Err(LodError::VertexCount { found, expected });
            }
        }
        let mut previous = 1.0;
        for (i, &ratio) in ratios.iter().enumerate() {
            if !(ratio > 0.0 && ratio < previous) {
                return Err(LodError::BadRatio {
                    level: i + 1,
                    ratio,
                });
            }
            previous = ratio;
        }
        // the render vertices as the simplifier sees them: position, then the normal
        let render_positions: Vec<[f32; 3]> = layout
            .render_to_model
            .iter()
            .map(|&v| positions[v as usize])
            .collect();
        let attributes: Vec<f32> = layout
            .render_to_model
            .iter()
            .flat_map(|&v| normals[v as usize])
            .collect();
        let bytes: Vec<u8> = render_positions
            .iter()
            .flatten()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let adapter = meshopt::VertexDataAdapter::new(&bytes, 12, 0)
            .expect("12-byte vertices with the position first");
        let locks = vec![false; layout.vertex_count()];
        let full_triangles = layout.triangles.len();
        let mut indices: Vec<u32> = layout.triangles.iter().flatten().copied().collect();
        let mut levels = Vec::with_capacity(ratios.len());
        for &ratio in ratios {
            let target = 3 * ((ratio * full_triangles as f32).round() as usize).max(1);
            let mut relative_error = 0.0;
            indices = meshopt::simplify_with_attributes_and_locks(
                &indices,
                &adapter,
                &attributes,
                &[NORMAL_WEIGHT; 3],
                12,
                &locks,
                target,
                1.0,
                meshopt::SimplifyOptions::None,
                Some(&mut relative_error),
            );
            levels.push(Self::from_render_triangles(
                layout,
                indices.as_chunks::<3>().0,
                relative_error,
            ));
        }
        Ok(levels)
    }

    /// A level from triangles over the full layout's render vertices.
    fn from_render_triangles(
        layout: &RenderLayout,
        triangles: &[[u32; 3]],
        relative_error: f32,
    ) -> Self {
        let mut full_render_vertices: Vec<u32> = triangles.iter().flatten().copied().collect();
        full_render_vertices.sort_unstable();
        full_render_vertices.dedup();
        let mut model_vertices: Vec<u32> = full_render_vertices
            .iter()
            .map(|&r| layout.render_to_model[r as usize])
            .collect();
        model_vertices.sort_unstable();
        model_vertices.dedup();
        let level_render: HashMap<u32, u32> = full_render_vertices
            .iter()
            .enumerate()
            .map(|(i, &r)| (r, i as u32))
            .collect();
        let level_model: HashMap<u32, u32> = model_vertices
            .iter()
            .enumerate()
            .map(|(i, &v)| (v, i as u32))
            .collect();
        let render = RenderLayout {
            render_to_model: full_render_vertices
                .iter()
                .map(|&r| level_model[&layout.render_to_model[r as usize]])
                .collect(),
            uvs: match layout.uvs.is_empty() {
                true => Vec::new(),
                false => full_render_vertices
                    .iter()
                    .map(|&r| layout.uvs[r as usize])
                    .collect(),
            },
            triangles: triangles
                .iter()
                .map(|t| t.map(|r| level_render[&r]))
                .collect(),
        };
        Self {
            normals: NormalSolver::new(&welded_topology(&render)),
            model_vertices,
            render,
            full_render_vertices,
            relative_error,
        }
    }

    /// The level's positions out of a body's positions at every model vertex, `[level vertices]`.
    #[must_use]
    pub fn gather(&self, positions: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.model_vertices
            .iter()
            .map(|&v| positions[v as usize])
            .collect()
    }

    /// The level's triangles as a topology over its own vertices (welded), its faces in the order
    /// of the level's triangles.
    #[must_use]
    pub fn welded_topology(&self) -> MeshTopology {
        welded_topology(&self.render)
    }

    /// The level's triangles over its own vertices (welded), `[triangles]`.
    #[must_use]
    pub fn welded_triangles(&self) -> Vec<[u32; 3]> {
        self.render
            .triangles
            .iter()
            .map(|t| t.map(|r| self.render.render_to_model[r as usize]))
            .collect()
    }
}

/// `render`'s triangles over its model vertices, as a topology of triangles.
fn welded_topology(render: &RenderLayout) -> MeshTopology {
    MeshTopology {
        face_arities: vec![3; render.triangles.len()],
        indices: render
            .triangles
            .iter()
            .flatten()
            .map(|&r| render.render_to_model[r as usize])
            .collect(),
        ..Default::default()
    }
}

/// How far a level of detail lies from the full body: both ways, as distances of points on one
/// surface to the other (metres when the body is).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LodDeviation {
    /// The largest distance either way (a Hausdorff distance measured at the full body's
    /// vertices and at the level's triangle centroids and edge midpoints).
    pub hausdorff: f32,
    /// Mean distance of the full body's vertices to the level's surface.
    pub mean: f32,
}

/// Compares a level of detail with the full body it came from: `full` is the body at every model
/// vertex, `full_triangles` the model's (welded) triangles, `level` its level.
#[must_use]
pub fn lod_deviation(
    full: &[[f32; 3]],
    full_triangles: &[[u32; 3]],
    level: &LodMesh,
) -> LodDeviation {
    let level_positions = level.gather(full);
    let level_triangles = level.welded_triangles();
    let coarse = Surface::new(&level_positions, &level_triangles);
    let fine = Surface::new(full, full_triangles);
    let mut hausdorff = 0.0f32;
    let mut sum = 0.0f64;
    for p in full {
        // coarse triangles are large: look around more of the nearest vertices
        let d = coarse.closest(p, 24).map_or(f32::INFINITY, |c| c.distance);
        hausdorff = hausdorff.max(d);
        sum += f64::from(d);
    }
    let at = |i: u32| glam::Vec3::from(level_positions[i as usize]);
    for &[a, b, c] in &level_triangles {
        let (a, b, c) = (at(a), at(b), at(c));
        for q in [
            (a + b + c) / 3.0,
            (a + b) / 2.0,
            (b + c) / 2.0,
            (c + a) / 2.0,
        ] {
            let d = fine
                .closest(&q.to_array(), 8)
                .map_or(f32::INFINITY, |c| c.distance);
            hausdorff = hausdorff.max(d);
        }
    }
    LodDeviation {
        hausdorff,
        mean: (sum / full.len().max(1) as f64) as f32,
    }
}

//! [`Proxy`]: one item tied to the base mesh (MakeHuman's `.mhclo` / `.proxy`), validated, and
//! its evaluation on a body.

use thiserror::Error;

use crate::core::{MeshTopology, TopologyError};

/// The layer of an item without a `z_depth` line (MakeHuman's default).
pub const DEFAULT_Z_DEPTH: i32 = 50;

/// Model units per offset unit on an axis without a scale line: MakeHuman's offsets are in
/// decimetres (hm08's unit) and this crate's models in metres.
pub const DECIMETRE: f32 = 0.1;

/// Where one item vertex sits: `p = Σₖ weights[k]·V[vertices[k]] + S·offset`, `V` the base mesh
/// (the body's vertices, then its helper points) and `S` the item's per-axis scale on that body.
/// A single-index line of a `.mhclo` is `vertices = [i, i, i]`, `weights = [1, 0, 0]`, no offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProxyRef {
    /// Base-mesh vertices.
    pub vertices: [u32; 3],
    /// Their weights (summing to about 1; they may be slightly negative).
    pub weights: [f32; 3],
    /// Offset before scaling, in the file's units (decimetres for MakeHuman's items).
    pub offset: [f32; 3],
}

impl ProxyRef {
    /// A copy of base vertex `i` (a single-index line).
    #[must_use]
    pub fn copy_of(i: u32) -> Self {
        Self {
            vertices: [i; 3],
            weights: [1.0, 0.0, 0.0],
            offset: [0.0; 3],
        }
    }

    /// Whether this is a copy of one base vertex.
    #[must_use]
    pub fn is_copy(&self) -> bool {
        self.vertices[1] == self.vertices[0]
            && self.vertices[2] == self.vertices[0]
            && self.weights == [1.0, 0.0, 0.0]
            && self.offset == [0.0; 3]
    }
}

/// A scale line: `S = |V[a] − V[b]|` along its axis, divided by `reference` (the same distance
/// on the human the item was authored on, in the file's units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleRef {
    /// First base vertex.
    pub a: u32,
    /// Second base vertex.
    pub b: u32,
    /// The distance on the authoring human, > 0.
    pub reference: f32,
}

/// How an item is drawn (its `.mhmat`): colours 0–1 and texture paths as the file gives them,
/// relative to the material file.
#[derive(Clone, Debug, PartialEq)]
pub struct ProxyMaterial {
    /// `name`.
    pub name: Option<String>,
    /// `diffuseColor`, linear RGB as MakeHuman uses it.
    pub diffuse_color: [f32; 3],
    /// `specularColor`.
    pub specular_color: [f32; 3],
    /// `shininess`, 0–1.
    pub shininess: f32,
    /// `opacity`, 0–1.
    pub opacity: f32,
    /// `transparent`.
    pub transparent: bool,
    /// `backfaceCull`.
    pub backface_cull: bool,
    /// `diffuseTexture`.
    pub diffuse_texture: Option<String>,
    /// `normalmapTexture`.
    pub normal_texture: Option<String>,
}

impl Default for ProxyMaterial {
    fn default() -> Self {
        Self {
            name: None,
            diffuse_color: [1.0; 3],
            specular_color: [0.0; 3],
            shininess: 0.5,
            opacity: 1.0,
            transparent: false,
            backface_cull: true,
            diffuse_texture: None,
            normal_texture: None,
        }
    }
}

/// Everything a [`Proxy`] is made of; [`Proxy::new`] validates it.
#[derive(Clone, Debug, PartialEq)]
pub struct ProxyParts {
    /// `name`.
    pub name: String,
    /// `uuid`, when given.
    pub uuid: Option<String>,
    /// `tag` lines.
    pub tags: Vec<String>,
    /// One reference per item vertex, `[v]`, in the item mesh's vertex order.
    pub refs: Vec<ProxyRef>,
    /// `x_scale`, `y_scale`, `z_scale`.
    pub scale: [Option<ScaleRef>; 3],
    /// The scale of an axis without a scale line, model units per file unit ([`DECIMETRE`]
    /// for MakeHuman's items on a model in metres).
    pub offset_unit: f32,
    /// `delete_verts`: base vertices this item hides (sorted, distinct).
    pub delete_verts: Vec<u32>,
    /// `z_depth`: the layer, higher is outer.
    pub z_depth: i32,
    /// The item mesh's faces and UVs (its `obj_file`; the positions come from the references).
    pub topology: MeshTopology,
    /// Its material, when it has one (proxy meshes use the skin's).
    pub material: Option<ProxyMaterial>,
}

/// One item that follows the body: clothes, hair, eyebrows, eyes, teeth, or a proxy mesh that
/// replaces the body (MakeHuman's `.mhclo` and `.proxy`; read with [`crate::io::read_proxy`],
/// made for any mesh by [`crate::proxy::bind`]).
///
/// Its vertices are fixed combinations of the base mesh, so it is evaluated on any body of a
/// model ([`Self::evaluate`]), and posed with the body's joints through skin weights derived from
/// the body's ([`Self::skin`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Proxy {
    parts: ProxyParts,
    /// The largest base index any reference or scale line uses.
    max_index: u32,
}

/// Why an item is invalid or does not fit a body.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ProxyError {
    /// The item has no vertices.
    #[error("the item has no vertices")]
    Empty,
    /// The item mesh has another vertex count than the references.
    #[error("{references} vertex references but the item mesh has {mesh} vertices")]
    CountMismatch {
        /// Data lines of the `verts` section.
        references: usize,
        /// `v` lines of the item's OBJ.
        mesh: usize,
    },
    /// A weight or offset is not finite.
    #[error("item vertex {0} has a weight or offset that is not finite")]
    NonFinite(usize),
    /// A scale line's reference distance is not finite and positive.
    #[error("the {axis} scale's reference distance {reference} is not a positive number")]
    BadScale {
        /// `x`, `y` or `z`.
        axis: char,
        /// The value given.
        reference: f32,
    },
    /// The unit of unscaled offsets is not finite and positive.
    #[error("the offset unit {0} is not a positive number")]
    BadOffsetUnit(f32),
    /// The item's mesh is inconsistent.
    #[error(transparent)]
    Topology(#[from] TopologyError),
    /// A reference points past the base mesh of the body it is evaluated on.
    #[error(
        "the item refers to base vertex {index}, the base mesh has {base} (a model without helper points has only its body's vertices)"
    )]
    OutOfRange {
        /// The largest index the item uses.
        index: u32,
        /// Base vertices given.
        base: usize,
    },
    /// An output buffer has another length than the item's vertices.
    #[error("an output of {found} vertices for an item of {expected}")]
    OutputLength {
        /// Length given.
        found: usize,
        /// Item vertices.
        expected: usize,
    },
}

impl Proxy {
    /// Validates `parts`: references, scales and offsets finite, reference distances positive,
    /// the mesh's faces over exactly the referenced vertices; sorts and dedupes `delete_verts`.
    pub fn new(mut parts: ProxyParts) -> Result<Self, ProxyError> {
        let v = parts.refs.len();
        if v == 0 {
            return Err(ProxyError::Empty);
        }
        if let Some(k) = parts
            .refs
            .iter()
            .position(|r| r.weights.iter().chain(&r.offset).any(|x| !x.is_finite()))
        {
            return Err(ProxyError::NonFinite(k));
        }
        for (axis, scale) in ['x', 'y', 'z'].into_iter().zip(&parts.scale) {
            if let Some(s) = scale
                && !(s.reference.is_finite() && s.reference > 0.0)
            {
                return Err(ProxyError::BadScale {
                    axis,
                    reference: s.reference,
                });
            }
        }
        if !(parts.offset_unit.is_finite() && parts.offset_unit > 0.0) {
            return Err(ProxyError::BadOffsetUnit(parts.offset_unit));
        }
        parts.topology.validate(v)?;
        parts.delete_verts.sort_unstable();
        parts.delete_verts.dedup();
        let max_index = parts
            .refs
            .iter()
            .flat_map(|r| r.vertices)
            .chain(parts.scale.iter().flatten().flat_map(|s| [s.a, s.b]))
            .max()
            .unwrap_or(0);
        Ok(Self { parts, max_index })
    }

    /// The item's data.
    #[must_use]
    pub fn parts(&self) -> &ProxyParts {
        &self.parts
    }

    /// `name`.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.parts.name
    }

    /// Number of item vertices, v.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.parts.refs.len()
    }

    /// The references, `[v]`.
    #[must_use]
    pub fn refs(&self) -> &[ProxyRef] {
        &self.parts.refs
    }

    /// The item mesh's faces and UVs.
    #[must_use]
    pub fn topology(&self) -> &MeshTopology {
        &self.parts.topology
    }

    /// The layer (`z_depth`): higher is outer.
    #[must_use]
    pub fn z_depth(&self) -> i32 {
        self.parts.z_depth
    }

    /// The base vertices it hides, sorted.
    #[must_use]
    pub fn delete_verts(&self) -> &[u32] {
        &self.parts.delete_verts
    }

    /// Its material, when it has one.
    #[must_use]
    pub fn material(&self) -> Option<&ProxyMaterial> {
        self.parts.material.as_ref()
    }

    /// The smallest base mesh the item fits: one past its largest index.
    #[must_use]
    pub fn base_needed(&self) -> usize {
        self.max_index as usize + 1
    }

    /// Checks that a base mesh of `base` vertices holds every index the item uses.
    pub fn check_base(&self, base: usize) -> Result<(), ProxyError> {
        if base < self.base_needed() {
            return Err(ProxyError::OutOfRange {
                index: self.max_index,
                base,
            });
        }
        Ok(())
    }

    /// The per-axis scale `S` on the body with base mesh `base` (trusted: checked).
    fn scale_on(&self, base: &[[f32; 3]]) -> [f32; 3] {
        std::array::from_fn(|axis| match &self.parts.scale[axis] {
            Some(s) => {
                let (a, b) = (base[s.a as usize][axis], base[s.b as usize][axis]);
                (a - b).abs() / s.reference
            }
            None => self.parts.offset_unit,
        })
    }

    /// The item on the body whose base mesh (its vertices, then its helper points: see
    /// [`crate::model::BodyModel::evaluate_base`]) is `base`, written to `out` `[v]`, MakeHuman's
    /// rule: `p = Σₖ wₖ·V[iₖ] + S·d`. Allocation-free.
    pub fn evaluate(&self, base: &[[f32; 3]], out: &mut [[f32; 3]]) -> Result<(), ProxyError> {
        self.check_base(base.len())?;
        if out.len() != self.vertex_count() {
            return Err(ProxyError::OutputLength {
                found: out.len(),
                expected: self.vertex_count(),
            });
        }
        let s = self.scale_on(base);
        for (o, r) in out.iter_mut().zip(&self.parts.refs) {
            let [i, j, k] = r.vertices.map(|i| base[i as usize]);
            let [wi, wj, wk] = r.weights;
            *o = std::array::from_fn(|a| wi * i[a] + wj * j[a] + wk * k[a] + s[a] * r.offset[a]);
        }
        Ok(())
    }

    /// [`Self::evaluate`] into a new vector.
    pub fn evaluate_to_vec(&self, base: &[[f32; 3]]) -> Result<Vec<[f32; 3]>, ProxyError> {
        let mut out = vec![[0.0; 3]; self.vertex_count()];
        self.evaluate(base, &mut out)?;
        Ok(out)
    }
}

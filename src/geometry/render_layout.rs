//! The render layout: one render vertex per distinct (model vertex, UV) pair, so UV seams split
//! vertices for the GPU while shapes and normals are computed on the welded model topology.

use std::collections::HashMap;

use crate::core::MeshTopology;

/// How a model's welded vertices map to render vertices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderLayout {
    /// Model vertex of each render vertex, `[render vertices]`.
    pub render_to_model: Vec<u32>,
    /// UV of each render vertex, `[render vertices]`; empty when the model has no UVs.
    pub uvs: Vec<[f32; 2]>,
    /// Triangles in render vertex indices (fan triangulation of the faces), `[triangles]`.
    pub triangles: Vec<[u32; 3]>,
}

impl RenderLayout {
    /// Splits vertices along UV seams. Without UVs the render vertices are the model vertices.
    #[must_use]
    pub fn new(topology: &MeshTopology) -> Self {
        let corners = topology.triangle_corners();
        if !topology.has_uvs() {
            let vertices = topology
                .indices
                .iter()
                .copied()
                .max()
                .map_or(0, |m| m as usize + 1);
            return Self {
                render_to_model: (0..vertices as u32).collect(),
                uvs: Vec::new(),
                triangles: corners
                    .iter()
                    .map(|t| t.map(|c| topology.indices[c as usize]))
                    .collect(),
            };
        }
        let mut render_of: HashMap<(u32, u32), u32> =
            HashMap::with_capacity(topology.indices.len());
        let mut layout = Self::default();
        let mut render_of_corner = Vec::with_capacity(topology.indices.len());
        for (&v, &t) in topology.indices.iter().zip(&topology.uv_indices) {
            let next = layout.render_to_model.len() as u32;
            let r = *render_of.entry((v, t)).or_insert_with(|| {
                layout.render_to_model.push(v);
                layout.uvs.push(topology.uvs[t as usize]);
                next
            });
            render_of_corner.push(r);
        }
        layout.triangles = corners
            .iter()
            .map(|t| t.map(|c| render_of_corner[c as usize]))
            .collect();
        layout
    }

    /// Number of render vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.render_to_model.len()
    }

    /// `out[r] = values[render_to_model[r]]` for every render vertex.
    pub fn scatter(&self, values: &[[f32; 3]], out: &mut [[f32; 3]]) {
        for (o, &v) in out.iter_mut().zip(&self.render_to_model) {
            *o = values[v as usize];
        }
    }
}

//! What the plugin derives once per model: the render layout and the normal solver.

use bevy::asset::RenderAssetUsages;
use bevy::mesh::{Indices, Mesh, PrimitiveTopology};

use crate::geometry::{NormalSolver, RenderLayout};
use crate::model::BodyModel;

/// What the plugin derives once per model: the render layout and the normal solver.
#[derive(Debug)]
pub(super) struct ModelLayout {
    pub(super) render: RenderLayout,
    pub(super) normals: NormalSolver,
}

impl ModelLayout {
    pub(super) fn new(model: &BodyModel) -> Self {
        Self {
            render: RenderLayout::new(model.topology()),
            normals: NormalSolver::new(model.topology()),
        }
    }

    /// A render mesh for a shape at the model's vertices.
    pub(super) fn mesh(
        &self,
        positions: &[[f32; 3]],
        normals: &[[f32; 3]],
        usages: RenderAssetUsages,
    ) -> Mesh {
        let r = &self.render;
        let mut render_positions = vec![[0.0; 3]; r.vertex_count()];
        let mut render_normals = vec![[0.0; 3]; r.vertex_count()];
        r.scatter(positions, &mut render_positions);
        r.scatter(normals, &mut render_normals);
        let mut mesh = Mesh::new(PrimitiveTopology::TriangleList, usages)
            .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, render_positions)
            .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, render_normals);
        if !r.uvs.is_empty() {
            mesh.insert_attribute(Mesh::ATTRIBUTE_UV_0, r.uvs.clone());
        }
        mesh.insert_indices(Indices::U32(
            r.triangles.iter().flatten().copied().collect(),
        ));
        mesh
    }
}

//! What the plugin derives once per model: the render layout and the normal solver.

use std::sync::Arc;

use bevy::asset::RenderAssetUsages;
use bevy::math::{Quat, Vec3};
use bevy::mesh::{Indices, Mesh, PrimitiveTopology};

use crate::geometry::{NormalSolver, RenderLayout};
use crate::model::BodyModel;

/// What the plugin derives once per model: the render layout and the normal solver.
#[derive(Debug)]
pub(super) struct ModelLayout {
    pub(super) render: RenderLayout,
    pub(super) normals: NormalSolver,
    /// For a model with a rig.
    pub(super) skin: Option<SkinLayout>,
    /// A sphere around every body of the model (centre and radius, metres, in the entity's
    /// frame): the mean body's bounding box, its half diagonal grown by half for extreme shapes.
    pub(super) bounding_sphere: (Vec3, f32),
}

/// What skeleton entities of a rigged model share.
#[derive(Debug)]
pub(super) struct SkinLayout {
    /// The rig's rest rotations (the same for every body).
    pub(super) rest_rotations: Vec<Quat>,
    /// Bone names, in the rig's order.
    pub(super) names: Arc<[String]>,
    /// `JOINT_INDEX` per render vertex.
    pub(super) joint_indices: Vec<[u16; 4]>,
    /// `JOINT_WEIGHT` per render vertex.
    pub(super) joint_weights: Vec<[f32; 4]>,
}

impl ModelLayout {
    pub(super) fn new(model: &BodyModel) -> Self {
        let render = RenderLayout::new(model.topology());
        let skin = model.rig().map(|rig| SkinLayout {
            rest_rotations: rig.rest_rotations(),
            names: rig.bones.iter().map(|b| b.name.clone()).collect(),
            joint_indices: render
                .render_to_model
                .iter()
                .map(|&v| rig.skin[v as usize].bones)
                .collect(),
            joint_weights: render
                .render_to_model
                .iter()
                .map(|&v| rig.skin[v as usize].weights)
                .collect(),
        });
        let (min, max) = model.mean().iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(min, max), &p| (min.min(p.into()), max.max(p.into())),
        );
        Self {
            normals: NormalSolver::new(model.topology()),
            render,
            skin,
            bounding_sphere: ((min + max) / 2.0, 0.75 * (max - min).length()),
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

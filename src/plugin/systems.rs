//! The systems of [`BodyShapeSystems`](super::BodyShapeSystems), in the order they run.

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use bevy::asset::{AssetEvent, AssetId, Assets};
use bevy::ecs::prelude::*;
use bevy::log::warn;
use bevy::mesh::{Mesh, Mesh3d, VertexAttributeValues};
use bevy::utils::Parallel;

use crate::geometry::NormalScratch;
use crate::model::{BodyModel, BodyModelScratch};
use crate::rig::lowest_y;

use super::BodyModelSettings;
use super::budget::ReshapeQueue;
use super::components::{BodyShape, BodyShapeMesh, BodyShapeMeshRebuilt, ReshapeState};
use super::layout::ModelLayout;

/// Render layouts of the loaded models, refreshed on their asset events.
#[derive(Resource, Default)]
pub(super) struct BodyModelLayouts {
    layouts: HashMap<AssetId<BodyModel>, Arc<ModelLayout>>,
    /// Models (re)loaded this frame: their entities are reshaped.
    reloaded: HashSet<AssetId<BodyModel>>,
}

impl BodyModelLayouts {
    /// The layout of a loaded model.
    pub(super) fn get(&self, id: AssetId<BodyModel>) -> Option<&ModelLayout> {
        self.layouts.get(&id).map(|l| &**l)
    }

    /// Whether the model was (re)loaded this frame.
    pub(super) fn reloaded(&self, id: AssetId<BodyModel>) -> bool {
        self.reloaded.contains(&id)
    }
}

pub(super) fn refresh_layouts(
    mut events: MessageReader<AssetEvent<BodyModel>>,
    models: Res<Assets<BodyModel>>,
    mut layouts: ResMut<BodyModelLayouts>,
) {
    layouts.reloaded.clear();
    for event in events.read() {
        match *event {
            AssetEvent::Added { id } | AssetEvent::Modified { id } => {
                if let Some(model) = models.get(id) {
                    layouts
                        .layouts
                        .insert(id, Arc::new(ModelLayout::new(model)));
                    layouts.reloaded.insert(id);
                }
            }
            AssetEvent::Removed { id } => {
                layouts.layouts.remove(&id);
            }
            _ => {}
        }
    }
}

/// Gives this frame's share of new bodies (see [`ReshapeQueue`]) their own mesh, at the mean
/// shape until the next steps write theirs.
pub(super) fn attach_body_meshes(
    mut commands: Commands,
    shapes: Query<&BodyShape, Without<BodyShapeMesh>>,
    queue: Res<ReshapeQueue>,
    models: Res<Assets<BodyModel>>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
    mut meshes: ResMut<Assets<Mesh>>,
) {
    for &entity in &queue.chosen {
        let Ok(shape) = shapes.get(entity) else {
            continue; // already has its mesh: a reshape
        };
        let id = shape.model.id();
        let (Some(model), Some(layout)) = (models.get(id), layouts.get(id)) else {
            continue;
        };
        let normals = vec![[0.0, 1.0, 0.0]; model.vertex_count()];
        let mesh = meshes.add(layout.mesh(model.mean(), &normals, settings.mesh_usages));
        commands.entity(entity).insert((
            Mesh3d(mesh.clone()),
            BodyShapeMesh {
                lowest: lowest_y(model.mean()),
                ..BodyShapeMesh::new(mesh, id)
            },
        ));
    }
}

/// Lends this frame's share of bodies (new ones, changed [`BodyShape`]s, changed or reloaded
/// models; see [`ReshapeQueue`]) their mesh's position and normal buffers, so the parallel step
/// writes straight into the mesh data (moving a `Vec` out and back costs nothing).
pub(super) fn lend_mesh_buffers(
    mut shapes: Query<(&BodyShape, &mut BodyShapeMesh)>,
    queue: Res<ReshapeQueue>,
    layouts: Res<BodyModelLayouts>,
    mut meshes: ResMut<Assets<Mesh>>,
) {
    for &entity in &queue.chosen {
        let Ok((shape, mut body)) = shapes.get_mut(entity) else {
            continue;
        };
        if layouts.get(shape.model.id()).is_none() {
            continue; // the model went away since it was queued: keep the current shape
        }
        let body = &mut *body;
        let lent = meshes.get_mut_untracked(&body.mesh).is_some_and(|mesh| {
            swap_render_buffers(mesh, &mut body.render_positions, &mut body.render_normals)
        });
        body.state = if lent {
            ReshapeState::Lent
        } else {
            ReshapeState::Marked
        };
    }
}

/// Swaps the mesh's position and normal data with `positions` and `normals`; false when the mesh
/// has no main-world data or lacks either attribute (then nothing is swapped).
fn swap_render_buffers(
    mesh: &mut Mesh,
    positions: &mut Vec<[f32; 3]>,
    normals: &mut Vec<[f32; 3]>,
) -> bool {
    let Ok(attributes) = mesh.try_attributes_mut() else {
        return false;
    };
    let (mut p, mut n) = (None, None);
    for (attribute, values) in attributes {
        if let VertexAttributeValues::Float32x3(data) = values {
            if attribute.id == Mesh::ATTRIBUTE_POSITION.id {
                p = Some(data);
            } else if attribute.id == Mesh::ATTRIBUTE_NORMAL.id {
                n = Some(data);
            }
        }
    }
    let (Some(p), Some(n)) = (p, n) else {
        return false;
    };
    std::mem::swap(p, positions);
    std::mem::swap(n, normals);
    true
}

/// Per-thread buffers of the parallel step: shapes are computed where they stay in cache, and
/// nothing is allocated once every thread has seen the largest model.
#[derive(Default)]
pub(super) struct ShapeScratch {
    /// Positions at the model's vertices, `[n]`.
    positions: Vec<[f32; 3]>,
    /// Welded normals, `[n]`.
    normals: Vec<[f32; 3]>,
    model: BodyModelScratch,
    normal: NormalScratch,
}

/// Evaluates the marked bodies in parallel: positions through the model (its upsampling map),
/// welded normals, then both scattered into the lent render buffers. A body whose coefficients
/// are rejected keeps its last good shape and gets a warning naming the entity.
pub(super) fn compute_body_shapes(
    mut shapes: Query<(Entity, &BodyShape, &mut BodyShapeMesh)>,
    models: Res<Assets<BodyModel>>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
    scratch: Local<Parallel<ShapeScratch>>,
) {
    shapes.par_iter_mut().for_each(|(entity, shape, mut body)| {
        if body.state != ReshapeState::Lent {
            return;
        }
        let id = shape.model.id();
        let (Some(model), Some(layout)) = (models.get(id), layouts.layouts.get(&id)) else {
            return;
        };
        let body = &mut *body;
        let render_vertices = layout.render.vertex_count();
        if body.render_positions.len() != render_vertices
            || body.render_normals.len() != render_vertices
        {
            return; // a new topology: handled when the buffers are handed back
        }
        let mut scratch = scratch.borrow_local_mut();
        let ShapeScratch {
            positions,
            normals,
            model: model_scratch,
            normal: normal_scratch,
        } = &mut *scratch;
        positions.resize(model.vertex_count(), [0.0; 3]);
        if let Err(err) = model.evaluate(&shape.coefficients, model_scratch, positions) {
            warn!("{entity}: body shape not updated, {err}");
            return; // the lent buffers still hold the last good shape
        }
        layout.render.scatter(positions, &mut body.render_positions);
        body.lowest = lowest_y(positions);
        if settings.normals {
            normals.resize(model.vertex_count(), [0.0; 3]);
            layout.normals.compute(positions, normal_scratch, normals);
            layout.render.scatter(normals, &mut body.render_normals);
        }
        body.model = id;
        body.state = ReshapeState::Reshaped;
    });
}

/// Hands the lent buffers back to the meshes; a reshaped mesh is marked modified (one
/// `AssetEvent::Modified` per reshaped entity) and announced with [`BodyShapeMeshRebuilt`].
/// A body whose model changed topology (hot reload of a different file) gets a fresh mesh here.
pub(super) fn return_mesh_buffers(
    mut shapes: Query<(Entity, &BodyShape, &mut BodyShapeMesh)>,
    models: Res<Assets<BodyModel>>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut rebuilt: MessageWriter<BodyShapeMeshRebuilt>,
) {
    for (entity, shape, mut body) in &mut shapes {
        if body.state == ReshapeState::Idle {
            continue;
        }
        let body = &mut *body;
        let state = std::mem::take(&mut body.state);
        let dirty = state == ReshapeState::Reshaped;
        if state != ReshapeState::Marked {
            let mesh = if dirty {
                meshes.get_mut(&body.mesh).map(|m| m.into_inner())
            } else {
                meshes.get_mut_untracked(&body.mesh)
            };
            if let Some(mesh) = mesh {
                swap_render_buffers(mesh, &mut body.render_positions, &mut body.render_normals);
            }
        }
        if dirty {
            rebuilt.write(BodyShapeMeshRebuilt {
                entity,
                mesh: body.mesh.id(),
            });
            continue;
        }
        let id = shape.model.id();
        let (Some(model), Some(layout)) = (models.get(id), layouts.layouts.get(&id)) else {
            continue;
        };
        let fits = meshes
            .get(&body.mesh)
            .is_some_and(|m| m.count_vertices() == layout.render.vertex_count());
        if fits {
            continue; // rejected coefficients: the mesh keeps its last good shape
        }
        // A new topology: a fresh mesh in the same handle (rare, so it may allocate).
        let positions = match model.evaluate_to_vec(&shape.coefficients) {
            Ok(p) => p,
            Err(err) => {
                warn!("{entity}: body shape not updated, {err}");
                model.mean().to_vec()
            }
        };
        let mut normals = vec![[0.0; 3]; positions.len()];
        layout
            .normals
            .compute(&positions, &mut NormalScratch::default(), &mut normals);
        body.lowest = lowest_y(&positions);
        if meshes
            .insert(
                &body.mesh,
                layout.mesh(&positions, &normals, settings.mesh_usages),
            )
            .is_err()
        {
            warn!("{entity}: its body mesh could not be replaced");
            continue;
        }
        body.model = id;
        rebuilt.write(BodyShapeMeshRebuilt {
            entity,
            mesh: body.mesh.id(),
        });
    }
}

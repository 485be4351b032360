//! The systems of [`BodyShapeSystems`](super::BodyShapeSystems), in the order they run.

use std::sync::Arc;

use bevy::asset::{AssetEvent, AssetId, AssetServer, Assets, Handle};
use bevy::camera::visibility::NoAutoAabb;
use bevy::ecs::name::Name;
use bevy::ecs::prelude::*;
use bevy::log::warn;
use bevy::math::Vec3A;
use bevy::mesh::morph::{MeshMorphWeights, MorphWeights};
use bevy::mesh::{Mesh, Mesh3d, VertexAttributeValues};
use bevy::tasks::ComputeTaskPool;
use bevy::utils::Parallel;

use crate::core::LanePair;
use crate::geometry::{NormalScratch, scatter_lanes};
use crate::model::{BodyModel, BodyModelScratch};
use crate::rig::lowest_y;

use super::budget::ReshapeQueue;
use super::components::{
    BodyShape, BodyShapeMesh, BodyShapeMeshRebuilt, BuiltBefore, ReshapeState,
};
use super::events::BodyBuilt;
use super::layout::{BodyModelLayouts, ModelLayout};
use super::loader::{LoadedLayouts, LoadedModel};
use super::lod::{BodyLod, BodyLodMeshes, LevelMesh, detach_body};
use super::render::BodyRender;
use super::settings::BodyModelSettings;
use super::shared::{SharedBodyMeshes, shared_bounds, wants_shared, write_weights};
use super::skeleton::BodySkeleton;

/// Takes the layouts the loader made for (re)loaded models; a model added by hand (no path, or
/// no layout from the loader) gets one made here, in this frame.
pub(super) fn refresh_layouts(
    mut events: MessageReader<AssetEvent<BodyModel>>,
    models: Res<Assets<BodyModel>>,
    settings: Res<BodyModelSettings>,
    asset_server: Res<AssetServer>,
    loaded: Res<LoadedLayouts>,
    mut layouts: ResMut<BodyModelLayouts>,
    mut shared: ResMut<SharedBodyMeshes>,
) {
    layouts.start_frame();
    for event in events.read() {
        match *event {
            AssetEvent::Added { id } | AssetEvent::Modified { id } => {
                shared.forget(id);
                if let Some(model) = models.get(id) {
                    let made = asset_server
                        .get_path(id)
                        .and_then(|path| loaded.take(&path));
                    let layout = match made {
                        Some(LoadedModel {
                            layout,
                            shared: meshes,
                        }) => {
                            if let Some(meshes) = meshes {
                                shared.insert(id, meshes);
                            }
                            layout
                        }
                        None => Arc::new(ModelLayout::new(model, &settings.lod_ratios)),
                    };
                    layouts.insert(id, layout);
                }
            }
            AssetEvent::Removed { id } => {
                shared.forget(id);
                layouts.remove(id);
            }
            _ => {}
        }
    }
    loaded.forget_unless(|path| asset_server.get_path_id(path).is_some());
}

/// Gives this frame's share of new bodies (see [`ReshapeQueue`]) their mesh: their own, at the
/// mean shape until the next steps write theirs, or their model's shared one with morph weights
/// ([`BodyRender::SharedMesh`]). A body with a [`BodyLod`] gets its first level as its mesh and a
/// child entity for each further level, all with their `VisibilityRange`.
#[expect(
    clippy::too_many_arguments,
    clippy::type_complexity,
    reason = "a system's parameters are its data access"
)]
pub(super) fn attach_body_meshes(
    mut commands: Commands,
    shapes: Query<
        (
            &BodyShape,
            Option<&BodyLod>,
            Option<&BodyRender>,
            Has<BodySkeleton>,
        ),
        Without<BodyShapeMesh>,
    >,
    queue: Res<ReshapeQueue>,
    models: Res<Assets<BodyModel>>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
    mut shared_meshes: ResMut<SharedBodyMeshes>,
    mut meshes: ResMut<Assets<Mesh>>,
) {
    for &entity in &queue.chosen {
        let Ok((shape, lod, render, skeleton)) = shapes.get(entity) else {
            continue; // already has its mesh: a reshape
        };
        let id = shape.model.id();
        let (Some(model), Some(layout)) = (models.get(id), layouts.get(id)) else {
            continue;
        };
        let drawn = lod.map_or_else(Vec::new, |lod| lod.drawn(layout.level_count()));
        let first = drawn.first().map_or(0, |&(level, _)| level);
        let shared = match wants_shared(render, settings.render) {
            true => shared_meshes
                .get_or_make(id, model, layout, &mut meshes, skeleton)
                .ok()
                .map(<[_]>::to_vec),
            false => None,
        };
        let mut level_mesh = |level: usize| match &shared {
            Some(levels) => levels[level].clone(),
            None => meshes.add(layout.level_mesh(model, level, settings.mesh_usages)),
        };
        let mesh = level_mesh(first);
        commands.entity(entity).insert((
            Mesh3d(mesh.clone()),
            BodyShapeMesh {
                lowest: lowest_y(model.mean()),
                level: first,
                shared: shared.is_some(),
                ..BodyShapeMesh::new(mesh, id)
            },
        ));
        // the body and its level entities draw the body's weights, within bounds for any body
        let morph = shared.is_some().then(|| {
            (
                MeshMorphWeights::Reference(entity),
                shared_bounds(layout),
                NoAutoAabb,
            )
        });
        if let Some(morph) = &morph {
            let mut weights = vec![0.0; model.component_count()];
            if model.check_coefficients(&shape.coefficients).is_ok() {
                write_weights(&mut weights, &shape.coefficients);
            }
            let weights = MorphWeights::new(weights, None).expect("at most MAX_MORPH_WEIGHTS");
            commands.entity(entity).insert((weights, morph.clone()));
        }
        if drawn.len() < 2 {
            continue;
        }
        let mut levels = Vec::with_capacity(drawn.len() - 1);
        for (level, range) in drawn.iter().skip(1) {
            let mesh = level_mesh(*level);
            let mut child = commands.spawn((
                Name::new(format!("body LOD{level}")),
                Mesh3d(mesh.clone()),
                range.clone(),
                ChildOf(entity),
            ));
            if let Some(morph) = morph.clone() {
                child.insert(morph);
            }
            levels.push(LevelMesh {
                level: *level,
                entity: child.id(),
                mesh,
                render_positions: Vec::new(),
                render_normals: Vec::new(),
            });
        }
        commands
            .entity(entity)
            .insert((drawn[0].1.clone(), BodyLodMeshes { levels }));
    }
}

/// Lends this frame's share of bodies (new ones, changed [`BodyShape`]s, changed or reloaded
/// models; see [`ReshapeQueue`]) their meshes' position and normal buffers, so the parallel step
/// writes straight into the mesh data (moving a `Vec` out and back costs nothing).
pub(super) fn lend_mesh_buffers(
    mut shapes: Query<(&BodyShape, &mut BodyShapeMesh, Option<&mut BodyLodMeshes>)>,
    queue: Res<ReshapeQueue>,
    layouts: Res<BodyModelLayouts>,
    mut meshes: ResMut<Assets<Mesh>>,
) {
    for &entity in &queue.chosen {
        let Ok((shape, mut body, levels)) = shapes.get_mut(entity) else {
            continue;
        };
        if layouts.get(shape.model.id()).is_none() {
            continue; // the model went away since it was queued: keep the current shape
        }
        let body = &mut *body;
        if body.shared {
            body.state = ReshapeState::Lent; // nothing to lend: the weights are the shape
            continue;
        }
        let lent = meshes.get_mut_untracked(&body.mesh).is_some_and(|mesh| {
            swap_render_buffers(mesh, &mut body.render_positions, &mut body.render_normals)
        });
        body.state = if lent {
            ReshapeState::Lent
        } else {
            ReshapeState::Marked
        };
        for level in levels
            .into_iter()
            .flat_map(|l| l.into_inner().levels.iter_mut())
        {
            if let Some(mesh) = meshes.get_mut_untracked(&level.mesh) {
                swap_render_buffers(mesh, &mut level.render_positions, &mut level.render_normals);
            }
        }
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
    /// Positions at the model's vertices (valid at those of the finest level drawn, when that
    /// is the full body or when coarser levels are drawn too) in 16-byte lanes, `[n]`.
    positions: Vec<Vec3A>,
    /// A coarse level's positions out of [`SubsetModel::evaluate`](crate::model::SubsetModel),
    /// `[level vertices]`.
    subset_positions: Vec<[f32; 3]>,
    /// One level's positions, in lanes, `[level vertices]`.
    level_positions: Vec<Vec3A>,
    /// Two bodies' positions at the model's vertices, side by side, `[n]`.
    pair_positions: Vec<LanePair>,
    model: BodyModelScratch,
    normal: NormalScratch,
}

/// Evaluates the marked bodies in parallel: positions through the model (its upsampling map, or
/// the baked level when the finest level drawn is a coarse one), then each drawn level's
/// positions and welded normals written straight into its lent render buffers. Bodies drawn at
/// full detail alone are shaped two at a time where they share a model
/// ([`BodyModel::evaluate_pair_padded`], [`NormalSolver::write_pair_at`]: the same bits as one
/// at a time). A body whose coefficients are rejected keeps its last good shape and gets a
/// warning naming the entity.
///
/// [`NormalSolver::write_pair_at`]: crate::geometry::NormalSolver::write_pair_at
#[expect(
    clippy::type_complexity,
    reason = "a system's parameters are its data access"
)]
pub(super) fn compute_body_shapes(
    mut shapes: Query<(
        Entity,
        &BodyShape,
        &mut BodyShapeMesh,
        Option<&mut BodyLodMeshes>,
        Option<&mut MorphWeights>,
        Has<BodySkeleton>,
    )>,
    models: Res<Assets<BodyModel>>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
    scratch: Local<Parallel<ShapeScratch>>,
) {
    // (one list a frame, of the lent bodies only: the pairs need two bodies' data at once)
    let mut lent: Vec<ShapeItem> = shapes
        .iter_mut()
        .filter(|item| item.2.state == ReshapeState::Lent)
        .collect();
    if lent.is_empty() {
        return;
    }
    let reshaper = Reshaper {
        models: &models,
        layouts: &layouts,
        normals: settings.normals,
    };
    let pool = ComputeTaskPool::get();
    // a few batches a thread, for balance; even, so that pairs rarely straddle two
    let batch = lent
        .len()
        .div_ceil(4 * pool.thread_num().max(1))
        .next_multiple_of(2);
    let (reshaper, scratch) = (&reshaper, &*scratch);
    pool.scope(|scope| {
        for batch in lent.chunks_mut(batch) {
            scope.spawn(async move {
                let mut scratch = scratch.borrow_local_mut();
                let mut waiting: Option<(&mut ShapeItem, (AssetId<BodyModel>, usize))> = None;
                for item in batch {
                    let Some(drawn) = reshaper.pairable(item) else {
                        reshaper.one(item, &mut scratch);
                        continue;
                    };
                    match waiting.take() {
                        Some((first, other)) if other == drawn => {
                            reshaper.pair([first, item], drawn, &mut scratch);
                        }
                        other => {
                            if let Some((first, _)) = other {
                                reshaper.one(first, &mut scratch);
                            }
                            waiting = Some((item, drawn));
                        }
                    }
                }
                if let Some((last, _)) = waiting {
                    reshaper.one(last, &mut scratch);
                }
            });
        }
    });
}

/// One body as [`compute_body_shapes`] queries it.
type ShapeItem<'w> = (
    Entity,
    &'w BodyShape,
    Mut<'w, BodyShapeMesh>,
    Option<Mut<'w, BodyLodMeshes>>,
    Option<Mut<'w, MorphWeights>>,
    bool,
);

/// What [`compute_body_shapes`] reads besides the bodies.
struct Reshaper<'a> {
    models: &'a Assets<BodyModel>,
    layouts: &'a BodyModelLayouts,
    /// [`BodyModelSettings::normals`].
    normals: bool,
}

impl Reshaper<'_> {
    /// The model and level of a lent body (the only ones [`compute_body_shapes`] passes on)
    /// when it can be shaped in a pair: its own mesh, one level drawn (no cross-faded others), with normals, its buffers of the right size and
    /// its coefficients accepted.
    fn pairable(
        &self,
        (_, shape, body, levels, ..): &ShapeItem,
    ) -> Option<(AssetId<BodyModel>, usize)> {
        let id = shape.model.id();
        let (model, layout) = (self.models.get(id)?, self.layouts.get(id)?);
        let count = (body.level < layout.level_count())
            .then(|| layout.level_render(body.level).vertex_count());
        let pairable = self.normals
            && !body.shared
            && levels.as_ref().is_none_or(|l| l.levels.is_empty())
            && count == Some(body.render_positions.len())
            && count == Some(body.render_normals.len())
            && model.check_coefficients(&shape.coefficients).is_ok();
        pairable.then_some((id, body.level))
    }

    /// Two [`Self::pairable`] bodies drawn at `level` of model `id`, shaped together.
    fn pair(
        &self,
        [a, b]: [&mut ShapeItem; 2],
        (id, level): (AssetId<BodyModel>, usize),
        scratch: &mut ShapeScratch,
    ) {
        let (Some(model), Some(layout)) = (self.models.get(id), self.layouts.get(id)) else {
            return;
        };
        let coefficients = [&a.1.coefficients[..], &b.1.coefficients[..]];
        let positions = &mut scratch.pair_positions;
        let evaluated = match level {
            0 => {
                positions.resize(model.vertex_count(), LanePair::ZERO);
                model.evaluate_pair_padded(coefficients, &mut scratch.model, positions)
            }
            k => {
                // each body's level positions (the baked subset), then side by side
                let shape = &layout.levels[k - 1].shape;
                positions.resize(shape.vertex_count(), LanePair::ZERO);
                let local = &mut scratch.subset_positions;
                local.resize(shape.vertex_count(), [0.0; 3]);
                coefficients.into_iter().enumerate().try_for_each(|(b, c)| {
                    shape.evaluate(c, local)?;
                    for (o, p) in positions.iter_mut().zip(local.iter()) {
                        o.half_mut(b)[..3].copy_from_slice(p);
                    }
                    Ok(())
                })
            }
        };
        if evaluated.is_err() {
            // (checked by `pairable`; each alone names what is wrong)
            self.one(a, scratch);
            self.one(b, scratch);
            return;
        }
        let (body_a, body_b) = (&mut *a.2, &mut *b.2);
        let lowest = layout.level_normals(level).write_pair_at(
            positions,
            &mut scratch.normal,
            &layout.level_render(level).render_to_model,
            [
                (&mut body_a.render_positions, &mut body_a.render_normals),
                (&mut body_b.render_positions, &mut body_b.render_normals),
            ],
        );
        for (body, lowest) in [body_a, body_b].into_iter().zip(lowest) {
            body.lowest = lowest;
            body.model = id;
            body.state = ReshapeState::Reshaped;
        }
    }

    /// One lent body shaped alone.
    fn one(&self, item: &mut ShapeItem, scratch: &mut ShapeScratch) {
        let (entity, shape, body, levels, weights, skeleton) = item;
        let (entity, skeleton) = (*entity, *skeleton);
        let id = shape.model.id();
        let (Some(model), Some(layout)) = (self.models.get(id), self.layouts.get(id)) else {
            return;
        };
        let body = &mut **body;
        if body.shared {
            let Some(weights) = weights else {
                return;
            };
            if let Err(err) = model.check_coefficients(&shape.coefficients) {
                warn!("{entity}: body shape not updated, {err}");
                return; // the weights keep the last good shape
            }
            write_weights(weights.weights_mut(), &shape.coefficients);
            // the ground offset, for the skeleton (a body without one never needs it)
            if skeleton && let Some(sole) = &layout.sole {
                let positions = &mut scratch.subset_positions;
                positions.resize(sole.vertex_count(), [0.0; 3]);
                if sole.evaluate(&shape.coefficients, positions).is_ok() {
                    body.lowest = lowest_y(positions);
                }
            }
            body.model = id;
            body.state = ReshapeState::Reshaped;
            return;
        }
        let fits = |level: usize, positions: &[[f32; 3]], normals: &[[f32; 3]]| {
            let count =
                (level < layout.level_count()).then(|| layout.level_render(level).vertex_count());
            count == Some(positions.len()) && count == Some(normals.len())
        };
        if !fits(body.level, &body.render_positions, &body.render_normals) {
            return; // a new topology: handled when the buffers are handed back
        }
        scratch.positions.resize(model.vertex_count(), Vec3A::ZERO);
        let evaluated = match body.level {
            0 => model.evaluate_padded(
                &shape.coefficients,
                &mut scratch.model,
                &mut scratch.positions,
            ),
            k => {
                let level = &layout.levels[k - 1];
                let local = &mut scratch.subset_positions;
                local.resize(level.shape.vertex_count(), [0.0; 3]);
                // the level's own positions, in its order (its shape's vertices are its
                // mesh's), and at the model's vertices only when other levels need them
                let others = levels.as_ref().is_some_and(|l| !l.levels.is_empty());
                level.shape.evaluate(&shape.coefficients, local).map(|()| {
                    let lanes = local.iter().map(|p| Vec3A::from_array(*p));
                    scratch.level_positions.clear();
                    scratch.level_positions.extend(lanes);
                    if others {
                        for (p, &v) in local.iter().zip(level.shape.vertices()) {
                            scratch.positions[v as usize] = Vec3A::from_array(*p);
                        }
                    }
                })
            }
        };
        if let Err(err) = evaluated {
            warn!("{entity}: body shape not updated, {err}");
            return; // the lent buffers still hold the last good shape
        }
        let at_level = match body.level {
            0 => &scratch.positions,
            _ => &scratch.level_positions,
        };
        body.lowest = write_level(
            layout,
            body.level,
            self.normals,
            at_level,
            &mut scratch.normal,
            &mut body.render_positions,
            &mut body.render_normals,
        );
        for level in levels.iter_mut().flat_map(|l| l.levels.iter_mut()) {
            if fits(level.level, &level.render_positions, &level.render_normals) {
                let at_level = gather_level(
                    layout,
                    level.level,
                    &scratch.positions,
                    &mut scratch.level_positions,
                );
                write_level(
                    layout,
                    level.level,
                    self.normals,
                    at_level,
                    &mut scratch.normal,
                    &mut level.render_positions,
                    &mut level.render_normals,
                );
            }
        }
        body.model = id;
        body.state = ReshapeState::Reshaped;
    }
}

/// The lowest height of positions in lanes (model units).
fn lowest_y_of_lanes(positions: &[Vec3A]) -> f32 {
    // whole lanes compared, four chains at a time (a vector min each, no dependent chain of
    // scalar mins); the same value for finite positions
    let (fours, rest) = positions.as_chunks::<4>();
    let mut lowest = [Vec3A::INFINITY; 4];
    for four in fours {
        for (l, p) in lowest.iter_mut().zip(four) {
            *l = l.min(*p);
        }
    }
    lowest
        .iter()
        .chain(rest)
        .map(|p| p.y)
        .fold(f32::INFINITY, f32::min)
}

/// The positions of level `level`'s vertices, in its order: `positions` itself at level 0
/// (the model's vertices), else gathered from it into `out`.
fn gather_level<'a>(
    layout: &ModelLayout,
    level: usize,
    positions: &'a [Vec3A],
    out: &'a mut Vec<Vec3A>,
) -> &'a [Vec3A] {
    match level {
        0 => positions,
        k => {
            let vertices = &layout.levels[k - 1].mesh.model_vertices;
            out.clear();
            out.extend(vertices.iter().map(|&v| positions[v as usize]));
            out
        }
    }
}

/// Writes level `level` of the body, `positions` at that level's vertices (in its order), into
/// its render buffers: positions, and welded normals when `normals`, each straight to the render
/// vertex that needs it. Returns the lowest height of the level's vertices.
fn write_level(
    layout: &ModelLayout,
    level: usize,
    normals: bool,
    positions: &[Vec3A],
    normal: &mut NormalScratch,
    render_positions: &mut [[f32; 3]],
    render_normals: &mut [[f32; 3]],
) -> f32 {
    let (render, solver) = (layout.level_render(level), layout.level_normals(level));
    if normals {
        solver.write_at(
            positions,
            normal,
            &render.render_to_model,
            render_positions,
            render_normals,
        )
    } else {
        scatter_lanes(positions, &render.render_to_model, render_positions);
        lowest_y_of_lanes(positions)
    }
}

/// Hands the lent buffers back to the meshes; a reshaped mesh is marked modified (one
/// `AssetEvent::Modified` per reshaped mesh) and the body is announced with
/// [`BodyShapeMeshRebuilt`], and after a (re)build with the entity event [`BodyBuilt`]. A body whose model changed topology (hot reload of a different
/// file) loses its meshes here and is built again from the new model.
#[expect(
    clippy::type_complexity,
    reason = "a system's parameters are its data access"
)]
pub(super) fn return_mesh_buffers(
    mut commands: Commands,
    mut shapes: Query<(
        Entity,
        &BodyShape,
        &mut BodyShapeMesh,
        Option<&mut BodyLodMeshes>,
        Has<BuiltBefore>,
    )>,
    layouts: Res<BodyModelLayouts>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut rebuilt: MessageWriter<BodyShapeMeshRebuilt>,
) {
    for (entity, shape, mut body, mut levels, built_before) in &mut shapes {
        if body.state == ReshapeState::Idle {
            continue;
        }
        let body = &mut *body;
        let state = std::mem::take(&mut body.state);
        let dirty = state == ReshapeState::Reshaped;
        // the first return after a (re)build: the meshes hold the body's shape (or the mean,
        // for rejected coefficients)
        let mut announce = |body: &mut BodyShapeMesh| {
            if !std::mem::replace(&mut body.announced, true) {
                commands.entity(entity).insert(BuiltBefore);
                commands.trigger(BodyBuilt {
                    entity,
                    mesh: body.mesh.id(),
                    rebuilt: built_before,
                });
            }
        };
        if body.shared {
            if dirty {
                rebuilt.write(BodyShapeMeshRebuilt {
                    entity,
                    mesh: body.mesh.id(),
                });
            }
            announce(body);
            continue; // (a model change rebuilds it: `reset_changed_render`)
        }
        let mut give_back = |mesh: &Handle<Mesh>, p: &mut Vec<[f32; 3]>, n: &mut Vec<[f32; 3]>| {
            let mesh = if dirty {
                meshes.get_mut(mesh).map(|m| m.into_inner())
            } else {
                meshes.get_mut_untracked(mesh)
            };
            if let Some(mesh) = mesh {
                swap_render_buffers(mesh, p, n);
            }
        };
        if state != ReshapeState::Marked {
            give_back(
                &body.mesh,
                &mut body.render_positions,
                &mut body.render_normals,
            );
            for level in levels.iter_mut().flat_map(|l| l.levels.iter_mut()) {
                if !level.render_positions.is_empty() {
                    give_back(
                        &level.mesh,
                        &mut level.render_positions,
                        &mut level.render_normals,
                    );
                }
            }
        }
        if dirty {
            rebuilt.write(BodyShapeMeshRebuilt {
                entity,
                mesh: body.mesh.id(),
            });
            announce(body);
            continue;
        }
        let Some(layout) = layouts.get(shape.model.id()) else {
            continue;
        };
        let fits = body.level < layout.level_count()
            && meshes.get(&body.mesh).is_some_and(|m| {
                m.count_vertices() == layout.level_render(body.level).vertex_count()
            });
        if fits {
            // rejected coefficients: the meshes keep their last good shape
            announce(body);
        } else {
            // a new topology: built again from the new model (within the reshape budget)
            detach_body(&mut commands, entity, levels.as_deref());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lowest_of_lanes_is_the_plain_minimum_for_every_tail_length() {
        let mut rng = crate::core::NormalRng::new(2);
        for len in 0..23 {
            let lanes: Vec<Vec3A> = (0..len)
                .map(|_| {
                    Vec3A::new(
                        rng.next_normal() as f32,
                        rng.next_normal() as f32,
                        rng.next_normal() as f32,
                    )
                })
                .collect();
            let plain = lanes.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
            assert_eq!(lowest_y_of_lanes(&lanes), plain, "{len} lanes");
        }
    }
}

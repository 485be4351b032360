//! The reshape budget: which bodies are built or reshaped this frame, and the backlog of the rest.
//!
//! Every body that needs work (a first build, a changed [`BodyShape`], a changed or reloaded
//! model) waits in [`ReshapeQueue`] with the frame it started waiting in. Each frame the plugin
//! takes the oldest ones up to the [`ReshapeBudget`]; a body outside every active camera's frustum
//! counts as if it had asked [`UNSEEN_DELAY_FRAMES`] frames later, so bodies in view go first and
//! none waits forever.

use std::collections::{HashMap, HashSet};
use std::time::Duration;

use bevy::asset::{AssetId, AssetServer, LoadState};
use bevy::camera::Camera;
use bevy::camera::primitives::{Frustum, Sphere};
use bevy::ecs::prelude::*;
use bevy::log::error;
use bevy::platform::time::Instant;
use bevy::transform::components::GlobalTransform;

use crate::model::BodyModel;

use super::components::{BodyShape, BodyShapeMesh};
use super::events::BodyModelFailed;
use super::layout::BodyModelLayouts;
use super::settings::{BodyModelSettings, ReshapeBudget};

/// A body outside every active camera's view waits as if it had asked this many frames later.
pub const UNSEEN_DELAY_FRAMES: u64 = 30;

/// Written by the plugin each frame: the bodies that wait for a build or a reshape.
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct BodyReshapeBacklog {
    /// Bodies still waiting after this frame's share.
    pub waiting: usize,
    /// Bodies built or reshaped this frame.
    pub this_frame: usize,
    /// How many frames the oldest waiting body has waited (0 when none waits).
    pub oldest_wait_frames: u64,
    /// Wall time per body of the last frames (build, shape, normals, skeleton; all threads),
    /// once something was measured.
    pub cost_per_body: Option<Duration>,
}

/// The waiting bodies and this frame's share of them.
#[derive(Resource, Default)]
pub(super) struct ReshapeQueue {
    frame: u64,
    /// Waiting bodies and the frame each started waiting in.
    waiting: HashMap<Entity, u64>,
    /// This frame's share.
    pub(super) chosen: Vec<Entity>,
    /// Sort keys, reused: (frame it counts as asking in, entity).
    order: Vec<(u64, Entity)>,
    /// When this frame's share started.
    started: Option<Instant>,
}

/// Queues every body that needs work, reports models that failed to load (once per entity) and
/// chooses this frame's share.
#[expect(
    clippy::too_many_arguments,
    clippy::type_complexity,
    reason = "a system's parameters are its data access"
)]
pub(super) fn queue_reshapes(
    mut commands: Commands,
    shapes: Query<(
        Entity,
        Ref<BodyShape>,
        Option<&BodyShapeMesh>,
        Option<&GlobalTransform>,
    )>,
    cameras: Query<(&Camera, &Frustum)>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
    asset_server: Res<AssetServer>,
    mut queue: ResMut<ReshapeQueue>,
    mut backlog: ResMut<BodyReshapeBacklog>,
    mut reported: Local<HashSet<(Entity, AssetId<BodyModel>)>>,
) {
    let queue = &mut *queue;
    queue.frame += 1;
    let frame = queue.frame;
    reported.retain(|&(entity, id)| {
        shapes
            .get(entity)
            .is_ok_and(|(_, s, mesh, _)| mesh.is_none() && s.model.id() == id)
    });
    for (entity, shape, body, _) in &shapes {
        let id = shape.model.id();
        let needed = match body {
            None => true,
            Some(body) => shape.is_changed() || body.model != id || layouts.reloaded(id),
        };
        if !needed {
            continue;
        }
        if layouts.get(id).is_some() {
            queue.waiting.entry(entity).or_insert(frame);
        } else if body.is_none()
            && let Some(LoadState::Failed(err)) = asset_server.get_load_state(id)
            && reported.insert((entity, id))
        {
            let path = shape.model.path().cloned();
            let shown = path
                .as_ref()
                .map_or_else(|| format!("{id:?}"), ToString::to_string);
            error!("{entity}: body model {shown} failed to load: {err}");
            commands.trigger(BodyModelFailed {
                entity,
                model: id,
                path,
                error: err,
            });
        }
    }
    // despawned entities leave the queue
    queue.waiting.retain(|&entity, _| shapes.contains(entity));

    let share = match settings.reshape_budget {
        ReshapeBudget::Unlimited => usize::MAX,
        ReshapeBudget::Bodies(n) => n.max(1),
        ReshapeBudget::Time(budget) => backlog.cost_per_body.map_or(1, |cost| {
            (budget.as_secs_f64() / cost.as_secs_f64().max(1e-9)).max(1.0) as usize
        }),
    };
    queue.chosen.clear();
    if share >= queue.waiting.len() {
        queue
            .chosen
            .extend(queue.waiting.drain().map(|(entity, _)| entity));
        queue.chosen.sort_unstable();
    } else {
        let active: Vec<&Frustum> = cameras
            .iter()
            .filter(|(camera, _)| camera.is_active)
            .map(|(_, frustum)| frustum)
            .collect();
        queue.order.clear();
        for (&entity, &since) in &queue.waiting {
            let seen = active.is_empty()
                || shapes.get(entity).is_ok_and(|(_, shape, _, transform)| {
                    let (Some(layout), Some(transform)) =
                        (layouts.get(shape.model.id()), transform)
                    else {
                        return true;
                    };
                    let (centre, radius) = layout.bounding_sphere;
                    let sphere = Sphere {
                        center: transform.transform_point(centre).into(),
                        radius: radius * transform.scale().abs().max_element(),
                    };
                    active.iter().any(|f| f.intersects_sphere(&sphere, true))
                });
            let asks = if seen {
                since
            } else {
                since + UNSEEN_DELAY_FRAMES
            };
            queue.order.push((asks, entity));
        }
        queue.order.select_nth_unstable(share - 1);
        queue.order.truncate(share);
        queue.order.sort_unstable();
        for &(_, entity) in &queue.order {
            queue.waiting.remove(&entity);
            queue.chosen.push(entity);
        }
    }
    backlog.waiting = queue.waiting.len();
    backlog.this_frame = queue.chosen.len();
    backlog.oldest_wait_frames = queue
        .waiting
        .values()
        .map(|&since| frame - since)
        .max()
        .unwrap_or(0);
    queue.started = (!queue.chosen.is_empty()).then(Instant::now);
}

/// Measures this frame's share (from [`queue_reshapes`] to the end of the skeleton updates) into
/// [`BodyReshapeBacklog::cost_per_body`], a moving average over the last frames.
pub(super) fn measure_reshapes(
    mut queue: ResMut<ReshapeQueue>,
    mut backlog: ResMut<BodyReshapeBacklog>,
) {
    let Some(started) = queue.started.take() else {
        return;
    };
    let cost = started.elapsed() / queue.chosen.len() as u32;
    backlog.cost_per_body = Some(match backlog.cost_per_body {
        None => cost,
        Some(average) => average.mul_f64(0.7) + cost.mul_f64(0.3),
    });
}

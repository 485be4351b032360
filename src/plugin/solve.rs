//! Semantic solves and the variety sampler on Bevy's [`AsyncComputeTaskPool`], not in a frame:
//! [`BodySolve`] (written by users) asks for a body's coefficients to be solved for measured
//! values, [`BodySolving`] (written by the plugin) says one is running, [`BodySolved`] says it
//! ended; [`BodyVarietyRequest`] draws a crowd's coefficients the same way and ends in
//! [`BodyVarietyReady`].
//!
//! A solve reads the model through one shared copy per model asset (made for the first task
//! that needs it, dropped when the asset changes), so a task never borrows the asset storage.
//! Without Bevy's `multi_threaded` feature the pool runs each task inside `spawn`, in the frame.

use std::collections::HashMap;
use std::sync::Arc;

use bevy::asset::{AssetEvent, AssetId, Assets, Handle};
use bevy::ecs::prelude::*;
use bevy::tasks::{AsyncComputeTaskPool, Task, futures::check_ready};

use crate::geometry::Measurement;
use crate::model::BodyModel;
use crate::semantic::{Target, TargetError, TargetOptions, Variety, VarietyError, VarietyOptions};

use super::components::BodyShape;

/// User-written, next to a [`BodyShape`]: solve its coefficients on the async pool, starting
/// from the coefficients it has when the solve starts (once its model has loaded). The plugin
/// takes the request away, marks the body [`BodySolving`] while it runs, then writes the
/// coefficients (the mesh follows in the same frame) and triggers [`BodySolved`]. A new request
/// while one runs replaces it.
#[derive(Component, Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum BodySolve {
    /// The nearest body whose measured values equal these targets
    /// ([`BodyModel::fit_targets`]).
    Targets {
        /// The values asked for ("1.80 m, 75 kg").
        targets: Vec<Target>,
        /// How the search goes.
        options: TargetOptions,
    },
    /// One measurement changed while stature, mass and the girths keep their values
    /// ([`BodyModel::edit_measurement`]).
    Measurement {
        /// Which one.
        measurement: Measurement,
        /// Its new value (model units; kg for mass).
        value: f32,
        /// How the search goes.
        options: TargetOptions,
    },
}

impl BodySolve {
    /// Solve for `targets` with the default options.
    #[must_use]
    pub fn targets(targets: impl Into<Vec<Target>>) -> Self {
        Self::Targets {
            targets: targets.into(),
            options: TargetOptions::default(),
        }
    }

    /// Set `measurement` to `value`, the others held, with the default options.
    #[must_use]
    pub fn measurement(measurement: Measurement, value: f32) -> Self {
        Self::Measurement {
            measurement,
            value,
            options: TargetOptions::default(),
        }
    }

    fn run(&self, model: &BodyModel, start: &[f32]) -> Result<Vec<f32>, TargetError> {
        match self {
            Self::Targets { targets, options } => model.fit_targets(start, targets, options),
            Self::Measurement {
                measurement,
                value,
                options,
            } => model.edit_measurement(start, *measurement, *value, options),
        }
    }
}

/// Written by the plugin while a [`BodySolve`] runs on the async pool (removed when it ends).
#[derive(Component, Debug)]
pub struct BodySolving {
    task: Task<Result<Vec<f32>, TargetError>>,
}

/// Triggered on a body when its [`BodySolve`] ended: on success its coefficients were written;
/// on error they are as they were.
#[derive(EntityEvent, Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct BodySolved {
    /// The body.
    pub entity: Entity,
    /// Why it failed, if it did (e.g. "stature = 2.6 m is out of reach").
    pub result: Result<(), TargetError>,
}

/// User-written on any entity: draw `options.count` varied bodies of `model`
/// ([`BodyModel::sample_variety`]) on the async pool. When done, the plugin replaces it with
/// [`BodyVariety`] and triggers [`BodyVarietyReady`] on the entity.
#[derive(Component, Clone, Debug)]
pub struct BodyVarietyRequest {
    /// The model to draw from.
    pub model: Handle<BodyModel>,
    /// What to draw.
    pub options: VarietyOptions,
}

/// Written by the plugin while a [`BodyVarietyRequest`] is drawn.
#[derive(Component, Debug)]
pub struct BodyVarietyDrawing {
    task: Task<Result<Variety, VarietyError>>,
}

/// Written by the plugin: the bodies a [`BodyVarietyRequest`] drew, or why it drew none.
#[derive(Component, Clone, Debug)]
pub struct BodyVariety(pub Result<Variety, VarietyError>);

/// Triggered on the entity of a [`BodyVarietyRequest`] once its [`BodyVariety`] is there.
#[derive(EntityEvent, Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub struct BodyVarietyReady {
    /// The entity with the [`BodyVariety`].
    pub entity: Entity,
}

/// One copy of each model asset that tasks share.
#[derive(Resource, Default)]
pub(super) struct TaskModels(HashMap<AssetId<BodyModel>, Arc<BodyModel>>);

impl TaskModels {
    fn get(
        &mut self,
        id: AssetId<BodyModel>,
        models: &Assets<BodyModel>,
    ) -> Option<Arc<BodyModel>> {
        if let Some(model) = self.0.get(&id) {
            return Some(model.clone());
        }
        let model = Arc::new(models.get(id)?.clone());
        self.0.insert(id, model.clone());
        Some(model)
    }
}

/// Drops the copies of models that changed or went away (running tasks keep theirs).
pub(super) fn forget_task_models(
    mut events: MessageReader<AssetEvent<BodyModel>>,
    mut copies: ResMut<TaskModels>,
) {
    for event in events.read() {
        if let AssetEvent::Modified { id } | AssetEvent::Removed { id } = *event {
            copies.0.remove(&id);
        }
    }
}

/// Starts the requested solves and draws whose models have loaded.
pub(super) fn start_solves(
    mut commands: Commands,
    solves: Query<(Entity, &BodySolve, &BodyShape)>,
    draws: Query<(Entity, &BodyVarietyRequest)>,
    models: Res<Assets<BodyModel>>,
    mut copies: ResMut<TaskModels>,
) {
    let pool = AsyncComputeTaskPool::get();
    for (entity, solve, shape) in &solves {
        let Some(model) = copies.get(shape.model.id(), &models) else {
            continue; // not loaded yet
        };
        let (solve, start) = (solve.clone(), shape.coefficients.clone());
        let task = pool.spawn(async move { solve.run(&model, &start) });
        commands
            .entity(entity)
            .remove::<BodySolve>()
            .insert(BodySolving { task });
    }
    for (entity, request) in &draws {
        let Some(model) = copies.get(request.model.id(), &models) else {
            continue;
        };
        let options = request.options.clone();
        let task = pool.spawn(async move { model.sample_variety(&options) });
        commands
            .entity(entity)
            .remove::<BodyVarietyRequest>()
            .insert(BodyVarietyDrawing { task });
    }
}

/// Writes the results of finished solves and draws, and triggers their events.
pub(super) fn finish_solves(
    mut commands: Commands,
    mut solving: Query<(Entity, &mut BodySolving, &mut BodyShape)>,
    mut drawing: Query<(Entity, &mut BodyVarietyDrawing)>,
) {
    for (entity, mut solving, mut shape) in &mut solving {
        let Some(result) = check_ready(&mut solving.task) else {
            continue;
        };
        let result = result.map(|coefficients| shape.coefficients = coefficients);
        commands.entity(entity).remove::<BodySolving>();
        commands.trigger(BodySolved { entity, result });
    }
    for (entity, mut drawing) in &mut drawing {
        let Some(result) = check_ready(&mut drawing.task) else {
            continue;
        };
        commands
            .entity(entity)
            .remove::<BodyVarietyDrawing>()
            .insert(BodyVariety(result));
        commands.trigger(BodyVarietyReady { entity });
    }
}

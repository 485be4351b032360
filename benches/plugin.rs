//! The recompute system in a headless app (no GPU): 1000 entities of the shipped model, with all
//! of them changed in a frame, and with one changed among them. A frame includes change
//! detection, parallel evaluation and normals, and the in-place write into each mesh.
//!
//! And 1000 walking bodies: skeletons (53 joint entities each) driven by Bevy's animation
//! playing the built-in walk clip; a frame is animation, root motion, transform propagation and
//! the plugin's systems (no shape change; skinning itself runs on the GPU).
//!
//! And the shared-mesh path with 10,000 bodies: none, 100 or all reshaped in a frame (each
//! writes its morph weights), and all of them walking.
//!
//! And the main thread's longest frame while a model loads and while a body is solved for
//! semantic targets (see `main_thread`).
#![expect(
    missing_docs,
    reason = "criterion_group! defines an undocumented public function"
)]

use bevy::asset::{AssetPlugin, AssetServer, Assets, Handle};
use bevy::mesh::MeshPlugin;
use bevy::prelude::*;
use bevy_pca_body::model::BodyModel;
use std::time::{Duration, Instant};

use bevy_pca_body::geometry::Measurement;
use bevy_pca_body::plugin::{
    BodyLod, BodyModelLoaderSettings, BodyModelPlugin, BodyRender, BodyShape, BodyShapeMesh,
    BodySkeleton, BodySkeletonJoints, BodySolve, BodySolving, animation_clip,
};
use bevy_pca_body::rig::Motion;
use bevy_pca_body::semantic::{Target, TargetOptions};
use criterion::{Criterion, criterion_group, criterion_main};

mod common;

const ENTITIES: usize = 1000;

fn crowd_app() -> (App, Vec<Entity>) {
    crowd_app_with(false, None)
}

/// 1000 bodies, walking or not, drawn at a fixed level of detail when `level` is given.
fn crowd_app_with(walking: bool, level: Option<usize>) -> (App, Vec<Entity>) {
    crowd_app_of(ENTITIES, BodyRender::OwnMesh, walking, level)
}

/// `count` bodies drawn as `render` says, walking or not, at a fixed level when given.
fn crowd_app_of(
    count: usize,
    render: BodyRender,
    walking: bool,
    level: Option<usize>,
) -> (App, Vec<Entity>) {
    let mut app = common::two_core_app(render);
    let (handle, model) = common::load_shipped_model(&mut app);
    let clip = animation_clip(&model, &Motion::Walk.clip(&model).unwrap()).unwrap();
    let clip = app
        .world_mut()
        .resource_mut::<Assets<AnimationClip>>()
        .add(clip);
    let (graph, node) = AnimationGraph::from_clip(clip);
    let graph = app
        .world_mut()
        .resource_mut::<Assets<AnimationGraph>>()
        .add(graph);
    let entities: Vec<Entity> = (0..count as u64)
        .map(|seed| {
            let shape =
                BodyShape::sample(handle.clone(), seed, 20, Some(3.0)).expect("a valid clip");
            let mut entity = app.world_mut().spawn(shape);
            if let Some(level) = level {
                entity.insert(BodyLod::fixed(level));
            }
            if walking {
                let mut player = AnimationPlayer::default();
                player
                    .play(node)
                    .repeat()
                    .set_speed(0.9 + 0.2 * (seed % 7) as f32 / 7.0)
                    .seek_to(seed as f32 * 0.013);
                entity.insert((BodySkeleton, player, AnimationGraphHandle(graph.clone())));
            }
            entity.id()
        })
        .collect();
    for _ in 0..3 {
        app.update();
    }
    assert_eq!(
        app.world_mut()
            .query::<&BodyShapeMesh>()
            .iter(app.world())
            .count(),
        count
    );
    (app, entities)
}

/// Changes the first coefficient of every body in `entities` and runs a frame.
fn change_all(app: &mut App, entities: &[Entity], step: &mut f32) {
    *step += 0.01;
    for &e in entities {
        app.world_mut()
            .get_mut::<BodyShape>(e)
            .unwrap()
            .coefficients[0] = step.sin();
    }
    app.update();
}

fn recompute(c: &mut Criterion) {
    let (mut app, entities) = crowd_app();
    let mut group = c.benchmark_group("recompute system, 1000 bodies of 13380 vertices");
    group.sample_size(20);
    let mut step = 0.0f32;
    group.bench_function("all 1000 changed", |b| {
        b.iter(|| change_all(&mut app, &entities, &mut step))
    });
    group.bench_function("1 of 1000 changed", |b| {
        b.iter(|| {
            step += 0.01;
            app.world_mut()
                .get_mut::<BodyShape>(entities[17])
                .unwrap()
                .coefficients[0] = step.sin();
            app.update();
        })
    });
    group.bench_function("none changed", |b| b.iter(|| app.update()));
    drop(app);
    for level in [2, 3] {
        let (mut app, entities) = crowd_app_with(false, Some(level));
        group.bench_function(
            format!("all 1000 changed, at level of detail {level}"),
            |b| b.iter(|| change_all(&mut app, &entities, &mut step)),
        );
    }
    group.finish();
}

fn walking(c: &mut Criterion) {
    let (mut app, _) = crowd_app_with(true, None);
    let joints = app
        .world_mut()
        .query::<&BodySkeletonJoints>()
        .iter(app.world())
        .count();
    assert_eq!(joints, ENTITIES, "every body has its skeleton");
    let mut group = c.benchmark_group("1000 walking bodies (53 joints each)");
    group.sample_size(20);
    group.bench_function(
        "frame: animation, root motion, transforms, body systems",
        |b| b.iter(|| app.update()),
    );
    group.finish();
}

/// The shared-mesh path: 10,000 bodies of one shared mesh (morph weights), none, 100 or all of
/// them reshaped in a frame, and 10,000 walking (skeletons, animation, transforms).
fn shared(c: &mut Criterion) {
    const BODIES: usize = 10_000;
    let (mut app, entities) = crowd_app_of(BODIES, BodyRender::SharedMesh, false, None);
    let mut group = c.benchmark_group("shared mesh, 10000 bodies");
    group.sample_size(20);
    let mut step = 0.0f32;
    group.bench_function("none changed", |b| b.iter(|| app.update()));
    let mut next = 0;
    group.bench_function("100 changed", |b| {
        b.iter(|| {
            let chosen: Vec<Entity> = (0..100).map(|k| entities[(next + k) % BODIES]).collect();
            next += 100;
            change_all(&mut app, &chosen, &mut step);
        })
    });
    group.bench_function("all changed", |b| {
        b.iter(|| change_all(&mut app, &entities, &mut step))
    });
    drop(app);
    let (mut app, _) = crowd_app_of(BODIES, BodyRender::SharedMesh, true, None);
    group.sample_size(10);
    group.bench_function(
        "walking: animation, root motion, transforms, body systems",
        |b| b.iter(|| app.update()),
    );
    group.finish();
}

/// A headless app with the plugin, its asset folder the crate's `assets/`, and both cores for
/// compute and async work.
fn stall_app() -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/assets").into(),
            ..Default::default()
        },
        MeshPlugin,
        BodyModelPlugin::default(),
    ));
    app.finish();
    app.cleanup();
    app
}

/// Runs frames until `done`, returning the longest one (the main thread's worst stall).
fn longest_frame_until(app: &mut App, mut done: impl FnMut(&App) -> bool) -> Duration {
    let mut longest = Duration::ZERO;
    while !done(app) {
        let start = Instant::now();
        app.update();
        longest = longest.max(start.elapsed());
    }
    longest
}

fn built(body: Entity) -> impl Fn(&App) -> bool {
    move |app| app.world().get::<BodyShapeMesh>(body).is_some()
}

/// Marks a body whose targets a system solves in its frame (the way before `BodySolve`).
#[derive(Component)]
struct SolveHere;

fn solve_here(
    mut commands: Commands,
    models: Res<Assets<BodyModel>>,
    mut shapes: Query<(Entity, &mut BodyShape), With<SolveHere>>,
) {
    for (entity, mut shape) in &mut shapes {
        let Some(model) = models.get(&shape.model) else {
            continue;
        };
        shape
            .apply_targets(model, &TALL, &TargetOptions::default())
            .unwrap();
        commands.entity(entity).remove::<SolveHere>();
    }
}

const TALL: [Target; 2] = [
    Target {
        measurement: Measurement::Stature,
        value: 1.80,
    },
    Target {
        measurement: Measurement::Mass,
        value: 75.0,
    },
];

/// The main thread's longest frame while the shipped model loads and its first body is built
/// (the layout and levels of detail made by the loader, against a model added by hand, whose
/// layout is made in the frame as every load's was before), and while one body is solved for
/// "1.80 m, 75 kg" (`apply_targets` in a system, against `BodySolve` on the async pool); the
/// first body on the shared-mesh path with its model's shared meshes made by the loader
/// (`BodyModelLoaderSettings::render`) or in the frame.
fn main_thread(c: &mut Criterion) {
    let mut group = c.benchmark_group("main thread, longest frame");
    group.sample_size(10);
    group.bench_function(
        "load: through the asset server (layout by the loader)",
        |b| {
            b.iter_custom(|iters| {
                (0..iters)
                    .map(|_| {
                        let mut app = stall_app();
                        let model: Handle<BodyModel> = app
                            .world()
                            .resource::<AssetServer>()
                            .load("bodies/makehuman.pcabody");
                        let body = app.world_mut().spawn(BodyShape::mean(model)).id();
                        longest_frame_until(&mut app, built(body))
                    })
                    .sum()
            })
        },
    );
    let shipped = bevy_pca_body::io::read_model(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/bodies/makehuman.pcabody"
        )
        .as_ref(),
    )
    .unwrap();
    group.bench_function("load: added by hand (layout in the frame)", |b| {
        b.iter_custom(|iters| {
            (0..iters)
                .map(|_| {
                    let mut app = stall_app();
                    let model = app
                        .world_mut()
                        .resource_mut::<Assets<BodyModel>>()
                        .add(shipped.clone());
                    let body = app.world_mut().spawn(BodyShape::mean(model)).id();
                    longest_frame_until(&mut app, built(body))
                })
                .sum()
        })
    });
    for (name, by_loader) in [
        ("first shared body: shared meshes by the loader", true),
        ("first shared body: shared meshes made in the frame", false),
    ] {
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                (0..iters)
                    .map(|_| {
                        let mut app = stall_app();
                        let render = by_loader.then_some(BodyRender::SharedMesh);
                        let model: Handle<BodyModel> = app
                            .world()
                            .resource::<AssetServer>()
                            .load_builder()
                            .with_settings(move |s: &mut BodyModelLoaderSettings| s.render = render)
                            .load("bodies/makehuman.pcabody");
                        let body = app
                            .world_mut()
                            .spawn((BodyShape::mean(model), BodyRender::SharedMesh))
                            .id();
                        longest_frame_until(&mut app, built(body))
                    })
                    .sum()
            })
        });
    }
    for (name, async_pool) in [
        ("targets: apply_targets in a system", false),
        ("targets: BodySolve on the async pool", true),
    ] {
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut app = stall_app();
                app.add_systems(Update, solve_here);
                let model: Handle<BodyModel> = app
                    .world()
                    .resource::<AssetServer>()
                    .load("bodies/makehuman.pcabody");
                let body = app.world_mut().spawn(BodyShape::mean(model)).id();
                longest_frame_until(&mut app, built(body));
                (0..iters)
                    .map(|k| {
                        let start = vec![0.01 * k as f32];
                        let mut entity = app.world_mut().entity_mut(body);
                        entity.get_mut::<BodyShape>().unwrap().coefficients = start.clone();
                        match async_pool {
                            true => entity.insert(BodySolve::targets(TALL)),
                            false => entity.insert(SolveHere),
                        };
                        // the first frame solves in place, or starts the task
                        let start = Instant::now();
                        app.update();
                        let first = start.elapsed();
                        first.max(longest_frame_until(&mut app, |app| {
                            app.world().get::<BodySolving>(body).is_none()
                                && app.world().get::<BodySolve>(body).is_none()
                                && app.world().get::<SolveHere>(body).is_none()
                        }))
                    })
                    .sum()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, recompute, walking, shared, main_thread);
criterion_main!(benches);

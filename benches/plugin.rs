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
#![expect(
    missing_docs,
    reason = "criterion_group! defines an undocumented public function"
)]

use bevy::asset::{AssetPlugin, AssetServer, Assets, Handle};
use bevy::mesh::MeshPlugin;
use bevy::prelude::*;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{
    BodyLod, BodyModelPlugin, BodyRender, BodyShape, BodyShapeMesh, BodySkeleton,
    BodySkeletonJoints, animation_clip,
};
use bevy_pca_body::rig::Motion;
use criterion::{Criterion, criterion_group, criterion_main};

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
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins.set(bevy::app::TaskPoolPlugin {
            // Bevy's default leaves one compute thread on a 2-core machine (one each for I/O and
            // async compute); the body system is compute work, so let it use both cores.
            task_pool_options: {
                let mut options = bevy::app::TaskPoolOptions::default();
                options.compute.min_threads = 2;
                options
            },
        }),
        AssetPlugin {
            file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/assets").into(),
            ..Default::default()
        },
        MeshPlugin,
        TransformPlugin,
        bevy::animation::AnimationPlugin,
        BodyModelPlugin::default().with_render(render),
    ));
    app.finish();
    app.cleanup();
    let handle: Handle<BodyModel> = app
        .world()
        .resource::<AssetServer>()
        .load("bodies/makehuman.pcabody");
    while !app
        .world()
        .resource::<Assets<BodyModel>>()
        .contains(&handle)
    {
        app.update();
    }
    let model = app
        .world()
        .resource::<Assets<BodyModel>>()
        .get(&handle)
        .unwrap()
        .clone();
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
                BodyShape::random(handle.clone(), 20, seed, Some(3.0)).expect("a valid clip");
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

criterion_group!(benches, recompute, walking, shared);
criterion_main!(benches);

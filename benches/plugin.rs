//! The recompute system in a headless app (no GPU): 1000 entities of the shipped model, with all
//! of them changed in a frame, and with one changed among them. A frame includes change
//! detection, parallel evaluation and normals, and the in-place write into each mesh.
#![expect(
    missing_docs,
    reason = "criterion_group! defines an undocumented public function"
)]

use bevy::asset::{AssetPlugin, AssetServer, Assets, Handle};
use bevy::mesh::MeshPlugin;
use bevy::prelude::*;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{BodyModelPlugin, BodyShape, BodyShapeMesh};
use criterion::{Criterion, criterion_group, criterion_main};

const ENTITIES: usize = 1000;

fn crowd_app() -> (App, Vec<Entity>) {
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
        BodyModelPlugin::default(),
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
    let entities: Vec<Entity> = (0..ENTITIES as u64)
        .map(|seed| {
            app.world_mut()
                .spawn(
                    BodyShape::random(handle.clone(), 20, seed, Some(3.0)).expect("a valid clip"),
                )
                .id()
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
        ENTITIES
    );
    (app, entities)
}

fn recompute(c: &mut Criterion) {
    let (mut app, entities) = crowd_app();
    let mut group = c.benchmark_group("recompute system, 1000 bodies of 13380 vertices");
    group.sample_size(20);
    let mut step = 0.0f32;
    group.bench_function("all 1000 changed", |b| {
        b.iter(|| {
            step += 0.01;
            for &e in &entities {
                app.world_mut()
                    .get_mut::<BodyShape>(e)
                    .unwrap()
                    .coefficients[0] = step.sin();
            }
            app.update();
        })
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
    group.finish();
}

criterion_group!(benches, recompute);
criterion_main!(benches);

//! The cost of a dressed body per reshape: 50 bodies, naked or wearing the work suit, short hair
//! and shoes, all reshaped in a frame, on the own-mesh path (the items fitted on the CPU, the
//! garments pushed out of the skin, or not) and on the shared-mesh path (the items' morph weights
//! are their body's: nothing to do per item), and with the default levels of detail (every drawn
//! level of the body and of its items reshaped). Headless, both cores.
#![expect(
    missing_docs,
    reason = "criterion_group! defines an undocumented public function"
)]

use bevy::asset::{AssetServer, Assets, Handle};
use bevy::prelude::*;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{
    BodyItem, BodyLod, BodyOutfit, BodyOutfitMeshes, BodyRender, BodyShape, BodyShapeMesh,
};
use criterion::{Criterion, criterion_group, criterion_main};

mod common;

const BODIES: usize = 50;

const OUTFIT: [&str; 3] = [
    "items/clothes/male_worksuit01/male_worksuit01.mhclo",
    "items/hair/short02/short02.mhclo",
    "items/clothes/shoes01/shoes01.mhclo",
];

/// `BODIES` bodies drawn as `render` says, dressed with `OUTFIT` (pushed out or not) or naked,
/// with the default [`BodyLod`] when `lod`.
fn app(render: BodyRender, dressed: Option<Option<f32>>, lod: bool) -> (App, Vec<Entity>) {
    let mut app = common::two_core_app(render);
    let server = app.world().resource::<AssetServer>().clone();
    let model: Handle<BodyModel> = server.load("bodies/makehuman.pcabody");
    let items: Vec<Handle<BodyItem>> = OUTFIT.iter().map(|p| server.load(*p)).collect();
    while !(app.world().resource::<Assets<BodyModel>>().contains(&model)
        && items
            .iter()
            .all(|i| app.world().resource::<Assets<BodyItem>>().contains(i)))
    {
        app.update();
    }
    let entities: Vec<Entity> = (0..BODIES as u64)
        .map(|seed| {
            let shape = BodyShape::sample(model.clone(), seed, 20, Some(3.0)).expect("a clip");
            let mut entity = app.world_mut().spawn(shape);
            if lod {
                entity.insert(BodyLod::default());
            }
            if let Some(push_out) = dressed {
                entity.insert(BodyOutfit::new(items.clone()).with_push_out(push_out));
            }
            entity.id()
        })
        .collect();
    for _ in 0..4 {
        app.update();
    }
    let world = app.world_mut();
    assert_eq!(world.query::<&BodyShapeMesh>().iter(world).count(), BODIES);
    if dressed.is_some() {
        let worn: usize = world
            .query::<&BodyOutfitMeshes>()
            .iter(world)
            .map(|o| o.entities().count())
            .sum();
        assert_eq!(worn, BODIES * OUTFIT.len());
    }
    (app, entities)
}

fn reshape(c: &mut Criterion) {
    let mut group = c.benchmark_group("50 bodies reshaped in a frame");
    group.sample_size(20);
    let pushed = Some(Some(bevy_pca_body::plugin::DEFAULT_PUSH_OUT));
    for (name, render, dressed, lod) in [
        ("own mesh, naked", BodyRender::OwnMesh, None, false),
        (
            "own mesh, suit + hair + shoes (MakeHuman's fit)",
            BodyRender::OwnMesh,
            Some(None),
            false,
        ),
        (
            "own mesh, suit + hair + shoes, pushed out",
            BodyRender::OwnMesh,
            pushed,
            false,
        ),
        (
            "own mesh, naked, 4 levels of detail",
            BodyRender::OwnMesh,
            None,
            true,
        ),
        (
            "own mesh, suit + hair + shoes, pushed out, 4 levels of detail",
            BodyRender::OwnMesh,
            pushed,
            true,
        ),
        ("shared mesh, naked", BodyRender::SharedMesh, None, false),
        (
            "shared mesh, suit + hair + shoes",
            BodyRender::SharedMesh,
            Some(None),
            false,
        ),
    ] {
        let (mut app, entities) = app(render, dressed, lod);
        let mut step = 0.0f32;
        group.bench_function(name, |b| {
            b.iter(|| {
                step += 0.01;
                for &e in &entities {
                    let mut shape = app.world_mut().get_mut::<BodyShape>(e).unwrap();
                    shape.coefficients[0] = step.sin();
                }
                app.update();
            });
        });
    }
    group.finish();
}

criterion_group!(benches, reshape);
criterion_main!(benches);

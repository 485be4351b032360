//! A body's lifecycle in a headless app: the embedded default model in a game with no `assets/`,
//! the entity events (built, rebuilt, skeleton ready, load failed), and an attachment on
//! `hand_r` that survives every kind of rebuild.

mod common;

use std::path::Path;

use bevy::asset::{AssetServer, Assets, Handle};
use bevy::mesh::Mesh;
use bevy::mesh::skinning::SkinnedMesh;
use bevy::prelude::*;
use bevy_pca_body::io;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{
    BodyBuilt, BodyLod, BodyModelFailed, BodyModelPlugin, BodyRender, BodyShape, BodyShapeMesh,
    BodySkeleton, BodySkeletonJoints, BodySkeletonReady, DEFAULT_MODEL,
};
use common::{headless_app, settle, update_until};

const SHIPPED: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/bodies/makehuman.pcabody"
);

/// What the global observers saw, in order.
#[derive(Resource, Default)]
struct Seen {
    built: Vec<(Entity, bool)>,
    skeletons: Vec<(Entity, bool)>,
    failed: Vec<(Entity, String)>,
}

/// A headless app whose asset folder is `root`, with observers recording the lifecycle events.
fn app(root: &Path) -> App {
    let mut app = headless_app(root.to_str().unwrap(), BodyModelPlugin::default());
    app.init_resource::<Seen>()
        .add_observer(|e: On<BodyBuilt>, mut seen: ResMut<Seen>| {
            seen.built.push((e.entity, e.rebuilt));
        })
        .add_observer(|e: On<BodySkeletonReady>, mut seen: ResMut<Seen>| {
            seen.skeletons.push((e.entity, e.kept_joints));
        })
        .add_observer(|e: On<BodyModelFailed>, mut seen: ResMut<Seen>| {
            seen.failed.push((e.entity, e.error.to_string()));
        });
    app
}

fn take_seen(app: &mut App) -> Seen {
    std::mem::take(&mut *app.world_mut().resource_mut::<Seen>())
}

#[test]
fn the_embedded_model_draws_a_body_in_a_game_without_an_assets_folder() {
    let empty = tempfile::tempdir().unwrap();
    let mut app = app(empty.path());
    let model: Handle<BodyModel> = app.world().resource::<AssetServer>().load(DEFAULT_MODEL);
    let body = app
        .world_mut()
        .spawn(BodyShape::new(model.clone(), vec![1.5, -1.0, 0.5]))
        .id();
    update_until(&mut app, 3000, |app| {
        app.world().get::<BodyShapeMesh>(body).is_some()
            && !app.world().resource::<Seen>().built.is_empty()
    });
    let seen = take_seen(&mut app);
    assert_eq!(seen.built, [(body, false)], "one BodyBuilt, a first build");
    assert!(seen.failed.is_empty());
    // the embedded bytes are the shipped file
    let shipped = io::read_model(Path::new(SHIPPED)).unwrap();
    let models = app.world().resource::<Assets<BodyModel>>();
    let embedded = models.get(&model).unwrap();
    assert_eq!(embedded.mean(), shipped.mean());
    assert_eq!(embedded.component_count(), shipped.component_count());
    // and the entity's mesh is that model's body: its first position is the evaluated one
    let mut positions = vec![[0.0; 3]; shipped.vertex_count()];
    shipped
        .evaluate(&[1.5, -1.0, 0.5], &mut Default::default(), &mut positions)
        .unwrap();
    let handle = app
        .world()
        .get::<BodyShapeMesh>(body)
        .unwrap()
        .mesh()
        .clone();
    let mesh = app.world().resource::<Assets<Mesh>>().get(&handle).unwrap();
    let drawn = mesh
        .attribute(Mesh::ATTRIBUTE_POSITION)
        .unwrap()
        .as_float3()
        .unwrap();
    let lowest = drawn.iter().map(|p| p[1]).fold(f32::MAX, f32::min);
    let expected = positions.iter().map(|p| p[1]).fold(f32::MAX, f32::min);
    assert!((lowest - expected).abs() < 1e-5, "{lowest} vs {expected}");
    // a reshape is not a rebuild: no second BodyBuilt
    app.world_mut()
        .get_mut::<BodyShape>(body)
        .unwrap()
        .coefficients[0] = -2.0;
    settle(&mut app);
    assert!(take_seen(&mut app).built.is_empty());
}

#[test]
fn a_model_that_fails_to_load_is_an_event_on_the_body_once() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("broken.pcabody"), b"not a model at all").unwrap();
    let mut app = app(dir.path());
    let model: Handle<BodyModel> = app.world().resource::<AssetServer>().load("broken.pcabody");
    let body = app
        .world_mut()
        .spawn(BodyShape::mean(model))
        .observe(|e: On<BodyModelFailed>, mut commands: Commands| {
            commands.entity(e.entity).insert(Name::new("failed"));
        })
        .id();
    update_until(&mut app, 3000, |app| {
        app.world().get::<Name>(body).is_some()
    });
    settle(&mut app);
    let seen = take_seen(&mut app);
    assert_eq!(seen.failed.len(), 1, "{:?}", seen.failed);
    assert_eq!(seen.failed[0].0, body);
    assert!(
        seen.failed[0].1.contains("pcabody"),
        "the error names the file: {}",
        seen.failed[0].1
    );
    assert!(seen.built.is_empty());
    assert!(app.world().get::<BodyShapeMesh>(body).is_none());
}

/// The shipped model with `edit` applied, written to `dir/body.pcabody` (atomically, so a
/// reload never reads half a file).
fn write_variant(dir: &Path, edit: impl FnOnce(&mut bevy_pca_body::model::BodyModelParts)) {
    let mut parts = io::read_model(Path::new(SHIPPED)).unwrap().into_parts();
    edit(&mut parts);
    io::write_model(
        &dir.join("body.pcabody"),
        &BodyModel::from_parts(parts).unwrap(),
    )
    .unwrap();
}

/// The joint named `name` of the body's current skeleton.
fn joint(app: &App, body: Entity, name: &str) -> Entity {
    app.world()
        .get::<BodySkeletonJoints>(body)
        .expect("a skeleton")
        .joint(name)
        .unwrap_or_else(|| panic!("no joint {name}"))
}

/// After a rebuild: the body is bound to the joints of its current skeleton, and the sword
/// hangs on `parent`.
fn assert_bound(app: &App, body: Entity, sword: Entity, parent: Entity) {
    let joints = app.world().get::<BodySkeletonJoints>(body).unwrap();
    let skinned = app.world().get::<SkinnedMesh>(body).expect("skinned again");
    assert_eq!(skinned.joints, joints.joints());
    assert!(
        app.world().get_entity(sword).is_ok(),
        "the sword was despawned"
    );
    assert_eq!(app.world().get::<ChildOf>(sword).unwrap().parent(), parent);
}

#[test]
fn a_sword_on_hand_r_survives_every_rebuild() {
    let dir = tempfile::tempdir().unwrap();
    write_variant(dir.path(), |_| {});
    let mut app = app(dir.path());
    let model: Handle<BodyModel> = app.world().resource::<AssetServer>().load("body.pcabody");
    let body = app
        .world_mut()
        .spawn((BodyShape::new(model, vec![1.0, -0.5]), BodySkeleton))
        .id();
    update_until(&mut app, 3000, |app| {
        app.world().get::<SkinnedMesh>(body).is_some()
    });
    settle(&mut app);
    let seen = take_seen(&mut app);
    assert_eq!(seen.built, [(body, false)]);
    assert_eq!(
        seen.skeletons,
        [(body, false)],
        "new joints, the first ones"
    );
    let hand = joint(&app, body, "hand_r");
    let joints: Vec<Entity> = app
        .world()
        .get::<BodySkeletonJoints>(body)
        .unwrap()
        .joints()
        .to_vec();
    let sword = app
        .world_mut()
        .spawn((Name::new("sword"), Transform::default(), ChildOf(hand)))
        .id();

    // each rebuild with the same rig keeps the joints, so the sword stays on the same entity
    let same_rig: [(&str, Rebuild); 4] = [
        ("levels of detail", |app, body| {
            app.world_mut().entity_mut(body).insert(BodyLod::default());
        }),
        ("the shared mesh", |app, body| {
            app.world_mut()
                .entity_mut(body)
                .insert(BodyRender::SharedMesh);
        }),
        ("a model reload under the shared mesh", |app, _| {
            let dir = app.world().resource::<ModelDir>().0.clone();
            write_variant(&dir, |parts| {
                parts.mean.iter_mut().for_each(|p| p[1] += 0.05)
            });
            app.world().resource::<AssetServer>().reload("body.pcabody");
        }),
        ("back to its own mesh", |app, body| {
            app.world_mut().entity_mut(body).insert(BodyRender::OwnMesh);
        }),
    ];
    app.insert_resource(ModelDir(dir.path().to_path_buf()));
    for (what, rebuild) in same_rig {
        rebuild(&mut app, body);
        update_until(&mut app, 3000, |app| {
            !app.world().resource::<Seen>().skeletons.is_empty()
        });
        settle(&mut app);
        let seen = take_seen(&mut app);
        assert_eq!(seen.built, [(body, true)], "{what}: one rebuild");
        assert_eq!(seen.skeletons, [(body, true)], "{what}: the joints kept");
        assert_eq!(
            app.world()
                .get::<BodySkeletonJoints>(body)
                .unwrap()
                .joints(),
            joints,
            "{what}"
        );
        assert_bound(&app, body, sword, hand);
    }

    // a new topology (no UV seams: fewer render vertices), the same rig
    let vertices = |app: &App| {
        let handle = app
            .world()
            .get::<BodyShapeMesh>(body)
            .unwrap()
            .mesh()
            .clone();
        let meshes = app.world().resource::<Assets<Mesh>>();
        meshes.get(&handle).unwrap().count_vertices()
    };
    let before = vertices(&app);
    let seen = reload_variant(&mut app, dir.path(), |parts| {
        parts.topology.uv_indices.iter_mut().for_each(|i| *i = 0);
    });
    assert_eq!(seen.built, [(body, true)], "the new topology: one rebuild");
    assert_eq!(seen.skeletons, [(body, true)]);
    let after = vertices(&app);
    assert!(
        after < before,
        "{after} render vertices, not fewer than {before}"
    );
    assert_bound(&app, body, sword, hand);

    // another rig (a bone above the hand renamed): new joints, the sword moves to the new hand_r
    let seen = reload_variant(&mut app, dir.path(), |parts| {
        rename(parts, "spine_01", "spine_1")
    });
    assert_eq!(seen.skeletons, [(body, false)], "another rig: new joints");
    let new_hand = joint(&app, body, "hand_r");
    assert_ne!(new_hand, hand);
    assert!(
        app.world().get_entity(hand).is_err(),
        "the old joints are gone"
    );
    assert_eq!(
        app.world().get::<Name>(new_hand).unwrap().as_str(),
        "hand_r"
    );
    assert_bound(&app, body, sword, new_hand);

    // a rig without hand_r: the sword hangs on the body (and a warning says so)
    reload_variant(&mut app, dir.path(), |parts| {
        rename(parts, "hand_r", "right_hand")
    });
    assert!(app.world().get_entity(new_hand).is_err());
    assert_bound(&app, body, sword, body);
}

/// Renames the rig's bone `from` to `to`.
fn rename(parts: &mut bevy_pca_body::model::BodyModelParts, from: &str, to: &str) {
    let bones = &mut parts.rig.as_mut().unwrap().bones;
    bones.iter_mut().find(|b| b.name == from).unwrap().name = to.into();
}

/// Writes the shipped model with `edit` over `dir/body.pcabody`, reloads it, runs until a
/// skeleton is bound again and returns what the observers saw.
fn reload_variant(
    app: &mut App,
    dir: &Path,
    edit: impl FnOnce(&mut bevy_pca_body::model::BodyModelParts),
) -> Seen {
    write_variant(dir, edit);
    app.world().resource::<AssetServer>().reload("body.pcabody");
    update_until(app, 3000, |app| {
        !app.world().resource::<Seen>().skeletons.is_empty()
    });
    settle(app);
    take_seen(app)
}

/// A change that rebuilds a body.
type Rebuild = fn(&mut App, Entity);

/// The folder the shipped-model variants are written to.
#[derive(Resource)]
struct ModelDir(std::path::PathBuf);

#[test]
fn the_loader_makes_the_built_in_clips_and_takes_its_settings() {
    use bevy::animation::AnimationClip;
    use bevy_pca_body::plugin::{BodyLodMeshes, BodyModelAssetLabel, BodyModelLoaderSettings};
    use bevy_pca_body::rig::Motion;
    let dir = tempfile::tempdir().unwrap();
    write_variant(dir.path(), |_| {});
    for copy in ["plain.pcabody", "shared.pcabody"] {
        std::fs::copy(dir.path().join("body.pcabody"), dir.path().join(copy)).unwrap();
    }
    let mut app = app(dir.path());
    let server = app.world().resource::<AssetServer>().clone();
    let walk: Handle<AnimationClip> = server.load("body.pcabody#Clip/walk");
    let model: Handle<BodyModel> = server.load("body.pcabody");
    // the same file loaded with no levels of detail
    let plain: Handle<BodyModel> = server
        .load_builder()
        .with_settings(|s: &mut BodyModelLoaderSettings| s.lod_ratios = Some(Vec::new()))
        .load("plain.pcabody");
    // and once prepared for the shared-mesh path
    let shared: Handle<BodyModel> = server
        .load_builder()
        .with_settings(|s: &mut BodyModelLoaderSettings| s.render = Some(BodyRender::SharedMesh))
        .load("shared.pcabody");
    let bodies = [model.clone(), plain].map(|m| {
        app.world_mut()
            .spawn((BodyShape::mean(m), BodyLod::default()))
            .id()
    });
    let shared_body = app
        .world_mut()
        .spawn((BodyShape::mean(shared), BodyRender::SharedMesh))
        .id();
    update_until(&mut app, 3000, |app| {
        app.world()
            .resource::<Assets<AnimationClip>>()
            .contains(&walk)
            && bodies
                .iter()
                .chain([&shared_body])
                .all(|&b| app.world().get::<BodyShapeMesh>(b).is_some())
    });
    settle(&mut app);
    // the shared body draws the mesh the loader made; the other loads made none
    let loader_made: Handle<Mesh> = server
        .get_handle("shared.pcabody#SharedMesh/0")
        .expect("the loader made the shared mesh");
    let drawn = app.world().get::<Mesh3d>(shared_body).unwrap();
    assert_eq!(drawn.id(), loader_made.id());
    let meshes = app.world().resource::<Assets<Mesh>>();
    assert!(meshes.get(&loader_made).unwrap().morph_targets().is_some());
    for other in ["body.pcabody", "plain.pcabody"] {
        let label = BodyModelAssetLabel::SharedMesh(0).from_asset(other);
        assert!(server.get_handle::<Mesh>(label).is_none(), "{other}");
    }
    let clips = app.world().resource::<Assets<AnimationClip>>();
    let clip = clips.get(&walk).unwrap();
    let models = app.world().resource::<Assets<BodyModel>>();
    let loaded = models.get(&model).unwrap();
    let expected = Motion::Walk.clip(loaded).unwrap();
    assert_eq!(clip.duration(), expected.duration());
    let bones = loaded.rig().unwrap().bones.len();
    assert_eq!(clip.curves().len(), bones, "one target a bone");
    // the default levels of detail for one, none for the other
    let levels = |b: Entity| {
        app.world()
            .get::<BodyLodMeshes>(b)
            .map_or(0, |l| l.entities().count())
    };
    assert_eq!(levels(bodies[0]), 3);
    assert_eq!(levels(bodies[1]), 0);
}

#[test]
fn a_solve_runs_off_the_frame_and_ends_in_an_event() {
    use bevy_pca_body::geometry::Measurement;
    use bevy_pca_body::plugin::{BodySolve, BodySolved, BodySolving};
    use bevy_pca_body::semantic::Target;
    let empty = tempfile::tempdir().unwrap();
    let mut app = app(empty.path());
    let model: Handle<BodyModel> = app.world().resource::<AssetServer>().load(DEFAULT_MODEL);
    let tall = [
        Target::new(Measurement::Stature, 1.80),
        Target::new(Measurement::Mass, 75.0),
    ];
    let giant = [Target::new(Measurement::Stature, 3.0)];
    let ends = |app: &mut App, body: Entity| {
        app.world_mut()
            .entity_mut(body)
            .observe(|e: On<BodySolved>, mut commands: Commands| {
                let name = match &e.result {
                    Ok(()) => "solved".to_string(),
                    Err(error) => error.to_string(),
                };
                commands.entity(e.entity).insert(Name::new(name));
            });
    };
    let a = app
        .world_mut()
        .spawn((
            BodyShape::new(model.clone(), vec![0.5]),
            BodySolve::targets(tall),
        ))
        .id();
    let b = app
        .world_mut()
        .spawn((
            BodyShape::new(model.clone(), vec![0.5]),
            BodySolve::targets(giant),
        ))
        .id();
    ends(&mut app, a);
    ends(&mut app, b);
    let mut seen_solving = false;
    update_until(&mut app, 5000, |app| {
        seen_solving |= app.world().get::<BodySolving>(a).is_some();
        [a, b].iter().all(|&e| app.world().get::<Name>(e).is_some())
    });
    assert!(seen_solving, "the solve ran across frames");
    assert!(app.world().get::<BodySolving>(a).is_none());
    assert_eq!(app.world().get::<Name>(a).unwrap().as_str(), "solved");
    let failed = app.world().get::<Name>(b).unwrap().as_str().to_string();
    assert!(failed.contains("out of reach"), "{failed}");
    let models = app.world().resource::<Assets<BodyModel>>();
    let model = models.get(&model).unwrap();
    let shape = app.world().get::<BodyShape>(a).unwrap();
    let measured = model.measure(&shape.coefficients).unwrap();
    assert!(
        (measured.stature - 1.80).abs() < 1e-3,
        "{}",
        measured.stature
    );
    assert!((measured.mass - 75.0).abs() < 0.1, "{}", measured.mass);
    assert_eq!(
        app.world().get::<BodyShape>(b).unwrap().coefficients,
        [0.5],
        "left as it was"
    );
}

#[test]
fn a_variety_request_is_drawn_off_the_frame() {
    use bevy_pca_body::plugin::{BodyVariety, BodyVarietyReady, BodyVarietyRequest};
    use bevy_pca_body::semantic::VarietyOptions;
    let empty = tempfile::tempdir().unwrap();
    let mut app = app(empty.path());
    let model: Handle<BodyModel> = app.world().resource::<AssetServer>().load(DEFAULT_MODEL);
    let options = VarietyOptions::default().count(6).seed(3);
    let request = app
        .world_mut()
        .spawn(BodyVarietyRequest {
            model: model.clone(),
            options: options.clone(),
        })
        .observe(|e: On<BodyVarietyReady>, mut commands: Commands| {
            commands.entity(e.entity).insert(Name::new("ready"));
        })
        .id();
    update_until(&mut app, 5000, |app| {
        app.world().get::<Name>(request).is_some()
    });
    let drawn = app
        .world()
        .get::<BodyVariety>(request)
        .unwrap()
        .0
        .clone()
        .unwrap();
    let models = app.world().resource::<Assets<BodyModel>>();
    let direct = models
        .get(&model)
        .unwrap()
        .sample_variety(&options)
        .unwrap();
    assert_eq!(drawn, direct, "the same bodies as drawn in place");
    assert_eq!(drawn.bodies.len(), 6);
}

#[test]
fn what_a_game_saves_round_trips_through_serde() {
    use bevy_pca_body::plugin::{BodyModelSettings, ReshapeBudget, SavedBodyShape};
    let empty = tempfile::tempdir().unwrap();
    let app = app(empty.path());
    let server = app.world().resource::<AssetServer>().clone();
    let shape = BodyShape::new(server.load(DEFAULT_MODEL), vec![1.0, -0.5]);
    let json = serde_json::to_string(&shape.to_saved().unwrap()).unwrap();
    assert!(json.contains(DEFAULT_MODEL), "{json}");
    let saved: SavedBodyShape = serde_json::from_str(&json).unwrap();
    assert_eq!(
        saved.load(&server),
        shape,
        "the same model handle and coefficients"
    );
    // a model added by hand has no path to save
    let by_hand = Handle::<BodyModel>::default();
    assert!(BodyShape::mean(by_hand).to_saved().is_none());
    // the components and the settings resource
    let lod = BodyLod::fixed(2);
    let back: BodyLod = serde_json::from_str(&serde_json::to_string(&lod).unwrap()).unwrap();
    assert_eq!(back, lod);
    let render: BodyRender = serde_json::from_str("\"SharedMesh\"").unwrap();
    assert_eq!(render, BodyRender::SharedMesh);
    let settings = app.world().resource::<BodyModelSettings>().clone();
    let mut changed = settings.clone();
    changed.reshape_budget = ReshapeBudget::Time(std::time::Duration::from_millis(4));
    let text = serde_json::to_string(&changed).unwrap();
    let back: BodyModelSettings = serde_json::from_str(&text).unwrap();
    assert_eq!(back, changed);
    assert_ne!(back, settings);
}

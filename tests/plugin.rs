//! The plugin in a headless app (no GPU, no window): loading, per-entity meshes, change
//! detection, bad coefficients, broken files, despawn and hot reload.

mod common;

use std::collections::HashSet;
use std::path::Path;
use std::time::Duration;

use bevy::asset::{AssetEvent, AssetServer, Assets, Handle, LoadState};
use bevy::mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy::mesh::{Mesh, VertexAttributeValues};
use bevy::prelude::*;
use bevy_pca_body::geometry::Measurement;
use bevy_pca_body::geometry::{NormalScratch, NormalSolver, RenderLayout};
use bevy_pca_body::io;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{
    BodyModelLoaderError, BodyModelPlugin, BodyModelSettings, BodyReshapeBacklog, BodyShape,
    BodyShapeMesh, BodyShapeMeshRebuilt, BodySkeleton, BodySkeletonJoints, ReshapeBudget,
    animation_clip,
};
use bevy_pca_body::rig::Motion;
use bevy_pca_body::semantic::{Target, TargetOptions};
use common::{ASSETS, headless_app, load_model, model_of, settle, update_until};

const SHIPPED: &str = "bodies/makehuman.pcabody";

fn app(asset_root: &str) -> App {
    app_with(asset_root, BodyModelPlugin::default())
}

fn app_with(asset_root: &str, plugin: BodyModelPlugin) -> App {
    headless_app(asset_root, plugin)
}

fn shipped_app() -> App {
    app(ASSETS)
}

fn load(app: &mut App, path: &str) -> Handle<BodyModel> {
    load_model(app, path)
}

fn mesh_positions(app: &App, entity: Entity) -> Vec<[f32; 3]> {
    mesh_attribute(app, entity, Mesh::ATTRIBUTE_POSITION)
}

/// A three-float attribute of the entity's own mesh.
fn mesh_attribute(
    app: &App,
    entity: Entity,
    attribute: bevy::mesh::MeshVertexAttribute,
) -> Vec<[f32; 3]> {
    let body = app
        .world()
        .get::<BodyShapeMesh>(entity)
        .expect("a body mesh");
    let mesh = app
        .world()
        .resource::<Assets<Mesh>>()
        .get(body.mesh())
        .expect("the mesh asset");
    match mesh.attribute(attribute) {
        Some(VertexAttributeValues::Float32x3(p)) => p.clone(),
        other => panic!("{}: {other:?}", attribute.name),
    }
}

fn assert_mesh_is_model_body(
    app: &App,
    entity: Entity,
    handle: &Handle<BodyModel>,
    coefficients: &[f32],
) {
    let model = app
        .world()
        .resource::<Assets<BodyModel>>()
        .get(handle)
        .unwrap();
    let expected = model.evaluate_to_vec(coefficients).unwrap();
    let layout = RenderLayout::new(model.topology());
    let positions = mesh_positions(app, entity);
    assert_eq!(positions.len(), layout.vertex_count());
    for (p, &v) in positions.iter().zip(&layout.render_to_model) {
        for a in 0..3 {
            assert!(
                (p[a] - expected[v as usize][a]).abs() <= 1e-5,
                "render vertex of model vertex {v}"
            );
        }
    }
    // the normals: the plain solver on the plain evaluation, at each render vertex
    let mut reference = vec![[0.0; 3]; expected.len()];
    NormalSolver::new(model.topology()).compute(
        &expected,
        &mut NormalScratch::default(),
        &mut reference,
    );
    let normals = mesh_attribute(app, entity, Mesh::ATTRIBUTE_NORMAL);
    for (n, &v) in normals.iter().zip(&layout.render_to_model) {
        let r = reference[v as usize];
        let error = (0..3).map(|a| (n[a] - r[a]).abs()).fold(0.0, f32::max);
        assert!(
            error <= 1e-5,
            "normal at model vertex {v}: {n:?} against {r:?}"
        );
    }
}

#[test]
fn entity_mesh_is_the_model_evaluation_and_the_mean_mesh_is_a_sub_asset() {
    let mut app = shipped_app();
    let handle = load(&mut app, SHIPPED);
    let coefficients = vec![1.5, -1.0, 0.5, 2.0, -0.3];
    let entity = app
        .world_mut()
        .spawn(BodyShape::new(handle.clone(), coefficients.clone()))
        .id();
    settle(&mut app);
    assert_mesh_is_model_body(&app, entity, &handle, &coefficients);
    let body = app.world().get::<BodyShapeMesh>(entity).unwrap();
    assert_eq!(
        app.world().get::<Mesh3d>(entity).unwrap().0,
        *body.mesh(),
        "the entity renders its own mesh"
    );
    assert!(
        app.world().get::<Visibility>(entity).is_some()
            && app.world().get::<Transform>(entity).is_some()
    );
    // normals are unit length and point away from the body's vertical axis on the torso
    let mesh = app
        .world()
        .resource::<Assets<Mesh>>()
        .get(body.mesh())
        .unwrap();
    let Some(VertexAttributeValues::Float32x3(normals)) = mesh.attribute(Mesh::ATTRIBUTE_NORMAL)
    else {
        panic!()
    };
    assert!(
        normals
            .iter()
            .all(|n| ((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-4)
    );
    // the mean as a labeled sub-asset
    let mean: Handle<Mesh> = app
        .world()
        .resource::<AssetServer>()
        .load(format!("{SHIPPED}#Mesh"));
    let m = mean.clone();
    update_until(&mut app, 500, move |app| {
        app.world().resource::<Assets<Mesh>>().contains(&m)
    });
    let model = app
        .world()
        .resource::<Assets<BodyModel>>()
        .get(&handle)
        .unwrap();
    let mean_mesh = app.world().resource::<Assets<Mesh>>().get(&mean).unwrap();
    assert_eq!(
        mean_mesh.count_vertices(),
        RenderLayout::new(model.topology()).vertex_count()
    );
    // a second entity gets a mesh of its own
    let other = app.world_mut().spawn(BodyShape::mean(handle.clone())).id();
    settle(&mut app);
    assert_ne!(
        app.world().get::<BodyShapeMesh>(other).unwrap().mesh(),
        app.world().get::<BodyShapeMesh>(entity).unwrap().mesh()
    );
    assert_mesh_is_model_body(&app, other, &handle, &[]);
}

#[derive(Resource, Default)]
struct ModifiedMeshes(Vec<AssetId<Mesh>>, Vec<Entity>);

fn record(
    mut events: MessageReader<AssetEvent<Mesh>>,
    mut rebuilt: MessageReader<BodyShapeMeshRebuilt>,
    mut seen: ResMut<ModifiedMeshes>,
) {
    for event in events.read() {
        if let AssetEvent::Modified { id } = event {
            seen.0.push(*id);
        }
    }
    seen.1.extend(rebuilt.read().map(|r| r.entity));
}

#[test]
fn changing_one_entity_rewrites_only_its_mesh() {
    let mut app = shipped_app();
    app.init_resource::<ModifiedMeshes>()
        .add_systems(Last, record);
    let handle = load(&mut app, SHIPPED);
    let entities: Vec<Entity> = (0..3)
        .map(|i| {
            app.world_mut()
                .spawn(BodyShape::sample(handle.clone(), i, 10, Some(3.0)).expect("a valid clip"))
                .id()
        })
        .collect();
    settle(&mut app);
    app.world_mut().resource_mut::<ModifiedMeshes>().0.clear();
    app.world_mut().resource_mut::<ModifiedMeshes>().1.clear();
    settle(&mut app);
    assert!(
        app.world().resource::<ModifiedMeshes>().0.is_empty(),
        "nothing changed, nothing rewritten"
    );
    app.world_mut()
        .get_mut::<BodyShape>(entities[1])
        .unwrap()
        .coefficients[0] = 2.5;
    app.update();
    let seen = app.world().resource::<ModifiedMeshes>();
    let mesh = app
        .world()
        .get::<BodyShapeMesh>(entities[1])
        .unwrap()
        .mesh()
        .id();
    assert_eq!(
        seen.0,
        vec![mesh],
        "exactly one Modified mesh event, for the changed entity"
    );
    assert_eq!(seen.1, vec![entities[1]], "one rebuilt message, naming it");
    let mut c = app
        .world()
        .get::<BodyShape>(entities[1])
        .unwrap()
        .coefficients
        .clone();
    c[0] = 2.5;
    assert_mesh_is_model_body(&app, entities[1], &handle, &c);
}

#[test]
fn bad_coefficients_keep_the_last_good_shape() {
    let mut app = shipped_app();
    let handle = load(&mut app, SHIPPED);
    let entity = app
        .world_mut()
        .spawn(BodyShape::new(handle.clone(), vec![1.0, 1.0]))
        .id();
    settle(&mut app);
    let good = mesh_positions(&app, entity);
    app.world_mut()
        .get_mut::<BodyShape>(entity)
        .unwrap()
        .coefficients = vec![0.5; 500];
    settle(&mut app);
    assert_eq!(
        mesh_positions(&app, entity),
        good,
        "too many coefficients: unchanged"
    );
    app.world_mut()
        .get_mut::<BodyShape>(entity)
        .unwrap()
        .coefficients = vec![0.5, f32::NAN];
    settle(&mut app);
    assert_eq!(mesh_positions(&app, entity), good, "NaN: unchanged");
    app.world_mut()
        .get_mut::<BodyShape>(entity)
        .unwrap()
        .coefficients = vec![-1.0];
    settle(&mut app);
    assert_mesh_is_model_body(&app, entity, &handle, &[-1.0]);
}

#[test]
fn broken_model_files_fail_to_load_with_the_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets")
            .join(SHIPPED),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("truncated.pcabody"),
        &shipped[..shipped.len() / 2],
    )
    .unwrap();
    let mut corrupt = shipped.clone();
    corrupt[..8].copy_from_slice(b"GARBAGE!");
    std::fs::write(dir.path().join("corrupt.pcabody"), &corrupt).unwrap();
    let mut app = app(dir.path().to_str().unwrap());
    for name in ["truncated.pcabody", "corrupt.pcabody"] {
        let handle: Handle<BodyModel> = app.world().resource::<AssetServer>().load(name);
        let entity = app.world_mut().spawn(BodyShape::mean(handle.clone())).id();
        let h = handle.clone();
        update_until(&mut app, 2000, move |app| {
            matches!(
                app.world().resource::<AssetServer>().get_load_state(&h),
                Some(LoadState::Failed(_))
            )
        });
        let Some(LoadState::Failed(err)) = app
            .world()
            .resource::<AssetServer>()
            .get_load_state(&handle)
        else {
            panic!()
        };
        let text = err.to_string();
        assert!(text.contains(name), "the error names the file: {text}");
        assert!(
            matches!(&*err, bevy::asset::AssetLoadError::AssetLoaderError(e) if e.error().downcast_ref::<BodyModelLoaderError>().is_some()),
            "{err:?}"
        );
        settle(&mut app);
        assert!(
            app.world().get::<BodyShapeMesh>(entity).is_none(),
            "the entity waits without a mesh"
        );
    }
}

#[test]
fn despawning_frees_the_meshes() {
    let mut app = shipped_app();
    let handle = load(&mut app, SHIPPED);
    settle(&mut app);
    let before = app.world().resource::<Assets<Mesh>>().len();
    for cycle in 0..1000u64 {
        let entity = app
            .world_mut()
            .spawn(BodyShape::sample(handle.clone(), cycle, 5, None).expect("a valid clip"))
            .id();
        app.update();
        assert!(app.world().get::<BodyShapeMesh>(entity).is_some());
        app.world_mut().despawn(entity);
    }
    settle(&mut app);
    assert_eq!(app.world().resource::<Assets<Mesh>>().len(), before);
}

#[test]
fn reloading_the_model_file_reshapes_live_entities() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("body.pcabody");
    let shipped = io::read_model(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets")
            .join(SHIPPED),
    )
    .unwrap();
    io::write_model(&path, &shipped).unwrap();
    let mut app = app(dir.path().to_str().unwrap());
    let handle = load(&mut app, "body.pcabody");
    let entity = app
        .world_mut()
        .spawn(BodyShape::new(handle.clone(), vec![1.0]))
        .id();
    settle(&mut app);
    let before = mesh_positions(&app, entity);
    // The same model lifted by 10 cm, written over the file, then reloaded.
    let mut parts = shipped.into_parts();
    for p in &mut parts.mean {
        p[1] += 0.1;
    }
    let lifted = BodyModel::from_parts(parts).unwrap();
    io::write_model(&path, &lifted).unwrap();
    app.world().resource::<AssetServer>().reload("body.pcabody");
    update_until(&mut app, 2000, |app| {
        (mesh_positions(app, entity)[0][1] - before[0][1] - 0.1).abs() < 1e-4
    });
    assert_mesh_is_model_body(&app, entity, &handle, &[1.0]);
}

#[test]
fn semantic_targets_reshape_the_entity_mesh() {
    let mut app = shipped_app();
    let handle = load(&mut app, SHIPPED);
    let entity = app.world_mut().spawn(BodyShape::mean(handle.clone())).id();
    settle(&mut app);
    let targets = [
        Target::new(Measurement::Stature, 1.80),
        Target::new(Measurement::Mass, 75.0),
    ];
    let model = app
        .world()
        .resource::<Assets<BodyModel>>()
        .get(&handle)
        .unwrap()
        .clone();
    app.world_mut()
        .get_mut::<BodyShape>(entity)
        .unwrap()
        .apply_targets(&model, &targets, &TargetOptions::default())
        .unwrap();
    settle(&mut app);
    let positions = mesh_positions(&app, entity);
    let (lo, hi) = positions.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
        (lo.min(p[1]), hi.max(p[1]))
    });
    assert!((hi - lo - 1.80).abs() < 1e-3, "mesh stature {}", hi - lo);
    let shape = app.world().get::<BodyShape>(entity).unwrap();
    assert!((shape.measure(&model).unwrap().mass - 75.0).abs() < 0.1);
    // an unreachable request leaves the body as it was
    let before = shape.coefficients.clone();
    let mut shape = app.world_mut().get_mut::<BodyShape>(entity).unwrap();
    let giant = [Target::new(Measurement::Stature, 3.0)];
    assert!(
        shape
            .apply_targets(&model, &giant, &TargetOptions::default())
            .is_err()
    );
    assert_eq!(shape.coefficients, before);
}

/// The headless app with transforms and animation, for skeletons.
fn animated_app() -> App {
    shipped_app()
}

#[test]
fn a_skeleton_entity_in_its_rest_pose_draws_the_unposed_body_on_the_ground() {
    let mut app = animated_app();
    let handle = load(&mut app, SHIPPED);
    let coefficients = vec![1.0, -2.0, 0.5];
    let entity = app
        .world_mut()
        .spawn((
            BodyShape::new(handle.clone(), coefficients.clone()),
            BodySkeleton,
        ))
        .id();
    update_until(&mut app, 50, |app| {
        app.world().get::<BodySkeletonJoints>(entity).is_some()
    });
    settle(&mut app);
    let model = model_of(&app, &handle);
    let rest = model.evaluate_to_vec(&coefficients).unwrap();
    let ground = model.rest_skeleton(&coefficients).unwrap().ground_offset;
    let layout = RenderLayout::new(model.topology());
    let drawn = common::drawn(&app, entity, None);
    for (p, &v) in drawn.iter().zip(&layout.render_to_model) {
        let expected = Vec3::from(rest[v as usize]) + Vec3::Y * ground;
        assert!(
            p.distance(expected) <= 1e-5,
            "vertex {v}: {p} vs {expected}"
        );
    }
    let joints = app.world().get::<BodySkeletonJoints>(entity).unwrap();
    let hand = joints
        .joint("hand_r")
        .expect("joints are found by bone name");
    assert_eq!(app.world().get::<Name>(hand).unwrap().as_str(), "hand_r");
    assert!(joints.joint("tail").is_none());
}

#[test]
fn reshaping_while_a_clip_plays_moves_joints_and_bind_poses_in_the_same_frame() {
    let mut app = animated_app();
    let handle = load(&mut app, SHIPPED);
    let model = model_of(&app, &handle);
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
    let mut player = AnimationPlayer::default();
    player.play(node).repeat();
    let entity = app
        .world_mut()
        .spawn((
            BodyShape::new(handle.clone(), vec![0.5]),
            BodySkeleton,
            player,
            AnimationGraphHandle(graph),
        ))
        .id();
    update_until(&mut app, 50, |app| {
        app.world().get::<BodySkeletonJoints>(entity).is_some()
    });
    for _ in 0..5 {
        app.update();
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let thigh = app
        .world()
        .get::<BodySkeletonJoints>(entity)
        .unwrap()
        .joint("thigh_l")
        .unwrap();
    let before = app.world().get::<Transform>(thigh).unwrap().translation;
    let new = vec![-2.0, 2.5, 1.0];
    app.world_mut()
        .get_mut::<BodyShape>(entity)
        .unwrap()
        .coefficients = new.clone();
    app.update();
    let expected = model.rest_skeleton(&new).unwrap();
    let world = app.world();
    let joints = world.get::<BodySkeletonJoints>(entity).unwrap();
    assert_eq!(
        joints.rest(),
        &expected,
        "the stored rest skeleton is the new body's"
    );
    for (b, &joint) in joints.joints().iter().enumerate().skip(1) {
        let t = world.get::<Transform>(joint).unwrap().translation;
        assert!(t.distance(expected.local_translation[b]) < 1e-6, "bone {b}");
    }
    assert!(
        world
            .get::<Transform>(thigh)
            .unwrap()
            .translation
            .distance(before)
            > 1e-3
    );
    let skin = world.get::<SkinnedMesh>(entity).unwrap();
    let inverse = world
        .resource::<Assets<SkinnedMeshInverseBindposes>>()
        .get(&skin.inverse_bindposes)
        .unwrap();
    for (bind, ib) in expected.world.iter().zip(inverse.iter()) {
        let product = Mat4::from(*bind) * *ib;
        assert!(
            product.abs_diff_eq(Mat4::IDENTITY, 1e-5),
            "bind × inverse bind = {product}"
        );
    }
    // the clip keeps playing: the thigh is swung away from its rest rotation
    let player = world.get::<AnimationPlayer>(entity).unwrap();
    assert!(!player.all_finished() && player.playing_animations().count() == 1);
    let rotation = world.get::<Transform>(thigh).unwrap().rotation;
    let thigh_index = model.rig().unwrap().bone_index("thigh_l").unwrap();
    assert!(rotation.angle_between(expected.local_rotation[thigh_index]) > 0.01);
}

/// A small model (the synthetic sphere bodies, 266 vertices) written to a temporary asset folder,
/// and an app with `budget` that has loaded it.
fn small_model_app(budget: ReshapeBudget) -> (tempfile::TempDir, App, Handle<BodyModel>) {
    use bevy_pca_body::model::{BuildOptions, ComponentSelection, build_model};
    let dir = tempfile::tempdir().unwrap();
    let options = BuildOptions::default().components(ComponentSelection::Count(5));
    let model = build_model(&common::set(20, 3), &options, &mut |_| {}).unwrap();
    io::write_model(&dir.path().join("small.pcabody"), &model).unwrap();
    let mut app = app_with(
        dir.path().to_str().unwrap(),
        BodyModelPlugin::default().with_reshape_budget(budget),
    );
    app.init_resource::<ModifiedMeshes>()
        .add_systems(Last, record);
    let handle = load(&mut app, "small.pcabody");
    (dir, app, handle)
}

/// Entities named by this frame's `BodyShapeMeshRebuilt` messages (the recorder's list emptied).
fn rebuilt_this_frame(app: &mut App) -> Vec<Entity> {
    std::mem::take(&mut app.world_mut().resource_mut::<ModifiedMeshes>().1)
}

#[test]
fn ten_thousand_bodies_spawned_at_once_are_built_within_the_budget_each_once() {
    const BODIES: usize = 10_000;
    const BUDGET: usize = 700;
    let (_dir, mut app, handle) = small_model_app(ReshapeBudget::Bodies(BUDGET));
    let entities: HashSet<Entity> = (0..BODIES)
        .map(|i| {
            let shape = BodyShape::sample(handle.clone(), i as u64, 5, Some(3.0)).unwrap();
            app.world_mut().spawn(shape).id()
        })
        .collect();
    let frames = BODIES.div_ceil(BUDGET);
    let mut built = HashSet::new();
    for frame in 1..=frames + 3 {
        app.update();
        let this_frame = rebuilt_this_frame(&mut app);
        assert!(
            this_frame.len() <= BUDGET,
            "frame {frame} reshaped {} bodies, budget {BUDGET}",
            this_frame.len()
        );
        for entity in this_frame {
            assert!(built.insert(entity), "{entity} built twice");
        }
        let backlog = app.world().resource::<BodyReshapeBacklog>().clone();
        assert_eq!(backlog.waiting, BODIES - built.len(), "frame {frame}");
        if frame == frames {
            assert_eq!(built, entities, "all built after {frames} frames");
            assert_eq!(backlog.oldest_wait_frames, 0);
        }
    }
    // and each got its own shape
    for &entity in entities.iter().take(20) {
        let c = app
            .world()
            .get::<BodyShape>(entity)
            .unwrap()
            .coefficients
            .clone();
        assert_mesh_is_model_body(&app, entity, &handle, &c);
    }
}

#[test]
fn bodies_in_view_are_built_first_and_the_oldest_request_before_newer_ones() {
    use bevy::camera::primitives::Frustum;
    use bevy::math::primitives::ViewFrustum;
    let (_dir, mut app, handle) = small_model_app(ReshapeBudget::Bodies(10));
    // a camera at z = 10 looking at the origin; bodies at x = 1000 are out of its view
    let clip_from_world = Mat4::perspective_rh(1.0, 1.0, 0.1, 100.0)
        * Mat4::look_at_rh(Vec3::new(0.0, 0.0, 10.0), Vec3::ZERO, Vec3::Y);
    app.world_mut().spawn((
        Camera::default(),
        Frustum(ViewFrustum::from_clip_from_world(&clip_from_world)),
    ));
    let spawn = |app: &mut App, x: f32| {
        app.world_mut()
            .spawn((
                BodyShape::mean(handle.clone()),
                Transform::from_xyz(x, 0.0, 0.0),
                GlobalTransform::from_xyz(x, 0.0, 0.0),
            ))
            .id()
    };
    let unseen: HashSet<Entity> = (0..15).map(|_| spawn(&mut app, 1000.0)).collect();
    let seen: HashSet<Entity> = (0..15).map(|_| spawn(&mut app, 0.0)).collect();
    app.update();
    let first: HashSet<Entity> = rebuilt_this_frame(&mut app).into_iter().collect();
    assert_eq!(first.len(), 10);
    assert!(first.is_subset(&seen), "bodies in view first");
    app.update();
    let second: HashSet<Entity> = rebuilt_this_frame(&mut app).into_iter().collect();
    assert_eq!(second.len(), 10);
    assert!(seen.difference(&first).all(|e| second.contains(e)));
    assert_eq!(second.intersection(&unseen).count(), 5);
    app.update();
    let third: HashSet<Entity> = rebuilt_this_frame(&mut app).into_iter().collect();
    assert_eq!(third.len(), 10, "the other unseen bodies");
    assert!(third.is_subset(&unseen));

    // none waits forever: one body a frame, a new one in view every frame, and the unseen body
    // is still built once it has waited UNSEEN_DELAY_FRAMES frames
    app.world_mut()
        .resource_mut::<BodyModelSettings>()
        .reshape_budget = ReshapeBudget::Bodies(1);
    let late = spawn(&mut app, 1000.0);
    let delay = bevy_pca_body::plugin::UNSEEN_DELAY_FRAMES as usize;
    let mut built_at = None;
    for frame in 1..=delay + 2 {
        spawn(&mut app, 0.0);
        app.update();
        let this_frame = rebuilt_this_frame(&mut app);
        assert_eq!(this_frame.len(), 1);
        if this_frame[0] == late {
            built_at = Some(frame);
            break;
        }
    }
    let built_at = built_at.expect("the unseen body was built");
    assert!(
        built_at >= delay,
        "it waited behind the bodies in view ({built_at} frames)"
    );
}

#[test]
fn a_zero_time_budget_still_builds_one_body_a_frame_and_measures_its_cost() {
    let (_dir, mut app, handle) = small_model_app(ReshapeBudget::Time(Duration::ZERO));
    for i in 0..3 {
        app.world_mut()
            .spawn(BodyShape::sample(handle.clone(), i, 5, None).unwrap());
    }
    for frame in 1..=3 {
        app.update();
        assert_eq!(rebuilt_this_frame(&mut app).len(), 1, "frame {frame}");
        let backlog = app.world().resource::<BodyReshapeBacklog>();
        assert_eq!(backlog.waiting, 3 - frame);
        assert!(backlog.cost_per_body.is_some_and(|c| c > Duration::ZERO));
    }
    // lifting the budget at run time lets a reshape of all three through in one frame
    app.world_mut()
        .resource_mut::<BodyModelSettings>()
        .reshape_budget = ReshapeBudget::Unlimited;
    let mut shapes = app.world_mut().query::<&mut BodyShape>();
    for mut shape in shapes.iter_mut(app.world_mut()) {
        shape.coefficients = vec![1.0];
    }
    app.update();
    assert_eq!(rebuilt_this_frame(&mut app).len(), 3);
}

/// The levels the plugin makes for the shipped model, made again here (the simplifier is
/// deterministic): `(mesh, render positions of a body)` per level.
fn shipped_levels(model: &BodyModel) -> Vec<bevy_pca_body::geometry::LodMesh> {
    let layout = RenderLayout::new(model.topology());
    model
        .levels_of_detail(&layout, &bevy_pca_body::geometry::DEFAULT_LOD_RATIOS)
        .unwrap()
}

fn mesh_of(app: &App, mesh: &Handle<Mesh>) -> Vec<[f32; 3]> {
    let mesh = app
        .world()
        .resource::<Assets<Mesh>>()
        .get(mesh)
        .expect("the mesh");
    match mesh.attribute(Mesh::ATTRIBUTE_POSITION) {
        Some(VertexAttributeValues::Float32x3(p)) => p.clone(),
        other => panic!("positions: {other:?}"),
    }
}

/// The level's render positions of a body evaluated in full.
fn level_positions(lod: &bevy_pca_body::geometry::LodMesh, full: &[[f32; 3]]) -> Vec<[f32; 3]> {
    lod.render
        .render_to_model
        .iter()
        .map(|&local| full[lod.model_vertices[local as usize] as usize])
        .collect()
}

fn assert_close(found: &[[f32; 3]], expected: &[[f32; 3]], what: &str) {
    assert_eq!(found.len(), expected.len(), "{what}: vertex count");
    for (i, (p, q)) in found.iter().zip(expected).enumerate() {
        let d = (0..3).map(|a| (p[a] - q[a]).abs()).fold(0.0, f32::max);
        assert!(d <= 1e-5, "{what}: render vertex {i} is {d} m off");
    }
}

#[test]
fn a_body_with_levels_of_detail_reshapes_every_level_and_switches_by_distance() {
    use bevy::camera::visibility::VisibilityRange;
    use bevy_pca_body::plugin::{BodyLod, BodyLodMeshes};
    let mut app = shipped_app();
    let handle = load(&mut app, SHIPPED);
    let model = model_of(&app, &handle);
    let levels = shipped_levels(&model);
    let coefficients = vec![2.0, -1.5, 1.0];
    let entity = app
        .world_mut()
        .spawn((
            BodyShape::new(handle.clone(), coefficients.clone()),
            BodyLod::default(),
        ))
        .id();
    settle(&mut app);
    let check = |app: &App, coefficients: &[f32]| {
        let full = model.evaluate_to_vec(coefficients).unwrap();
        assert_mesh_is_model_body(app, entity, &handle, coefficients);
        let lods = app
            .world()
            .get::<BodyLodMeshes>(entity)
            .expect("level entities");
        let children: Vec<(usize, Entity)> = lods.entities().collect();
        assert_eq!(children.iter().map(|c| c.0).collect::<Vec<_>>(), [1, 2, 3]);
        for (level, child) in children {
            let mesh = &app.world().get::<Mesh3d>(child).expect("a mesh").0;
            let lod = &levels[level - 1];
            let expected = level_positions(lod, &full);
            assert_close(&mesh_of(app, mesh), &expected, &format!("level {level}"));
            // its normals: the level's own solver on the level's positions, not stale ones
            let at_level: Vec<[f32; 3]> = lod
                .model_vertices
                .iter()
                .map(|&v| full[v as usize])
                .collect();
            let mut normals = vec![[0.0; 3]; at_level.len()];
            lod.normals
                .compute(&at_level, &mut NormalScratch::default(), &mut normals);
            let expected: Vec<[f32; 3]> = lod
                .render
                .render_to_model
                .iter()
                .map(|&local| normals[local as usize])
                .collect();
            let drawn = match app
                .world()
                .resource::<Assets<Mesh>>()
                .get(mesh)
                .unwrap()
                .attribute(Mesh::ATTRIBUTE_NORMAL)
            {
                Some(VertexAttributeValues::Float32x3(n)) => n.clone(),
                other => panic!("normals: {other:?}"),
            };
            assert_close(&drawn, &expected, &format!("level {level} normals"));
            let range = app.world().get::<VisibilityRange>(child).expect("a range");
            let lod = BodyLod::default();
            let start = lod.switch[level - 1];
            assert_eq!(
                range.start_margin,
                start - 1.0..start + 1.0,
                "level {level}"
            );
        }
        let own = app.world().get::<VisibilityRange>(entity).expect("a range");
        assert_eq!(own.end_margin, 7.0..9.0);
    };
    check(&app, &coefficients);
    // one change reshapes all four levels in the same frame
    app.world_mut()
        .get_mut::<BodyShape>(entity)
        .unwrap()
        .coefficients[0] = -2.5;
    app.update();
    check(&app, &[-2.5, -1.5, 1.0]);
    // a coarser choice rebuilds the body: its own mesh is then level 2, with no children
    let old_children: Vec<Entity> = app
        .world()
        .get::<BodyLodMeshes>(entity)
        .unwrap()
        .entities()
        .map(|c| c.1)
        .collect();
    app.world_mut().entity_mut(entity).insert(BodyLod::fixed(2));
    settle(&mut app);
    let body = app.world().get::<BodyShapeMesh>(entity).unwrap();
    assert_eq!(body.level(), 2);
    let own = mesh_of(&app, body.mesh());
    let full = model.evaluate_to_vec(&[-2.5, -1.5, 1.0]).unwrap();
    assert_close(&own, &level_positions(&levels[1], &full), "fixed level 2");
    assert!(app.world().get::<BodyLodMeshes>(entity).is_none());
    assert!(
        old_children
            .iter()
            .all(|&c| app.world().get_entity(c).is_err()),
        "old levels despawned"
    );
    // and removing it brings back the full mesh
    app.world_mut().entity_mut(entity).remove::<BodyLod>();
    settle(&mut app);
    assert_eq!(app.world().get::<BodyShapeMesh>(entity).unwrap().level(), 0);
    assert_mesh_is_model_body(&app, entity, &handle, &[-2.5, -1.5, 1.0]);
}

#[test]
fn every_level_of_a_skinned_body_follows_its_skeleton() {
    use bevy_pca_body::plugin::{BodyLod, BodyLodMeshes};
    let mut app = animated_app();
    let handle = load(&mut app, SHIPPED);
    let entity = app
        .world_mut()
        .spawn((
            BodyShape::new(handle.clone(), vec![1.0, 0.5]),
            BodySkeleton,
            BodyLod::default(),
        ))
        .id();
    settle(&mut app);
    let joints = app
        .world()
        .get::<BodySkeletonJoints>(entity)
        .expect("a skeleton");
    let skinned = app
        .world()
        .get::<SkinnedMesh>(entity)
        .expect("skinned")
        .clone();
    assert_eq!(skinned.joints, joints.joints());
    for (level, child) in app.world().get::<BodyLodMeshes>(entity).unwrap().entities() {
        let child_skin = app
            .world()
            .get::<SkinnedMesh>(child)
            .expect("a skinned level");
        assert_eq!(child_skin.joints, skinned.joints, "level {level}");
        assert_eq!(child_skin.inverse_bindposes, skinned.inverse_bindposes);
        let mesh = &app.world().get::<Mesh3d>(child).unwrap().0;
        let mesh = app.world().resource::<Assets<Mesh>>().get(mesh).unwrap();
        assert!(
            mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX).is_some(),
            "level {level}"
        );
        assert!(
            mesh.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT).is_some(),
            "level {level}"
        );
    }
}

#[test]
fn bodies_shaped_in_pairs_get_the_bits_of_bodies_shaped_alone() {
    // five bodies at full detail and three at level 2 (pairs and a body left over in each),
    // then all reshaped, one of them with a rejected coefficient
    use bevy_pca_body::plugin::BodyLod;
    let mut app = shipped_app();
    let handle = load(&mut app, SHIPPED);
    let shape = |seed: u64| BodyShape::sample(handle.clone(), seed, 20, Some(3.0)).unwrap();
    let mut entities: Vec<(Entity, usize)> = (0..5)
        .map(|seed| (app.world_mut().spawn(shape(seed)).id(), 0))
        .collect();
    entities.extend((5..8).map(|seed| {
        let entity = app.world_mut().spawn((shape(seed), BodyLod::fixed(2)));
        (entity.id(), 2)
    }));
    settle(&mut app);
    let model = model_of(&app, &handle);
    let layout = RenderLayout::new(model.topology());
    let level = &shipped_levels(&model)[1];
    let subset = model.subset(&level.model_vertices).unwrap();
    // what the plugin writes for one body shaped alone, bit for bit
    let alone = |coefficients: &[f32], level_drawn: usize| {
        let lanes: Vec<Vec3A> = if level_drawn == 0 {
            let mut lanes = vec![Vec3A::ZERO; model.vertex_count()];
            let mut scratch = bevy_pca_body::model::BodyModelScratch::default();
            model
                .evaluate_padded(coefficients, &mut scratch, &mut lanes)
                .unwrap();
            lanes
        } else {
            let mut local = vec![[0.0; 3]; subset.vertex_count()];
            subset.evaluate(coefficients, &mut local).unwrap();
            local.iter().map(|p| Vec3A::from_array(*p)).collect()
        };
        let (solver, at) = if level_drawn == 0 {
            (NormalSolver::new(model.topology()), &layout.render_to_model)
        } else {
            (level.normals.clone(), &level.render.render_to_model)
        };
        let mut p = vec![[0.0; 3]; at.len()];
        let mut n = vec![[0.0; 3]; at.len()];
        solver.write_at(&lanes, &mut NormalScratch::default(), at, &mut p, &mut n);
        (p, n)
    };
    let drawn = |app: &App, entity: Entity| {
        (
            mesh_positions(app, entity),
            mesh_attribute(app, entity, Mesh::ATTRIBUTE_NORMAL),
        )
    };
    let bits = |(p, n): (Vec<[f32; 3]>, Vec<[f32; 3]>)| {
        let of = |v: Vec<[f32; 3]>| -> Vec<[u32; 3]> {
            v.into_iter().map(|p| p.map(f32::to_bits)).collect()
        };
        (of(p), of(n))
    };
    for round in 0..2 {
        if round == 1 {
            for (k, &(entity, _)) in entities.iter().enumerate() {
                let mut shape = app.world_mut().get_mut::<BodyShape>(entity).unwrap();
                shape.coefficients[1] = if k == 2 { f32::NAN } else { -0.5 * k as f32 };
            }
            settle(&mut app);
        }
        for (k, &(entity, level_drawn)) in entities.iter().enumerate() {
            let mut coefficients = app
                .world()
                .get::<BodyShape>(entity)
                .unwrap()
                .coefficients
                .clone();
            if round == 1 && k == 2 {
                coefficients[1] = shape(2).coefficients[1]; // the last good shape
            }
            assert!(
                bits(drawn(&app, entity)) == bits(alone(&coefficients, level_drawn)),
                "round {round}, body {k} (level {level_drawn})"
            );
        }
    }
}

#[test]
fn lerp_goes_from_a_at_zero_to_b_at_one() {
    let model = Handle::<BodyModel>::default();
    let a = BodyShape::new(model.clone(), vec![1.0, 2.0]);
    let b = BodyShape::new(model, vec![3.0]);
    assert_eq!(BodyShape::lerp(&a, &b, 0.0).coefficients, [1.0, 2.0]);
    assert_eq!(BodyShape::lerp(&a, &b, 1.0).coefficients, [3.0, 0.0]);
    assert_eq!(BodyShape::lerp(&a, &b, 0.25).coefficients, [1.5, 1.5]);
}

#[test]
fn a_sampled_body_is_the_models_first_sample_for_the_same_seed() {
    let model = io::read_model(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets")
            .join(SHIPPED),
    )
    .unwrap();
    let m = model.component_count();
    for seed in [0, 7, 2026] {
        let shape = BodyShape::sample(Handle::default(), seed, m, Some(3.0)).unwrap();
        let first = model.sample(seed, 1, Some(3.0)).unwrap().remove(0);
        assert_eq!(shape.coefficients, first, "seed {seed}");
    }
    assert!(BodyShape::sample(Handle::default(), 1, 3, Some(f32::NAN)).is_err());
}

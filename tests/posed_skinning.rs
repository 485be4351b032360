//! Posed skinning as the GPU draws it, on both render paths and at every level of detail: a
//! headless app plays a clip, and at several of its keys each drawn mesh, skinned by its own
//! joint indices and weights with its joints' world matrices and inverse bind poses, is the
//! model's own CPU skinning ([`BodyModel::pose`]) of the same body at the same key, put on the
//! ground as the library puts it ([`BodyModel::grounded_pose`]: its lowest point follows the
//! mean body's).

mod common;

use bevy::asset::{Assets, Handle};
use bevy::mesh::morph::MorphWeights;
use bevy::prelude::*;
use bevy_pca_body::geometry::{DEFAULT_LOD_RATIOS, LodMesh, RenderLayout};
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{
    BodyLod, BodyLodMeshes, BodyModelPlugin, BodyRender, BodyShape, BodySkeleton,
    BodySkeletonJoints, animation_clip,
};
use bevy_pca_body::rig::{Clip, ContactPoints, Motion, Pose};
use common::{ASSETS, drawn, headless_app, load_model, model_of, update_until};

/// `posed` (model vertices) at the render vertices of level `level` (0: the full mesh).
fn at_level(
    level: usize,
    layout: &RenderLayout,
    levels: &[LodMesh],
    posed: &[[f32; 3]],
) -> Vec<Vec3> {
    let (render_to_model, model_vertices) = if level == 0 {
        (&layout.render_to_model, None)
    } else {
        let lod = &levels[level - 1];
        (&lod.render.render_to_model, Some(&lod.model_vertices))
    };
    render_to_model
        .iter()
        .map(|&r| {
            let v = model_vertices.map_or(r, |m| m[r as usize]);
            Vec3::from(posed[v as usize])
        })
        .collect()
}

/// The body with `coefficients` in `pose`, on the ground as the library puts it.
fn grounded(model: &BodyModel, coefficients: &[f32], pose: &Pose) -> Vec<[f32; 3]> {
    let contacts = ContactPoints::new(model).unwrap();
    let pose = model.grounded_pose(&contacts, coefficients, pose).unwrap();
    model.pose(coefficients, &pose).unwrap()
}

/// The body entity and its level entities, `(level, entity)`.
fn levels_of(app: &App, body: Entity) -> Vec<(usize, Entity)> {
    let mut out = vec![(0, body)];
    out.extend(
        app.world()
            .get::<BodyLodMeshes>(body)
            .expect("levels")
            .entities(),
    );
    out
}

/// A body on `render`, with every level of detail and a skeleton, playing `clip` (paused).
fn spawn_playing(
    app: &mut App,
    model: &Handle<BodyModel>,
    coefficients: &[f32],
    render: BodyRender,
    clip: Handle<AnimationClip>,
) -> (Entity, AnimationNodeIndex) {
    let (graph, node) = AnimationGraph::from_clip(clip);
    let graph = app
        .world_mut()
        .resource_mut::<Assets<AnimationGraph>>()
        .add(graph);
    let mut player = AnimationPlayer::default();
    player.play(node).repeat().pause();
    let body = app
        .world_mut()
        .spawn((
            BodyShape::new(model.clone(), coefficients.to_vec()),
            render,
            BodyLod::default(),
            BodySkeleton,
            player,
            AnimationGraphHandle(graph),
        ))
        .id();
    (body, node)
}

#[test]
fn posed_bodies_draw_the_models_skinning_on_both_paths_at_every_level_and_key() {
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let handle = load_model(&mut app, "bodies/makehuman.pcabody");
    let model = model_of(&app, &handle);
    let layout = RenderLayout::new(model.topology());
    let levels = model
        .levels_of_detail(&layout, &DEFAULT_LOD_RATIOS)
        .unwrap();
    let walk: Clip = Motion::Walk.clip(&model).unwrap();
    let clip = app
        .world_mut()
        .resource_mut::<Assets<AnimationClip>>()
        .add(animation_clip(&model, &walk).unwrap());
    let coefficients = [1.5, -1.0, 0.8, 0.5, -0.7];
    let bodies = [BodyRender::OwnMesh, BodyRender::SharedMesh]
        .map(|render| spawn_playing(&mut app, &handle, &coefficients, render, clip.clone()));
    update_until(&mut app, 100, |app| {
        bodies.iter().all(|(body, _)| {
            app.world().get::<BodySkeletonJoints>(*body).is_some()
                && app.world().get::<BodyLodMeshes>(*body).is_some()
        })
    });
    let k = walk.keys().len();
    for key in [0, k / 4, k / 2 + 1, k - 1] {
        let time = walk.duration() * key as f32 / k as f32;
        for (body, node) in bodies {
            let mut player = app.world_mut().get_mut::<AnimationPlayer>(body).unwrap();
            player.animation_mut(node).unwrap().seek_to(time);
        }
        app.update();
        let posed = grounded(&model, &coefficients, &walk.keys()[key]);
        for (path, (body, _)) in bodies.iter().enumerate() {
            let weights = (path == 1).then(|| {
                app.world()
                    .get::<MorphWeights>(*body)
                    .expect("shared bodies are morph weights")
                    .weights()
                    .to_vec()
            });
            for (level, entity) in levels_of(&app, *body) {
                let drawn = drawn(&app, entity, weights.as_deref());
                let expected = at_level(level, &layout, &levels, &posed);
                assert_eq!(drawn.len(), expected.len(), "level {level}");
                let worst = drawn
                    .iter()
                    .zip(&expected)
                    .map(|(p, q)| p.distance(*q))
                    .fold(0.0, f32::max);
                assert!(
                    worst <= 1e-5,
                    "path {path}, level {level}, key {key}: a vertex is {worst} m off"
                );
            }
        }
    }
}

#[test]
fn a_bvh_file_loads_as_a_clip_that_plays_its_retargeted_keys() {
    use bevy::asset::AssetServer;
    use bevy_pca_body::plugin::RetargetSettings;
    use bevy_pca_body::rig::{RetargetOptions, retarget};
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let handle = load_model(&mut app, "bodies/makehuman.pcabody");
    let model = model_of(&app, &handle);
    // the asset: retargeted on the loader's thread onto the model its settings name
    let clip: Handle<AnimationClip> = app
        .world()
        .resource::<AssetServer>()
        .load_builder()
        .with_settings(|s: &mut RetargetSettings| s.model = "bodies/makehuman.pcabody".into())
        .load("motion/cmu_131_01_walk.bvh");
    let id = clip.id();
    update_until(&mut app, 3000, move |app| {
        app.world().resource::<Assets<AnimationClip>>().contains(id)
    });
    // the library's retarget of the same file, the reference
    let path = std::path::Path::new(ASSETS).join("motion/cmu_131_01_walk.bvh");
    let source = bevy_pca_body::io::read_bvh(&path).unwrap();
    let (walk, _) = retarget(&model, &source, &RetargetOptions::default()).unwrap();
    let coefficients = [-1.0, 0.5, 0.3];
    let (body, node) = spawn_playing(&mut app, &handle, &coefficients, BodyRender::OwnMesh, clip);
    update_until(&mut app, 100, |app| {
        app.world().get::<BodySkeletonJoints>(body).is_some()
            && app.world().get::<BodyLodMeshes>(body).is_some()
    });
    let layout = RenderLayout::new(model.topology());
    let k = walk.keys().len();
    for key in [3, k / 3, 2 * k / 3] {
        let time = walk.duration() * key as f32 / k as f32;
        let mut player = app.world_mut().get_mut::<AnimationPlayer>(body).unwrap();
        player.animation_mut(node).unwrap().seek_to(time);
        app.update();
        let posed = grounded(&model, &coefficients, &walk.keys()[key]);
        let drawn = drawn(&app, body, None);
        let expected = at_level(0, &layout, &[], &posed);
        let worst = drawn
            .iter()
            .zip(&expected)
            .map(|(p, q)| p.distance(*q))
            .fold(0.0, f32::max);
        assert!(worst <= 1e-5, "key {key}: a vertex is {worst} m off");
    }
}

#[test]
fn a_glb_files_animations_load_as_retargeted_clips_beside_bevys_gltf_loader() {
    use bevy::asset::{AssetServer, LoadState};
    use bevy::gltf::{Gltf, GltfPlugin};
    use bevy_pca_body::io::{GltfExportOptions, parse_gltf_clips, read_model, write_gltf};
    use bevy_pca_body::plugin::GltfClips;
    use bevy_pca_body::rig::{RetargetOptions, retarget};
    // an asset folder with the model and a GLB of the mean body playing the walk
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("bodies")).unwrap();
    let shipped = std::path::Path::new(ASSETS).join("bodies/makehuman.pcabody");
    std::fs::copy(&shipped, dir.path().join("bodies/makehuman.pcabody")).unwrap();
    let model = read_model(&shipped).unwrap();
    let options = GltfExportOptions::default()
        .shape_keys(0)
        .clips(vec![Motion::Walk, Motion::Wave]);
    let glb = dir.path().join("moves.glb");
    write_gltf(&glb, &model, &[], &options).unwrap();
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: dir.path().to_string_lossy().into_owned(),
            ..Default::default()
        },
        bevy::mesh::MeshPlugin,
        TransformPlugin,
        bevy::animation::AnimationPlugin,
        bevy::world_serialization::WorldSerializationPlugin,
        bevy::image::ImagePlugin::default(),
        GltfPlugin::default(),
        BodyModelPlugin::default(),
    ));
    app.finish();
    app.cleanup();
    let handle = load_model(&mut app, "bodies/makehuman.pcabody");
    // by type: ours; untyped, or as a scene: Bevy's (its loader keeps `.glb`)
    let server = app.world().resource::<AssetServer>().clone();
    let clips: Handle<GltfClips> = server
        .load_builder()
        .with_settings(|s: &mut bevy_pca_body::plugin::RetargetSettings| {
            s.model = "bodies/makehuman.pcabody".into();
        })
        .load("moves.glb");
    let scene: Handle<Gltf> = server.load("moves.glb");
    update_until(&mut app, 5000, |app| {
        let server = app.world().resource::<AssetServer>();
        for state in [server.get_load_state(&clips), server.get_load_state(&scene)] {
            if let Some(LoadState::Failed(err)) = state {
                panic!("{err}");
            }
        }
        server.is_loaded_with_dependencies(&clips) && server.is_loaded_with_dependencies(&scene)
    });
    let loaded = app
        .world()
        .resource::<Assets<GltfClips>>()
        .get(&clips)
        .unwrap();
    assert_eq!(loaded.clips.len(), 2);
    let mut names: Vec<&String> = loaded.named.keys().collect();
    names.sort();
    assert_eq!(names, ["walk", "wave"]);
    let walk_clip = loaded.named["walk"].clone();
    assert_eq!(
        app.world()
            .resource::<Assets<Gltf>>()
            .get(&scene)
            .unwrap()
            .animations
            .len(),
        2
    );
    // played by a body: the library's retarget of the same file, grounded for the body
    let source = parse_gltf_clips(&std::fs::read(&glb).unwrap(), "moves.glb", "moves")
        .unwrap()
        .remove(0);
    let (walk, _) = retarget(&model, &source, &RetargetOptions::default()).unwrap();
    let coefficients = [0.8, -0.6];
    let (body, node) = spawn_playing(
        &mut app,
        &handle,
        &coefficients,
        BodyRender::OwnMesh,
        walk_clip,
    );
    update_until(&mut app, 100, |app| {
        app.world().get::<BodySkeletonJoints>(body).is_some()
            && app.world().get::<BodyLodMeshes>(body).is_some()
    });
    let layout = RenderLayout::new(model.topology());
    let k = walk.keys().len();
    for key in [1, k / 2] {
        let time = walk.duration() * key as f32 / k as f32;
        let mut player = app.world_mut().get_mut::<AnimationPlayer>(body).unwrap();
        player.animation_mut(node).unwrap().seek_to(time);
        app.update();
        let expected = at_level(
            0,
            &layout,
            &[],
            &grounded(&model, &coefficients, &walk.keys()[key]),
        );
        let worst = drawn(&app, body, None)
            .iter()
            .zip(&expected)
            .map(|(p, q)| p.distance(*q))
            .fold(0.0, f32::max);
        assert!(worst <= 1e-5, "key {key}: a vertex is {worst} m off");
    }
}

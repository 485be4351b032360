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
    use bevy_pca_body::plugin::BvhClipSettings;
    use bevy_pca_body::rig::{RetargetOptions, retarget};
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let handle = load_model(&mut app, "bodies/makehuman.pcabody");
    let model = model_of(&app, &handle);
    // the asset: retargeted on the loader's thread onto the model its settings name
    let clip: Handle<AnimationClip> = app
        .world()
        .resource::<AssetServer>()
        .load_builder()
        .with_settings(|s: &mut BvhClipSettings| s.model = "bodies/makehuman.pcabody".into())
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

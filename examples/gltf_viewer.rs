//! Loads a GLB through Bevy's own glTF loader and plays its first animation: the check that an
//! export reads back in an engine. Without a file it exports a body of the shipped model first
//! (10 shape keys, the skin, the walk clip) into a temporary folder.
//!
//! ```sh
//! cargo run --example gltf_viewer [FILE.glb] [--coefficients 1.5,-1] [--screenshot PATH [--frames N]]
//! ```
//! Drag in the view to orbit, scroll to zoom.

mod common;

use std::path::PathBuf;

use bevy::asset::io::AssetSourceBuilder;
use bevy::prelude::*;
use bevy::world_serialization::{WorldAssetRoot, WorldInstanceReady};
use bevy_pca_body::io::{GltfExportOptions, SHIPPED_MODEL_COPYRIGHT, read_model, write_gltf};
use bevy_pca_body::rig::Motion;
use common::{OrbitCamera, ScreenshotRequest};

fn main() -> AppExit {
    let screenshot = ScreenshotRequest::from_args();
    let file = match common::positional(&["--coefficients", "--screenshot", "--frames"]) {
        Some(file) => PathBuf::from(file),
        None => match export_a_body() {
            Ok(file) => file,
            Err(e) => {
                eprintln!("error: {e}");
                return AppExit::error();
            }
        },
    };
    let folder = file.parent().map(PathBuf::from).unwrap_or_default();
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut app = App::new();
    // the file's folder as the asset source `file://`, so any GLB on disk loads
    let root = folder.to_string_lossy().into_owned();
    app.register_asset_source("file", AssetSourceBuilder::platform_default(&root, None))
        .add_plugins(common::default_plugins(
            "bevy_pca_body: glTF viewer",
            screenshot.is_some(),
        ))
        .insert_resource(Viewed(format!("file://{name}")))
        .add_plugins(register_gltf_scene_types)
        .add_systems(Startup, setup)
        .add_systems(
            Update,
            (common::orbit_camera, common::screenshot_when_ready),
        );
    if let Some(request) = screenshot {
        app.insert_resource(request);
    }
    app.run()
}

/// This crate's examples build Bevy without `reflect_auto_register` (a game on Bevy's default
/// features has it), so the component types of a glTF scene's entities are registered here.
fn register_gltf_scene_types(app: &mut App) {
    use bevy::animation::{AnimatedBy, AnimationTargetId};
    use bevy::camera::primitives::Aabb;
    use bevy::camera::visibility::{DynamicSkinnedMeshBounds, NoFrustumCulling};
    use bevy::gltf::{
        GltfExtras, GltfMaterialExtras, GltfMaterialName, GltfMeshExtras, GltfMeshName,
        GltfSceneExtras, GltfSceneName,
    };
    use bevy::mesh::morph::{MeshMorphWeights, MorphWeights};
    use bevy::mesh::skinning::SkinnedMesh;
    app.register_type::<Transform>()
        .register_type::<GlobalTransform>()
        .register_type::<bevy::transform::components::TransformTreeChanged>()
        .register_type::<Name>()
        .register_type::<ChildOf>()
        .register_type::<Children>()
        .register_type::<Visibility>()
        .register_type::<InheritedVisibility>()
        .register_type::<ViewVisibility>()
        .register_type::<Mesh3d>()
        .register_type::<MeshMaterial3d<StandardMaterial>>()
        .register_type::<SkinnedMesh>()
        .register_type::<DynamicSkinnedMeshBounds>()
        .register_type::<NoFrustumCulling>()
        .register_type::<MeshMorphWeights>()
        .register_type::<MorphWeights>()
        .register_type::<Aabb>()
        .register_type::<AnimationPlayer>()
        .register_type::<AnimationTargetId>()
        .register_type::<AnimatedBy>()
        .register_type::<GltfExtras>()
        .register_type::<GltfMeshExtras>()
        .register_type::<GltfMaterialExtras>()
        .register_type::<GltfMeshName>()
        .register_type::<GltfMaterialName>()
        .register_type::<GltfSceneName>()
        .register_type::<GltfSceneExtras>();
}

/// The asset path of the viewed file.
#[derive(Resource)]
struct Viewed(String);

/// Exports a body of the shipped model with its skin, 10 shape keys and the walk clip.
fn export_a_body() -> Result<PathBuf, String> {
    let model_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let model = read_model(model_path.as_ref()).map_err(|e| e.to_string())?;
    let coefficients: Vec<f32> = common::flag("--coefficients")
        .map(|list| {
            list.split(',')
                .filter_map(|c| c.trim().parse().ok())
                .collect()
        })
        .unwrap_or_else(|| vec![1.2, -1.0, 0.6, 0.4]);
    let folder = std::env::temp_dir().join(format!("bevy_pca_body_viewer_{}", std::process::id()));
    std::fs::create_dir_all(&folder).map_err(|e| format!("{}: {e}", folder.display()))?;
    let file = folder.join("body.glb");
    let options = GltfExportOptions::default()
        .clips(vec![Motion::Walk])
        .copyright(Some(SHIPPED_MODEL_COPYRIGHT.into()));
    let bytes = write_gltf(&file, &model, &coefficients, &options).map_err(|e| e.to_string())?;
    info!("exported {} ({bytes} bytes)", file.display());
    Ok(file)
}

fn setup(
    mut commands: Commands,
    viewed: Res<Viewed>,
    asset_server: Res<AssetServer>,
    mut graphs: ResMut<Assets<AnimationGraph>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    common::spawn_stage(&mut commands, &mut meshes, &mut materials, 40.0);
    let path = viewed.0.clone();
    let (graph, node) = AnimationGraph::from_clip(
        asset_server.load(GltfAssetLabel::Animation(0).from_asset(path.clone())),
    );
    let graph = graphs.add(graph);
    commands
        .spawn(WorldAssetRoot(
            asset_server.load(GltfAssetLabel::Scene(0).from_asset(path)),
        ))
        .observe(
            move |ready: On<WorldInstanceReady>,
                  mut commands: Commands,
                  children: Query<&Children>,
                  mut players: Query<&mut AnimationPlayer>| {
                for entity in children.iter_descendants(ready.entity) {
                    if let Ok(mut player) = players.get_mut(entity) {
                        player.play(node).repeat();
                        commands
                            .entity(entity)
                            .insert(AnimationGraphHandle(graph.clone()));
                    }
                }
                commands.entity(ready.entity).insert(common::SceneReady);
            },
        );
    let orbit = OrbitCamera {
        focus: Vec3::new(0.0, 0.9, 0.0),
        yaw: 0.5,
        pitch: 0.1,
        distance: 3.4,
        panel_width: 0.0,
    };
    commands.spawn((Camera3d::default(), orbit.transform(), orbit));
}

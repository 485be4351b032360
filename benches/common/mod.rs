//! What the plugin benchmarks share: a headless app of the shipped assets on both cores.

use bevy::asset::AssetPlugin;
use bevy::mesh::MeshPlugin;
use bevy::prelude::*;
use bevy_pca_body::plugin::{BodyModelPlugin, BodyRender};

/// A headless app (no window, no renderer) with the crate's `assets/`, meshes, transforms,
/// animation and the plugin drawing bodies as `render` says, its compute pool on both cores.
pub fn two_core_app(render: BodyRender) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins.set(bevy::app::TaskPoolPlugin {
            // Bevy's default leaves one compute thread on a 2-core machine (one each for I/O and
            // async compute); the body systems are compute work, so let them use both cores.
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
    app
}

/// Loads the shipped model into `app`, updating until it is there: its handle and a copy.
#[allow(
    dead_code,
    reason = "the outfit benchmark waits for its model with its items"
)]
pub fn load_shipped_model(
    app: &mut App,
) -> (
    Handle<bevy_pca_body::model::BodyModel>,
    bevy_pca_body::model::BodyModel,
) {
    use bevy_pca_body::model::BodyModel;
    let handle: Handle<BodyModel> = app
        .world()
        .resource::<AssetServer>()
        .load("bodies/makehuman.pcabody");
    loop {
        if let Some(model) = app.world().resource::<Assets<BodyModel>>().get(&handle) {
            return (handle.clone(), model.clone());
        }
        app.update();
    }
}

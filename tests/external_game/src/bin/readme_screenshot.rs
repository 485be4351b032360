//! The README's game snippet in a window, photographed: `readme_screenshot OUT.png` runs the
//! game's own `setup` (`src/main.rs`), waits until its three bodies are built, renders a few more
//! frames, saves the window to `OUT.png` and exits (with an error if no body came in 2 minutes).

use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured, save_to_disk};
use bevy_pca_body::prelude::*;

/// Where the picture goes, and how many bodies were built so far.
#[derive(Resource)]
struct Shot {
    path: std::path::PathBuf,
    built: usize,
    frames: u32,
    taken: bool,
}

fn main() -> AppExit {
    let path = std::env::args()
        .nth(1)
        .expect("usage: readme_screenshot OUT.png");
    let mut app = App::new();
    app.add_plugins((
        DefaultPlugins.set(RenderPlugin {
            synchronous_pipeline_compilation: true,
            ..default()
        }),
        BodyModelPlugin::default(),
    ))
    .insert_resource(Shot {
        path: path.into(),
        built: 0,
        frames: 0,
        taken: false,
    })
    .add_observer(|_: On<BodyBuilt>, mut shot: ResMut<Shot>| shot.built += 1)
    .add_systems(Update, take_when_built);
    external_game::add_game(&mut app);
    app.run()
}

fn take_when_built(
    mut commands: Commands,
    mut shot: ResMut<Shot>,
    time: Res<Time<Real>>,
    mut exit: MessageWriter<AppExit>,
) {
    if shot.taken {
        return;
    }
    if shot.built < 3 {
        if time.elapsed_secs() > 120.0 {
            error!(
                "{} of 3 bodies built within two minutes: no screenshot",
                shot.built
            );
            exit.write(AppExit::error());
        }
        return;
    }
    shot.frames += 1;
    if shot.frames < 6 {
        return;
    }
    shot.taken = true;
    let path = shot.path.clone();
    commands
        .spawn(Screenshot::primary_window())
        .observe(save_to_disk(path.clone()))
        .observe(
            move |_: On<ScreenshotCaptured>, mut exit: MessageWriter<AppExit>| {
                info!("screenshot saved to {}", path.display());
                exit.write(AppExit::Success);
            },
        );
}

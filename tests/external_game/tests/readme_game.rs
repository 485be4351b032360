//! The README's game snippet (this crate's `src/main.rs`), as a game outside the crate with no
//! `assets/` folder runs it: headless, its `setup` builds three bodies of the embedded model, and
//! the one that asked for 1.80 m and 75 kg is that tall and that heavy.

#[allow(
    dead_code,
    reason = "the game's own `main` opens a window; the test runs its setup"
)]
mod game {
    include!("../src/main.rs");

    /// The game's systems, as its `main` adds them.
    pub(crate) fn add_to(app: &mut App) {
        app.add_systems(Startup, setup);
    }
}

use bevy::mesh::MeshPlugin;
use bevy::prelude::*;
use bevy_pca_body::prelude::*;

#[test]
fn the_readme_snippet_is_this_game_word_for_word() {
    let readme = include_str!("../../../README.md");
    let game = include_str!("../src/main.rs");
    assert!(
        readme.contains(&format!("```rust,no_run\n{game}```")),
        "README.md's game snippet and tests/external_game/src/main.rs differ"
    );
}

#[test]
fn the_snippet_builds_its_three_bodies_without_an_assets_folder() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/assets");
    assert!(
        !std::path::Path::new(root).exists(),
        "this game has no assets/"
    );
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: root.into(),
            ..default()
        },
        MeshPlugin,
        BodyModelPlugin::default(),
    ))
    .init_asset::<StandardMaterial>();
    game::add_to(&mut app);
    app.finish();
    app.cleanup();
    let mut frames = 0;
    loop {
        app.update();
        let built = app
            .world_mut()
            .query::<&BodyShapeMesh>()
            .iter(app.world())
            .count();
        if built == 3 {
            break;
        }
        frames += 1;
        assert!(frames < 3000, "{built} of 3 bodies built");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    app.update(); // the observer's targets reshape the tall body
    let world = app.world_mut();
    let shapes: Vec<BodyShape> = world.query::<&BodyShape>().iter(world).cloned().collect();
    let models = world.resource::<Assets<BodyModel>>();
    let model = models.get(&shapes[0].model).expect("the embedded model");
    let tall = shapes
        .iter()
        .map(|s| model.measure(&s.coefficients).unwrap())
        .find(|m| (m.stature - 1.80).abs() < 1e-3)
        .expect("one body is 1.80 m");
    assert!((tall.mass - 75.0).abs() < 0.1, "{} kg", tall.mass);
}

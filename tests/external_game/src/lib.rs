//! The game's `src/main.rs` as a library module, so that its headless test and its screenshot
//! binary run the game's own systems (`main.rs` stays the README's snippet, word for word).

#[allow(
    dead_code,
    reason = "the game's own `main` opens a window; the test and the screenshot run its setup"
)]
mod game {
    include!("main.rs");

    /// The game's systems, as its `main` adds them.
    pub(crate) fn add_to(app: &mut App) {
        app.add_systems(Startup, setup);
    }
}

/// Adds the game's systems (its `setup`) to `app`, as its `main` does.
pub fn add_game(app: &mut bevy::app::App) {
    game::add_to(app);
}

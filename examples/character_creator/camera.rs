//! The cameras: the egui panel's own camera over the whole window, and the orbit camera (drag to
//! orbit, wheel to zoom; `common::orbit_camera` moves it) that draws the body beside the panel.

use bevy::prelude::*;
use bevy_egui::{EguiGlobalSettings, PrimaryEguiContext};

use crate::common::OrbitCamera;
use crate::panels::PANEL_WIDTH;

/// The panel gets a camera of its own over the whole window; the 3D camera draws beside it.
pub fn spawn_panel_camera(commands: &mut Commands, egui_settings: &mut EguiGlobalSettings) {
    egui_settings.auto_create_primary_context = false;
    commands.spawn((
        PrimaryEguiContext,
        Camera2d,
        bevy::camera::visibility::RenderLayers::none(),
        Camera {
            order: 1,
            output_mode: bevy::camera::CameraOutputMode::Write {
                blend_state: Some(bevy::render::render_resource::BlendState::ALPHA_BLENDING),
                clear_color: ClearColorConfig::None,
            },
            clear_color: ClearColorConfig::Custom(Color::NONE),
            ..default()
        },
    ));
}

/// The 3D camera, orbiting the body's middle (its head for a `closeup`), its viewport beside
/// the panel.
pub fn spawn_orbit_camera(commands: &mut Commands, closeup: bool) {
    let (focus, distance) = match closeup {
        true => (Vec3::new(0.0, 1.52, 0.0), 0.75),
        false => (Vec3::new(0.0, 0.88, 0.0), 3.6),
    };
    let orbit = OrbitCamera {
        focus,
        yaw: 0.35,
        pitch: 0.08,
        distance,
        panel_width: PANEL_WIDTH,
    };
    commands.spawn((Camera3d::default(), orbit.transform(), orbit));
}

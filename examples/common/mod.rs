//! Shared by the windowed examples: command-line flags, the scene (orbit camera, three-point
//! light, ground), skin materials, and `--screenshot` (render N frames, save a PNG, exit).
#![allow(
    dead_code,
    reason = "each binary that includes this module uses a part of it"
)]

pub mod wardrobe;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::light::{CascadeShadowConfigBuilder, DirectionalLightShadowMap};
use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::settings::WgpuSettings;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured, save_to_disk};
use bevy_pca_body::plugin::{BodyShapeMeshRebuilt, BodyShapeSystems, BodySolve, BodySolving};

/// `--name value` from the command line.
pub fn flag(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

/// The first argument that is not a flag or a flag's value.
pub fn positional(flags_with_values: &[&str]) -> Option<String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        if flags_with_values.contains(&args[i].as_str()) {
            i += 2;
        } else if args[i].starts_with("--") {
            i += 1;
        } else {
            return Some(args[i].clone());
        }
    }
    None
}

/// `--screenshot PATH [--frames N]`.
#[derive(Resource, Clone, Debug)]
pub struct ScreenshotRequest {
    pub path: PathBuf,
    pub frames: u32,
}

impl ScreenshotRequest {
    pub fn from_args() -> Option<Self> {
        let path = flag("--screenshot")?;
        let frames = flag("--frames").and_then(|f| f.parse().ok()).unwrap_or(10);
        Some(Self {
            path: path.into(),
            frames,
        })
    }
}

/// The asset folder: `$BEVY_ASSET_ROOT/assets` when that is set (Bevy's rule), else this crate's
/// own `assets/`, so the examples find the model wherever their binaries are run from.
pub fn asset_plugin() -> bevy::asset::AssetPlugin {
    if std::env::var_os("BEVY_ASSET_ROOT").is_some() {
        return bevy::asset::AssetPlugin::default();
    }
    bevy::asset::AssetPlugin {
        file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/assets").into(),
        ..default()
    }
}

/// In screenshot mode, exits at once with the error when a body's model failed to load (instead
/// of waiting for bodies that will never come).
pub fn exit_if_a_model_failed(
    request: Option<Res<ScreenshotRequest>>,
    shapes: Query<&bevy_pca_body::plugin::BodyShape>,
    server: Res<AssetServer>,
    mut exit: MessageWriter<AppExit>,
) {
    if request.is_none() {
        return;
    }
    for shape in &shapes {
        if let Some(bevy::asset::LoadState::Failed(err)) = server.get_load_state(&shape.model) {
            error!("the body model failed to load, no screenshot: {err}");
            exit.write(AppExit::error());
            return;
        }
    }
}

/// DefaultPlugins with a titled window; synchronous pipeline compilation for screenshots, so
/// the frame that is saved has everything drawn.
pub fn default_plugins(title: &str, screenshot: bool) -> impl PluginGroup {
    DefaultPlugins
        .set(WindowPlugin {
            primary_window: Some(Window {
                title: title.into(),
                resolution: (1280u32, 720u32).into(),
                // `--no-vsync`: frames as fast as they come (for timing them)
                present_mode: match std::env::args().any(|a| a == "--no-vsync") {
                    true => bevy::window::PresentMode::AutoNoVsync,
                    false => bevy::window::PresentMode::AutoVsync,
                },
                ..default()
            }),
            ..default()
        })
        .set(asset_plugin())
        .set(RenderPlugin {
            synchronous_pipeline_compilation: screenshot,
            render_creation: WgpuSettings::default().into(),
            ..default()
        })
}

/// Marks an entity of a scene without bodies as ready to be photographed.
#[derive(Component)]
pub struct SceneReady;

/// A built body or a [`SceneReady`] entity.
type ReadyFilter = Or<(With<bevy_pca_body::plugin::BodyShapeMesh>, With<SceneReady>)>;

/// A body whose semantic solve waits or runs.
type Solving = Or<(With<BodySolve>, With<BodySolving>)>;

/// Counts frames once the bodies (or [`SceneReady`] entities) are in place and no solve is
/// running, then takes the screenshot and exits; exits with an error if nothing appeared within two minutes (a model
/// that failed to load).
#[expect(
    clippy::too_many_arguments,
    reason = "a system's parameters are its data access"
)]
pub fn screenshot_when_ready(
    mut commands: Commands,
    request: Option<Res<ScreenshotRequest>>,
    mut frames: Local<u32>,
    mut taken: Local<bool>,
    ready: Query<(), ReadyFilter>,
    solving: Query<(), Solving>,
    time: Res<Time<Real>>,
    mut exit: MessageWriter<AppExit>,
    cameras: Query<(&Camera, &GlobalTransform), With<Camera3d>>,
    bodies: Query<
        (
            &GlobalTransform,
            &bevy::camera::primitives::Aabb,
            &InheritedVisibility,
        ),
        With<bevy_pca_body::plugin::BodyShapeMesh>,
    >,
) {
    let Some(request) = request else { return };
    if *taken {
        return;
    }
    if ready.is_empty() || !solving.is_empty() {
        if time.elapsed_secs() > 120.0 {
            error!("no body was built within two minutes: no screenshot");
            exit.write(AppExit::error());
        }
        return;
    }
    *frames += 1;
    if *frames < request.frames {
        return;
    }
    *taken = true;
    let path = request.path.clone();
    write_body_boxes(&path, &cameras, &bodies);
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

/// Writes `PATH.bodies.json` beside the screenshot: the image size and each visible body's
/// bounding box (its `Aabb`, as culling sees it) projected by the active 3D camera, in pixels
/// `[x0, y0, x1, y1]`, so `.ci/check_png.py --bodies` can check that a body was drawn there.
fn write_body_boxes(
    path: &std::path::Path,
    cameras: &Query<(&Camera, &GlobalTransform), With<Camera3d>>,
    bodies: &Query<
        (
            &GlobalTransform,
            &bevy::camera::primitives::Aabb,
            &InheritedVisibility,
        ),
        With<bevy_pca_body::plugin::BodyShapeMesh>,
    >,
) {
    let Some((camera, eye)) = cameras.iter().find(|(c, _)| c.is_active) else {
        return;
    };
    let Some(size) = camera.physical_target_size() else {
        return;
    };
    let scale = camera.target_scaling_factor().unwrap_or(1.0);
    let mut boxes = Vec::new();
    for (transform, aabb, visible) in bodies {
        if !visible.get() {
            continue;
        }
        let (centre, half) = (Vec3::from(aabb.center), Vec3::from(aabb.half_extents));
        let corners = (0..8).map(|k| {
            let sign = Vec3::new(
                if k & 1 == 0 { -1.0 } else { 1.0 },
                if k & 2 == 0 { -1.0 } else { 1.0 },
                if k & 4 == 0 { -1.0 } else { 1.0 },
            );
            transform.transform_point(centre + sign * half)
        });
        let projected: Option<Vec<Vec2>> = corners
            .map(|c| camera.world_to_viewport(eye, c).ok())
            .collect();
        let Some(projected) = projected else {
            continue; // a corner behind the camera
        };
        let lo = projected.iter().fold(Vec2::INFINITY, |a, p| a.min(*p)) * scale;
        let hi = projected.iter().fold(Vec2::NEG_INFINITY, |a, p| a.max(*p)) * scale;
        boxes.push(format!(
            "[{:.1}, {:.1}, {:.1}, {:.1}]",
            lo.x, lo.y, hi.x, hi.y
        ));
    }
    let json = format!(
        "{{\"width\": {}, \"height\": {}, \"boxes\": [{}]}}\n",
        size.x,
        size.y,
        boxes.join(", ")
    );
    let mut sidecar = path.as_os_str().to_owned();
    sidecar.push(".bodies.json");
    if let Err(e) = std::fs::write(&sidecar, json) {
        error!("{}: {e}", std::path::Path::new(&sidecar).display());
    }
}

/// How long the body systems ([`BodyShapeSystems`]) took this frame, and in the last frame that
/// rebuilt a mesh.
#[derive(Resource, Default, Debug)]
pub struct UpdateTiming {
    started: Option<Instant>,
    pub frame: Duration,
    pub last_rebuild: Option<Duration>,
}

/// Times [`BodyShapeSystems`] every frame into [`UpdateTiming`].
pub fn add_update_timing(app: &mut App) {
    fn start(mut timing: ResMut<UpdateTiming>) {
        timing.started = Some(Instant::now());
    }
    fn stop(mut timing: ResMut<UpdateTiming>, mut rebuilt: MessageReader<BodyShapeMeshRebuilt>) {
        let Some(started) = timing.started else {
            return;
        };
        timing.frame = started.elapsed();
        if rebuilt.read().count() > 0 {
            timing.last_rebuild = Some(timing.frame);
        }
    }
    app.init_resource::<UpdateTiming>().add_systems(
        PostUpdate,
        (start.before(BodyShapeSystems), stop.after(BodyShapeSystems)),
    );
}

/// A camera orbiting `focus`: drag with the left mouse button to rotate, wheel to zoom.
#[derive(Component, Clone, Debug)]
pub struct OrbitCamera {
    pub focus: Vec3,
    pub yaw: f32,
    pub pitch: f32,
    pub distance: f32,
    /// Screen pixels from the left edge that belong to a UI panel (drags there are the UI's).
    pub panel_width: f32,
}

impl OrbitCamera {
    pub fn transform(&self) -> Transform {
        let rotation = Quat::from_euler(EulerRot::YXZ, self.yaw, -self.pitch, 0.0);
        let position = self.focus + rotation * Vec3::new(0.0, 0.0, self.distance);
        Transform::from_translation(position).looking_at(self.focus, Vec3::Y)
    }
}

pub fn orbit_camera(
    mut cameras: Query<(&mut OrbitCamera, &mut Transform)>,
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    windows: Query<&Window>,
) {
    let cursor_x = windows
        .iter()
        .next()
        .and_then(|w| w.cursor_position())
        .map_or(f32::MAX, |p| p.x);
    for (mut orbit, mut transform) in &mut cameras {
        if cursor_x > orbit.panel_width {
            if buttons.pressed(MouseButton::Left) {
                orbit.yaw -= motion.delta.x * 0.006;
                orbit.pitch = (orbit.pitch + motion.delta.y * 0.004).clamp(-0.4, 1.2);
            }
            if scroll.delta.y != 0.0 {
                orbit.distance =
                    (orbit.distance * (1.0 - 0.1 * scroll.delta.y.signum())).clamp(0.8, 40.0);
            }
        }
        *transform = orbit.transform();
    }
}

/// Keeps the 3D view in the part of the window right of the UI panel, so the body is centred
/// in what is visible.
pub fn viewport_beside_panel(
    mut cameras: Query<(&OrbitCamera, &mut Camera)>,
    windows: Query<&Window>,
) {
    let Some(window) = windows.iter().next() else {
        return;
    };
    for (orbit, mut camera) in &mut cameras {
        let left = (orbit.panel_width * window.scale_factor()) as u32;
        let size = UVec2::new(
            window.physical_width().saturating_sub(left),
            window.physical_height(),
        );
        if size.x > 0 && size.y > 0 {
            camera.viewport = Some(bevy::camera::Viewport {
                physical_position: UVec2::new(left, 0),
                physical_size: size,
                ..default()
            });
        }
    }
}

/// Soft three-point lighting, a ground plane and a background colour.
pub fn spawn_stage(
    commands: &mut Commands,
    meshes: &mut Assets<Mesh>,
    materials: &mut Assets<StandardMaterial>,
    ground_size: f32,
) {
    commands.insert_resource(ClearColor(Color::srgb(0.58, 0.64, 0.70)));
    commands.insert_resource(GlobalAmbientLight {
        color: Color::srgb(0.85, 0.88, 1.0),
        brightness: 350.0,
        ..default()
    });
    commands.insert_resource(DirectionalLightShadowMap { size: 2048 });
    // key light: warm, high, front-left, with shadows
    commands.spawn((
        DirectionalLight {
            illuminance: 9000.0,
            color: Color::srgb(1.0, 0.95, 0.88),
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_xyz(3.0, 6.0, 4.0).looking_at(Vec3::new(0.0, 0.9, 0.0), Vec3::Y),
        CascadeShadowConfigBuilder {
            maximum_distance: 40.0,
            first_cascade_far_bound: 6.0,
            ..default()
        }
        .build(),
    ));
    // fill light: cool, soft, front-right
    commands.spawn((
        DirectionalLight {
            illuminance: 2500.0,
            color: Color::srgb(0.85, 0.9, 1.0),
            ..default()
        },
        Transform::from_xyz(-4.0, 2.5, 3.0).looking_at(Vec3::new(0.0, 0.9, 0.0), Vec3::Y),
    ));
    // rim light: from behind, outlines the silhouette
    commands.spawn((
        DirectionalLight {
            illuminance: 4000.0,
            color: Color::srgb(1.0, 1.0, 1.0),
            ..default()
        },
        Transform::from_xyz(0.0, 3.0, -5.0).looking_at(Vec3::new(0.0, 1.0, 0.0), Vec3::Y),
    ));
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(ground_size, ground_size))),
        Transform::from_xyz(0.0, 0.0, -ground_size * 0.3),
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgb(0.80, 0.79, 0.76),
            perceptual_roughness: 0.95,
            ..default()
        })),
    ));
}

/// A skin-toned PBR material; `tone` in [0, 1] runs from light to dark.
pub fn skin_material(tone: f32) -> StandardMaterial {
    let light = Vec3::new(0.93, 0.76, 0.65);
    let dark = Vec3::new(0.36, 0.22, 0.15);
    let c = light.lerp(dark, tone.clamp(0.0, 1.0));
    StandardMaterial {
        base_color: Color::srgb(c.x, c.y, c.z),
        perceptual_roughness: 0.62,
        reflectance: 0.35,
        ..default()
    }
}

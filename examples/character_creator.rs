//! The character creator: sliders over the principal components, body sliders in real units
//! (stature and girths in cm, mass in kg, solved exactly on the measured mesh), random bodies, a morph
//! between two stored bodies, presets, OBJ export, and (with `--train-dir`) the source report's
//! build panel that rebuilds the model in the background and swaps it in live; a pose and
//! animation picker (rest, T-pose, A-pose, idle, walk, wave) and a skeleton overlay.
//!
//! ```sh
//! cargo run --release --example character_creator [MODEL.pcabody] [--coefficients 2,-1,0.5]
//!     [--height 1.80] [--mass 75] [--pose walk] [--skeleton] [--train-dir DIR]
//!     [--screenshot PATH [--frames N]]
//! ```
//! Drag in the view to orbit, scroll to zoom.

mod common;

use std::sync::{Arc, Mutex};

use bevy::prelude::*;
use bevy_egui::egui::{self, LayerId, UiBuilder};
use bevy_egui::{
    EguiContexts, EguiGlobalSettings, EguiPlugin, EguiPrimaryContextPass, PrimaryEguiContext,
};
use bevy_pca_body::geometry::{Measurement, Measurements};
use bevy_pca_body::io::{read_model, read_registered_set};
use bevy_pca_body::model::{BodyModel, BuildOptions, ComponentSelection, build_model};
use bevy_pca_body::plugin::{
    BodyModelPlugin, BodyRootMotion, BodyShape, BodyShapeMesh, BodySkeleton, BodySkeletonJoints,
    BodySolve, BodySolved, animation_clip,
};
use bevy_pca_body::rig::{Motion, StillPose};
use bevy_pca_body::semantic::{Target, TargetOptions};
use common::{OrbitCamera, ScreenshotRequest};

const PANEL_WIDTH: f32 = 330.0;

fn main() -> AppExit {
    let screenshot = ScreenshotRequest::from_args();
    let mut app = App::new();
    app.add_plugins(common::default_plugins(
        "bevy_pca_body: character creator",
        screenshot.is_some(),
    ))
    .add_plugins((EguiPlugin::default(), BodyModelPlugin::default()))
    .init_resource::<Creator>()
    .add_systems(Startup, (setup, skeleton_overlay_on_top))
    .add_systems(EguiPrimaryContextPass, panel)
    .add_systems(
        Update,
        (
            common::orbit_camera,
            common::viewport_beside_panel,
            finish_rebuild,
            apply_pose,
            draw_skeleton,
            (
                common::exit_if_a_model_failed,
                common::screenshot_when_ready,
            ),
        ),
    );
    common::add_update_timing(&mut app);
    if let Some(request) = screenshot {
        app.insert_resource(request);
    }
    app.run()
}

/// The creator's state (the body itself lives in the entity's [`BodyShape`]).
#[derive(Resource)]
struct Creator {
    model: Handle<BodyModel>,
    body: Option<Entity>,
    sliders: usize,
    alpha_mode: bool,
    alpha: [f32; 6],
    seed: u64,
    undo: Vec<Vec<f32>>,
    morph_a: Option<Vec<f32>>,
    morph_b: Option<Vec<f32>>,
    morph_t: f32,
    preset_path: String,
    export_path: String,
    /// The shape code field: what is typed or pasted, and the coefficients it was last set from.
    code: String,
    code_of: Option<Vec<f32>>,
    /// The glTF export's path and shape-key count.
    gltf_path: String,
    shape_keys: usize,
    /// `asset.copyright` of exported files (the shipped model's CC0 notice when it is shown).
    copyright: Option<String>,
    status: String,
    train: Option<TrainPanel>,
    /// The measurements of the coefficients they were taken for.
    measured: Option<(Vec<f32>, Measurements)>,
    /// The body sliders' values (cm, kg), and the one being dragged (solved on release).
    body_values: [f32; 5],
    body_drag: Option<usize>,
    /// The chosen entry of [`POSES`], and the one on screen.
    pose: usize,
    shown_pose: Option<usize>,
    /// Draw the bones over the body.
    skeleton_overlay: bool,
}

/// The pose picker's entries: still poses, then clips.
const POSES: [&str; 6] = ["rest", "t-pose", "a-pose", "idle", "walk", "wave"];

impl Default for Creator {
    fn default() -> Self {
        Self {
            model: Handle::default(),
            body: None,
            sliders: 10,
            alpha_mode: false,
            alpha: [1.0; 6],
            seed: 1,
            undo: Vec::new(),
            morph_a: None,
            morph_b: None,
            morph_t: 0.5,
            preset_path: "body_preset.json".into(),
            export_path: "body.obj".into(),
            code: String::new(),
            code_of: None,
            gltf_path: "body.glb".into(),
            shape_keys: 10,
            copyright: None,
            status: String::new(),
            train: None,
            measured: None,
            body_values: [0.0; 5],
            body_drag: None,
            pose: 0,
            shown_pose: None,
            skeleton_overlay: false,
        }
    }
}

/// The source report's build panel: how many models k to load, how many sample points.
struct TrainPanel {
    dir: std::path::PathBuf,
    models: usize,
    samples: usize,
    components: usize,
    job: Option<Arc<Mutex<Job>>>,
}

#[derive(Default)]
struct Job {
    progress: f32,
    stage: String,
    result: Option<Result<BodyModel, String>>,
}

fn setup(
    mut commands: Commands,
    mut creator: ResMut<Creator>,
    asset_server: Res<AssetServer>,
    mut models: ResMut<Assets<BodyModel>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut egui_settings: ResMut<EguiGlobalSettings>,
) {
    // The panel gets a camera of its own over the whole window; the 3D camera draws beside it.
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
    let flags = [
        "--coefficients",
        "--height",
        "--mass",
        "--train-dir",
        "--screenshot",
        "--frames",
        "--pose",
    ];
    if let Some(pose) = common::flag("--pose") {
        match POSES.iter().position(|p| *p == pose) {
            Some(i) => creator.pose = i,
            None => {
                error!("--pose {pose}: expected one of {}", POSES.join(", "));
                std::process::exit(2);
            }
        }
    }
    creator.skeleton_overlay = std::env::args().any(|a| a == "--skeleton");
    creator.model = match common::positional(&flags) {
        Some(path) => match read_model(path.as_ref()) {
            Ok(model) => models.add(model),
            Err(err) => {
                error!("{path}: {err}");
                std::process::exit(1);
            }
        },
        None => {
            creator.copyright = Some(bevy_pca_body::io::SHIPPED_MODEL_COPYRIGHT.into());
            asset_server.load("bodies/makehuman.pcabody")
        }
    };
    let coefficients: Vec<f32> = common::flag("--coefficients")
        .map(|list| {
            list.split(',')
                .filter_map(|c| c.trim().parse().ok())
                .collect()
        })
        .unwrap_or_default();
    let mut targets = Vec::new();
    for (flag, measurement) in [
        ("--height", Measurement::Stature),
        ("--mass", Measurement::Mass),
    ] {
        if let Some(value) = common::flag(flag).and_then(|v| v.parse().ok()) {
            targets.push(Target::new(measurement, value));
        }
    }
    if let Some(dir) = common::flag("--train-dir") {
        creator.train = Some(TrainPanel {
            dir: dir.into(),
            models: 25,
            samples: 1500,
            components: 20,
            job: None,
        });
    }
    common::spawn_stage(&mut commands, &mut meshes, &mut materials, 60.0);
    let mut body = commands.spawn((
        BodyShape::new(creator.model.clone(), coefficients),
        BodySkeleton,
        MeshMaterial3d(materials.add(common::skin_material(0.25))),
    ));
    if !targets.is_empty() {
        // solved on the async pool once the model has loaded; the status line tells how it went
        body.insert(BodySolve::targets(targets)).observe(
            |solved: On<BodySolved>, mut creator: ResMut<Creator>| {
                if let Err(e) = &solved.result {
                    creator.status = e.to_string();
                }
            },
        );
    }
    let body = body.id();
    creator.body = Some(body);
    let orbit = OrbitCamera {
        focus: Vec3::new(0.0, 0.88, 0.0),
        yaw: 0.35,
        pitch: 0.08,
        distance: 3.6,
        panel_width: PANEL_WIDTH,
    };
    commands.spawn((Camera3d::default(), orbit.transform(), orbit));
}

fn panel(
    mut contexts: EguiContexts,
    mut creator: ResMut<Creator>,
    mut shapes: Query<&mut BodyShape>,
    bodies: Query<&BodyShapeMesh>,
    models: Res<Assets<BodyModel>>,
    timing: Res<common::UpdateTiming>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let mut root = egui::Ui::new(
        ctx.clone(),
        "creator".into(),
        UiBuilder::new()
            .layer_id(LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );
    let creator = &mut *creator;
    let Some(entity) = creator.body else {
        return Ok(());
    };
    let Ok(mut shape) = shapes.get_mut(entity) else {
        return Ok(());
    };
    egui::Panel::left("body_panel")
        .exact_size(PANEL_WIDTH)
        .show(&mut root, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.spacing_mut().slider_width = 150.0;
                ui.spacing_mut().text_edit_width = 190.0;
                ui.heading("Body shape");
                let Some(model) = models.get(&creator.model) else {
                    ui.label("loading the model…");
                    return;
                };
                let m = model.component_count();
                let vertices = if bodies.contains(entity) {
                    model.vertex_count()
                } else {
                    0
                };
                ui.label(format!(
                    "{vertices} vertices, {m} components, {} training bodies",
                    model.training_bodies()
                ));
                match timing.last_rebuild {
                    Some(t) => {
                        ui.label(format!("last mesh update: {:.2} ms", t.as_secs_f64() * 1e3))
                    }
                    None => ui.label("last mesh update: –"),
                };
                ui.separator();
                ui.horizontal(|ui| {
                    ui.selectable_value(&mut creator.alpha_mode, false, "PCA sliders (σ)");
                    ui.selectable_value(&mut creator.alpha_mode, true, "Report's α sliders");
                });
                let mut edited: Option<Vec<f32>> = None;
                let current = shape.coefficients.clone();
                if creator.alpha_mode {
                    ui.label(
                        "α scales the mean's projection on the first six components (1 = mean).",
                    );
                    let mut changed = false;
                    for i in 0..6.min(m) {
                        let r = ui.add(
                            egui::Slider::new(&mut creator.alpha[i], 0.0..=2.0)
                                .text(format!("α{}", i + 1)),
                        );
                        changed |= r.changed();
                    }
                    if changed
                        && let Ok(c) = model.alpha_to_coefficients(&creator.alpha[..6.min(m)])
                    {
                        edited = Some(c);
                    }
                } else {
                    ui.horizontal(|ui| {
                        ui.label("sliders");
                        ui.add(egui::DragValue::new(&mut creator.sliders).range(1..=m));
                    });
                    let mut values = current.clone();
                    values.resize(m.max(values.len()), 0.0);
                    let mut changed = false;
                    let shown = creator.sliders.min(m);
                    for (i, (value, share)) in values
                        .iter_mut()
                        .zip(model.explained_variance())
                        .take(shown)
                        .enumerate()
                    {
                        let share = 100.0 * share;
                        // ±3 σ, widened when the body sliders went further
                        let reach = value.abs().max(3.0);
                        let r = ui.add(
                            egui::Slider::new(value, -reach..=reach)
                                .text(format!("PC {} ({share:.1} %)", i + 1)),
                        );
                        if r.drag_started() {
                            creator.undo.push(current.clone());
                        }
                        changed |= r.changed();
                    }
                    if changed {
                        edited = Some(values);
                    }
                }
                ui.separator();
                ui.horizontal(|ui| {
                    if ui.button("Random").clicked() {
                        creator.seed = creator.seed.wrapping_add(1);
                        creator.undo.push(current.clone());
                        edited = Some(model.sample(creator.seed, 1, Some(3.0)).unwrap().remove(0));
                    }
                    ui.label("seed");
                    ui.add(egui::DragValue::new(&mut creator.seed));
                    if ui.button("Reset").clicked() {
                        creator.undo.push(current.clone());
                        creator.alpha = [1.0; 6];
                        edited = Some(Vec::new());
                    }
                    if ui
                        .add_enabled(!creator.undo.is_empty(), egui::Button::new("Undo"))
                        .clicked()
                    {
                        edited = creator.undo.pop();
                    }
                });
                ui.separator();
                if let Some(c) = body_section(ui, creator, model, &current) {
                    edited = Some(c);
                }
                ui.separator();
                ui.heading("Pose");
                if model.rig().is_some() {
                    ui.horizontal_wrapped(|ui| {
                        for (i, name) in POSES.iter().enumerate() {
                            ui.selectable_value(&mut creator.pose, i, *name);
                        }
                    });
                    ui.checkbox(&mut creator.skeleton_overlay, "skeleton overlay");
                } else {
                    ui.label("this model has no rig (pcabody build --rig)");
                }
                ui.separator();
                ui.heading("Morph");
                ui.horizontal(|ui| {
                    if ui.button("Store A").clicked() {
                        creator.morph_a = Some(current.clone());
                    }
                    if ui.button("Store B").clicked() {
                        creator.morph_b = Some(current.clone());
                    }
                });
                if let (Some(a), Some(b)) = (&creator.morph_a, &creator.morph_b) {
                    if ui
                        .add(egui::Slider::new(&mut creator.morph_t, 0.0..=1.0).text("t (A → B)"))
                        .changed()
                    {
                        // the report's α c₁ + (1 − α) c₂ with c₁ = B, α = t
                        edited = model.interpolate(b, a, creator.morph_t).ok();
                    }
                } else {
                    ui.label("store two bodies to morph between them");
                }
                ui.separator();
                ui.heading("Files");
                ui.horizontal(|ui| {
                    ui.text_edit_singleline(&mut creator.preset_path);
                });
                ui.horizontal(|ui| {
                    if ui.button("Save preset").clicked() {
                        let json =
                            serde_json::json!({ "coefficients": current, "seed": creator.seed });
                        creator.status =
                            match std::fs::write(&creator.preset_path, json.to_string()) {
                                Ok(()) => format!("saved {}", creator.preset_path),
                                Err(e) => format!("could not save: {e}"),
                            };
                    }
                    if ui.button("Load preset").clicked() {
                        match load_preset(&creator.preset_path, model) {
                            Ok(c) => {
                                creator.undo.push(current.clone());
                                edited = Some(c);
                                creator.status = format!("loaded {}", creator.preset_path);
                            }
                            Err(e) => creator.status = e,
                        }
                    }
                });
                // the shape code: follows the body, and a pasted code sets it
                if creator.code_of.as_ref() != Some(&current) {
                    creator.code = bevy_pca_body::model::ShapeCode::encode(model, &current)
                        .map_or_else(|e| format!("({e})"), |c| c.to_string());
                    creator.code_of = Some(current.clone());
                }
                ui.horizontal(|ui| {
                    ui.label("code");
                    ui.text_edit_singleline(&mut creator.code);
                    if ui.button("Apply").clicked() {
                        match creator
                            .code
                            .parse::<bevy_pca_body::model::ShapeCode>()
                            .and_then(|code| code.decode(model))
                        {
                            Ok(c) => {
                                creator.undo.push(current.clone());
                                creator.status = format!("applied code {}", creator.code.trim());
                                edited = Some(c);
                            }
                            Err(e) => creator.status = e.to_string(),
                        }
                    }
                });
                ui.horizontal(|ui| {
                    ui.text_edit_singleline(&mut creator.export_path);
                    if ui.button("Export OBJ").clicked() {
                        creator.status = match model.evaluate_to_vec(&current) {
                            Ok(positions) => {
                                let comment = format!(
                                    "bevy_pca_body character creator\ncoefficients {current:?}"
                                );
                                match bevy_pca_body::io::write_obj(
                                    creator.export_path.as_ref(),
                                    &positions,
                                    model.topology(),
                                    &comment,
                                ) {
                                    Ok(()) => format!("exported {}", creator.export_path),
                                    Err(e) => format!("{e}"),
                                }
                            }
                            Err(e) => format!("{e}"),
                        };
                    }
                });
                ui.horizontal(|ui| {
                    ui.text_edit_singleline(&mut creator.gltf_path);
                });
                ui.horizontal(|ui| {
                    let m = model.component_count();
                    ui.label("shape keys");
                    ui.add(egui::DragValue::new(&mut creator.shape_keys).range(0..=m));
                    if ui.button("Export glTF").clicked() {
                        let rigged = model.rig().is_some();
                        let options = bevy_pca_body::io::GltfExportOptions::default()
                            .shape_keys(creator.shape_keys.min(m))
                            .skin(rigged)
                            .clips(match rigged {
                                true => vec![Motion::Idle, Motion::Walk],
                                false => Vec::new(),
                            })
                            .copyright(creator.copyright.clone());
                        let path = std::path::Path::new(&creator.gltf_path);
                        creator.status =
                            match bevy_pca_body::io::write_gltf(path, model, &current, &options) {
                                Ok(bytes) => {
                                    let shown = std::fs::canonicalize(path)
                                        .unwrap_or_else(|_| path.to_path_buf());
                                    format!("exported {} ({bytes} bytes)", shown.display())
                                }
                                Err(e) => format!("{e}"),
                            };
                    }
                });
                if !creator.status.is_empty() {
                    ui.label(&creator.status);
                }
                if let Some(train) = &mut creator.train {
                    ui.separator();
                    build_panel(ui, train);
                }
                if let Some(c) = edited {
                    shape.coefficients = c;
                }
            });
        });
    Ok(())
}

/// Shows the picked pose: a clip through the body's `AnimationPlayer`, a still pose written to
/// the joints (the clips' graph is made once the model has loaded).
#[expect(
    clippy::too_many_arguments,
    reason = "a system's parameters are its data access"
)]
fn apply_pose(
    mut commands: Commands,
    mut creator: ResMut<Creator>,
    models: Res<Assets<BodyModel>>,
    mut clips: ResMut<Assets<AnimationClip>>,
    mut graphs: ResMut<Assets<AnimationGraph>>,
    skeletons: Query<&BodySkeletonJoints>,
    mut joints: Query<(&mut Transform, Option<&mut BodyRootMotion>)>,
    mut graph: Local<Option<(Handle<AnimationGraph>, Vec<AnimationNodeIndex>)>>,
) {
    let (Some(entity), Some(model)) = (creator.body, models.get(&creator.model)) else {
        return;
    };
    let Ok(skeleton) = skeletons.get(entity) else {
        return;
    };
    if creator.shown_pose == Some(creator.pose) {
        return;
    }
    let (handle, nodes) = graph.get_or_insert_with(|| {
        let made: Vec<Handle<AnimationClip>> = Motion::ALL
            .iter()
            .map(|m| {
                let clip = m.clip(model).expect("a rigged model");
                clips.add(animation_clip(model, &clip).expect("a valid clip"))
            })
            .collect();
        let (g, nodes) = AnimationGraph::from_clips(made);
        (graphs.add(g), nodes)
    });
    let pose = creator.pose;
    if pose >= StillPose::ALL.len() {
        let mut player = AnimationPlayer::default();
        player.play(nodes[pose - StillPose::ALL.len()]).repeat();
        commands
            .entity(entity)
            .insert((player, AnimationGraphHandle(handle.clone())));
    } else {
        commands.entity(entity).remove::<AnimationPlayer>();
        let Ok(still) = StillPose::ALL[pose].pose(model) else {
            return;
        };
        let rest = skeleton.rest();
        for (b, &joint) in skeleton.joints().iter().enumerate() {
            if let Ok((mut transform, motion)) = joints.get_mut(joint) {
                transform.rotation = rest.local_rotation[b] * still.rotations[b];
                if let Some(mut motion) = motion {
                    motion.offset = still.root_translation;
                }
            }
        }
    }
    creator.shown_pose = Some(pose);
}

/// Gizmos drawn in front of the body.
fn skeleton_overlay_on_top(mut store: ResMut<GizmoConfigStore>) {
    store.config_mut::<DefaultGizmoConfigGroup>().0.depth_bias = -1.0;
}

/// The skeleton overlay: a line from every joint to each child joint, drawn over the body.
fn draw_skeleton(
    creator: Res<Creator>,
    skeletons: Query<&BodySkeletonJoints>,
    globals: Query<(&GlobalTransform, &ChildOf)>,
    mut gizmos: Gizmos,
) {
    let Some(skeleton) = creator.body.and_then(|e| skeletons.get(e).ok()) else {
        return;
    };
    if !creator.skeleton_overlay {
        return;
    }
    for &joint in skeleton.joints() {
        let Ok((global, parent)) = globals.get(joint) else {
            continue;
        };
        if let Ok((parent_global, _)) = globals.get(parent.parent()) {
            gizmos.line(
                parent_global.translation(),
                global.translation(),
                Color::srgb(1.0, 0.85, 0.1),
            );
        }
        gizmos.sphere(global.translation(), 0.008, Color::srgb(0.1, 0.9, 1.0));
    }
}

/// The "Body" section: stature, mass and girths as sliders in real units. Releasing a slider
/// solves for the nearest body with that measured value while the others are held
/// ([`BodyModel::edit_measurement`]); gender moves along the feature regression (Allen's edit).
fn body_section(
    ui: &mut egui::Ui,
    creator: &mut Creator,
    model: &BodyModel,
    current: &[f32],
) -> Option<Vec<f32>> {
    ui.heading("Body");
    if creator.measured.as_ref().is_none_or(|(c, _)| c != current) {
        creator.measured = model.measure(current).ok().map(|m| (current.to_vec(), m));
    }
    let Some((_, measured)) = creator.measured else {
        ui.label("this model has no measurement landmarks");
        return None;
    };
    let rows = [
        (Measurement::Stature, "stature (cm)", 140.0..=210.0, 100.0),
        (Measurement::Mass, "mass (kg)", 35.0..=130.0, 1.0),
        (Measurement::Chest, "chest (cm)", 70.0..=140.0, 100.0),
        (Measurement::Waist, "waist (cm)", 55.0..=130.0, 100.0),
        (Measurement::Hips, "hips (cm)", 75.0..=140.0, 100.0),
    ];
    let mut edited = None;
    for (i, (measurement, label, range, scale)) in rows.into_iter().enumerate() {
        let shown = measured.get(measurement) * scale;
        if creator.body_drag != Some(i) {
            creator.body_values[i] = shown;
        }
        let r = ui.add(
            egui::Slider::new(&mut creator.body_values[i], range)
                .text(label)
                .fixed_decimals(1),
        );
        if r.drag_started() {
            creator.body_drag = Some(i);
        }
        let moved = (creator.body_values[i] - shown).abs() >= 0.05;
        if r.drag_stopped() || (r.changed() && !r.dragged()) {
            creator.body_drag = None;
        }
        if moved && (r.drag_stopped() || (r.changed() && !r.dragged())) {
            let value = creator.body_values[i] / scale;
            match model.edit_measurement(current, measurement, value, &TargetOptions::default()) {
                Ok(c) => {
                    creator.undo.push(current.to_vec());
                    creator.status = format!("{label}: {:.1}", creator.body_values[i]);
                    edited = Some(c);
                }
                Err(e) => creator.status = e.to_string(),
            }
        }
    }
    ui.label(format!(
        "inseam {:.1} cm, volume {:.1} L (release a slider to solve; the others are held)",
        100.0 * measured.inseam,
        1e3 * measured.volume
    ));
    if let Some(regression) = model.semantics().map(|s| &s.regression)
        && let Ok(g) = regression.feature_index("gender")
    {
        let predicted = regression.predict_features(current)[g];
        let mut value = predicted;
        let range = predicted.min(0.0)..=predicted.max(1.0);
        let r = ui
            .add(
                egui::Slider::new(&mut value, range)
                    .text("gender (regression)")
                    .fixed_decimals(2),
            )
            .on_hover_text("0 female, 1 male: Allen's edit along the feature regression");
        if r.drag_started() {
            creator.undo.push(current.to_vec());
        }
        if r.changed() && (value - predicted).abs() >= 0.005 {
            edited = Some(regression.edit(current, g, value - predicted));
        }
    }
    edited
}

fn load_preset(path: &str, model: &BodyModel) -> Result<Vec<f32>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
    let c: Vec<f32> = value["coefficients"]
        .as_array()
        .ok_or_else(|| format!("{path}: no \"coefficients\" list"))?
        .iter()
        .map(|v| {
            v.as_f64()
                .map(|x| x as f32)
                .ok_or_else(|| format!("{path}: a coefficient is not a number"))
        })
        .collect::<Result<_, _>>()?;
    model
        .check_coefficients(&c)
        .map_err(|e| format!("{path}: {e}"))?;
    Ok(c)
}

/// The report's GUI: k models, sample points, rebuild in the background with a progress bar.
fn build_panel(ui: &mut egui::Ui, train: &mut TrainPanel) {
    ui.heading("Build the model");
    ui.label(format!("from {}", train.dir.display()));
    let running = train.job.is_some();
    ui.add_enabled_ui(!running, |ui| {
        ui.add(egui::Slider::new(&mut train.models, 2..=200).text("models k"));
        ui.add(
            egui::Slider::new(&mut train.samples, 100..=13380)
                .logarithmic(true)
                .text("sample points"),
        );
        ui.add(egui::Slider::new(&mut train.components, 1..=60).text("components"));
        if ui.button("Rebuild").clicked() {
            let job = Arc::new(Mutex::new(Job {
                stage: "reading".into(),
                ..default()
            }));
            let (dir, k, samples, components) = (
                train.dir.clone(),
                train.models,
                train.samples,
                train.components,
            );
            let worker = job.clone();
            std::thread::spawn(move || {
                let set_progress = |p: f32, stage: &str| {
                    if let Ok(mut j) = worker.lock() {
                        j.progress = p;
                        j.stage = stage.into();
                    }
                };
                let result = read_registered_set(&[dir], Some(k), &|done, total| {
                    set_progress(0.5 * done as f32 / total as f32, "reading")
                })
                .map_err(|e| e.to_string())
                .and_then(|set| {
                    let options = BuildOptions::default()
                        .components(ComponentSelection::Count(components))
                        .samples(Some(samples));
                    build_model(&set, &options, &mut |stage| {
                        set_progress(0.75, &format!("{stage:?}"))
                    })
                    .map_err(|e| e.to_string())
                });
                if let Ok(mut j) = worker.lock() {
                    j.progress = 1.0;
                    j.result = Some(result);
                }
            });
            train.job = Some(job);
        }
    });
    if let Some(job) = &train.job
        && let Ok(j) = job.lock()
    {
        ui.add(egui::ProgressBar::new(j.progress).text(j.stage.clone()));
    }
}

/// Swaps a finished rebuild into the model asset: every entity using it reshapes.
fn finish_rebuild(
    mut creator: ResMut<Creator>,
    mut models: ResMut<Assets<BodyModel>>,
    mut shapes: Query<&mut BodyShape>,
) {
    let creator = &mut *creator;
    let Some(train) = &mut creator.train else {
        return;
    };
    let Some(job) = &train.job else { return };
    let result = job.lock().ok().and_then(|mut j| j.result.take());
    let Some(result) = result else { return };
    train.job = None;
    creator.status = match result {
        Ok(model) => {
            let text = format!(
                "rebuilt: {} bodies, {} samples, {} components",
                model.training_bodies(),
                model.sample_count(),
                model.component_count()
            );
            // a model with fewer components must not get more coefficients than it has
            for mut shape in &mut shapes {
                if shape.coefficients.len() > model.component_count() {
                    shape.coefficients.truncate(model.component_count());
                }
            }
            if models.insert(&creator.model, model).is_err() {
                "could not swap the model in".into()
            } else {
                text
            }
        }
        Err(e) => format!("rebuild failed: {e}"),
    };
}

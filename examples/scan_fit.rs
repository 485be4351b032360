//! Template fitting shown: a range scan, the model fit (stage 2) and the refined fit (stage 3)
//! side by side.
//!
//! ```sh
//! cargo run --release --example scan_fit                                  # a synthetic scan
//! cargo run --release --example scan_fit -- SCAN.obj --markers MARKERS.json [--model M.pcabody]
//!     [--truth BODY.obj] [--screenshot PATH [--frames N]]
//! ```
//! Without a scan it makes one from a random body of the model (a hole on the belly, 1 mm of
//! noise, markers with 5 mm of noise). `--truth` adds the vertex errors to the caption.

mod common;

use bevy::asset::RenderAssetUsages;
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_pca_body::core::MeshTopology;
use bevy_pca_body::core::NormalRng;
use bevy_pca_body::core::vertex_errors;
use bevy_pca_body::fit::{FitOptions, Marker, fit_scan, read_markers};
use bevy_pca_body::geometry::{NormalScratch, NormalSolver};
use bevy_pca_body::io::{ObjMesh, read_model, read_obj};
use bevy_pca_body::model::BodyModel;
use common::{OrbitCamera, ScreenshotRequest};

fn main() -> AppExit {
    let screenshot = ScreenshotRequest::from_args();
    let mut app = App::new();
    app.add_plugins(common::default_plugins(
        "bevy_pca_body: scan fitting",
        screenshot.is_some(),
    ))
    .add_plugins(EguiPlugin::default())
    .add_systems(Startup, setup)
    .add_systems(
        Update,
        (
            common::orbit_camera,
            common::exit_if_a_model_failed,
            common::screenshot_when_ready,
        ),
    )
    .add_systems(EguiPrimaryContextPass, caption);
    if let Some(request) = screenshot {
        app.insert_resource(request);
    }
    app.run()
}

/// The caption's text.
#[derive(Resource)]
struct Caption(String);

fn model_path() -> std::path::PathBuf {
    match common::flag("--model") {
        Some(path) => path.into(),
        None => std::env::var_os("BEVY_ASSET_ROOT")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into())
            .join("assets/bodies/makehuman.pcabody"),
    }
}

/// A scan made from a random body of `model`: triangles only, a 6 cm hole on the belly, 1 mm of
/// noise; 60 markers with 5 mm of noise; and the true body.
fn synthetic_scan(model: &BodyModel) -> (ObjMesh, Vec<Marker>, Vec<[f32; 3]>) {
    let c = model.sample(3, 1, Some(2.0)).unwrap().remove(0);
    let body = model.evaluate_to_vec(&c).expect("a valid sample");
    let mut rng = NormalRng::new(7);
    let belly = body
        .iter()
        .filter(|p| (1.0..1.15).contains(&p[1]))
        .max_by(|a, b| a[2].total_cmp(&b[2]))
        .copied()
        .unwrap_or_default();
    let near_belly =
        |p: &[f32; 3]| (0..3).map(|a| (p[a] - belly[a]).powi(2)).sum::<f32>() < 0.06 * 0.06;
    let indices: Vec<u32> = model
        .topology()
        .triangles()
        .into_iter()
        .filter(|t| t.iter().all(|&v| !near_belly(&body[v as usize])))
        .flatten()
        .collect();
    let mut noisy = |p: &[f32; 3], sd: f64| -> [f32; 3] {
        std::array::from_fn(|a| p[a] + (sd * rng.next_normal()) as f32)
    };
    let positions = body.iter().map(|p| noisy(p, 0.001)).collect();
    let markers = (0..60)
        .map(|k| {
            let v = (k * 223) % body.len();
            Marker {
                name: format!("m{k}"),
                vertex: v as u32,
                position: noisy(&body[v], 0.005),
            }
        })
        .collect();
    let topology = MeshTopology {
        face_arities: vec![3; indices.len() / 3],
        indices,
        uvs: Vec::new(),
        uv_indices: Vec::new(),
    };
    (
        ObjMesh {
            positions,
            topology,
        },
        markers,
        body,
    )
}

/// A render mesh with area-weighted vertex normals from positions and triangles.
fn render_mesh(positions: &[[f32; 3]], triangles: &[[u32; 3]], offset: f32) -> Mesh {
    let moved: Vec<[f32; 3]> = positions
        .iter()
        .map(|p| [p[0] + offset, p[1], p[2]])
        .collect();
    let topology = MeshTopology {
        face_arities: vec![3; triangles.len()],
        indices: triangles.concat(),
        uvs: Vec::new(),
        uv_indices: Vec::new(),
    };
    let mut normals = vec![[0.0; 3]; moved.len()];
    NormalSolver::new(&topology).compute(&moved, &mut NormalScratch::default(), &mut normals);
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    );
    mesh.insert_attribute(Mesh::ATTRIBUTE_POSITION, moved);
    mesh.insert_attribute(Mesh::ATTRIBUTE_NORMAL, normals);
    mesh.insert_indices(Indices::U32(topology.indices));
    mesh
}

fn setup(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let path = model_path();
    let model = match read_model(&path) {
        Ok(model) => model,
        Err(e) => {
            error!("{}: {e}", path.display());
            std::process::exit(1);
        }
    };
    let (scan, markers, truth) = match common::positional(&[
        "--markers",
        "--model",
        "--truth",
        "--screenshot",
        "--frames",
    ]) {
        Some(scan_path) => {
            let loaded = read_obj(scan_path.as_ref()).and_then(|scan| {
                let truth = match common::flag("--truth") {
                    Some(t) => Some(read_obj(t.as_ref())?.positions),
                    None => None,
                };
                Ok((scan, truth))
            });
            let markers = common::flag("--markers")
                .ok_or_else(|| "--markers is required with a scan".to_string())
                .and_then(|m| read_markers(m.as_ref()).map_err(|e| e.to_string()));
            match (loaded, markers) {
                (Ok((scan, truth)), Ok(markers)) => (scan, markers, truth),
                (Err(e), _) => {
                    error!("{e}");
                    std::process::exit(1);
                }
                (_, Err(e)) => {
                    error!("{e}");
                    std::process::exit(1);
                }
            }
        }
        None => {
            let (scan, markers, truth) = synthetic_scan(&model);
            (scan, markers, Some(truth))
        }
    };
    let fit = match fit_scan(&model, &scan, &markers, &FitOptions::default()) {
        Ok(fit) => fit,
        Err(e) => {
            error!("fit: {e}");
            std::process::exit(1);
        }
    };
    let mut caption = format!(
        "scan ({} vertices)  ·  model fit: scan-to-fit {:.2} mm  ·  refined: scan-to-fit {:.2} mm  ·  {:.2} s",
        scan.positions.len(),
        1e3 * fit.model_mean_surface_distance,
        1e3 * fit.mean_surface_distance,
        fit.seconds
    );
    if let Some(truth) = &truth {
        caption += &format!(
            "  ·  vertex error: model fit {:.2} mm, refined {:.2} mm",
            1e3 * vertex_errors(&fit.model_positions, truth).0,
            1e3 * vertex_errors(&fit.positions, truth).0
        );
    }
    commands.insert_resource(Caption(caption));
    common::spawn_stage(&mut commands, &mut meshes, &mut materials, 30.0);
    let scan_material = materials.add(StandardMaterial {
        base_color: Color::srgb(0.62, 0.66, 0.72),
        perceptual_roughness: 0.8,
        double_sided: true,
        cull_mode: None,
        ..default()
    });
    let skin = materials.add(common::skin_material(0.25));
    let model_triangles = model.topology().triangles();
    // place the scan's body at x = 0 whatever its frame: the fitted pose tells where it stands
    let centre_x = fit.positions.iter().map(|p| p[0]).sum::<f32>() / fit.positions.len() as f32;
    for (positions, triangles, material, x) in [
        (
            &scan.positions,
            scan.topology.triangles(),
            scan_material,
            -1.1,
        ),
        (
            &fit.model_positions,
            model_triangles.clone(),
            skin.clone(),
            0.0,
        ),
        (&fit.positions, model_triangles, skin, 1.1),
    ] {
        commands.spawn((
            Mesh3d(meshes.add(render_mesh(positions, &triangles, x - centre_x))),
            MeshMaterial3d(material),
            common::SceneReady,
        ));
    }
    let orbit = OrbitCamera {
        focus: Vec3::new(0.0, 0.9, 0.0),
        yaw: 0.0,
        pitch: 0.05,
        distance: 4.3,
        panel_width: 0.0,
    };
    commands.spawn((Camera3d::default(), orbit.transform(), orbit));
}

fn caption(mut contexts: EguiContexts, caption: Option<Res<Caption>>) -> Result {
    let Some(caption) = caption else {
        return Ok(());
    };
    let ctx = contexts.ctx_mut()?;
    egui::Area::new("caption".into())
        .fixed_pos(egui::pos2(12.0, 10.0))
        .show(ctx, |ui| {
            egui::Frame::popup(ui.style()).show(ui, |ui| {
                ui.label(
                    egui::RichText::new("scan   |   model fit (stage 2)   |   refined (stage 3)")
                        .size(16.0),
                );
                ui.label(egui::RichText::new(&caption.0).size(14.0));
            });
        });
    Ok(())
}

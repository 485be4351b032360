//! `pcabody info`: describe a model (size, components and their variance, upsampling,
//! semantics, rig, helper points).

use std::path::{Path, PathBuf};

use bevy_pca_body::geometry::{Landmarks, Measurements};
use bevy_pca_body::io;
use serde::Serialize;

use crate::common::{CliResult, print_json, read_model_named};

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

pub(crate) fn run(args: Args) -> CliResult {
    info(&args.model, args.json)
}

/// `info --json`.
#[derive(Serialize)]
struct InfoReport<'a> {
    vertices: usize,
    faces: usize,
    uvs: usize,
    components: usize,
    samples: usize,
    training_bodies: u32,
    std_devs: &'a [f32],
    explained_variance: &'a [f32],
    cumulative_variance: &'a [f32],
    file_bytes: u64,
    training_bytes: u64,
    compression_ratio: f64,
    format_version: u32,
    upsampling: Option<UpsamplingReport<'a>>,
    semantics: Option<SemanticsReport<'a>>,
    rig: Option<RigReport<'a>>,
    helpers: Option<HelperReport<'a>>,
}

/// The helper points in `info --json`.
#[derive(Serialize)]
struct HelperReport<'a> {
    points: usize,
    /// Base-mesh index of the first (items index the body's vertices, then these).
    first_index: usize,
    source: &'a str,
    skin_weights: bool,
    training_mean_error: Option<f32>,
    training_max_error: Option<f32>,
}

/// The rig in `info --json`.
#[derive(Serialize)]
struct RigReport<'a> {
    bones: Vec<&'a str>,
    joint_source: &'a str,
    training_mean_error: Option<f32>,
    training_max_error: Option<f32>,
}

/// The upsampling map in `info --json`.
#[derive(Serialize)]
struct UpsamplingReport<'a> {
    samples: usize,
    neighbours: usize,
    scheme: &'a str,
    sampling: &'a str,
    training_mean_error: f32,
    training_max_error: f32,
}

/// The semantic data in `info --json`.
#[derive(Serialize)]
struct SemanticsReport<'a> {
    features: &'a [String],
    feature_means: &'a [f32],
    density: f32,
    landmarks: Landmarks,
    mean_body: Option<Measurements>,
}

fn info(path: &Path, as_json: bool) -> CliResult {
    let model = read_model_named(path)?;
    let file_bytes = std::fs::metadata(path)
        .map_err(|e| format!("{}: {e}", path.display()))?
        .len();
    let training_bytes = model.training_set_bytes();
    let compression = training_bytes as f64 / file_bytes as f64;
    let cumulative = model.cumulative_variance();
    if as_json {
        let report = InfoReport {
            vertices: model.vertex_count(),
            faces: model.topology().face_count(),
            uvs: model.topology().uvs.len(),
            components: model.component_count(),
            samples: model.sample_count(),
            training_bodies: model.training_bodies(),
            std_devs: model.std_devs(),
            explained_variance: model.explained_variance(),
            cumulative_variance: &cumulative,
            file_bytes,
            training_bytes,
            compression_ratio: compression,
            format_version: io::FORMAT_VERSION,
            upsampling: model.upsampling().map(|(map, info)| UpsamplingReport {
                samples: model.sample_count(),
                neighbours: map.neighbours(),
                scheme: &info.scheme,
                sampling: &info.sampling,
                training_mean_error: info.training_mean_error,
                training_max_error: info.training_max_error,
            }),
            semantics: model.semantics().map(|s| SemanticsReport {
                features: &s.regression.names,
                feature_means: &s.regression.feature_means,
                density: s.density,
                landmarks: s.landmarks,
                mean_body: model.measure(&[]).ok(),
            }),
            rig: model.rig().map(|r| RigReport {
                bones: r.bones.iter().map(|b| b.name.as_str()).collect(),
                joint_source: &r.joints.source,
                training_mean_error: r.joints.training_mean_error,
                training_max_error: r.joints.training_max_error,
            }),
            helpers: model.helpers().map(|h| HelperReport {
                points: h.len(),
                first_index: model.vertex_count(),
                source: &h.points.source,
                skin_weights: h.skin.is_some(),
                training_mean_error: h.points.training_mean_error,
                training_max_error: h.points.training_max_error,
            }),
        };
        return print_json(&report);
    }
    println!("{}", path.display());
    println!(
        "  {} vertices, {} faces, {} UVs, {} training bodies",
        model.vertex_count(),
        model.topology().face_count(),
        model.topology().uvs.len(),
        model.training_bodies()
    );
    println!(
        "  {} bytes on disk; the training meshes take {} bytes: compression {:.1}×",
        file_bytes, training_bytes, compression
    );
    match model.upsampling() {
        Some((map, info)) => println!(
            "  {} samples, upsampling map with {} neighbours ({}, {}): training mean error {:.3} mm, max {:.3} mm",
            model.sample_count(),
            map.neighbours(),
            info.scheme,
            info.sampling,
            1e3 * info.training_mean_error,
            1e3 * info.training_max_error
        ),
        None => println!("  all vertices sampled (no upsampling map)"),
    }
    if let Some(rig) = model.rig() {
        println!(
            "  rig: {} bones, joint regressor from {}",
            rig.bones.len(),
            rig.joints.source
        );
    }
    if let Some(helpers) = model.helpers() {
        println!(
            "  {} helper points (base vertices {}…{}) from {}{}",
            helpers.len(),
            model.vertex_count(),
            model.base_vertex_count() - 1,
            helpers.points.source,
            if helpers.skin.is_some() {
                ", with skin weights"
            } else {
                ""
            }
        );
    }
    println!(
        "  {:>4} {:>12} {:>10} {:>11}",
        "PC", "std dev (m)", "variance", "cumulative"
    );
    for (i, ((s, e), c)) in model
        .std_devs()
        .iter()
        .zip(model.explained_variance())
        .zip(&cumulative)
        .enumerate()
    {
        println!(
            "  {:>4} {:>12.4} {:>9.3} % {:>9.3} %",
            i + 1,
            s,
            100.0 * e,
            100.0 * c
        );
    }
    Ok(())
}

//! `pcabody fit`: range scans with their markers fitted by the model, as meshes in its topology.

use std::path::{Path, PathBuf};

use bevy_pca_body::fit::{FitOptions, Marker, fit_scan, read_markers};
use bevy_pca_body::io::{read_obj, write_obj};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::common::{CliResult, FileReport, err, join, output_paths, print_json, read_model_named};

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    #[arg(required = true)]
    scans: Vec<PathBuf>,
    /// A marker file, or a folder where `scan_XXX.obj` has `markers_XXX.json`.
    #[arg(long)]
    markers: PathBuf,
    /// Folder for the fitted OBJ files (same names as the scans).
    #[arg(short, long)]
    output: PathBuf,
    /// Stop after the model fit (no per-vertex refinement).
    #[arg(long)]
    no_refine: bool,
    /// Units of the scans and their markers (the model's are metres); the fits are written
    /// in the scans' units.
    #[arg(long, value_enum, default_value_t = Units::M)]
    scan_units: Units,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

pub(crate) fn run(args: Args) -> CliResult {
    fit(
        &args.model,
        &args.scans,
        &args.markers,
        &args.output,
        !args.no_refine,
        args.scan_units.metres(),
        args.json,
    )
}

/// `fit --json`, per scan.
#[derive(Serialize)]
struct FitReport {
    mean_surface_distance: f32,
    model_mean_surface_distance: f32,
    coefficients: Vec<f32>,
    rotation: [[f32; 3]; 3],
    translation: [f32; 3],
    seconds: f64,
}

/// The marker file of `scan`: `markers` itself, or in the folder `markers`, `markers_XXX.json`
/// for `scan_XXX.obj` (else `<scan stem>.json`).
fn marker_file(markers: &Path, scan: &Path) -> PathBuf {
    if !markers.is_dir() {
        return markers.to_path_buf();
    }
    let stem = scan
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    match stem.strip_prefix("scan_") {
        Some(id) => markers.join(format!("markers_{id}.json")),
        None => markers.join(format!("{stem}.json")),
    }
}

/// Length units of `fit --scan-units`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Units {
    /// Metres.
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
}

impl Units {
    /// One unit in metres.
    fn metres(self) -> f32 {
        match self {
            Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
        }
    }
}

/// `points` times `factor`, in place.
fn scale(points: &mut [[f32; 3]], factor: f32) {
    for c in points.as_flattened_mut() {
        *c *= factor;
    }
}

/// Refuses a marker file whose `scan` field (the shared scans' files have one) names another scan
/// than `scan`, compared by file name: markers of another scan "fit" with a small marker error
/// and a wrong body.
fn check_markers_are_for(markers: &Path, scan: &Path) -> CliResult {
    let text =
        std::fs::read_to_string(markers).map_err(|e| format!("{}: {e}", markers.display()))?;
    let file: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", markers.display()))?;
    let Some(named) = file.get("scan").and_then(serde_json::Value::as_str) else {
        return Ok(());
    };
    if Path::new(named).file_name() == scan.file_name() {
        return Ok(());
    }
    Err(format!(
        "{}: the markers are for the scan {named}, not {}",
        markers.display(),
        scan.display()
    ))
}

/// How far (model units, metres for the shipped model) and how many times the median marker's
/// distance a marker must lie from its vertex on the fit to be named as misplaced.
const STRAY_MARKER: (f32, f32) = (0.03, 5.0);

/// The markers that lie far from their vertex on the fit (`fitted`, the scan's frame), each as a
/// warning naming it: a misplaced or mislabelled marker among good ones leaves the fit right but
/// itself far off.
fn stray_markers(markers: &[Marker], fitted: &[[f32; 3]]) -> Vec<String> {
    let distance = |m: &Marker| {
        let p = fitted[m.vertex as usize];
        (0..3)
            .map(|a| (p[a] - m.position[a]).powi(2))
            .sum::<f32>()
            .sqrt()
    };
    let mut sorted: Vec<f32> = markers.iter().map(distance).collect();
    sorted.sort_by(f32::total_cmp);
    let Some(&median) = sorted.get(sorted.len() / 2) else {
        return Vec::new();
    };
    let (far, times) = STRAY_MARKER;
    markers
        .iter()
        .filter(|m| distance(m) > far.max(times * median))
        .map(|m| {
            format!(
                "marker {:?} (vertex {}) lies {:.1} cm from its vertex on the fit (the median marker {:.1} cm): is it misplaced?",
                m.name,
                m.vertex,
                100.0 * distance(m),
                100.0 * median
            )
        })
        .collect()
}

fn fit(
    model_path: &Path,
    scans: &[PathBuf],
    markers: &Path,
    output: &Path,
    refine: bool,
    unit: f32,
    as_json: bool,
) -> CliResult {
    let model = read_model_named(model_path)?;
    let outputs = output_paths(scans, output, "fit.obj")?;
    std::fs::create_dir_all(output).map_err(|e| format!("{}: {e}", output.display()))?;
    let options = FitOptions::default().refine(refine);
    let bar = ProgressBar::new(scans.len() as u64).with_style(
        ProgressStyle::with_template("fitting {msg} [{bar:30}] {pos}/{len}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let mut results = Vec::new();
    for (scan_path, out) in scans.iter().zip(&outputs) {
        bar.set_message(scan_path.display().to_string());
        let named = |e: &dyn std::fmt::Display| format!("{}: {e}", scan_path.display());
        let mut scan = read_obj(scan_path).map_err(err)?;
        let marker_path = marker_file(markers, scan_path);
        let mut markers = read_markers(&marker_path).map_err(err)?;
        check_markers_are_for(&marker_path, scan_path)?;
        scale(&mut scan.positions, unit);
        for marker in &mut markers {
            scale(std::slice::from_mut(&mut marker.position), unit);
        }
        let mut fitted = fit_scan(&model, &scan, &markers, &options).map_err(|e| named(&e))?;
        for warning in stray_markers(&markers, &fitted.positions) {
            bar.suspend(|| eprintln!("warning: {}: {warning}", scan_path.display()));
        }
        scale(&mut fitted.positions, 1.0 / unit);
        let comment = format!(
            "fit of {} by pcabody\ncoefficients {}",
            scan_path.display(),
            join(&fitted.coefficients)
        );
        write_obj(out, &fitted.positions, model.topology(), &comment).map_err(err)?;
        bar.inc(1);
        if !as_json {
            bar.suspend(|| {
                println!(
                    "{}: scan → fit {:.3} mm (model fit {:.3} mm), {:.2} s",
                    scan_path.display(),
                    1e3 * fitted.mean_surface_distance,
                    1e3 * fitted.model_mean_surface_distance,
                    fitted.seconds
                )
            });
        }
        results.push(FileReport {
            file: scan_path.display().to_string(),
            report: FitReport {
                mean_surface_distance: fitted.mean_surface_distance,
                model_mean_surface_distance: fitted.model_mean_surface_distance,
                coefficients: fitted.coefficients,
                rotation: fitted.rotation,
                translation: fitted.translation,
                seconds: fitted.seconds,
            },
        });
    }
    bar.finish_and_clear();
    if as_json {
        print_json(&results)?;
    }
    Ok(())
}

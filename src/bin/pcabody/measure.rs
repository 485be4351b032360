//! `pcabody measure`: stature, volume, mass, girths and inseam of meshes.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use bevy_pca_body::core::MeshTopology;
use bevy_pca_body::geometry::{Landmarks, Measurements, Measurer};
use bevy_pca_body::io::read_obj;

use crate::common::{CliResult, FileReport, describe, err, print_json, read_model_named};

#[derive(clap::Args)]
pub(crate) struct Args {
    #[arg(required = true)]
    meshes: Vec<PathBuf>,
    /// Take the landmarks (and density) of this model; without it they are found on each mesh.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Body density for mass, kg/m³ (default: the model's, else 985).
    #[arg(long)]
    density: Option<f32>,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

pub(crate) fn run(args: Args) -> CliResult {
    measure(&args.meshes, args.model.as_deref(), args.density, args.json)
}

/// Refuses a mesh with holes: every edge of a closed surface borders exactly two faces, and the
/// volume (hence the mass) of an open one means nothing.
fn check_closed(topology: &MeshTopology) -> CliResult {
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for (first, arity) in topology.faces() {
        let face = &topology.indices[first..first + arity];
        for (k, &a) in face.iter().enumerate() {
            let b = face[(k + 1) % arity];
            *edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let open = edges.values().filter(|&&faces| faces != 2).count();
    if open > 0 {
        return Err(format!(
            "the mesh is not closed ({open} of its {} edges do not border exactly two faces): its volume and mass would mean nothing",
            edges.len()
        ));
    }
    Ok(())
}

/// The tallest and shortest person measured (m): a stature outside is a mesh in other units.
const STATURE_RANGE: std::ops::RangeInclusive<f32> = 0.3..=3.0;

/// Refuses a mesh whose height (its vertical extent) is no person's stature in metres.
fn check_stature(positions: &[[f32; 3]]) -> CliResult {
    let (low, high) = positions
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p[1]), hi.max(p[1]))
        });
    let stature = high - low;
    // (a non-finite coordinate is the measurer's error to name)
    if stature.is_finite() && !STATURE_RANGE.contains(&stature) {
        return Err(format!(
            "a stature of {stature:.2} is no person's in metres (measure takes metres: {} to {} m): is the mesh in millimetres or centimetres, or not standing +Y up?",
            STATURE_RANGE.start(),
            STATURE_RANGE.end()
        ));
    }
    Ok(())
}

/// Refuses a negative volume: faces wound inside out.
fn check_outside_out(measured: &Measurements) -> CliResult {
    if measured.volume < 0.0 {
        return Err(format!(
            "the volume is {:.4} m³: the faces are wound inside out (clockwise seen from outside)",
            measured.volume
        ));
    }
    Ok(())
}

fn measure(
    meshes: &[PathBuf],
    model: Option<&Path>,
    density: Option<f32>,
    as_json: bool,
) -> CliResult {
    let model = model.map(read_model_named).transpose()?;
    let shared = match &model {
        Some(model) => {
            let measurer = model.measurer().map_err(err)?;
            let density = density.unwrap_or(measurer.density());
            Some(
                Measurer::new(
                    model.topology(),
                    model.vertex_count(),
                    measurer.landmarks(),
                    density,
                )
                .map_err(err)?,
            )
        }
        None => None,
    };
    let mut results = Vec::new();
    for path in meshes {
        let named = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
        let mesh = read_obj(path).map_err(err)?;
        check_closed(&mesh.topology).map_err(|e| named(&e))?;
        check_stature(&mesh.positions).map_err(|e| named(&e))?;
        let measured = match &shared {
            Some(measurer) => measurer.measure(&mesh.positions),
            None => Landmarks::detect(&mesh.positions, &mesh.topology)
                .and_then(|landmarks| {
                    Measurer::new(
                        &mesh.topology,
                        mesh.positions.len(),
                        landmarks,
                        density.unwrap_or(bevy_pca_body::geometry::DEFAULT_DENSITY),
                    )
                })
                .and_then(|measurer| measurer.measure(&mesh.positions)),
        }
        .map_err(|e| named(&e))?;
        check_outside_out(&measured).map_err(|e| named(&e))?;
        if !as_json {
            println!("{}: {}", path.display(), describe(&measured));
        }
        results.push(FileReport {
            file: path.display().to_string(),
            report: measured,
        });
    }
    if as_json {
        print_json(&results)?;
    }
    Ok(())
}

//! `pcabody measure`: stature, volume, mass, girths and inseam of meshes.

use std::path::{Path, PathBuf};

use bevy_pca_body::geometry::{Landmarks, Measurer};
use bevy_pca_body::io::{read_model, read_obj};

use crate::common::{CliResult, FileReport, describe, err, print_json};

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

fn measure(
    meshes: &[PathBuf],
    model: Option<&Path>,
    density: Option<f32>,
    as_json: bool,
) -> CliResult {
    let model = model.map(read_model).transpose().map_err(err)?;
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

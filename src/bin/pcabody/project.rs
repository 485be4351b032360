//! `pcabody project`: coefficients and reconstruction error of registered meshes.

use std::path::{Path, PathBuf};

use bevy_pca_body::io::write_obj;

use crate::common::{
    CliResult, FileReport, err, join, output_paths, print_json, read_body_mesh, read_model_named,
};

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    #[arg(required = true)]
    meshes: Vec<PathBuf>,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
    /// Also write each reconstruction as an OBJ into this folder.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

pub(crate) fn run(args: Args) -> CliResult {
    project(&args.model, &args.meshes, args.json, args.output.as_deref())
}

fn project(path: &Path, meshes: &[PathBuf], as_json: bool, output: Option<&Path>) -> CliResult {
    let model = read_model_named(path)?;
    let outputs = match output {
        Some(dir) => output_paths(meshes, dir, "mesh.obj")?,
        None => Vec::new(),
    };
    if let Some(dir) = output {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let mut results = Vec::new();
    let projector = model.projector().map_err(err)?;
    for (i, mesh_path) in meshes.iter().enumerate() {
        let positions = read_body_mesh(&model, mesh_path)?;
        let projection = projector
            .project(&positions)
            .map_err(|e| format!("{}: {e}", mesh_path.display()))?;
        if let Some(out) = outputs.get(i) {
            let reconstruction = model
                .evaluate_to_vec(&projection.coefficients)
                .map_err(err)?;
            let comment = format!(
                "projection of {}\ncoefficients {}",
                mesh_path.display(),
                join(&projection.coefficients)
            );
            write_obj(out, &reconstruction, model.topology(), &comment).map_err(err)?;
        }
        if !as_json {
            println!(
                "{}: mean error {:.3} mm, max {:.3} mm, rms {:.3} mm; coefficients {}",
                mesh_path.display(),
                1e3 * projection.mean_error,
                1e3 * projection.max_error,
                1e3 * projection.rms_error,
                join(&projection.coefficients)
            );
        }
        results.push(FileReport {
            file: mesh_path.display().to_string(),
            report: projection,
        });
    }
    if as_json {
        print_json(&results)?;
    }
    Ok(())
}

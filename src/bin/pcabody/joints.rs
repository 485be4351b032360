//! `pcabody joints`: each bone's head and tail for meshes (projected first) or coefficients.

use std::path::{Path, PathBuf};

use bevy_pca_body::rig::SkeletonError;
use serde::Serialize;

use crate::common::{
    CliResult, FileReport, check_is_a_body, err, print_json, read_body_mesh, read_model_named,
};

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    /// Registered meshes to project onto the model first.
    #[arg(required_unless_present = "coefficients")]
    meshes: Vec<PathBuf>,
    /// Coefficients in standard deviations, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "meshes"
    )]
    coefficients: Vec<f32>,
    /// Print one JSON document.
    #[arg(long)]
    json: bool,
}

pub(crate) fn run(args: Args) -> CliResult {
    joints(&args.model, &args.meshes, &args.coefficients, args.json)
}

/// `joints --json`, per body.
#[derive(Serialize)]
struct JointsReport {
    bones: Vec<BoneReport>,
}

/// One bone in `joints --json`.
#[derive(Serialize)]
struct BoneReport {
    name: String,
    parent: Option<String>,
    head: [f32; 3],
    tail: [f32; 3],
}

fn joints(path: &Path, meshes: &[PathBuf], coefficients: &[f32], as_json: bool) -> CliResult {
    let model = read_model_named(path)?;
    let rig = model
        .rig()
        .ok_or_else(|| format!("{}: {}", path.display(), SkeletonError::NoRig))?;
    let bodies: Vec<(String, Vec<f32>)> = if meshes.is_empty() {
        vec![("--coefficients".into(), coefficients.to_vec())]
    } else {
        let projector = model.projector().map_err(err)?;
        meshes
            .iter()
            .map(|mesh| {
                let positions = read_body_mesh(&model, mesh)?;
                let projection = projector
                    .project(&positions)
                    .map_err(|e| format!("{}: {e}", mesh.display()))?;
                check_is_a_body(&model, mesh, &projection)?;
                Ok((mesh.display().to_string(), projection.coefficients))
            })
            .collect::<Result<_, String>>()?
    };
    let mut reports = Vec::new();
    for (file, coefficients) in bodies {
        let points = model
            .joints(&coefficients)
            .map_err(|e| format!("{file}: {e}"))?;
        let bones = rig
            .bones
            .iter()
            .enumerate()
            .map(|(b, bone)| BoneReport {
                name: bone.name.clone(),
                parent: bone.parent.map(|p| rig.bones[usize::from(p)].name.clone()),
                head: points[2 * b],
                tail: points[2 * b + 1],
            })
            .collect();
        reports.push(FileReport {
            file,
            report: JointsReport { bones },
        });
    }
    if as_json {
        return print_json(&reports);
    }
    for report in &reports {
        println!("{}", report.file);
        for bone in &report.report.bones {
            let [hx, hy, hz] = bone.head;
            let [tx, ty, tz] = bone.tail;
            println!(
                "  {:<12} head {hx:8.4} {hy:8.4} {hz:8.4}  tail {tx:8.4} {ty:8.4} {tz:8.4}",
                bone.name
            );
        }
    }
    Ok(())
}

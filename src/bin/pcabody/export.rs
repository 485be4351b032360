//! `pcabody export`: a body as glTF 2.0 binary (GLB) with skin, morph targets and clips.

use std::path::PathBuf;

use bevy_pca_body::io;
use bevy_pca_body::io::{GltfExportOptions, read_model};
use bevy_pca_body::rig::Motion;
use serde::Serialize;

use crate::common::{
    BodyArgs, CliResult, check_not_an_input, check_writable_folder, err, print_json,
};

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    /// The GLB file to write.
    #[arg(short, long)]
    output: PathBuf,
    #[command(flatten)]
    body: BodyArgs,
    /// Leading components exported as morph targets (shape keys) PC1…PCK.
    #[arg(long, default_value_t = 10)]
    shape_keys: usize,
    /// No skeleton or skin weights (a model without a rig needs it).
    #[arg(long)]
    no_skin: bool,
    /// Built-in clips to add as animations, comma-separated: idle, walk, wave.
    #[arg(long, value_delimiter = ',')]
    clip: Vec<String>,
    /// `asset.copyright` of the file (the model's licence and provenance); `shipped` is the
    /// shipped model's CC0 notice.
    #[arg(long)]
    copyright: Option<String>,
    /// Print a JSON summary (vertices, joints, targets, animations, bytes).
    #[arg(long)]
    json: bool,
}

/// `export --json`.
#[derive(Serialize)]
struct ExportReport {
    file: String,
    vertices: usize,
    joints: usize,
    targets: usize,
    animations: Vec<&'static str>,
    bytes: u64,
    coefficients: Vec<f32>,
}

pub(crate) fn run(args: Args) -> CliResult {
    let Args {
        model,
        output,
        body,
        shape_keys,
        no_skin,
        clip,
        copyright,
        json,
    } = args;
    check_not_an_input(&output, &[&model])?;
    let model = read_model(&model).map_err(err)?;
    let body = body.coefficients(&model)?;
    let clips = clip
        .iter()
        .map(|c| c.parse::<Motion>().map_err(err))
        .collect::<Result<Vec<_>, _>>()?;
    let options = GltfExportOptions::default()
        .shape_keys(shape_keys)
        .skin(!no_skin)
        .clips(clips)
        .copyright(copyright.map(|c| match c.as_str() {
            "shipped" => io::SHIPPED_MODEL_COPYRIGHT.to_string(),
            _ => c,
        }));
    check_writable_folder(&output)?;
    let bytes = io::write_gltf(&output, &model, &body, &options).map_err(err)?;
    let summary = ExportReport {
        file: output.display().to_string(),
        vertices: bevy_pca_body::geometry::RenderLayout::new(model.topology()).vertex_count(),
        joints: if options.skin {
            model.rig().map_or(0, |r| r.bones.len())
        } else {
            0
        },
        targets: shape_keys,
        animations: options.clips.iter().map(|m| m.name()).collect(),
        bytes,
        coefficients: body,
    };
    if json {
        return print_json(&summary);
    }
    eprintln!(
        "{}: {} vertices, {} joints, {} morph targets, animations [{}], {} bytes",
        summary.file,
        summary.vertices,
        summary.joints,
        summary.targets,
        summary.animations.join(", "),
        summary.bytes
    );
    Ok(())
}

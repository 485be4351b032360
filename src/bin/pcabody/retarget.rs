//! `pcabody retarget`: a BVH clip carried onto the model's rig, reported, and written as BVH on
//! the model's own skeleton.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use bevy_pca_body::io::{read_bvh, save_bvh};
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::rig::{
    BoneMap, BonePreset, Clip, RetargetOptions, RetargetReport, SourceReference, retarget,
};

use crate::common::{
    CliResult, check_extension, check_not_an_input, err, print_json, read_model_named,
};

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    /// The clip (`.bvh`).
    clip: PathBuf,
    /// The bone map: a preset (game_engine or unreal, cmu, cmu_3dsmax, mixamo, makehuman) or a
    /// JSON file `{"source joint": "our bone", …}`; default: the preset the names match.
    #[arg(long)]
    map: Option<String>,
    /// The source pose the motion is measured from: `offsets` (its zero pose) or `first-frame`.
    #[arg(long, default_value = "offsets")]
    reference: String,
    /// Keys per second of the result.
    #[arg(long, default_value_t = 30.0)]
    rate: f32,
    /// Keep the clip's own height instead of putting the feet on the ground.
    #[arg(long)]
    no_ground: bool,
    /// Write the result as BVH on the model's skeleton (the mean body's bone lengths).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

/// The bone map `--map` names.
pub(crate) fn bone_map(given: Option<&str>) -> Result<BoneMap, String> {
    let Some(given) = given else {
        return Ok(BoneMap::Preset(None));
    };
    if given.ends_with(".json") {
        let text = std::fs::read_to_string(given).map_err(|e| format!("{given}: {e}"))?;
        let pairs: BTreeMap<String, String> =
            serde_json::from_str(&text).map_err(|e| format!("{given}: {e}"))?;
        return Ok(BoneMap::Pairs(pairs.into_iter().collect()));
    }
    Ok(BoneMap::Preset(Some(
        BonePreset::from_name(given).map_err(err)?,
    )))
}

/// `path` read and retargeted onto `model` with `options`; errors name the file.
pub(crate) fn retarget_file(
    model: &BodyModel,
    path: &Path,
    options: &RetargetOptions,
) -> Result<(Clip, RetargetReport), String> {
    let source = read_bvh(path).map_err(err)?;
    retarget(model, &source, options).map_err(|e| format!("{}: {e}", path.display()))
}

pub(crate) fn run(args: Args) -> CliResult {
    if let Some(out) = &args.output {
        check_extension(out, &["bvh"])?;
        check_not_an_input(out, &[&args.model, &args.clip])?;
    }
    let reference = match args.reference.as_str() {
        "offsets" => SourceReference::Offsets,
        "first-frame" => SourceReference::FirstFrame,
        other => return Err(format!("--reference {other}: give offsets or first-frame")),
    };
    let options = RetargetOptions::default()
        .map(bone_map(args.map.as_deref())?)
        .reference(reference)
        .rate(args.rate)
        .ground(!args.no_ground);
    let model = read_model_named(&args.model)?;
    let (clip, report) = retarget_file(&model, &args.clip, &options)?;
    if let Some(out) = &args.output {
        save_bvh(out, &model, &[], &clip).map_err(err)?;
    }
    if args.json {
        print_json(&report)
    } else {
        println!(
            "{}: {} frames, {:.2} s, {} keys; preset {}; up {}{}; {} bones driven, {} left at rest ({}); source joints unused: {}",
            args.clip.display(),
            report.frames,
            report.duration,
            report.keys,
            report.preset.unwrap_or("(a map file)"),
            report.up,
            if report.turned {
                ", turned to face +Z"
            } else {
                ""
            },
            report.mapped.len(),
            report.unmapped_bones.len(),
            report.unmapped_bones.join(" "),
            report.unmapped_source.join(" ")
        );
        Ok(())
    }
}

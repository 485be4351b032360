//! `pcabody retarget`: a BVH or glTF clip carried onto the model's rig, reported, and written as
//! BVH on the model's own skeleton, as a GLB of the mean body playing it, or as JSON keys.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use bevy_pca_body::io::{GltfExportOptions, read_bvh, read_gltf_clips, save_bvh, write_gltf};
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::rig::{
    BoneMap, BonePreset, Clip, RetargetOptions, RetargetReport, SourceClip, SourceReference,
    SourceUp, retarget,
};

use crate::common::{
    CliResult, check_extension, check_not_an_input, err, print_json, read_model_named,
};

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    /// The clip: `.bvh`, or `.glb` (its first animation, or `FILE.glb#NAME` the one named).
    clip: String,
    /// The bone map: a preset (game_engine or unreal, cmu, cmu_3dsmax, mixamo, makehuman) or a
    /// JSON file `{"source joint": "our bone", …}`; default: the preset the names match.
    #[arg(long)]
    map: Option<String>,
    /// The source pose the motion is measured from: `rest` (its rest: a BVH's zero pose, a glTF's node rest) or `first-frame`.
    #[arg(long, default_value = "rest")]
    reference: String,
    /// Keys per second of the result.
    #[arg(long, default_value_t = 30.0)]
    rate: f32,
    /// Keep the clip's own height instead of putting the feet on the ground.
    #[arg(long)]
    no_ground: bool,
    /// Take the root's travel out: the clip walks on the spot.
    #[arg(long)]
    in_place: bool,
    /// The source's up axis, `y` or `z` (default: found from its rest pose).
    #[arg(long)]
    up: Option<String>,
    /// Write the result: `.bvh` on the model's skeleton (the mean body's bone lengths), `.glb`
    /// the mean body playing it, `.json` its keys (per key a local rotation `[x, y, z, w]` per
    /// bone, relative to its rest, and the root translation in hip heights).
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

/// Whether `given` names a clip file (`.bvh`, `.glb`, `.glb#ANIMATION`) rather than a built-in.
pub(crate) fn is_clip_file(given: &str) -> bool {
    let file = given.split_once(".glb#").map_or(given, |(f, _)| f);
    file.ends_with(".bvh") || file.ends_with(".glb") || given.contains(".glb#")
}

/// The source clips `given` names: a BVH's one; a GLB's animations, or with `FILE.glb#NAME` the
/// one called `NAME`. Errors name the file.
pub(crate) fn read_sources(given: &str) -> Result<Vec<SourceClip>, String> {
    if given.ends_with(".bvh") {
        return Ok(vec![read_bvh(Path::new(given)).map_err(err)?]);
    }
    let (file, wanted) = match given.split_once(".glb#") {
        Some((stem, name)) => (format!("{stem}.glb"), Some(name)),
        None => (given.to_string(), None),
    };
    let clips = read_gltf_clips(Path::new(&file)).map_err(err)?;
    match wanted {
        None => Ok(clips),
        Some(name) => match clips.iter().position(|c| c.name == name) {
            Some(i) => Ok(vec![clips[i].clone()]),
            None => Err(format!(
                "{file} has no animation {name:?}; it has: {}",
                clips
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        },
    }
}

/// The clip `given` names (a GLB's first animation, or the one named) retargeted onto `model`
/// with `options`; errors name the file.
pub(crate) fn retarget_file(
    model: &BodyModel,
    given: &str,
    options: &RetargetOptions,
) -> Result<(Clip, RetargetReport), String> {
    let source = read_sources(given)?.swap_remove(0);
    retarget(model, &source, options).map_err(|e| format!("{given}: {e}"))
}

/// `retarget -o CLIP.json`.
#[derive(serde::Serialize)]
struct ClipKeys<'a> {
    name: &'a str,
    duration: f32,
    bones: Vec<&'a str>,
    keys: Vec<Key>,
}

#[derive(serde::Serialize)]
struct Key {
    rotations: Vec<[f32; 4]>,
    root_translation: [f32; 3],
}

pub(crate) fn run(args: Args) -> CliResult {
    if let Some(out) = &args.output {
        check_extension(out, &["bvh", "glb", "json"])?;
        check_not_an_input(out, &[&args.model, Path::new(&args.clip)])?;
    }
    let reference = match args.reference.as_str() {
        "rest" | "offsets" => SourceReference::Rest,
        "first-frame" => SourceReference::FirstFrame,
        other => return Err(format!("--reference {other}: give rest or first-frame")),
    };
    let options = RetargetOptions::default()
        .map(bone_map(args.map.as_deref())?)
        .reference(reference)
        .rate(args.rate)
        .ground(!args.no_ground)
        .in_place(args.in_place)
        .up(args
            .up
            .as_deref()
            .map(SourceUp::from_name)
            .transpose()
            .map_err(err)?);
    let model = read_model_named(&args.model)?;
    let (clip, report) = retarget_file(&model, &args.clip, &options)?;
    if let Some(out) = &args.output {
        match out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("glb") => {
                let options = GltfExportOptions::default()
                    .shape_keys(0)
                    .animations(vec![clip.clone()]);
                write_gltf(out, &model, &[], &options).map_err(err)?;
            }
            Some("json") => {
                let rig = model.rig().ok_or("the model has no rig")?;
                let keys = ClipKeys {
                    name: clip.name(),
                    duration: clip.duration(),
                    bones: rig.bones.iter().map(|b| b.name.as_str()).collect(),
                    keys: clip
                        .keys()
                        .iter()
                        .map(|k| Key {
                            rotations: k.rotations.iter().map(|q| q.to_array()).collect(),
                            root_translation: k.root_translation.to_array(),
                        })
                        .collect(),
                };
                let text = serde_json::to_string(&keys).map_err(err)?;
                bevy_pca_body::core::write_atomically(out, |w| {
                    std::io::Write::write_all(w, text.as_bytes())
                })
                .map_err(err)?;
            }
            _ => save_bvh(out, &model, &[], &clip).map_err(err)?,
        }
    }
    if args.json {
        print_json(&report)
    } else {
        println!(
            "{}: {} frames, {:.2} s, {} keys; preset {}; up {}{}; {} bones driven, {} left at rest ({}); source joints unused: {}",
            args.clip,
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

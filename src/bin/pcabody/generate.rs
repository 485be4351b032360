//! `pcabody generate`: bodies of the model (chosen, random or on measurement targets) as OBJ
//! files, posed on request.

use std::path::{Path, PathBuf};

use bevy_pca_body::model::BodyModel;
use bevy_pca_body::rig::{Motion, Pose, RetargetOptions, StillPose};
use bevy_pca_body::semantic::TargetOptions;

use crate::common::{
    BodyArgs, CliResult, check_not_an_input, describe, err, print_json, read_model_named,
    write_bodies,
};
use crate::retarget::{is_clip_file, retarget_file};
use crate::wear::Wardrobe;

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    /// Output OBJ file, or folder when --count > 1.
    #[arg(short, long)]
    output: PathBuf,
    #[command(flatten)]
    body: BodyArgs,
    /// Number of random bodies (with --random), at most 1,000,000.
    #[arg(long, default_value_t = 1, requires = "random")]
    count: usize,
    /// Clip random coefficients at ±k standard deviations.
    #[arg(long)]
    clip: Option<f32>,
    /// Write the bodies posed (CPU skinning; the model needs a rig): `rest`, `t-pose`,
    /// `a-pose`, a clip at a phase in [0, 1): `walk@0.25`, `idle@0.5`, `wave@0.1`, or a BVH
    /// or GLB file, retargeted: a pose `sit01.bvh`, a clip at a phase `walk.bvh@0.25` or
    /// `dance.glb#Dance@0.5`. Each body stands where the pose puts the mean body.
    #[arg(long)]
    pose: Option<String>,
    /// Items to wear (MakeHuman `.mhclo` files, comma-separated; the model needs helper points
    /// for items tied to them): each is written beside its body as `<body stem>.<item name>.obj`,
    /// and the body faces they hide are left out of the body's file.
    #[arg(long, value_delimiter = ',')]
    wear: Vec<PathBuf>,
    /// With --wear: print per body and item its vertex count, the body faces it hides and the
    /// share of its vertices inside the body (all faces, and drawn faces only), as JSON.
    #[arg(long, requires = "wear")]
    json: bool,
}

pub(crate) fn run(args: Args) -> CliResult {
    let Args {
        model,
        output,
        body,
        count,
        clip,
        pose,
        wear,
        json,
    } = args;
    let mut inputs: Vec<&Path> = vec![&model];
    inputs.extend(wear.iter().map(PathBuf::as_path));
    check_not_an_input(&output, &inputs)?;
    let model = read_model_named(&model)?;
    let pose = pose.map(|p| parse_pose(&model, &p)).transpose()?;
    let wardrobe = if wear.is_empty() {
        None
    } else {
        let wardrobe = Wardrobe::load(&model, &wear, pose.is_some())?;
        if !output.is_dir() {
            for item_output in wardrobe.outputs(&output) {
                check_not_an_input(&item_output, &inputs)?;
            }
        }
        Some(wardrobe)
    };
    let targets = body.targets.targets();
    // one body at a time: any count runs in the memory of one body
    let (chosen, total) = body.bodies(&model, count, clip)?;
    let bodies = chosen.enumerate().map(|(i, body)| {
        let body = body?;
        if targets.is_empty() {
            return Ok(body);
        }
        let body = model
            .fit_targets(&body, &targets, &TargetOptions::default())
            .map_err(|e| format!("body {i}: {e}"))?;
        let measured = model.measure(&body).map_err(err)?;
        eprintln!("body {i}: {}", describe(&measured));
        Ok(body)
    });
    let reports = write_bodies(
        &model,
        bodies,
        total,
        &output,
        pose.as_ref(),
        wardrobe.as_ref(),
        |i| format!("body_{i:03}.obj"),
    )?;
    if json {
        print_json(&reports)?;
    }
    Ok(())
}

/// `--pose NAME`, `--pose CLIP@PHASE` or `--pose POSE.bvh` (each body is then put where the
/// pose puts the mean body: see [`write_bodies`](crate::common::write_bodies)).
fn parse_pose(model: &BodyModel, given: &str) -> Result<Pose, String> {
    match given.split_once('@') {
        // a clip without its phase: say how to give one
        None if given.parse::<Motion>().is_ok() => Err(format!(
            "--pose {given} is a clip: give the phase of it to pose, in [0, 1): {given}@0.25"
        )),
        // a BVH file: a single-frame pose as it is, a clip at a phase
        None if is_clip_file(given) => {
            let (clip, _) = retarget_file(model, given, &RetargetOptions::default())?;
            if clip.keys().len() > 1 {
                return Err(format!(
                    "--pose {given} is a clip of {} keys: give the phase of it to pose, in [0, 1): {given}@0.25",
                    clip.keys().len()
                ));
            }
            Ok(clip.keys()[0].clone())
        }
        None => given
            .parse::<StillPose>()
            .map_err(err)?
            .pose(model)
            .map_err(err),
        Some((clip, phase)) => {
            let phase: f32 = phase
                .parse()
                .ok()
                .filter(|p: &f32| (0.0..1.0).contains(p))
                .ok_or_else(|| format!("--pose {given}: the phase must be a number in [0, 1)"))?;
            let clip = if is_clip_file(clip) {
                retarget_file(model, clip, &RetargetOptions::default())?.0
            } else {
                clip.parse::<Motion>()
                    .map_err(err)?
                    .clip(model)
                    .map_err(err)?
            };
            Ok(clip.at_phase(phase))
        }
    }
}

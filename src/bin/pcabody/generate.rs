//! `pcabody generate`: bodies of the model (chosen, random or on measurement targets) as OBJ
//! files, posed on request.

use std::path::PathBuf;

use bevy_pca_body::io::read_model;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::rig::{Motion, Pose, StillPose};
use bevy_pca_body::semantic::TargetOptions;

use crate::common::{BodyArgs, CliResult, check_not_an_input, describe, err, write_bodies};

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
    /// `a-pose`, or a clip at a phase in [0, 1): `walk@0.25`, `idle@0.5`, `wave@0.1`.
    #[arg(long)]
    pose: Option<String>,
}

pub(crate) fn run(args: Args) -> CliResult {
    let Args {
        model,
        output,
        body,
        count,
        clip,
        pose,
    } = args;
    check_not_an_input(&output, &[&model])?;
    let model = read_model(&model).map_err(err)?;
    let pose = pose.map(|p| parse_pose(&model, &p)).transpose()?;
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
    write_bodies(&model, bodies, total, &output, pose.as_ref(), |i| {
        format!("body_{i:03}.obj")
    })
}

/// `--pose NAME` or `--pose CLIP@PHASE`.
fn parse_pose(model: &BodyModel, given: &str) -> Result<Pose, String> {
    match given.split_once('@') {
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
            let clip = clip
                .parse::<Motion>()
                .map_err(err)?
                .clip(model)
                .map_err(err)?;
            Ok(clip.at_phase(phase))
        }
    }
}

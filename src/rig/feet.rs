//! The foot-contact pass of a retargeted clip: a stance foot planted where it lands, by a
//! two-bone leg IK (thigh and calf) on the model's mean body.
//!
//! **Contact** is found from the clip itself: a foot (its ball joint) is in contact at a key when
//! it is the lower of the two feet, within [`CONTACT_HEIGHT`] hip heights of its lowest over the
//! clip, and moving slower than [`CONTACT_SPEED`] hip heights a second horizontally. Each run of
//! contact keys is planted at the ball's mean position over the run (on its lowest height); the
//! leg reaches it by turning the thigh and calf in the plane of the knee, the foot keeping its
//! world rotation, blended in and out over [`BLEND_KEYS`] keys at the ends of the run. Done on the
//! mean body: the clip stays one clip for every body (rotations and a root motion in hip heights),
//! so a body of other proportions gets the mean body's planted feet, scaled.

use glam::{Affine3A, Quat, Vec3};

use crate::model::BodyModel;

use super::pose::Pose;
use super::skeleton::SkeletonError;

/// Contact height: within this many hip heights of the foot's lowest over the clip.
pub const CONTACT_HEIGHT: f32 = 0.03;
/// Contact speed: slower than this many hip heights a second, horizontally.
pub const CONTACT_SPEED: f32 = 0.6;
/// Keys over which a planted foot is blended in and out.
const BLEND_KEYS: usize = 3;

/// What the foot pass found and did.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct FootReport {
    /// Runs of contact keys found, both feet.
    pub contacts: usize,
    /// Keys with a foot planted.
    pub planted_keys: usize,
    /// The largest IK correction of an ankle, model units (on the mean body).
    pub largest_correction: f32,
}

/// The leg bones of one side: thigh, calf, foot, ball.
struct Leg {
    thigh: usize,
    calf: usize,
    foot: usize,
    ball: usize,
}

/// Plants the stance feet of `keys` (a clip of `duration` seconds on `model`'s rig).
///
/// # Errors
/// [`SkeletonError`] for a model without a rig or a key that does not fit it; a rig without the
/// game_engine leg bones is left as it is (an empty report).
pub fn plant_feet(
    model: &BodyModel,
    keys: &mut [Pose],
    duration: f32,
) -> Result<FootReport, SkeletonError> {
    let rig = model.rig().ok_or(SkeletonError::NoRig)?;
    let legs: Option<Vec<Leg>> = ["l", "r"]
        .iter()
        .map(|side| {
            Some(Leg {
                thigh: rig.bone_index(&format!("thigh_{side}"))?,
                calf: rig.bone_index(&format!("calf_{side}"))?,
                foot: rig.bone_index(&format!("foot_{side}"))?,
                ball: rig.bone_index(&format!("ball_{side}"))?,
            })
        })
        .collect();
    let (Some(legs), true) = (legs, keys.len() > 2) else {
        return Ok(FootReport::default());
    };
    let rest = model.rest_skeleton(&[])?;
    let hip = rest.hip_height.max(1e-6);
    let b = rig.bones.len();
    let mut world = vec![Affine3A::IDENTITY; b];
    let balls: Vec<[Vec3; 2]> = keys
        .iter()
        .map(|key| {
            key.check(b)?;
            rest.posed_world(rig, key, &mut world);
            Ok([
                world[legs[0].ball].translation.into(),
                world[legs[1].ball].translation.into(),
            ])
        })
        .collect::<Result<_, SkeletonError>>()?;
    let step = duration / keys.len() as f32;
    let n = keys.len();
    let flat = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
    let mut report = FootReport::default();
    // per foot, the contact runs and their targets
    let mut targets: Vec<Vec<Option<(Vec3, f32)>>> = vec![vec![None; n]; 2];
    for f in 0..2 {
        let floor = balls.iter().map(|p| p[f].y).fold(f32::INFINITY, f32::min);
        let contact: Vec<bool> = (0..n)
            .map(|k| {
                let speed = flat(balls[(k + 1).min(n - 1)][f] - balls[k.saturating_sub(1)][f])
                    .length()
                    / (step * ((k + 1).min(n - 1) - k.saturating_sub(1)) as f32);
                balls[k][f].y <= balls[k][1 - f].y
                    && balls[k][f].y - floor < CONTACT_HEIGHT * hip
                    && speed < CONTACT_SPEED * hip
            })
            .collect();
        let mut k = 0;
        while k < n {
            if !contact[k] {
                k += 1;
                continue;
            }
            let start = k;
            while k < n && contact[k] {
                k += 1;
            }
            let run = start..k;
            let mut at = run.clone().map(|i| balls[i][f]).sum::<Vec3>() / run.len() as f32;
            at.y = floor;
            report.contacts += 1;
            for i in run.clone() {
                let from_end = (i - run.start).min(run.end - 1 - i) + 1;
                let weight = (from_end as f32 / BLEND_KEYS as f32).min(1.0);
                targets[f][i] = Some((at, weight));
            }
        }
    }
    for (k, key) in keys.iter_mut().enumerate() {
        for (f, leg) in legs.iter().enumerate() {
            let Some((target, weight)) = targets[f][k] else {
                continue;
            };
            rest.posed_world(rig, key, &mut world);
            let rotation = |m: &Affine3A| m.to_scale_rotation_translation().1;
            let position = |m: &Affine3A| Vec3::from(m.translation);
            let (hip_at, knee, ankle) = (
                position(&world[leg.thigh]),
                position(&world[leg.calf]),
                position(&world[leg.foot]),
            );
            let ball = position(&world[leg.ball]);
            let goal = ankle + (target - ball) * weight;
            let Some((thigh_turn, calf_turn)) = two_bone(hip_at, knee, ankle, goal) else {
                continue;
            };
            report.largest_correction = report.largest_correction.max(goal.distance(ankle));
            // new world rotations: the thigh turned, the calf turned after it, the foot as it was
            let thigh_world = (thigh_turn * rotation(&world[leg.thigh])).normalize();
            let calf_world = (calf_turn * thigh_turn * rotation(&world[leg.calf])).normalize();
            let foot_world = rotation(&world[leg.foot]);
            let parent_of_thigh = rig.bones[leg.thigh]
                .parent
                .map_or(Quat::IDENTITY, |p| rotation(&world[usize::from(p)]));
            let local = |parent: Quat, bone: usize, target: Quat| {
                ((parent * rest.local_rotation[bone]).inverse() * target).normalize()
            };
            key.rotations[leg.thigh] = local(parent_of_thigh, leg.thigh, thigh_world);
            key.rotations[leg.calf] = local(thigh_world, leg.calf, calf_world);
            key.rotations[leg.foot] = local(calf_world, leg.foot, foot_world);
            report.planted_keys += 1;
        }
    }
    Ok(report)
}

/// The world-space turns of the thigh and then the calf that move the ankle of the chain
/// `hip → knee → ankle` to `goal` (as near as the leg reaches), bending in the plane the knee is
/// in; `None` for a degenerate (straight or zero-length) chain.
fn two_bone(hip: Vec3, knee: Vec3, ankle: Vec3, goal: Vec3) -> Option<(Quat, Quat)> {
    let (upper, lower) = (knee.distance(hip), ankle.distance(knee));
    let to_goal = goal - hip;
    let reach = to_goal
        .length()
        .clamp((upper - lower).abs() + 1e-5, upper + lower - 1e-5);
    if upper < 1e-6 || lower < 1e-6 || to_goal.length() < 1e-6 {
        return None;
    }
    // the bend plane: the one holding the hip → goal line and the current knee
    let axis = to_goal.normalize();
    let side = (knee - hip) - axis * (knee - hip).dot(axis);
    let side = if side.length() > 1e-6 {
        side.normalize()
    } else {
        axis.any_orthonormal_vector()
    };
    // the knee on the circle the two lengths allow (law of cosines)
    let along = (upper * upper - lower * lower + reach * reach) / (2.0 * reach);
    let out = (upper * upper - along * along).max(0.0).sqrt();
    let new_knee = hip + axis * along + side * out;
    let new_ankle = hip + axis * reach;
    let thigh_turn =
        Quat::from_rotation_arc((knee - hip).normalize(), (new_knee - hip).normalize());
    let turned_lower = thigh_turn * (ankle - knee);
    let calf_turn =
        Quat::from_rotation_arc(turned_lower.normalize(), (new_ankle - new_knee).normalize());
    Some((thigh_turn, calf_turn))
}

//! The built-in motions as Bevy `AnimationClip`s: rotation curves on the bone paths (so any body
//! of the model plays them with its own bone lengths) and the root's [`BodyRootMotion`] in hip
//! heights.

use bevy::animation::{AnimationClip, AnimationTargetId, animated_field, prelude::*};
use bevy::math::curve::UnevenSampleAutoCurve;
use bevy::transform::components::Transform;

use crate::model::BodyModel;
use crate::rig::{Clip, SkeletonError};

use super::skeleton::BodyRootMotion;

/// `clip` as a looping Bevy `AnimationClip` for bodies of `model` with a [`super::BodySkeleton`]:
/// one rotation curve per bone (the rest rotation times the pose's, sampled at the clip's keys
/// and closed on the first key) and one [`BodyRootMotion`] curve on the root.
///
/// # Errors
/// [`SkeletonError::NoRig`] for a model without a rig, [`SkeletonError::PoseLength`] or
/// [`SkeletonError::NonFinitePose`] for a key that does not fit it.
pub fn animation_clip(model: &BodyModel, clip: &Clip) -> Result<AnimationClip, SkeletonError> {
    let rig = model.rig().ok_or(SkeletonError::NoRig)?;
    for pose in clip.keys() {
        pose.check(rig.bones.len())?;
    }
    let rest = rig.rest_skeleton(&rig.joints.mean, &rig.rest_rotations(), 0.0);
    let k = clip.keys().len();
    let times: Vec<f32> = (0..=k)
        .map(|i| clip.duration() * i as f32 / k as f32)
        .collect();
    let key = |i: usize| &clip.keys()[i % k];
    let mut out = AnimationClip::default();
    for b in 0..rig.bones.len() {
        let target = AnimationTargetId::from_iter(rig.bone_path(b));
        let rotations = (0..=k).map(|i| (rest.local_rotation[b] * key(i).rotations[b]).normalize());
        let curve = UnevenSampleAutoCurve::new(times.iter().copied().zip(rotations))
            .map_err(|_| SkeletonError::InvalidClip("its key times are not increasing"))?;
        out.add_curve_to_target(
            target,
            AnimatableCurve::new(animated_field!(Transform::rotation), curve),
        );
    }
    let offsets = (0..=k).map(|i| key(i).root_translation);
    let curve = UnevenSampleAutoCurve::new(times.iter().copied().zip(offsets))
        .map_err(|_| SkeletonError::InvalidClip("its key times are not increasing"))?;
    out.add_curve_to_target(
        AnimationTargetId::from_iter(rig.bone_path(0)),
        AnimatableCurve::new(animated_field!(BodyRootMotion::offset), curve),
    );
    out.set_duration(clip.duration());
    Ok(out)
}

//! Root motion and grounding on the joint-entity path: after animation, each skeleton's lift
//! onto the ground is found from the rotations animation left on its joints, and its root joint
//! placed from its rest offset, its ground offset, its [`BodyRootMotion`] and that lift (bodies on
//! the crowd path are placed by it: [`super::crowd`]).

use bevy::asset::Assets;
use bevy::ecs::prelude::*;
use bevy::math::{Affine3A, Quat, Vec3};
use bevy::transform::components::Transform;

use crate::model::BodyModel;

use super::crowd::BodyClipPlayer;
use super::layout::BodyModelLayouts;
use super::skeleton::{BodyRootMotion, BodySkeletonJoints};

/// Finds each skeleton's lift onto the ground after animation: the body's lowest point where the
/// pose puts the mean body's ([`crate::rig::ContactPoints`]), found again only when its joints'
/// rotations or root motion changed; bodies in parallel.
pub(super) fn ground_bodies(
    mut skeletons: Query<&mut BodySkeletonJoints, Without<BodyClipPlayer>>,
    transforms: Query<&Transform>,
    motions: Query<&BodyRootMotion>,
    models: Res<Assets<BodyModel>>,
    layouts: Res<BodyModelLayouts>,
) {
    skeletons.par_iter_mut().for_each(|mut skeleton| {
        let skeleton = &mut *skeleton;
        let Some(motion) = skeleton.joints.first().and_then(|&r| motions.get(r).ok()) else {
            return;
        };
        let contacts = models.get(skeleton.model).and_then(|model| {
            Some((
                model.rig()?,
                layouts.get(skeleton.model)?.contacts.as_ref()?,
            ))
        });
        let (rest, ground) = (&skeleton.rest, &mut skeleton.ground);
        let bones = skeleton.joints.len();
        let Some((rig, contacts)) = contacts.filter(|(rig, contacts)| {
            rig.bones.len() == bones && ground.contacts.points().len() == contacts.vertices().len()
        }) else {
            ground.lift = 0.0;
            return;
        };
        // the pose as animation left it: each joint's rotation relative to its rest
        let mut changed =
            ground.pose.rotations.len() != bones || ground.pose.root_translation != motion.offset;
        ground.pose.rotations.resize(bones, Quat::IDENTITY);
        for (b, &joint) in skeleton.joints.iter().enumerate() {
            if let Ok(transform) = transforms.get(joint) {
                let rotation = (rest.local_rotation[b].inverse() * transform.rotation).normalize();
                if rotation != ground.pose.rotations[b] {
                    ground.pose.rotations[b] = rotation;
                    changed = true;
                }
            }
        }
        ground.pose.root_translation = motion.offset;
        if changed {
            ground.matrices.resize(bones, Affine3A::IDENTITY);
            ground.lift = contacts.lift(
                rig,
                rest,
                &ground.contacts,
                &ground.pose,
                &mut ground.matrices,
            );
        }
    });
}

/// Sets each root joint's translation from its rest offset, the body's ground offset, its
/// [`BodyRootMotion`] (after animation wrote it) and its lift onto the ground
/// ([`ground_bodies`]).
pub(super) fn apply_root_motion(
    skeletons: Query<&BodySkeletonJoints, Without<BodyClipPlayer>>,
    mut roots: Query<(&BodyRootMotion, &mut Transform)>,
) {
    for skeleton in &skeletons {
        let Some(&root) = skeleton.joints.first() else {
            continue;
        };
        if let Ok((motion, mut transform)) = roots.get_mut(root) {
            let rest = &skeleton.rest;
            let translation = rest.local_translation[0]
                + rest.root_offset(motion.offset)
                + Vec3::Y * skeleton.ground.lift;
            if transform.translation != translation {
                transform.translation = translation;
            }
        }
    }
}

//! Poses (a rotation per bone and a root translation in hip heights) and their world transforms.
//!
//! A pose carries **rotations only** (plus the root's translation), so bone lengths always come
//! from the body: one pose or clip fits a 1.50 m and a 1.95 m body with no stretching. A bone's
//! rotation is relative to its rest frame (identity = rest pose), in the bone's local axes.
//!
//! **Root motion rule.** [`Pose::root_translation`] is in hip heights: the root moves by
//! `root_translation × hip_height` of the body ([`RestSkeleton::hip_height`]), so a stride, a bob
//! or a crouch scales with the body's legs.

use glam::{Affine3A, Quat, Vec3};

use crate::core::UnknownName;
use crate::model::Rig;

use super::skeleton::{RestSkeleton, SkeletonError};

/// A pose of a rig: per bone, a local rotation relative to its rest frame; and a root translation.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// Local rotation of each bone relative to its rest frame, `[b]` (unit quaternions).
    pub rotations: Vec<Quat>,
    /// Root translation in hip heights, model frame (see the module's root motion rule).
    pub root_translation: Vec3,
}

impl Pose {
    /// The rest pose of a rig of `bones` bones (every rotation identity, no root motion).
    #[must_use]
    pub fn rest(bones: usize) -> Self {
        Self {
            rotations: vec![Quat::IDENTITY; bones],
            root_translation: Vec3::ZERO,
        }
    }

    /// Sets the local rotation of the bone called `name`.
    pub fn set_rotation(
        &mut self,
        rig: &Rig,
        name: &str,
        rotation: Quat,
    ) -> Result<(), UnknownName> {
        let bone = rig.bone_index(name).ok_or_else(|| UnknownName {
            kind: "bone",
            given: name.into(),
            expected: &[],
        })?;
        self.rotations[bone] = rotation;
        Ok(())
    }

    /// Checks the pose against a rig of `bones` bones.
    pub fn check(&self, bones: usize) -> Result<(), SkeletonError> {
        if self.rotations.len() != bones {
            return Err(SkeletonError::PoseLength {
                found: self.rotations.len(),
                expected: bones,
            });
        }
        if self.rotations.iter().any(|q| !q.is_finite()) {
            return Err(SkeletonError::NonFinitePose("rotation"));
        }
        if !self.root_translation.is_finite() {
            return Err(SkeletonError::NonFinitePose("root translation"));
        }
        Ok(())
    }

    /// The pose between `self` (t = 0) and `other` (t = 1): rotations slerped, translation lerped.
    #[must_use]
    pub fn lerp(&self, other: &Pose, t: f32) -> Pose {
        Pose {
            rotations: self
                .rotations
                .iter()
                .zip(&other.rotations)
                .map(|(a, b)| a.slerp(*b, t))
                .collect(),
            root_translation: self.root_translation.lerp(other.root_translation, t),
        }
    }
}

impl RestSkeleton {
    /// The local transform of bone `b` under `pose` (what a Bevy joint entity's `Transform`
    /// holds): the body's offset from the parent, the rest rotation times the pose's; the root
    /// also carries the ground offset and the root translation.
    #[must_use]
    pub fn local_transform(&self, b: usize, pose: &Pose) -> (Vec3, Quat) {
        let rotation = (self.local_rotation[b] * pose.rotations[b]).normalize();
        let mut translation = self.local_translation[b];
        if b == 0 {
            translation += self.root_offset(pose.root_translation);
        }
        (translation, rotation)
    }

    /// What the root adds to its rest translation: the ground offset and `root_translation`
    /// (hip heights) scaled by this body's hip height, model units.
    #[must_use]
    pub fn root_offset(&self, root_translation: Vec3) -> Vec3 {
        Vec3::Y * self.ground_offset + root_translation * self.hip_height
    }

    /// The world transform of every bone under `pose` into `out` `[b]` (parents first).
    ///
    /// # Panics
    /// If the pose or `out` is not for this skeleton's bone count (see [`Pose::check`]).
    pub fn posed_world(&self, rig: &Rig, pose: &Pose, out: &mut [Affine3A]) {
        for (b, bone) in rig.bones.iter().enumerate() {
            let (translation, rotation) = self.local_transform(b, pose);
            let local = Affine3A::from_rotation_translation(rotation, translation);
            out[b] = match bone.parent {
                None => local,
                Some(p) => out[usize::from(p)] * local,
            };
        }
    }

    /// The skinning matrix of every bone under `pose` (posed world × inverse rest world) into
    /// `out` `[b]`.
    ///
    /// # Panics
    /// As [`Self::posed_world`].
    pub fn skinning_matrices(&self, rig: &Rig, pose: &Pose, out: &mut [Affine3A]) {
        self.posed_world(rig, pose, out);
        for (m, rest) in out.iter_mut().zip(&self.world) {
            *m *= rest.inverse();
        }
    }

    /// Bone heads and tails under `pose`, `[b]` each, model units.
    #[must_use]
    pub fn posed_joints(&self, rig: &Rig, pose: &Pose) -> (Vec<Vec3>, Vec<Vec3>) {
        let mut world = vec![Affine3A::IDENTITY; self.heads.len()];
        self.skinning_matrices(rig, pose, &mut world);
        let heads = world
            .iter()
            .zip(&self.heads)
            .map(|(m, &h)| m.transform_point3(h))
            .collect();
        let tails = world
            .iter()
            .zip(&self.tails)
            .map(|(m, &t)| m.transform_point3(t))
            .collect();
        (heads, tails)
    }
}

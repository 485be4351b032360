//! A body's joints `J(c)` and its rest skeleton: every bone's rest frame in the model and its
//! offset from its parent, with the ground offset that puts the feet on y = 0.

use glam::{Affine3A, Quat, Vec3};
use thiserror::Error;

use crate::model::{BodyModel, BodyModelError, Rig};

/// Why a skeleton operation failed.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SkeletonError {
    /// The model was built without a rig (`pcabody build --rig`).
    #[error("the model has no rig (build it with `pcabody build --rig RIG.json`)")]
    NoRig,
    /// The coefficients (or a mesh) do not fit the model.
    #[error(transparent)]
    Model(#[from] BodyModelError),
    /// A pose or clip is for another bone count.
    #[error("a pose of {found} bones for a rig of {expected}")]
    PoseLength {
        /// Bones in the pose.
        found: usize,
        /// Bones of the rig.
        expected: usize,
    },
    /// A pose has a rotation or translation that is not finite.
    #[error("the pose's {0} is not finite")]
    NonFinitePose(&'static str),
    /// The rig lacks bones a built-in motion moves (a rig with other bone names, e.g.
    /// `mixamorig:*`): it would play the rest pose.
    #[error(
        "the rig has no bone {missing:?} (and {more} more) of those the built-in {motion} moves: they need the names of MakeHuman's game_engine rig"
    )]
    MissingBones {
        /// The motion or pose.
        motion: &'static str,
        /// The first missing bone.
        missing: &'static str,
        /// How many more are missing.
        more: usize,
    },
    /// A clip that cannot be played: no keys, or a duration that is not finite and positive.
    #[error("the clip cannot be played: {0}")]
    InvalidClip(&'static str),
}

/// One body's skeleton in its rest pose (the pose the mesh was modelled in), model frame.
#[derive(Clone, Debug, PartialEq)]
pub struct RestSkeleton {
    /// Bone heads, `[b]`.
    pub heads: Vec<Vec3>,
    /// Bone tails, `[b]`.
    pub tails: Vec<Vec3>,
    /// Rest transform of each bone in the model frame, `[b]`: the rig's shared rest rotation,
    /// translated to the bone's head. Inverse bind pose = its inverse.
    pub world: Vec<Affine3A>,
    /// Translation from the parent's frame to this bone's head, in the parent's frame, `[b]`
    /// (the root's: its head in the model frame). The body's bone lengths live here.
    pub local_translation: Vec<Vec3>,
    /// Rest rotation relative to the parent's, `[b]` (the same for every body of the model).
    pub local_rotation: Vec<Quat>,
    /// Lift (model units, +Y) that puts this body's lowest vertex at y = 0; applied to the root
    /// when posing, so every body stands on the ground.
    pub ground_offset: f32,
    /// Height of the hips above the ground (the head of the root's first child, `pelvis` in
    /// game_engine, plus the ground offset): the unit of a pose's root translation.
    pub hip_height: f32,
}

/// The model frame → Blender's frame (Z up, −Y front): (x, y, z) ↦ (x, −z, y).
const TO_BLENDER: Quat = Quat::from_xyzw(
    core::f32::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
    core::f32::consts::FRAC_1_SQRT_2,
);

/// A bone's rest rotation (bone space → model frame) from its head → tail direction and roll, by
/// Blender's `vec_roll_to_mat3` in Blender's frame: the shortest rotation taking +Y to the
/// direction, then the roll about it.
#[must_use]
pub fn bone_rest_rotation(direction: Vec3, roll: f32) -> Quat {
    let d = (TO_BLENDER * direction).normalize_or(Vec3::Y);
    let arc = if d.y < -1.0 + 1e-6 {
        Quat::from_rotation_z(core::f32::consts::PI) // Blender's case for −Y
    } else {
        Quat::from_rotation_arc(Vec3::Y, d)
    };
    (TO_BLENDER.inverse() * Quat::from_axis_angle(d, roll) * arc).normalize()
}

impl Rig {
    /// The rest rotation of every bone, `[b]`, from the mean skeleton (shared by every body).
    #[must_use]
    pub fn rest_rotations(&self) -> Vec<Quat> {
        self.bones
            .iter()
            .enumerate()
            .map(|(b, bone)| {
                let head = Vec3::from(self.joints.mean[2 * b]);
                let tail = Vec3::from(self.joints.mean[2 * b + 1]);
                bone_rest_rotation(tail - head, bone.roll)
            })
            .collect()
    }

    /// Bone heads and tails for `coefficients` (trusted: checked by the caller), written to
    /// `out` `[2b]` (head then tail per bone). Costs `2b × 3 × m` multiply-adds.
    ///
    /// # Panics
    /// If `out` is not `[2b]` or `coefficients` is longer than the model's components.
    pub fn joints_into(&self, coefficients: &[f32], out: &mut [[f32; 3]]) {
        self.joints.evaluate_into(coefficients, out);
    }

    /// The rest skeleton of a body with joints `[2b]` (from [`BodyModel::joints`]), rest rotations
    /// from [`Self::rest_rotations`] and its lowest vertex's height (see [`lowest_y`]; the
    /// ground offset lifts it to y = 0).
    #[must_use]
    pub fn rest_skeleton(
        &self,
        joints: &[[f32; 3]],
        rotations: &[Quat],
        lowest: f32,
    ) -> RestSkeleton {
        let b = self.bones.len();
        let heads: Vec<Vec3> = (0..b).map(|i| Vec3::from(joints[2 * i])).collect();
        let tails: Vec<Vec3> = (0..b).map(|i| Vec3::from(joints[2 * i + 1])).collect();
        let world: Vec<Affine3A> = (0..b)
            .map(|i| Affine3A::from_rotation_translation(rotations[i], heads[i]))
            .collect();
        let mut local_translation = Vec::with_capacity(b);
        let mut local_rotation = Vec::with_capacity(b);
        for (i, bone) in self.bones.iter().enumerate() {
            match bone.parent {
                None => {
                    local_translation.push(heads[i]);
                    local_rotation.push(rotations[i]);
                }
                Some(p) => {
                    let p = usize::from(p);
                    let inverse = rotations[p].inverse();
                    local_translation.push(inverse * (heads[i] - heads[p]));
                    local_rotation.push((inverse * rotations[i]).normalize());
                }
            }
        }
        let ground_offset = if lowest.is_finite() { -lowest } else { 0.0 };
        let hips = self
            .bones
            .iter()
            .position(|bone| bone.parent == Some(0))
            .unwrap_or(0);
        RestSkeleton {
            hip_height: heads[hips].y + ground_offset,
            heads,
            tails,
            world,
            local_translation,
            local_rotation,
            ground_offset,
        }
    }
}

/// The smallest y of `vertices` (+∞ for none).
#[must_use]
pub fn lowest_y(vertices: &[[f32; 3]]) -> f32 {
    vertices.iter().map(|v| v[1]).fold(f32::INFINITY, f32::min)
}

impl BodyModel {
    /// Every bone's head and tail for `coefficients` (`[≤ m]`, missing ones 0), `[2b]`, model
    /// units: `J(c) = J̄ + Σ cᵢ σᵢ Jᵢ`.
    pub fn joints(&self, coefficients: &[f32]) -> Result<Vec<[f32; 3]>, SkeletonError> {
        let rig = self.rig().ok_or(SkeletonError::NoRig)?;
        self.check_coefficients(coefficients)?;
        let mut out = vec![[0.0; 3]; 2 * rig.bones.len()];
        rig.joints_into(coefficients, &mut out);
        Ok(out)
    }

    /// The rest skeleton of the body with `coefficients` (evaluates the body for its ground
    /// offset; see [`Rig::rest_skeleton`] to reuse vertices already evaluated).
    pub fn rest_skeleton(&self, coefficients: &[f32]) -> Result<RestSkeleton, SkeletonError> {
        let joints = self.joints(coefficients)?;
        let vertices = self.evaluate_to_vec(coefficients)?;
        let rig = self.rig().ok_or(SkeletonError::NoRig)?;
        Ok(rig.rest_skeleton(&joints, &rig.rest_rotations(), lowest_y(&vertices)))
    }
}

//! Linear blend skinning on the CPU: the reference the GPU path and exports are held to, and
//! what the command-line tool writes posed meshes with.

use glam::{Affine3A, Vec3};

use crate::model::{BodyModel, SkinInfluences};

use super::pose::Pose;
use super::skeleton::{SkeletonError, lowest_y};

/// `out[v] = Σₖ wₖ · M[boneₖ] · rest[v]` over each vertex's influences (`rest`, `skin`, `out`:
/// `[n]`; `matrices`: `[b]`, from [`super::RestSkeleton::skinning_matrices`]).
///
/// # Panics
/// If the slices differ in length or an influence names a bone beyond `matrices` (a validated
/// [`crate::model::Rig`] never does).
pub fn skin_vertices(
    rest: &[[f32; 3]],
    skin: &[SkinInfluences],
    matrices: &[Affine3A],
    out: &mut [[f32; 3]],
) {
    assert!(
        rest.len() == skin.len() && rest.len() == out.len(),
        "one skin entry and one output per vertex"
    );
    for ((o, &v), influences) in out.iter_mut().zip(rest).zip(skin) {
        let v = Vec3::from(v);
        let mut p = Vec3::ZERO;
        for (&bone, &w) in influences.bones.iter().zip(&influences.weights) {
            if w != 0.0 {
                p += w * matrices[usize::from(bone)].transform_point3(v);
            }
        }
        *o = p.into();
    }
}

impl BodyModel {
    /// The skinning matrices of the body with `coefficients` and rest vertices `rest` (`[n]`,
    /// from [`BodyModel::evaluate`]) in `pose`, `[b]`: what [`skin_vertices`] takes, for the
    /// body and for anything skinned to its bones (items, attachments).
    pub fn skinning_matrices(
        &self,
        coefficients: &[f32],
        rest: &[[f32; 3]],
        pose: &Pose,
    ) -> Result<Vec<Affine3A>, SkeletonError> {
        let rig = self.rig().ok_or(SkeletonError::NoRig)?;
        pose.check(rig.bones.len())?;
        let joints = self.joints(coefficients)?;
        let skeleton = rig.rest_skeleton(&joints, &rig.rest_rotations(), lowest_y(rest));
        let mut matrices = vec![Affine3A::IDENTITY; rig.bones.len()];
        skeleton.skinning_matrices(rig, pose, &mut matrices);
        Ok(matrices)
    }

    /// The body with `coefficients` in `pose`, skinned on the CPU, `[n]`, standing on y = 0 in
    /// its rest pose (see [`super::RestSkeleton::ground_offset`]).
    pub fn pose(&self, coefficients: &[f32], pose: &Pose) -> Result<Vec<[f32; 3]>, SkeletonError> {
        let rig = self.rig().ok_or(SkeletonError::NoRig)?;
        let rest = self.evaluate_to_vec(coefficients)?;
        let matrices = self.skinning_matrices(coefficients, &rest, pose)?;
        let mut out = vec![[0.0; 3]; rest.len()];
        skin_vertices(&rest, &rig.skin, &matrices, &mut out);
        Ok(out)
    }
}

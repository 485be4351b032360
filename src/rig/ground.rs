//! Every body on the ground in any pose: its lowest point is put where the pose puts the mean
//! body's, in hip heights.
//!
//! A pose or clip is grounded once, on the mean body (its soles on the floor walking, its seat
//! sitting; a run's flight above it), and its root motion is in hip heights, so a body of other
//! proportions (larger feet, a fuller seat for its legs) would sink or float by the difference.
//! **The rule:** under a pose, the body's lowest point is at `lowest_mean × H / H_mean`, where
//! `lowest_mean` is the mean body's lowest point under that pose and `H`, `H_mean` the two hip
//! heights; [`ContactPoints::lift`] is the vertical move of the root that makes it so. The
//! plugin applies it to every skeleton after animation, the command-line tool and the glTF export
//! to their poses and clips.
//!
//! **Contact points.** The lowest point of a posed body is a vertex on the convex hull of a
//! nearly rigid part, so only those vertices are evaluated: for every bone, the vertices it
//! moves (weight ≥ ¼) that lie furthest along each of [`DIRECTIONS`] directions spread over the
//! sphere (on the shipped model 899 of its 13380 vertices: a body costs a few microseconds a
//! frame). Against every vertex, over 40 bodies within ±3 σ and the shipped clips, the contact
//! points' lowest is within 6 mm of the mesh's, and a grounded body's lowest vertex within 2.1 mm
//! of where the rule puts it.

use glam::{Affine3A, Vec3};

use crate::model::{BodyModel, Rig, SkinInfluences, SubsetModel};

use super::pose::Pose;
use super::skeleton::{RestSkeleton, SkeletonError};

/// Directions, spread over the sphere, along which each bone's furthest vertex is a contact point.
pub const DIRECTIONS: usize = 24;

/// A vertex is in a bone's part when the bone moves it with at least this weight.
const PART_WEIGHT: f32 = 0.5;

/// The vertices of a model where a posed body can touch the ground, and the mean body's pose
/// at them: made once per model, used for every body.
#[derive(Clone, Debug)]
pub struct ContactPoints {
    /// The model at the contact vertices (each body's rest positions there).
    subset: SubsetModel,
    /// The contact vertices' skin.
    skin: Vec<SkinInfluences>,
    /// The mean body there, and its rest skeleton.
    mean: BodyContacts,
    mean_rest: RestSkeleton,
}

impl ContactPoints {
    /// The contact points of `model` (see the module docs).
    ///
    /// # Errors
    /// [`SkeletonError::NoRig`] for a model without a rig.
    pub fn new(model: &BodyModel) -> Result<Self, SkeletonError> {
        let rig = model.rig().ok_or(SkeletonError::NoRig)?;
        let mean = model.mean();
        let mut chosen = vec![false; mean.len()];
        let directions = spread_directions(DIRECTIONS);
        let mut furthest = vec![(f32::NEG_INFINITY, usize::MAX); DIRECTIONS];
        for b in 0..rig.bones.len() {
            furthest.fill((f32::NEG_INFINITY, usize::MAX));
            for (v, influences) in rig.skin.iter().enumerate() {
                let moved = influences
                    .bones
                    .iter()
                    .zip(&influences.weights)
                    .any(|(&bone, &w)| usize::from(bone) == b && w >= PART_WEIGHT);
                if !moved {
                    continue;
                }
                let p = Vec3::from(mean[v]);
                for (best, d) in furthest.iter_mut().zip(&directions) {
                    let along = p.dot(*d);
                    if along > best.0 {
                        *best = (along, v);
                    }
                }
            }
            for &(_, v) in &furthest {
                if v != usize::MAX {
                    chosen[v] = true;
                }
            }
        }
        let vertices: Vec<u32> = (0..mean.len() as u32)
            .filter(|&v| chosen[v as usize])
            .collect();
        let subset = model
            .subset(&vertices)
            .expect("contact vertices are the model's");
        let skin = vertices.iter().map(|&v| rig.skin[v as usize]).collect();
        let mut contacts = Self {
            subset,
            skin,
            mean: BodyContacts::default(),
            mean_rest: model.rest_skeleton(&[])?,
        };
        contacts.mean = contacts.body(rig, &[], &contacts.mean_rest)?;
        Ok(contacts)
    }

    /// The contact vertices (model vertex indices, ascending).
    #[must_use]
    pub fn vertices(&self) -> &[u32] {
        self.subset.vertices()
    }

    /// The body with `coefficients` and rest skeleton `rest` at the contact points.
    ///
    /// # Errors
    /// As [`BodyModel::evaluate`].
    pub fn body(
        &self,
        rig: &Rig,
        coefficients: &[f32],
        rest: &RestSkeleton,
    ) -> Result<BodyContacts, SkeletonError> {
        let mut points = vec![[0.0; 3]; self.subset.vertex_count()];
        self.subset.evaluate(coefficients, &mut points)?;
        let mut matrices = vec![Affine3A::IDENTITY; rig.bones.len()];
        let rest_pose = Pose::rest(rig.bones.len());
        let rest_lowest = self.lowest(rig, rest, &points, &rest_pose, &mut matrices);
        Ok(BodyContacts {
            points,
            rest_lowest,
        })
    }

    /// The lowest y of a body's contact points (`rest`: its rest skeleton) posed in `pose`;
    /// `matrices` is scratch of the rig's bone count. Allocates nothing.
    ///
    /// # Panics
    /// If `points` are not at the contact points, or `pose` or `matrices` are not for the rig.
    #[must_use]
    pub fn lowest(
        &self,
        rig: &Rig,
        rest: &RestSkeleton,
        points: &[[f32; 3]],
        pose: &Pose,
        matrices: &mut [Affine3A],
    ) -> f32 {
        assert_eq!(
            points.len(),
            self.skin.len(),
            "one point per contact vertex"
        );
        rest.skinning_matrices(rig, pose, matrices);
        let mut lowest = f32::INFINITY;
        for (&p, influences) in points.iter().zip(&self.skin) {
            let p = Vec3::from(p);
            let mut y = 0.0;
            for (&bone, &w) in influences.bones.iter().zip(&influences.weights) {
                if w != 0.0 {
                    let m = &matrices[usize::from(bone)];
                    y += w * (m.matrix3.row(1).dot(p.into()) + m.translation.y);
                }
            }
            lowest = lowest.min(y);
        }
        lowest
    }

    /// How far to move the root of `body` (its rest skeleton `rest`) up under `pose`, model
    /// units, so that its lowest point is at the mean body's under `pose` scaled by the two hip
    /// heights (see the module docs). Measured from each body's own lowest point at rest, so it
    /// is 0 at rest. Allocates nothing.
    ///
    /// # Panics
    /// As [`Self::lowest`].
    #[must_use]
    pub fn lift(
        &self,
        rig: &Rig,
        rest: &RestSkeleton,
        body: &BodyContacts,
        pose: &Pose,
        matrices: &mut [Affine3A],
    ) -> f32 {
        let mean = self.lowest(rig, &self.mean_rest, &self.mean.points, pose, matrices)
            - self.mean.rest_lowest;
        let own = self.lowest(rig, rest, &body.points, pose, matrices) - body.rest_lowest;
        let scale = if self.mean_rest.hip_height > 0.0 {
            rest.hip_height / self.mean_rest.hip_height
        } else {
            1.0
        };
        let lift = mean * scale - own;
        if lift.is_finite() { lift } else { 0.0 }
    }
}

/// One body at the [`ContactPoints`] of its model: their rest positions and its lowest there.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BodyContacts {
    /// Rest positions, `[contact points]`, model units.
    points: Vec<[f32; 3]>,
    /// The lowest of them at rest, y.
    rest_lowest: f32,
}

impl BodyContacts {
    /// The body's rest positions at the contact points, `[contact points]`, model units.
    #[must_use]
    pub fn points(&self) -> &[[f32; 3]] {
        &self.points
    }
}

/// `n` unit vectors spread evenly over the sphere (a Fibonacci lattice).
fn spread_directions(n: usize) -> Vec<Vec3> {
    let golden = core::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let r = (1.0 - y * y).max(0.0).sqrt();
            let a = golden * i as f32;
            Vec3::new(r * a.cos(), y, r * a.sin())
        })
        .collect()
}

impl BodyModel {
    /// `pose` for the body with `coefficients`, its root moved up or down by
    /// [`ContactPoints::lift`] so that the body stands where the pose puts the mean body.
    ///
    /// # Errors
    /// As [`BodyModel::pose`].
    pub fn grounded_pose(
        &self,
        contacts: &ContactPoints,
        coefficients: &[f32],
        pose: &Pose,
    ) -> Result<Pose, SkeletonError> {
        let mut grounded =
            self.grounded_clip_keys(contacts, coefficients, std::slice::from_ref(pose))?;
        Ok(grounded.swap_remove(0))
    }

    /// Every key of `keys` grounded as [`Self::grounded_pose`] does (for a clip played by one
    /// body: an export, posed meshes).
    ///
    /// # Errors
    /// As [`BodyModel::pose`].
    pub fn grounded_clip_keys(
        &self,
        contacts: &ContactPoints,
        coefficients: &[f32],
        keys: &[Pose],
    ) -> Result<Vec<Pose>, SkeletonError> {
        let rig = self.rig().ok_or(SkeletonError::NoRig)?;
        let rest = self.rest_skeleton(coefficients)?;
        let body = contacts.body(rig, coefficients, &rest)?;
        let mut matrices = vec![Affine3A::IDENTITY; rig.bones.len()];
        keys.iter()
            .map(|key| {
                key.check(rig.bones.len())?;
                let lift = contacts.lift(rig, &rest, &body, key, &mut matrices);
                let mut grounded = key.clone();
                if rest.hip_height > 0.0 {
                    grounded.root_translation.y += lift / rest.hip_height;
                }
                Ok(grounded)
            })
            .collect()
    }
}

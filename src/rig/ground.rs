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

use glam::{Affine3A, Mat3A, Vec3, Vec3A};

use crate::model::{BodyModel, Rig, SkinInfluences, SubsetModel};

use super::pose::Pose;
use super::skeleton::{RestSkeleton, SkeletonError};

/// Directions, spread over the sphere, along which each bone's furthest vertex is a contact point.
pub const DIRECTIONS: usize = 24;

/// A vertex is in a bone's part when the bone moves it with at least this weight.
const PART_WEIGHT: f32 = 0.5;

/// How far, at most, skinning moves a contact point away from where its main bone alone would
/// carry it, model units: a part whose bounding sphere, so grown, lies above the lowest point
/// found so far is not evaluated. (A point is mostly its main bone's, weight ≥ ½, so it strays
/// by at most half the gap between its bones' transforms there; the tests hold the pruned search
/// to the exhaustive one.)
const STRAY: f32 = 0.1;

/// The vertices of a model where a posed body can touch the ground, and the mean body's pose
/// at them: made once per model, used for every body.
#[derive(Clone, Debug)]
pub struct ContactPoints {
    /// The model at the contact vertices (each body's rest positions there).
    subset: SubsetModel,
    /// The contact vertices' skin.
    skin: Vec<SkinInfluences>,
    /// The parts: each contact point's main bone (its largest weight), and the range of the
    /// points (grouped by part) it is the main bone of.
    parts: Vec<(u16, std::ops::Range<usize>)>,
    /// The mean body there, and its rest skeleton.
    mean: BodyContacts,
    mean_rest: RestSkeleton,
}

impl ContactPoints {
    /// The contact points of `model` (see the module docs).
    ///
    /// # Errors
    /// [`SkeletonError::NoRig`] for a model without a rig.
    ///
    /// # Panics
    /// Never: the contact vertices are the model's own.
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
        // grouped by main bone (a part), so a part can be skipped whole
        let mut vertices: Vec<u32> = (0..mean.len() as u32)
            .filter(|&v| chosen[v as usize])
            .collect();
        vertices.sort_by_key(|&v| (rig.skin[v as usize].bones[0], v));
        let mut parts: Vec<(u16, std::ops::Range<usize>)> = Vec::new();
        for (i, &v) in vertices.iter().enumerate() {
            let bone = rig.skin[v as usize].bones[0];
            match parts.last_mut() {
                Some((b, range)) if *b == bone => range.end = i + 1,
                _ => parts.push((bone, i..i + 1)),
            }
        }
        let subset = model
            .subset(&vertices)
            .expect("contact vertices are the model's");
        let skin = vertices.iter().map(|&v| rig.skin[v as usize]).collect();
        let mut contacts = Self {
            subset,
            skin,
            parts,
            mean: BodyContacts::default(),
            mean_rest: model.rest_skeleton(&[])?,
        };
        contacts.mean = contacts.body(&[], &contacts.mean_rest)?;
        Ok(contacts)
    }

    /// The contact vertices (model vertex indices, grouped by their main bone).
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
        coefficients: &[f32],
        rest: &RestSkeleton,
    ) -> Result<BodyContacts, SkeletonError> {
        let mut body = BodyContacts::default();
        self.update_body(coefficients, rest, &mut body)?;
        Ok(body)
    }

    /// [`Self::body`] into `body`, reusing its buffers (a reshape allocates nothing).
    ///
    /// # Errors
    /// As [`BodyModel::evaluate`]; `body` is then left as it was.
    pub fn update_body(
        &self,
        coefficients: &[f32],
        rest: &RestSkeleton,
        body: &mut BodyContacts,
    ) -> Result<(), SkeletonError> {
        let n = self.subset.vertex_count();
        if body.points.len() != n {
            body.points.resize(n, [0.0; 3]);
        }
        self.subset.evaluate(coefficients, &mut body.points)?;
        body.spheres.clear();
        for (_, range) in &self.parts {
            let part = &body.points[range.clone()];
            let centre = part.iter().map(|&p| Vec3::from(p)).sum::<Vec3>() / part.len() as f32;
            let radius = part
                .iter()
                .map(|&p| centre.distance(p.into()))
                .fold(0.0, f32::max);
            body.spheres.push((centre, radius));
        }
        body.rest_inverse.clear();
        body.rest_inverse
            .extend(rest.world.iter().map(Affine3A::inverse));
        // (the mean body's own contacts are made with its rest skeleton: `mean_rest`)
        body.shares_rest_frames = rest.local_rotation == self.mean_rest.local_rotation
            && rest
                .world
                .iter()
                .zip(&self.mean_rest.world)
                .all(|(a, b)| a.matrix3 == b.matrix3);
        // at rest every skinning matrix is the move onto the ground: the points lifted by it
        body.rest_lowest = body
            .points
            .iter()
            .map(|p| p[1])
            .fold(f32::INFINITY, f32::min)
            + rest.ground_offset;
        Ok(())
    }

    /// The lowest y of a body's contact points (`rest`: its rest skeleton) posed in `pose`;
    /// `matrices` is scratch of the rig's bone count. Allocates nothing. Parts whose bounding
    /// sphere lies above the lowest point found so far are skipped (see [`Self::lowest_of_all`]).
    ///
    /// # Panics
    /// If `body` is not of these contact points, or `pose` or `matrices` are not for the rig.
    #[must_use]
    pub fn lowest(
        &self,
        rig: &Rig,
        rest: &RestSkeleton,
        body: &BodyContacts,
        pose: &Pose,
        matrices: &mut [Affine3A],
    ) -> f32 {
        self.check_body(body);
        body.skinning_matrices(rig, rest, pose, matrices);
        self.lowest_skinned(body, matrices)
    }

    /// Panics unless `body` is of these contact points.
    fn check_body(&self, body: &BodyContacts) {
        assert_eq!(
            body.points.len(),
            self.skin.len(),
            "one point per contact vertex"
        );
    }

    /// The lowest y of `body`'s contact points under the skinning `matrices`, pruned.
    fn lowest_skinned(&self, body: &BodyContacts, matrices: &[Affine3A]) -> f32 {
        self.lowest_skinned_from(body, matrices, None).0
    }

    /// [`Self::lowest_skinned`], starting from part `first` when given (else from the part that
    /// reaches lowest), and the part the lowest point is in: the same lowest whatever the start,
    /// a good start (the part found for another body in the same pose) saves a pass.
    fn lowest_skinned_from(
        &self,
        body: &BodyContacts,
        matrices: &[Affine3A],
        first: Option<usize>,
    ) -> (f32, usize) {
        /// Parts whose bounds are kept while searching (more are bounded twice).
        const KEPT: usize = 64;
        let parts = self.parts.len();
        let bound = |p: usize| {
            let (centre, radius) = body.spheres[p];
            y_of(&matrices[usize::from(self.parts[p].0)], centre) - radius - STRAY
        };
        let mut bounds = [f32::INFINITY; KEPT];
        let first = match first.filter(|&f| f < parts) {
            Some(first) => first,
            None => {
                // the part that reaches lowest first
                let mut best = (f32::INFINITY, 0);
                for p in 0..parts {
                    let b = bound(p);
                    if let Some(kept) = bounds.get_mut(p) {
                        *kept = b;
                    }
                    if b < best.0 {
                        best = (b, p);
                    }
                }
                best.1
            }
        };
        // then every other that could reach below the lowest so far (its bound kept from the
        // first pass when there was one)
        let (mut lowest, mut at) = (self.part_lowest(first, body, matrices), first);
        for p in 0..parts {
            let b = match bounds.get(p) {
                Some(&b) if b.is_finite() => b,
                _ => bound(p),
            };
            if p != first && b < lowest {
                let l = self.part_lowest(p, body, matrices);
                if l < lowest {
                    (lowest, at) = (l, p);
                }
            }
        }
        (lowest, at)
    }

    /// [`Self::lowest`] over every contact point, no part skipped: the reference the pruned
    /// search is held to.
    ///
    /// # Panics
    /// As [`Self::lowest`].
    #[must_use]
    pub fn lowest_of_all(
        &self,
        rig: &Rig,
        rest: &RestSkeleton,
        body: &BodyContacts,
        pose: &Pose,
        matrices: &mut [Affine3A],
    ) -> f32 {
        self.check_body(body);
        body.skinning_matrices(rig, rest, pose, matrices);
        (0..self.parts.len())
            .map(|p| self.part_lowest(p, body, matrices))
            .fold(f32::INFINITY, f32::min)
    }

    /// The lowest skinned y of part `p`'s points.
    fn part_lowest(&self, p: usize, body: &BodyContacts, matrices: &[Affine3A]) -> f32 {
        let range = self.parts.get(p).map_or(0..0, |(_, r)| r.clone());
        let mut lowest = f32::INFINITY;
        for (&point, influences) in body.points[range.clone()].iter().zip(&self.skin[range]) {
            let point = Vec3::from(point);
            let mut y = 0.0;
            for (&bone, &w) in influences.bones.iter().zip(&influences.weights) {
                if w != 0.0 {
                    y += w * y_of(&matrices[usize::from(bone)], point);
                }
            }
            lowest = lowest.min(y);
        }
        lowest
    }

    /// How far to move the root of `body` (its rest skeleton `rest`) up under `pose`, model
    /// units, so that its lowest point is at the mean body's under `pose` scaled by the two hip
    /// heights (see the module docs). Measured from each body's own lowest point at rest, so it
    /// is 0 at rest (to rounding). Allocates nothing.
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
        let mean = self.lowest(rig, &self.mean_rest, &self.mean, pose, matrices);
        let own = self.lowest(rig, rest, body, pose, matrices);
        self.lift_between(rest, body, mean, own)
    }

    /// [`Self::lift`] for a body whose bones' world transforms under `pose` are already known
    /// (`world`, from [`RestSkeleton::posed_world`]): its own posing is not done again.
    /// `matrices` is scratch of the rig's bone count. Allocates nothing.
    ///
    /// # Panics
    /// As [`Self::lowest`], and if `world` is not for the rig.
    #[must_use]
    pub fn lift_posed(
        &self,
        rig: &Rig,
        rest: &RestSkeleton,
        body: &BodyContacts,
        pose: &Pose,
        world: &[Affine3A],
        matrices: &mut [Affine3A],
    ) -> f32 {
        let mean = self.lowest(rig, &self.mean_rest, &self.mean, pose, matrices);
        self.check_body(body);
        for ((m, w), inverse) in matrices.iter_mut().zip(world).zip(&body.rest_inverse) {
            *m = *w * *inverse;
        }
        let own = self.lowest_skinned(body, matrices);
        self.lift_between(rest, body, mean, own)
    }

    /// [`RestSkeleton::posed_world`] of `body` (its rest skeleton `rest`) under `pose` into
    /// `world`, moved up by [`Self::lift`], which it returns; the crowd animation path's per-body
    /// step. A bone's world rotation, and so its skinning matrix's, is the same for the body and
    /// the mean body (a model's rest frames are shared), so the bones are composed once with
    /// both bodies' translations, and only a body's own offsets and heads are read. A bone
    /// `skip[b]` says to leave at rest on its parent (a finger on a body drawn where its fingers
    /// are skinned to the hand) is not composed: its skin is its parent's, and its `world` entry is
    /// left as its parent's. `scratch` is of the rig's bone count. Allocates nothing (the tests
    /// hold it to `posed_world` and `lift`).
    ///
    /// # Panics
    /// As [`Self::lift_posed`].
    #[expect(
        clippy::too_many_arguments,
        reason = "a body's inputs and the two buffers it is posed into, none allocated here"
    )]
    pub fn posed_and_lifted(
        &self,
        rig: &Rig,
        rest: &RestSkeleton,
        body: &BodyContacts,
        pose: &Pose,
        skip: &[bool],
        world: &mut [Affine3A],
        scratch: &mut [Affine3A],
    ) -> f32 {
        let mean_rest = &self.mean_rest;
        if !body.shares_rest_frames {
            // (rest frames of its own: composed apart, every bone)
            rest.posed_world(rig, pose, world);
            let lift = self.lift_posed(rig, rest, body, pose, world, scratch);
            for bone in world.iter_mut() {
                bone.translation.y += lift;
            }
            return lift;
        }
        self.check_body(body);
        let skipped = |b: usize| skip.get(b).copied().unwrap_or(false);
        let (own_root, mean_root) = (
            Vec3A::from(rest.root_offset(pose.root_translation)),
            Vec3A::from(mean_rest.root_offset(pose.root_translation)),
        );
        // `world` gets the body's bones; `scratch` the skinning rotations and, for now, the
        // mean body's bone translations (the rotations are the mean's, which are every body's)
        for (b, bone) in rig.bones.iter().enumerate() {
            if let (true, Some(p)) = (skipped(b), bone.parent) {
                (world[b], scratch[b]) = (world[usize::from(p)], scratch[usize::from(p)]);
                continue;
            }
            let local =
                Mat3A::from_quat((mean_rest.local_rotation[b] * pose.rotations[b]).normalize());
            let (mut own, mut mean) = (
                Vec3A::from(rest.local_translation[b]),
                Vec3A::from(mean_rest.local_translation[b]),
            );
            if b == 0 {
                own += own_root;
                mean += mean_root;
            }
            let (rotation, own, mean) = match bone.parent {
                None => (local, own, mean),
                Some(p) => {
                    let (parent, parent_mean) =
                        (&world[usize::from(p)], scratch[usize::from(p)].translation);
                    (
                        parent.matrix3 * local,
                        parent.matrix3 * own + parent.translation,
                        parent.matrix3 * mean + parent_mean,
                    )
                }
            };
            world[b] = Affine3A {
                matrix3: rotation,
                translation: own,
            };
            scratch[b] = Affine3A {
                matrix3: rotation * self.mean.rest_inverse[b].matrix3,
                translation: mean,
            };
        }
        // skinning translations: a bone's posed translation less its skinning rotation times
        // its rest head (a skipped bone's are its parent's), the mean body's, then the body's
        let skin_translations =
            |scratch: &mut [Affine3A], heads: &[Vec3], posed: Option<&[Affine3A]>| {
                for (b, bone) in rig.bones.iter().enumerate() {
                    if let (true, Some(p)) = (skipped(b), bone.parent) {
                        scratch[b].translation = scratch[usize::from(p)].translation;
                        continue;
                    }
                    let posed = posed.map_or(scratch[b].translation, |w| w[b].translation);
                    scratch[b].translation = posed - scratch[b].matrix3 * Vec3A::from(heads[b]);
                }
            };
        skin_translations(scratch, &mean_rest.heads, None);
        let (mean, part) = self.lowest_skinned_from(&self.mean, scratch, None);
        skin_translations(scratch, &rest.heads, Some(world));
        // (in the same pose the body's lowest point is most often in the same part)
        let (own, _) = self.lowest_skinned_from(body, scratch, Some(part));
        let lift = self.lift_between(rest, body, mean, own);
        for bone in world.iter_mut() {
            bone.translation.y += lift;
        }
        lift
    }

    /// The lift that puts a body whose lowest posed point is `own` where the mean body's,
    /// `mean`, says (both before their rest lowest is taken off).
    fn lift_between(&self, rest: &RestSkeleton, body: &BodyContacts, mean: f32, own: f32) -> f32 {
        let (mean, own) = (mean - self.mean.rest_lowest, own - body.rest_lowest);
        let scale = if self.mean_rest.hip_height > 0.0 {
            rest.hip_height / self.mean_rest.hip_height
        } else {
            1.0
        };
        let lift = mean * scale - own;
        if lift.is_finite() { lift } else { 0.0 }
    }
}

/// The height (y) of `point` moved by `m`.
#[inline]
fn y_of(m: &Affine3A, point: Vec3) -> f32 {
    let r = &m.matrix3;
    r.x_axis.y * point.x + r.y_axis.y * point.y + r.z_axis.y * point.z + m.translation.y
}

/// One body at the [`ContactPoints`] of its model: their rest positions and its lowest there.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BodyContacts {
    /// Rest positions, `[contact points]`, model units.
    points: Vec<[f32; 3]>,
    /// Each part's bounding sphere at rest (centre, radius), `[parts]`.
    spheres: Vec<(Vec3, f32)>,
    /// The inverse of each bone's rest world transform, `[b]` (so a pose's skinning matrices
    /// need no inverse).
    rest_inverse: Vec<Affine3A>,
    /// The lowest of them at rest, y.
    rest_lowest: f32,
    /// The body's rest frames are the mean body's (so [`ContactPoints::posed_and_lifted`] may
    /// compose them together).
    shares_rest_frames: bool,
}

impl BodyContacts {
    /// `rest.skinning_matrices` with the stored inverses.
    fn skinning_matrices(&self, rig: &Rig, rest: &RestSkeleton, pose: &Pose, out: &mut [Affine3A]) {
        rest.posed_world(rig, pose, out);
        for (m, inverse) in out.iter_mut().zip(&self.rest_inverse) {
            *m *= *inverse;
        }
    }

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
        let body = contacts.body(coefficients, &rest)?;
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

//! Built-in poses and clips, made in code for the game_engine bone names: T-pose and A-pose;
//! idle (breathing and a weight shift), walk cycle and wave as looping [`Clip`]s.
//!
//! Honest procedural motion: sines on a handful of joints, authored as rotations about the
//! model's axes (X left, Y up, Z front) relative to the parent, then turned into each bone's
//! local axes through the rig's shared rest frames. The root's vertical bob is computed once per
//! key from the model's mean body, so that its lowest vertex stays on y = 0, and stored in hip
//! heights: every body then gets a bob in proportion to its legs.

use glam::{Affine3A, Quat, Vec3};

use crate::core::{UnknownName, parse_name};
use crate::model::{BodyModel, Rig};

use super::pose::Pose;
use super::skeleton::{SkeletonError, lowest_y};
use super::skinning::skin_vertices;

/// A looping clip: poses at evenly spaced keys over `duration` seconds; the last key blends back
/// into the first. Made by [`Clip::new`] (or [`Motion::clip`]), so it always has a key, a finite
/// positive duration and keys of one bone count.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    name: String,
    duration: f32,
    keys: Vec<Pose>,
}

impl Clip {
    /// A clip named `name` of `keys` over `duration` seconds (key `k` at
    /// `k / keys.len() × duration`).
    ///
    /// # Errors
    /// [`SkeletonError::InvalidClip`] for no keys, a duration that is not finite and positive, or
    /// keys of different bone counts; [`SkeletonError::NonFinitePose`] for a key that is not
    /// finite.
    pub fn new(
        name: impl Into<String>,
        duration: f32,
        keys: Vec<Pose>,
    ) -> Result<Self, SkeletonError> {
        let Some(first) = keys.first() else {
            return Err(SkeletonError::InvalidClip("it has no keys"));
        };
        if !(duration.is_finite() && duration > 0.0) {
            return Err(SkeletonError::InvalidClip(
                "its duration is not finite and positive",
            ));
        }
        let bones = first.rotations.len();
        for key in &keys {
            if key.rotations.len() != bones {
                return Err(SkeletonError::InvalidClip(
                    "its keys have different bone counts",
                ));
            }
            key.check(bones)?;
        }
        Ok(Self {
            name: name.into(),
            duration,
            keys,
        })
    }

    /// The clip's name (`idle`, `walk`, `wave` for the built-in ones).
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Seconds per loop (finite, > 0).
    #[must_use]
    pub fn duration(&self) -> f32 {
        self.duration
    }

    /// The keys: key `k` is the pose at `k / keys.len() × duration` (at least one).
    #[must_use]
    pub fn keys(&self) -> &[Pose] {
        &self.keys
    }

    /// The pose at `time` seconds (looping), interpolated between keys.
    #[must_use]
    pub fn sample(&self, time: f32) -> Pose {
        let (i, j, t) = self.segment(time);
        self.keys[i].lerp(&self.keys[j], t)
    }

    /// [`Self::sample`] into `out`, allocating nothing once `out` has the clip's bone count; the
    /// bones `frozen[b]` says keep their rest (identity) and cost no interpolation.
    pub fn sample_into(&self, time: f32, frozen: &[bool], out: &mut Pose) {
        let (i, j, t) = self.segment(time);
        let (a, b) = (&self.keys[i], &self.keys[j]);
        out.rotations.clear();
        out.rotations
            .extend(
                a.rotations
                    .iter()
                    .zip(&b.rotations)
                    .enumerate()
                    .map(|(bone, (a, b))| match frozen.get(bone) {
                        Some(true) => Quat::IDENTITY,
                        _ => a.slerp(*b, t),
                    }),
            );
        out.root_translation = a.root_translation.lerp(b.root_translation, t);
    }

    /// The keys around `time` (looping) and how far between them it is, `(i, j, t ∈ [0, 1])`:
    /// from the key times `duration × i / keys` as a Bevy curve of the clip has them
    /// (the plugin's `animation_clip`), so both sample alike.
    #[must_use]
    pub fn segment(&self, time: f32) -> (usize, usize, f32) {
        let k = self.keys.len();
        let time = time.rem_euclid(self.duration);
        let key_time = |i: usize| self.duration * i as f32 / k as f32;
        let mut i = ((time / self.duration) * k as f32).floor() as usize;
        i = i.min(k - 1);
        // (the division may round across a key)
        if time < key_time(i) && i > 0 {
            i -= 1;
        } else if i + 1 < k && time >= key_time(i + 1) {
            i += 1;
        }
        let (a, b) = (key_time(i), key_time(i + 1));
        let t = ((time - a) / (b - a)).clamp(0.0, 1.0);
        (i, (i + 1) % k, t)
    }

    /// The pose at `phase` ∈ [0, 1) of the loop.
    #[must_use]
    pub fn at_phase(&self, phase: f32) -> Pose {
        self.sample(phase * self.duration)
    }
}

/// A built-in motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Motion {
    /// Breathing and a slow weight shift, 4 s.
    Idle,
    /// A walk cycle in place, 1.1 s: left heel strike at phase 0, right at 0.5.
    Walk,
    /// The right arm raised, waving, 1.6 s.
    Wave,
}

/// A built-in still pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StillPose {
    /// The rest pose the meshes were modelled in.
    Rest,
    /// Arms straight out to the sides.
    TPose,
    /// Arms 45° down from the sides.
    APose,
}

const MOTION_NAMES: &[&str] = &["idle", "walk", "wave"];
const POSE_NAMES: &[&str] = &["rest", "t-pose", "a-pose"];

impl Motion {
    /// Every motion.
    pub const ALL: [Motion; 3] = [Motion::Idle, Motion::Walk, Motion::Wave];

    /// Its name (`idle`, `walk`, `wave`).
    #[must_use]
    pub fn name(self) -> &'static str {
        MOTION_NAMES[self as usize]
    }

    /// The motion called `name`.
    #[deprecated(since = "0.2.0", note = "use `name.parse::<Motion>()` (`FromStr`)")]
    pub fn from_name(name: &str) -> Result<Self, UnknownName> {
        name.parse()
    }

    fn parse(name: &str) -> Result<Self, UnknownName> {
        parse_name(
            "motion",
            name,
            &[
                ("idle", Motion::Idle),
                ("walk", Motion::Walk),
                ("wave", Motion::Wave),
            ],
            MOTION_NAMES,
        )
    }

    /// Seconds per loop.
    #[must_use]
    pub fn duration(self) -> f32 {
        match self {
            Motion::Idle => 4.0,
            Motion::Walk => 1.1,
            Motion::Wave => 1.6,
        }
    }

    /// The clip for `model` (which needs a rig with the game_engine bone names used here;
    /// missing bones are left at rest).
    pub fn clip(self, model: &BodyModel) -> Result<Clip, SkeletonError> {
        let rig = model.rig().ok_or(SkeletonError::NoRig)?;
        check_bones(
            rig,
            self.name(),
            TRUNK_AND_LEG_BONES.iter().chain(ARM_BONES),
        )?;
        let author = Author::new(rig);
        let keys = 32;
        let mut poses: Vec<Pose> = (0..keys)
            .map(|k| {
                let phase = k as f32 / keys as f32;
                match self {
                    Motion::Idle => author.idle(phase),
                    Motion::Walk => author.walk(phase),
                    Motion::Wave => author.wave(phase),
                }
            })
            .collect();
        keep_on_ground(model, rig, &mut poses);
        Clip::new(self.name(), self.duration(), poses)
    }
}

impl std::str::FromStr for Motion {
    type Err = UnknownName;

    /// The motion called `name` (`idle`, `walk`, `wave`).
    fn from_str(name: &str) -> Result<Self, UnknownName> {
        Self::parse(name)
    }
}

impl std::str::FromStr for StillPose {
    type Err = UnknownName;

    /// The pose called `name` (`rest`, `t-pose`, `a-pose`).
    fn from_str(name: &str) -> Result<Self, UnknownName> {
        Self::parse(name)
    }
}

impl StillPose {
    /// Every still pose.
    pub const ALL: [StillPose; 3] = [StillPose::Rest, StillPose::TPose, StillPose::APose];

    /// Its name (`rest`, `t-pose`, `a-pose`).
    #[must_use]
    pub fn name(self) -> &'static str {
        POSE_NAMES[self as usize]
    }

    /// The pose called `name`.
    #[deprecated(since = "0.2.0", note = "use `name.parse::<StillPose>()` (`FromStr`)")]
    pub fn from_name(name: &str) -> Result<Self, UnknownName> {
        name.parse()
    }

    fn parse(name: &str) -> Result<Self, UnknownName> {
        parse_name(
            "pose",
            name,
            &[
                ("rest", StillPose::Rest),
                ("t-pose", StillPose::TPose),
                ("a-pose", StillPose::APose),
            ],
            POSE_NAMES,
        )
    }

    /// The pose for `model`'s rig.
    pub fn pose(self, model: &BodyModel) -> Result<Pose, SkeletonError> {
        let rig = model.rig().ok_or(SkeletonError::NoRig)?;
        if self != StillPose::Rest {
            check_bones(rig, "arms-out pose", ARM_BONES.iter())?;
        }
        let author = Author::new(rig);
        Ok(match self {
            StillPose::Rest => Pose::rest(rig.bones.len()),
            StillPose::TPose => author.arms_out(0.0),
            StillPose::APose => author.arms_out(core::f32::consts::FRAC_PI_4),
        })
    }
}

/// The bones the arms-out poses turn.
const ARM_BONES: &[&str] = &[
    "upperarm_l",
    "upperarm_r",
    "lowerarm_l",
    "lowerarm_r",
    "hand_l",
    "hand_r",
];

/// The bones the built-in clips move besides [`ARM_BONES`] (by the names of MakeHuman's
/// `game_engine` rig).
const TRUNK_AND_LEG_BONES: &[&str] = &[
    "pelvis", "spine_01", "spine_02", "spine_03", "head", "thigh_l", "thigh_r", "calf_l", "calf_r",
    "foot_l", "foot_r",
];

/// Refuses a rig without every bone in `bones` (a motion authored on names would play the rest
/// pose on it).
fn check_bones<'a>(
    rig: &Rig,
    motion: &'static str,
    bones: impl Iterator<Item = &'a &'static str>,
) -> Result<(), SkeletonError> {
    let mut missing = bones.filter(|name| rig.bone_index(name).is_none());
    match missing.next() {
        Some(&first) => Err(SkeletonError::MissingBones {
            motion,
            missing: first,
            more: missing.count(),
        }),
        None => Ok(()),
    }
}

/// How far the walk and the idle lower the arms from the rest pose's A, radians.
const ARMS_DOWN: f32 = 0.55;

/// Writes poses as rotations about the model's axes relative to the parent.
struct Author<'a> {
    rig: &'a Rig,
    rest: Vec<Quat>,
}

impl<'a> Author<'a> {
    fn new(rig: &'a Rig) -> Self {
        Self {
            rig,
            rest: rig.rest_rotations(),
        }
    }

    /// Mean-skeleton direction of bone `b` (head → tail), unit.
    fn direction(&self, b: usize) -> Vec3 {
        let m = &self.rig.joints.mean;
        (Vec3::from(m[2 * b + 1]) - Vec3::from(m[2 * b])).normalize_or(Vec3::Y)
    }

    /// Sets bone `name` to the model-axes rotation `q` (applied before its parent's motion).
    fn turn(&self, pose: &mut Pose, name: &str, q: Quat) {
        if let Some(b) = self.rig.bone_index(name) {
            pose.rotations[b] = (self.rest[b].inverse() * q * self.rest[b]).normalize();
        }
    }

    /// Turns bone `name` so that it points along `target` (model axes) once its parent has moved
    /// by `parent` (the parent's rotation in model axes); returns the bone's own.
    fn aim(&self, pose: &mut Pose, name: &str, parent: Quat, target: Vec3) -> Quat {
        let Some(b) = self.rig.bone_index(name) else {
            return parent;
        };
        let q = Quat::from_rotation_arc(self.direction(b), parent.inverse() * target.normalize());
        self.turn(pose, name, q);
        parent * q
    }

    fn rest(&self) -> Pose {
        Pose::rest(self.rig.bones.len())
    }

    /// Arms out to the sides, `drop` radians below horizontal.
    fn arms_out(&self, drop: f32) -> Pose {
        let mut pose = self.rest();
        for (side, x) in [("l", 1.0f32), ("r", -1.0)] {
            let target = Vec3::new(x * drop.cos(), -drop.sin(), 0.0);
            let upper = self.aim(
                &mut pose,
                &format!("upperarm_{side}"),
                Quat::IDENTITY,
                target,
            );
            let lower = self.aim(&mut pose, &format!("lowerarm_{side}"), upper, target);
            self.aim(&mut pose, &format!("hand_{side}"), lower, target);
        }
        pose
    }

    fn walk(&self, phase: f32) -> Pose {
        let w = core::f32::consts::TAU * phase;
        let mut pose = self.rest();
        for (side, sign) in [("l", 1.0f32), ("r", -1.0)] {
            // forward swing of the thigh (left leg forward at phase 0), knee flex in the swing
            let swing = 0.36 * sign * w.cos();
            let flex = 1.0 * (-sign * w.sin()).max(0.0).powf(1.5);
            self.turn(
                &mut pose,
                &format!("thigh_{side}"),
                Quat::from_rotation_x(-swing),
            );
            self.turn(
                &mut pose,
                &format!("calf_{side}"),
                Quat::from_rotation_x(flex),
            );
            // the foot kept level: undo the leg's pitch (flat-footed contact at both heel strikes)
            self.turn(
                &mut pose,
                &format!("foot_{side}"),
                Quat::from_rotation_x(swing - flex),
            );
            // arms lowered from the rest pose's A, swinging against the legs, elbows a little bent
            self.turn(
                &mut pose,
                &format!("upperarm_{side}"),
                Quat::from_rotation_x(0.35 * sign * w.cos())
                    * Quat::from_rotation_z(-sign * ARMS_DOWN),
            );
            self.turn(
                &mut pose,
                &format!("lowerarm_{side}"),
                Quat::from_rotation_x(-0.3 - 0.15 * (sign * w.cos()).max(0.0)),
            );
        }
        self.turn(&mut pose, "pelvis", Quat::from_rotation_y(0.08 * w.cos()));
        self.turn(
            &mut pose,
            "spine_02",
            Quat::from_rotation_y(-0.12 * w.cos()),
        );
        self.turn(&mut pose, "head", Quat::from_rotation_y(0.04 * w.cos()));
        pose
    }

    fn idle(&self, phase: f32) -> Pose {
        let w = core::f32::consts::TAU * phase;
        let mut pose = self.rest();
        let breath = (2.0 * w).sin(); // two breaths per loop
        let shift = w.sin(); // one weight shift per loop
        self.turn(
            &mut pose,
            "spine_02",
            Quat::from_rotation_x(-0.015 * breath),
        );
        self.turn(&mut pose, "spine_03", Quat::from_rotation_x(-0.02 * breath));
        self.turn(&mut pose, "pelvis", Quat::from_rotation_z(0.035 * shift));
        self.turn(&mut pose, "spine_01", Quat::from_rotation_z(-0.05 * shift));
        self.turn(&mut pose, "thigh_l", Quat::from_rotation_z(-0.035 * shift));
        self.turn(&mut pose, "thigh_r", Quat::from_rotation_z(-0.035 * shift));
        self.turn(&mut pose, "foot_l", Quat::from_rotation_z(0.035 * shift));
        self.turn(&mut pose, "foot_r", Quat::from_rotation_z(0.035 * shift));
        self.turn(&mut pose, "head", Quat::from_rotation_y(0.1 * w.sin()));
        for (side, x) in [("l", 1.0f32), ("r", -1.0)] {
            self.turn(
                &mut pose,
                &format!("upperarm_{side}"),
                Quat::from_rotation_z(x * (0.02 * breath - ARMS_DOWN)),
            );
        }
        pose
    }

    fn wave(&self, phase: f32) -> Pose {
        let w = core::f32::consts::TAU * phase;
        let mut pose = self.rest();
        let upper = self.aim(
            &mut pose,
            "upperarm_r",
            Quat::IDENTITY,
            Vec3::new(-0.85, 0.45, 0.25),
        );
        let sway = 0.45 * w.sin();
        let forearm = Vec3::new(-sway.sin(), sway.cos(), 0.15);
        let lower = self.aim(&mut pose, "lowerarm_r", upper, forearm);
        self.aim(&mut pose, "hand_r", lower, forearm);
        self.turn(&mut pose, "head", Quat::from_rotation_y(-0.2));
        self.turn(&mut pose, "spine_03", Quat::from_rotation_z(0.04));
        pose
    }
}

/// Sets each pose's vertical root translation so that the mean body's lowest vertex is on y = 0.
fn keep_on_ground(model: &BodyModel, rig: &Rig, poses: &mut [Pose]) {
    let mean = model.mean();
    let skeleton = rig.rest_skeleton(&rig.joints.mean, &rig.rest_rotations(), lowest_y(mean));
    let mut matrices = vec![Affine3A::IDENTITY; rig.bones.len()];
    let mut posed = vec![[0.0; 3]; mean.len()];
    for pose in poses {
        pose.root_translation = Vec3::ZERO;
        skeleton.skinning_matrices(rig, pose, &mut matrices);
        skin_vertices(mean, &rig.skin, &matrices, &mut posed);
        pose.root_translation.y = -lowest_y(&posed) / skeleton.hip_height;
    }
}

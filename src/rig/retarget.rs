//! Motion from another skeleton (motion capture, another rig's clip) carried onto the model's rig
//! once, into a rotation-only [`Clip`] that every body plays with its own bone lengths.
//!
//! **Method (world-space deltas, per bone).** For each bone of ours mapped to a source joint,
//! the source joint's world rotation relative to its reference pose, `S(t) S(ref)⁻¹`, is applied
//! in world space to our bone's rest frame, after our bone has been turned once onto the
//! source's reference direction (the shortest rotation between our rest bone and the source's
//! bone at its reference, both in the model frame): `W(t) = S(t) S(ref)⁻¹ A⁻¹ W_rest`. So a T-posed
//! capture plays on our A-posed rest as it was captured (the arms' reference directions are
//! matched, not assumed equal), rests oriented differently in the source do not matter (only
//! world-space motion is used, never a local rotation copied), and a bone of ours that the map
//! leaves out keeps its rest relative to its parent. Each bone's local pose rotation follows from
//! its parent's world rotation. Translation is taken from the source's root (hips) only, as
//! root motion in the source's hip heights (our rule), so a 1.50 m and a 1.95 m body stride in
//! proportion to their legs. Units cancel out of that ratio; the up axis (Y or Z) and the facing
//! (±Z) are found from the reference pose.
//!
//! Godot's `SkeletonProfile` retargeter and Blender's "copy world rotation" constraints do the
//! same in spirit: motion relative to a shared reference pose, carried in world space.

use glam::{Quat, Vec3};
use thiserror::Error;

use crate::model::BodyModel;

use super::motion::Clip;
use super::pose::Pose;
use super::skeleton::SkeletonError;

/// A source skeleton: joints, parents first, with their rest offsets (source units and axes).
#[derive(Clone, Debug, PartialEq)]
pub struct SourceSkeleton {
    /// Joint names, `[j]`.
    pub names: Vec<String>,
    /// Each joint's parent (lower index), `None` for the root (joint 0), `[j]`.
    pub parents: Vec<Option<usize>>,
    /// Offset from the parent's origin in the parent's frame at zero rotation, `[j]`.
    pub offsets: Vec<Vec3>,
    /// Each joint's end-site offset, where it has one (the tip of a chain), `[j]`.
    pub end_sites: Vec<Option<Vec3>>,
}

/// A source clip: a local rotation per joint and the root's position per frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceClip {
    /// Its name (the file stem).
    pub name: String,
    /// The skeleton it moves.
    pub skeleton: SourceSkeleton,
    /// Seconds between frames (finite, > 0).
    pub frame_time: f32,
    /// The frames (at least one).
    pub frames: Vec<SourceFrame>,
}

/// One frame of a [`SourceClip`].
#[derive(Clone, Debug, PartialEq)]
pub struct SourceFrame {
    /// Each joint's rotation relative to its parent, `[j]` (identity: the rest offsets' pose).
    pub rotations: Vec<Quat>,
    /// The root joint's position in the source's frame (its offset when it has no position
    /// channels), source units.
    pub root_position: Vec3,
}

/// How source joint names are matched to the model's bones (the game_engine rig's names).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BonePreset {
    /// The game_engine (Unreal-style) names: `pelvis`, `thigh_l`, `upperarm_r`, … (a clip of
    /// this crate's own export, or of Unreal's mannequin naming).
    GameEngine,
    /// CMU motion capture, MotionBuilder-friendly names (`Hips`, `LeftUpLeg`, `LeftArm`, …).
    Cmu,
    /// CMU motion capture, 3dsMax-friendly names (`Hips`, `LeftHip`, `LeftShoulder` = the upper
    /// arm, `Chest`, …).
    Cmu3dsMax,
    /// Mixamo (`mixamorig:Hips`, `mixamorig:LeftUpLeg`, …; the prefix may be missing).
    Mixamo,
    /// MakeHuman's default 163-bone skeleton (its poses): `pelvis.L`, `upperleg01.L`, `spine05`….
    MakeHuman,
    /// Unity's Humanoid bone names (`HumanBodyBones`): `Hips`, `Spine`, `Chest`, `UpperChest`,
    /// `LeftUpperLeg`, `LeftIndexProximal`, ….
    Unity,
}

impl BonePreset {
    /// Every preset, in the order [`Self::detect`] tries them.
    pub const ALL: [Self; 6] = [
        Self::GameEngine,
        Self::Cmu,
        Self::Cmu3dsMax,
        Self::Mixamo,
        Self::MakeHuman,
        Self::Unity,
    ];

    /// The preset's name: `game_engine`, `cmu`, `cmu_3dsmax`, `mixamo`, `makehuman`, `unity`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::GameEngine => "game_engine",
            Self::Cmu => "cmu",
            Self::Cmu3dsMax => "cmu_3dsmax",
            Self::Mixamo => "mixamo",
            Self::MakeHuman => "makehuman",
            Self::Unity => "unity",
        }
    }

    /// The preset called `name` (as [`Self::name`] gives it; `unreal` for game_engine).
    pub fn from_name(name: &str) -> Result<Self, crate::core::UnknownName> {
        crate::core::parse_name(
            "bone-name preset",
            name,
            &[
                ("game_engine", Self::GameEngine),
                ("unreal", Self::GameEngine),
                ("cmu", Self::Cmu),
                ("cmu_3dsmax", Self::Cmu3dsMax),
                ("mixamo", Self::Mixamo),
                ("makehuman", Self::MakeHuman),
                ("unity", Self::Unity),
            ],
            &[
                "game_engine",
                "unreal",
                "cmu",
                "cmu_3dsmax",
                "mixamo",
                "makehuman",
                "unity",
            ],
        )
    }

    /// `(source joint, our bone)` pairs: the bones whose heads sit on the same MakeHuman joint
    /// (from MakeHuman's rigs for hm08: game_engine, cmu_mb, mixamo_unity and the default rig).
    ///
    /// # Panics
    /// Never: every bone a preset names is a game_engine bone.
    #[must_use]
    pub fn pairs(self) -> Vec<(String, &'static str)> {
        // (side word, our suffix, MakeHuman's suffix)
        const SIDES: [(&str, &str, &str); 2] = [("Left", "l", ".L"), ("Right", "r", ".R")];
        let mut pairs: Vec<(String, &'static str)> = Vec::new();
        let ours = |name: &str, side: &str| -> &'static str {
            GAME_ENGINE
                .iter()
                .copied()
                .find(|b| *b == format!("{name}_{side}"))
                .expect("a game_engine bone")
        };
        match self {
            Self::GameEngine => {
                return GAME_ENGINE.iter().map(|b| ((*b).to_string(), *b)).collect();
            }
            Self::Cmu | Self::Cmu3dsMax => {
                let three = self == Self::Cmu3dsMax;
                let trunk: &[(&str, &str)] = if three {
                    &[
                        ("Hips", "pelvis"),
                        ("lowerback", "spine_01"),
                        ("Chest", "spine_03"),
                        ("lowerneck", "neck_01"),
                        ("Head", "head"),
                    ]
                } else {
                    &[
                        ("Hips", "pelvis"),
                        ("LowerBack", "spine_01"),
                        ("Spine", "spine_03"),
                        ("Neck", "neck_01"),
                        ("Head", "head"),
                    ]
                };
                pairs.extend(trunk.iter().map(|(s, o)| ((*s).to_string(), *o)));
                for (long, side, _) in SIDES {
                    let limbs: [(&str, &str); 8] = if three {
                        [
                            ("Hip", "thigh"),
                            ("Knee", "calf"),
                            ("Ankle", "foot"),
                            ("Toe", "ball"),
                            ("Collar", "clavicle"),
                            ("Shoulder", "upperarm"),
                            ("Elbow", "lowerarm"),
                            ("Wrist", "hand"),
                        ]
                    } else {
                        [
                            ("UpLeg", "thigh"),
                            ("Leg", "calf"),
                            ("Foot", "foot"),
                            ("ToeBase", "ball"),
                            ("Shoulder", "clavicle"),
                            ("Arm", "upperarm"),
                            ("ForeArm", "lowerarm"),
                            ("Hand", "hand"),
                        ]
                    };
                    for (joint, bone) in limbs {
                        pairs.push((format!("{long}{joint}"), ours(bone, side)));
                    }
                }
            }
            Self::Mixamo => {
                pairs.extend(
                    [
                        ("Hips", "pelvis"),
                        ("Spine", "spine_01"),
                        ("Spine1", "spine_02"),
                        ("Spine2", "spine_03"),
                        ("Neck", "neck_01"),
                        ("Head", "head"),
                    ]
                    .iter()
                    .map(|(s, o)| (format!("mixamorig:{s}"), *o)),
                );
                for (long, side, _) in SIDES {
                    for (joint, bone) in [
                        ("UpLeg", "thigh"),
                        ("Leg", "calf"),
                        ("Foot", "foot"),
                        ("ToeBase", "ball"),
                        ("Shoulder", "clavicle"),
                        ("Arm", "upperarm"),
                        ("ForeArm", "lowerarm"),
                        ("Hand", "hand"),
                    ] {
                        pairs.push((format!("mixamorig:{long}{joint}"), ours(bone, side)));
                    }
                    for finger in ["Thumb", "Index", "Middle", "Ring", "Pinky"] {
                        for k in 1..=3 {
                            let bone = format!("{}_0{k}", finger.to_lowercase());
                            pairs.push((
                                format!("mixamorig:{long}Hand{finger}{k}"),
                                ours(&bone, side),
                            ));
                        }
                    }
                }
            }
            Self::Unity => {
                pairs.extend(
                    [
                        ("Hips", "pelvis"),
                        ("Spine", "spine_01"),
                        ("Chest", "spine_02"),
                        ("UpperChest", "spine_03"),
                        ("Neck", "neck_01"),
                        ("Head", "head"),
                    ]
                    .iter()
                    .map(|(s, o)| ((*s).to_string(), *o)),
                );
                for (long, side, _) in SIDES {
                    for (joint, bone) in [
                        ("UpperLeg", "thigh"),
                        ("LowerLeg", "calf"),
                        ("Foot", "foot"),
                        ("Toes", "ball"),
                        ("Shoulder", "clavicle"),
                        ("UpperArm", "upperarm"),
                        ("LowerArm", "lowerarm"),
                        ("Hand", "hand"),
                    ] {
                        pairs.push((format!("{long}{joint}"), ours(bone, side)));
                    }
                    for (finger, ours_finger) in [
                        ("Thumb", "thumb"),
                        ("Index", "index"),
                        ("Middle", "middle"),
                        ("Ring", "ring"),
                        ("Little", "pinky"),
                    ] {
                        for (k, part) in ["Proximal", "Intermediate", "Distal"].iter().enumerate() {
                            let bone = format!("{ours_finger}_0{}", k + 1);
                            pairs.push((format!("{long}{finger}{part}"), ours(&bone, side)));
                        }
                    }
                }
            }
            Self::MakeHuman => {
                pairs.extend(
                    [
                        ("root", "pelvis"),
                        ("spine04", "spine_01"),
                        ("spine03", "spine_02"),
                        ("spine02", "spine_03"),
                        ("neck01", "neck_01"),
                        ("head", "head"),
                    ]
                    .iter()
                    .map(|(s, o)| ((*s).to_string(), *o)),
                );
                for (_, side, suffix) in SIDES {
                    for (joint, bone) in [
                        ("upperleg01", "thigh"),
                        ("lowerleg01", "calf"),
                        ("foot", "foot"),
                        ("toe1-1", "ball"),
                        ("clavicle", "clavicle"),
                        ("upperarm01", "upperarm"),
                        ("lowerarm01", "lowerarm"),
                        ("wrist", "hand"),
                    ] {
                        pairs.push((format!("{joint}{suffix}"), ours(bone, side)));
                    }
                }
            }
        }
        pairs
    }

    /// Our bone `bone`'s name in this preset's naming (for an export to that ecosystem): the
    /// preset's joint whose head is the bone's, or the bone's own name where the preset has none
    /// (a Unity or Mixamo rig's extra bones keep game_engine names, which stay unique).
    #[must_use]
    pub fn renamed(self, bone: &str) -> String {
        self.pairs()
            .into_iter()
            .find(|(_, ours)| *ours == bone)
            .map_or_else(|| bone.to_string(), |(theirs, _)| theirs)
    }

    /// The preset whose names match most of `skeleton`'s joints (at least half of the preset's
    /// trunk and limb joints must be there), or `None`.
    #[must_use]
    pub fn detect(skeleton: &SourceSkeleton) -> Option<Self> {
        let strip = |n: &str| n.strip_prefix("mixamorig:").unwrap_or(n).to_string();
        let names: std::collections::HashSet<String> = skeleton.names.iter().cloned().collect();
        let bare: std::collections::HashSet<String> =
            skeleton.names.iter().map(|n| strip(n)).collect();
        Self::ALL
            .into_iter()
            .map(|preset| {
                let pairs = preset.pairs();
                let found = pairs
                    .iter()
                    .filter(|(s, _)| {
                        names.contains(s) || (preset == Self::Mixamo && bare.contains(&strip(s)))
                    })
                    .count();
                (preset, found, pairs.len())
            })
            .filter(|&(_, found, total)| 2 * found >= total.min(21))
            .max_by_key(|&(_, found, _)| found)
            .map(|(preset, _, _)| preset)
    }
}

/// The game_engine rig's bone names (the shipped model's rig).
const GAME_ENGINE: [&str; 53] = [
    "Root",
    "pelvis",
    "spine_01",
    "spine_02",
    "spine_03",
    "neck_01",
    "head",
    "clavicle_l",
    "upperarm_l",
    "lowerarm_l",
    "hand_l",
    "thumb_01_l",
    "thumb_02_l",
    "thumb_03_l",
    "index_01_l",
    "index_02_l",
    "index_03_l",
    "middle_01_l",
    "middle_02_l",
    "middle_03_l",
    "ring_01_l",
    "ring_02_l",
    "ring_03_l",
    "pinky_01_l",
    "pinky_02_l",
    "pinky_03_l",
    "clavicle_r",
    "upperarm_r",
    "lowerarm_r",
    "hand_r",
    "thumb_01_r",
    "thumb_02_r",
    "thumb_03_r",
    "index_01_r",
    "index_02_r",
    "index_03_r",
    "middle_01_r",
    "middle_02_r",
    "middle_03_r",
    "ring_01_r",
    "ring_02_r",
    "ring_03_r",
    "pinky_01_r",
    "pinky_02_r",
    "pinky_03_r",
    "thigh_l",
    "calf_l",
    "foot_l",
    "ball_l",
    "thigh_r",
    "calf_r",
    "foot_r",
    "ball_r",
];

/// Which source joint drives each of our bones.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BoneMap {
    /// A preset; `None`: detected from the source's names ([`BonePreset::detect`]).
    Preset(Option<BonePreset>),
    /// `(source joint, our bone)` pairs given by the user.
    Pairs(Vec<(String, String)>),
}

/// Which source pose the motion is measured from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SourceReference {
    /// The source's rest: its offsets at zero rotation (a BVH's T-pose or rest; a glTF
    /// skeleton's node rest pose, as [`crate::io::read_gltf_clips`] reads it; the default).
    #[default]
    Rest,
    /// The clip's first frame (a capture whose frame 0 is a T-pose or the rest).
    FirstFrame,
}

/// A source's up axis, when it is given rather than found ([`RetargetOptions::up`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SourceUp {
    /// +Y up (BVH's usual, glTF's).
    Y,
    /// +Z up (Blender's, 3ds Max's, MakeHuman's poses).
    Z,
}

impl SourceUp {
    /// The axis called `name`: `y` or `z`.
    pub fn from_name(name: &str) -> Result<Self, crate::core::UnknownName> {
        crate::core::parse_name(
            "up axis",
            name,
            &[("y", Self::Y), ("z", Self::Z)],
            &["y", "z"],
        )
    }
}

/// Options of [`retarget`].
#[derive(Clone, Debug, PartialEq)]
pub struct RetargetOptions {
    /// The bone map (default: a preset detected from the names).
    pub map: BoneMap,
    /// The source pose the motion is relative to.
    pub reference: SourceReference,
    /// Keys per second of the result (default 30).
    pub rate: f32,
    /// The clip's name (default: the source's).
    pub name: Option<String>,
    /// Put the body on the ground: the whole clip is moved up or down so that, on the mean
    /// body, the lowest vertex over all keys is on the ground, as at rest (default `true`).
    pub ground: bool,
    /// Plant the stance feet ([`super::plant_feet`]; default `true`).
    pub feet: bool,
    /// Take the root's travel out (after the foot pass): the clip walks on the spot, with its
    /// sway, for bodies a game moves itself (default `false`).
    pub in_place: bool,
    /// The source's up axis; `None` (the default): found from its reference pose (hips → head),
    /// which a source without a head joint the map names cannot tell (then +Y).
    pub up: Option<SourceUp>,
}

crate::core::setters!(RetargetOptions {
    map: BoneMap,
    reference: SourceReference,
    rate: f32,
    name: Option<String>,
    ground: bool,
    feet: bool,
    in_place: bool,
    up: Option<SourceUp>,
});

impl Default for RetargetOptions {
    fn default() -> Self {
        Self {
            map: BoneMap::Preset(None),
            reference: SourceReference::Rest,
            rate: 30.0,
            name: None,
            ground: true,
            feet: true,
            in_place: false,
            up: None,
        }
    }
}

/// What a retarget did.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RetargetReport {
    /// The preset used (`None` for a user map).
    pub preset: Option<&'static str>,
    /// `(source joint, our bone)` pairs used.
    pub mapped: Vec<(String, String)>,
    /// Source joints that drive no bone of ours.
    pub unmapped_source: Vec<String>,
    /// Our bones that no source joint drives (they keep their rest relative to their parent).
    pub unmapped_bones: Vec<String>,
    /// Frames read, keys made.
    pub frames: usize,
    /// Keys of the result.
    pub keys: usize,
    /// Seconds.
    pub duration: f32,
    /// The source's up axis as found (`"+Y"` or `"+Z"`) and whether it faced −Z (turned).
    pub up: &'static str,
    /// Whether the source faced away from ours (turned by 180° about the up axis).
    pub turned: bool,
    /// The source's hips above its lowest joint or end site at its reference, source units.
    pub source_hip_height: f32,
    /// What the foot pass did (`None` when it was off).
    pub feet: Option<super::feet::FootReport>,
}

/// Why a clip could not be retargeted.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum RetargetError {
    /// The model has no rig, or a pose does not fit it.
    #[error(transparent)]
    Skeleton(#[from] SkeletonError),
    /// No preset matches the source's joint names.
    #[error(
        "no bone-name preset matches the source's joints (first: {first:?}); give one (game_engine, cmu, cmu_3dsmax, mixamo, makehuman) or a map file"
    )]
    NoPreset {
        /// The source's first joint names.
        first: Vec<String>,
    },
    /// A map pair names a joint or bone that is not there.
    #[error("the bone map names {what} {name:?}, which the {side} does not have")]
    BadPair {
        /// `joint` or `bone`.
        what: &'static str,
        /// The name.
        name: String,
        /// `source` or `model`.
        side: &'static str,
    },
    /// Too few bones are mapped to carry a body's motion (the hips, both thighs and calves).
    #[error(
        "the map drives none of our bone {0:?}: a retarget needs the pelvis, thighs and calves"
    )]
    MissingKeyBone(&'static str),
    /// The source is degenerate (no frames, a zero hip height, a non-finite value, a rate).
    #[error("the source clip cannot be retargeted: {0}")]
    BadSource(String),
}

/// World rotations and positions of every source joint in one frame (source frame).
fn source_world(
    skeleton: &SourceSkeleton,
    rotations: &[Quat],
    root: Vec3,
) -> (Vec<Quat>, Vec<Vec3>) {
    let n = skeleton.names.len();
    let (mut world, mut position) = (vec![Quat::IDENTITY; n], vec![Vec3::ZERO; n]);
    for j in 0..n {
        match skeleton.parents[j] {
            None => {
                world[j] = rotations[j];
                position[j] = root;
            }
            Some(p) => {
                world[j] = (world[p] * rotations[j]).normalize();
                position[j] = position[p] + world[p] * skeleton.offsets[j];
            }
        }
    }
    (world, position)
}

/// `clip` carried onto `model`'s rig (see the module docs), with a report.
///
/// # Errors
/// [`RetargetError`]: no rig, no matching preset, a map naming what is not there, the hips,
/// thighs or calves left out, or a degenerate source.
///
/// # Panics
/// Never: the key bones are checked to be there and driven before they are looked up.
pub fn retarget(
    model: &BodyModel,
    clip: &SourceClip,
    options: &RetargetOptions,
) -> Result<(Clip, RetargetReport), RetargetError> {
    let rig = model.rig().ok_or(SkeletonError::NoRig)?;
    let skeleton = &clip.skeleton;
    let bad = |why: &str| RetargetError::BadSource(why.to_string());
    if clip.frames.is_empty() {
        return Err(bad("it has no frames"));
    }
    if !(clip.frame_time.is_finite() && clip.frame_time > 0.0) {
        return Err(bad("its frame time is not finite and positive"));
    }
    if !(options.rate.is_finite() && options.rate > 0.0 && options.rate <= 1000.0) {
        return Err(bad("the key rate must lie in (0, 1000] per second"));
    }
    // the map, by names
    let (preset, pairs): (Option<BonePreset>, Vec<(String, String)>) = match &options.map {
        BoneMap::Preset(given) => {
            let preset = given
                .or_else(|| BonePreset::detect(skeleton))
                .ok_or_else(|| RetargetError::NoPreset {
                    first: skeleton.names.iter().take(5).cloned().collect(),
                })?;
            let pairs = preset
                .pairs()
                .into_iter()
                .map(|(s, o)| (s, o.to_string()))
                .collect();
            (Some(preset), pairs)
        }
        BoneMap::Pairs(pairs) => (None, pairs.clone()),
    };
    let find_source = |name: &str| {
        skeleton.names.iter().position(|n| n == name).or_else(|| {
            // Mixamo files with or without their prefix
            let bare = name.strip_prefix("mixamorig:")?;
            skeleton.names.iter().position(|n| n == bare)
        })
    };
    let mut driver: Vec<Option<usize>> = vec![None; rig.bones.len()];
    let mut mapped = Vec::new();
    for (source, ours) in &pairs {
        let bone = rig.bone_index(ours);
        let joint = find_source(source);
        match (joint, bone) {
            (Some(j), Some(b)) => {
                driver[b] = Some(j);
                mapped.push((skeleton.names[j].clone(), ours.clone()));
            }
            // a preset's pair the source lacks (its fingers, a toe) is simply not used
            (None, _) if preset.is_some() => {}
            (None, _) => {
                return Err(RetargetError::BadPair {
                    what: "joint",
                    name: source.clone(),
                    side: "source",
                });
            }
            (_, None) => {
                return Err(RetargetError::BadPair {
                    what: "bone",
                    name: ours.clone(),
                    side: "model",
                });
            }
        }
    }
    for key in ["pelvis", "thigh_l", "thigh_r", "calf_l", "calf_r"] {
        if rig.bone_index(key).is_none_or(|b| driver[b].is_none()) {
            return Err(RetargetError::MissingKeyBone(key));
        }
    }
    let index = |name: &str| rig.bone_index(name).expect("checked above");
    // the reference pose of the source, in its own frame
    let reference_rotations = match options.reference {
        SourceReference::Rest => vec![Quat::IDENTITY; skeleton.names.len()],
        SourceReference::FirstFrame => clip.frames[0].rotations.clone(),
    };
    let reference_root = match options.reference {
        SourceReference::Rest => skeleton.offsets[0],
        SourceReference::FirstFrame => clip.frames[0].root_position,
    };
    let (ref_world, ref_position) = source_world(skeleton, &reference_rotations, reference_root);
    // the source's up axis and facing, from its reference: hips → head is up, left → right thigh
    let joint_of = |bone: &str| driver[index(bone)].expect("a key bone");
    let head = rig.bone_index("head").and_then(|b| driver[b]);
    let up_vector = match head {
        Some(h) => ref_position[h] - ref_position[joint_of("pelvis")],
        None => Vec3::Y,
    };
    let z_up = match options.up {
        Some(given) => given == SourceUp::Z,
        None => up_vector.z.abs() > up_vector.y.abs(),
    };
    let to_model = if z_up {
        Quat::from_rotation_x(-core::f32::consts::FRAC_PI_2) // (x, y, z) ↦ (x, z, −y)
    } else {
        Quat::IDENTITY
    };
    let left = to_model * (ref_position[joint_of("thigh_l")] - ref_position[joint_of("thigh_r")]);
    let turned = left.x < 0.0; // our left is +X: a source facing −Z is turned about Y
    let basis = if turned {
        Quat::from_rotation_y(core::f32::consts::PI) * to_model
    } else {
        to_model
    };
    let in_model = |q: Quat| (basis * q * basis.inverse()).normalize();
    // the hips' height above the lowest joint or end site of the reference (the soles)
    let ends = skeleton
        .end_sites
        .iter()
        .enumerate()
        .filter_map(|(j, e)| e.map(|e| ref_position[j] + ref_world[j] * e));
    let lowest = ref_position
        .iter()
        .copied()
        .chain(ends)
        .map(|p| (basis * p).y)
        .fold(f32::INFINITY, f32::min);
    let above_joints = (basis * ref_position[joint_of("pelvis")]).y - lowest;
    if !(above_joints.is_finite() && above_joints > 0.0) {
        return Err(bad(
            "its hips are not above its lowest joint in the reference pose",
        ));
    }
    // our hip heights are the hips above the ground (the soles), not above the lowest joint:
    // the source's is scaled by our mean body's ratio of the two
    // (measured on the same points on both sides: a glTF skeleton has no end sites)
    let with_tips = skeleton.end_sites.iter().any(Option::is_some);
    let hip_height = above_joints * ground_over_joints(model, with_tips)?;
    // our rest frames (shared by every body)
    let rest_world = rig.rest_rotations();
    let mean = &rig.joints.mean;
    // per driven bone, the turn taking our rest chord (its head to the head of the first driven
    // bone down its chain, through bones the map leaves out) onto the source's at its reference;
    // a bone with no driven bone below it (a hand, the head, the root) turns with its parent
    let head_of = |b: usize| Vec3::from(mean[2 * b]);
    let next_in_chain = |b: usize| {
        let tail = Vec3::from(mean[2 * b + 1]);
        (0..rig.bones.len())
            .find(|&c| rig.bones[c].parent == Some(b as u16) && head_of(c).distance(tail) < 1e-4)
    };
    let mut align = vec![Quat::IDENTITY; rig.bones.len()];
    for b in 0..rig.bones.len() {
        let inherited = rig.bones[b]
            .parent
            .map_or(Quat::IDENTITY, |p| align[usize::from(p)]);
        let Some(j) = driver[b] else {
            align[b] = inherited;
            continue;
        };
        let mut at = b;
        let below = loop {
            match next_in_chain(at) {
                Some(c) if driver[c].is_some() => break Some(c),
                Some(c) => at = c,
                None => break None,
            }
        };
        align[b] = match below {
            Some(d) => {
                let ours = (head_of(d) - head_of(b)).normalize_or_zero();
                let source = (basis * (ref_position[driver[d].expect("driven")] - ref_position[j]))
                    .normalize_or_zero();
                if ours == Vec3::ZERO || source == Vec3::ZERO {
                    inherited
                } else {
                    Quat::from_rotation_arc(ours, source)
                }
            }
            None => inherited,
        };
    }
    let reference_inverse: Vec<Quat> = ref_world.iter().map(|q| in_model(*q).inverse()).collect();
    let rest_local: Vec<Quat> = (0..rig.bones.len())
        .map(|b| match rig.bones[b].parent {
            None => rest_world[b],
            Some(p) => (rest_world[usize::from(p)].inverse() * rest_world[b]).normalize(),
        })
        .collect();
    // one pose per source frame, then resampled to the key rate. The root's reference: the
    // reference pose's, or, for a file whose root offset is zero and whose positions are
    // absolute (CMU's), its first frame's over a floor at 0, standing at its hip height
    let reference_hips =
        if reference_root == Vec3::ZERO && clip.frames[0].root_position != Vec3::ZERO {
            let mut first = basis * clip.frames[0].root_position;
            first.y = hip_height;
            first
        } else {
            basis * reference_root
        };
    let pose_of = |frame: &SourceFrame| -> Pose {
        let (world, _) = source_world(skeleton, &frame.rotations, frame.root_position);
        let mut ours_world = vec![Quat::IDENTITY; rig.bones.len()];
        let mut pose = Pose::rest(rig.bones.len());
        for b in 0..rig.bones.len() {
            let parent_world = rig.bones[b].parent.map(|p| ours_world[usize::from(p)]);
            ours_world[b] = match driver[b] {
                Some(j) => (in_model(world[j]) * reference_inverse[j] * align[b] * rest_world[b])
                    .normalize(),
                None => match parent_world {
                    Some(pw) => (pw * rest_local[b]).normalize(),
                    None => rest_world[b],
                },
            };
            let frame_of_parent = match parent_world {
                Some(pw) => (pw * rest_local[b]).normalize(),
                None => rest_local[b],
            };
            pose.rotations[b] = (frame_of_parent.inverse() * ours_world[b]).normalize();
        }
        pose.root_translation = (basis * frame.root_position - reference_hips) / hip_height;
        pose
    };
    let frames: Vec<Pose> = clip.frames.iter().map(pose_of).collect();
    if frames.iter().any(|p| p.check(rig.bones.len()).is_err()) {
        return Err(bad("a frame is not finite"));
    }
    let duration = clip.frame_time * clip.frames.len() as f32;
    let keys = ((duration * options.rate).round() as usize).max(1);
    let resampled: Vec<Pose> = (0..keys)
        .map(|k| {
            let at = k as f32 / keys as f32 * clip.frames.len() as f32;
            let i = (at.floor() as usize).min(frames.len() - 1);
            let next = (i + 1).min(frames.len() - 1);
            frames[i].lerp(&frames[next], at - i as f32)
        })
        .collect();
    let mut resampled = resampled;
    if options.ground {
        put_on_the_ground(model, &mut resampled)?;
    }
    let feet = if options.feet {
        Some(super::feet::plant_feet(model, &mut resampled, duration)?)
    } else {
        None
    };
    if options.in_place && resampled.len() > 1 {
        // the mean horizontal velocity over the clip, taken out key by key
        let last = resampled.len() - 1;
        let drift =
            (resampled[last].root_translation - resampled[0].root_translation) / last as f32;
        for (k, key) in resampled.iter_mut().enumerate() {
            key.root_translation.x -= drift.x * k as f32;
            key.root_translation.z -= drift.z * k as f32;
        }
    }
    let name = options.name.clone().unwrap_or_else(|| clip.name.clone());
    let result = Clip::new(name, duration, resampled)?;
    let driven: std::collections::HashSet<usize> = driver.iter().flatten().copied().collect();
    let report = RetargetReport {
        preset: preset.map(BonePreset::name),
        mapped,
        unmapped_source: (0..skeleton.names.len())
            .filter(|j| !driven.contains(j))
            .map(|j| skeleton.names[j].clone())
            .collect(),
        unmapped_bones: (0..rig.bones.len())
            .filter(|&b| driver[b].is_none())
            .map(|b| rig.bones[b].name.clone())
            .collect(),
        frames: clip.frames.len(),
        keys,
        duration,
        up: if z_up { "+Z" } else { "+Y" },
        turned,
        source_hip_height: above_joints,
        feet,
    };
    Ok((result, report))
}

/// Moves every key up or down by one amount so that the mean body's lowest vertex over the
/// clip (its soles walking, its seat sitting on the floor) is on the ground, as at rest.
fn put_on_the_ground(model: &BodyModel, keys: &mut [Pose]) -> Result<(), SkeletonError> {
    let rig = model.rig().ok_or(SkeletonError::NoRig)?;
    let rest = model.rest_skeleton(&[])?;
    if rest.hip_height.is_nan() || rest.hip_height <= 0.0 {
        return Ok(());
    }
    let vertices = model.evaluate_to_vec(&[])?;
    let mut matrices = vec![glam::Affine3A::IDENTITY; rig.bones.len()];
    let mut posed = vec![[0.0f32; 3]; vertices.len()];
    let mut over_clip = f32::INFINITY;
    for key in keys.iter() {
        rest.skinning_matrices(rig, key, &mut matrices);
        super::skinning::skin_vertices(&vertices, &rig.skin, &matrices, &mut posed);
        over_clip = posed.iter().map(|p| p[1]).fold(over_clip, f32::min);
    }
    // at rest the ground offset puts the lowest vertex at 0
    let lift = -over_clip / rest.hip_height;
    for key in keys {
        key.root_translation.y += lift;
    }
    Ok(())
}

/// On the mean body, its hip height (hips above the soles) over the hips' height above its
/// lowest joint (heads, and with `tips` the tails of bones without children).
fn ground_over_joints(model: &BodyModel, tips: bool) -> Result<f32, SkeletonError> {
    let rig = model.rig().ok_or(SkeletonError::NoRig)?;
    let rest = model.rest_skeleton(&[])?;
    let leaf = |b: usize| !rig.bones.iter().any(|c| c.parent == Some(b as u16));
    let lowest = (0..rig.bones.len())
        .flat_map(|b| {
            let tail = (tips && leaf(b)).then_some(rest.tails[b].y);
            std::iter::once(rest.heads[b].y).chain(tail)
        })
        .fold(f32::INFINITY, f32::min);
    let pelvis = rig
        .bones
        .iter()
        .position(|b| b.parent == Some(0))
        .ok_or(SkeletonError::InvalidClip("the rig's root has no child"))?;
    let above = rest.heads[pelvis].y - lowest;
    Ok(if above > 0.0 {
        rest.hip_height / above
    } else {
        1.0
    })
}

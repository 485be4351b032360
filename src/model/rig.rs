//! What a model stores about its skeleton: the bone tree, the skin weights and the joint
//! regressor, as plain validated data. Fitting the regressor, rest skeletons, poses and skinning
//! live in [`crate::rig`].

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::points::{PointRegressor, PointsError};

/// Most bones a rig may have (Bevy binds at most 256 joints per skin on its uniform path).
pub const MAX_BONES: usize = 256;
/// Influences per vertex (Bevy's `JOINT_INDEX` / `JOINT_WEIGHT` hold four).
pub const MAX_INFLUENCES: usize = 4;

/// A model's skeleton: bones (parents first), per-vertex skin weights and the joint regressor
/// `J(c) = J̄ + Σ cᵢ σᵢ Jᵢ` giving every bone's head and tail for coefficients `c`.
///
/// **Rest orientation rule.** Bone `b`'s rest frame has its Y axis along head → tail and its
/// X and Z axes turned by `roll` about Y, as Blender's `vec_roll_to_mat3` does (evaluated in
/// Blender's frame, Z up, which is (x, −z, y) of the model's frame, and brought back), so a bone's
/// local axes are those Blender shows for the same rig. The frames are those of the **mean**
/// body's skeleton and are shared by every body of the model: a rotation in a pose or clip means
/// the same motion on every body, and only the bone offsets (lengths) differ between bodies.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    /// The bones, `[b]`, each parent before its children; bone 0 is the root.
    pub bones: Vec<Bone>,
    /// Skin weights, `[n]` (one per model vertex).
    pub skin: Vec<SkinInfluences>,
    /// Heads and tails as functions of the coefficients.
    pub joints: JointRegressor,
}

/// One bone of a [`Rig`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bone {
    /// Unique, non-empty (e.g. `thigh_l`).
    pub name: String,
    /// Index of the parent bone, lower than this bone's; `None` only for bone 0.
    pub parent: Option<u16>,
    /// Roll about the head → tail axis, radians (Blender's bone roll).
    pub roll: f32,
}

/// Up to four bone influences of one vertex, largest first; unused slots have weight 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkinInfluences {
    /// Bone indices.
    pub bones: [u16; MAX_INFLUENCES],
    /// Weights, each in [0, 1], summing to 1.
    pub weights: [f32; MAX_INFLUENCES],
}

/// Bone heads and tails linear in the coefficients: `J(c) = mean + Σᵢ cᵢ σᵢ Jᵢ`.
///
/// Points are laid out per bone as head then tail: point `2b` is bone `b`'s head, `2b + 1` its
/// tail (`[2b]` points, model units). Its `source` is `"exact joints"` (least squares on the
/// training bodies' exact joints) or `"vertex rules"` (the rig's sparse vertex rules on the mean
/// and the components).
pub type JointRegressor = PointRegressor;

impl SkinInfluences {
    /// Checks the influences against a rig of `bones` bones: indices in range, weights in
    /// [0, 1] summing to 1, no bone listed twice with a weight.
    pub fn check(&self, bones: usize) -> Result<(), &'static str> {
        if self.bones.iter().any(|&j| usize::from(j) >= bones) {
            return Err("a bone index is out of range");
        }
        if self
            .weights
            .iter()
            .any(|w| !(w.is_finite() && (0.0..=1.0).contains(w)))
        {
            return Err("a weight is outside [0, 1]");
        }
        if (self.weights.iter().sum::<f32>() - 1.0).abs() > 1e-3 {
            return Err("the weights do not sum to 1");
        }
        let weighted = || {
            self.bones
                .iter()
                .zip(&self.weights)
                .filter(|(_, w)| **w > 0.0)
        };
        if weighted().any(|(j, _)| weighted().filter(|(k, _)| *k == j).count() > 1) {
            return Err("a bone is listed twice");
        }
        Ok(())
    }
}

/// Why a stored [`Rig`] does not fit its model.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum RigError {
    /// No bones, or more than [`MAX_BONES`].
    #[error("the rig has {0} bones, expected 1 to {MAX_BONES}")]
    BoneCount(usize),
    /// A bone name is empty, used twice, or holds a control character (a terminal escape).
    #[error(
        "bone {index} has an empty or repeated name, or one with a control character: {name:?}"
    )]
    BadName {
        /// The bone.
        index: usize,
        /// Its name.
        name: String,
    },
    /// A parent is missing, or not before its child, or the root has one.
    #[error(
        "bone {index} has parent {parent:?}: the root (bone 0) has none and every other bone's parent comes before it"
    )]
    BadParent {
        /// The bone.
        index: usize,
        /// Its parent.
        parent: Option<u16>,
    },
    /// A roll is not finite.
    #[error("bone {0}'s roll is not finite")]
    BadRoll(usize),
    /// Skin weights for another vertex count.
    #[error("skin weights for {found} vertices, the model has {expected}")]
    SkinLength {
        /// Vertices with weights.
        found: usize,
        /// Model vertices.
        expected: usize,
    },
    /// A vertex's influences are out of range or do not sum to 1.
    #[error("vertex {vertex}'s skin weights are invalid: {reason}")]
    BadSkin {
        /// The vertex.
        vertex: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// The regressor's arrays do not match the bones and components.
    #[error(
        "joint regressor {array} has {found} values, expected {expected} ({bones} bones, {components} components)"
    )]
    RegressorLength {
        /// `mean` or `directions`.
        array: &'static str,
        /// Values stored.
        found: usize,
        /// Values expected.
        expected: usize,
        /// Bones of the rig.
        bones: usize,
        /// Components of the model.
        components: usize,
    },
    /// A regressor value is NaN or infinite.
    #[error("joint regressor {0} has a value that is not finite")]
    NonFiniteRegressor(&'static str),
    /// Some joint of a body within ±[`MAX_COEFFICIENT`](super::MAX_COEFFICIENT) σ would leave
    /// ±[`MAX_EXTENT`](super::MAX_EXTENT) model units (a huge regressor value: its poses and
    /// exports would not be finite).
    #[error(
        "joints of this rig reach {bound:e} model units within the coefficients' range, beyond the ±{limit:e} a model may reach"
    )]
    UnboundedJoints {
        /// The largest coordinate a joint can reach.
        bound: f64,
        /// The largest allowed.
        limit: f64,
    },
    /// A joint of the mean body lies far outside it (joints in other units than the body, an
    /// outlier in a joints file, joint rules whose weights do not sum to one).
    #[error(
        "bone {bone:?}'s {end} at {point:?} is {distance:.3} model units outside the mean body's bounding box (at most {limit:.3}: half its diagonal)"
    )]
    JointOutsideBody {
        /// The bone's name.
        bone: String,
        /// `head` or `tail`.
        end: &'static str,
        /// Where it is, model units.
        point: [f32; 3],
        /// How far outside the box.
        distance: f32,
        /// The accepted distance.
        limit: f32,
    },
}

impl Rig {
    /// Checks the rig against a model of `vertices` vertices and `components` components.
    pub fn validate(&self, vertices: usize, components: usize) -> Result<(), RigError> {
        let b = self.bones.len();
        if b == 0 || b > MAX_BONES {
            return Err(RigError::BoneCount(b));
        }
        let mut names = std::collections::HashSet::new();
        for (index, bone) in self.bones.iter().enumerate() {
            if bone.name.is_empty()
                || bone.name.chars().any(char::is_control)
                || !names.insert(bone.name.as_str())
            {
                return Err(RigError::BadName {
                    index,
                    name: bone.name.clone(),
                });
            }
            let parent_ok = match bone.parent {
                None => index == 0,
                Some(p) => index > 0 && usize::from(p) < index,
            };
            if !parent_ok {
                return Err(RigError::BadParent {
                    index,
                    parent: bone.parent,
                });
            }
            if !bone.roll.is_finite() {
                return Err(RigError::BadRoll(index));
            }
        }
        if self.skin.len() != vertices {
            return Err(RigError::SkinLength {
                found: self.skin.len(),
                expected: vertices,
            });
        }
        for (vertex, influences) in self.skin.iter().enumerate() {
            influences
                .check(b)
                .map_err(|reason| RigError::BadSkin { vertex, reason })?;
        }
        self.joints
            .check(2 * b, components)
            .map_err(|e| self.joint_error(e, components))
    }

    /// Checks that the joints stay where bodies are (see [`PointRegressor::check_reach`]), with
    /// `body` the mean body.
    pub fn check_reach(&self, body: &[[f32; 3]], components: usize) -> Result<(), RigError> {
        self.joints
            .check_reach(body)
            .map_err(|e| self.joint_error(e, components))
    }

    /// A regressor's error in the rig's terms (bones, heads and tails).
    fn joint_error(&self, e: PointsError, components: usize) -> RigError {
        match e {
            PointsError::Length {
                array,
                found,
                expected,
            } => RigError::RegressorLength {
                array,
                found,
                expected,
                bones: self.bones.len(),
                components,
            },
            PointsError::NonFinite(array) => RigError::NonFiniteRegressor(array),
            PointsError::Unbounded { bound, limit } => RigError::UnboundedJoints { bound, limit },
            PointsError::OutsideBody {
                point,
                at,
                distance,
                limit,
            } => RigError::JointOutsideBody {
                bone: self.bones[point / 2].name.clone(),
                end: if point % 2 == 0 { "head" } else { "tail" },
                point: at,
                distance,
                limit,
            },
        }
    }

    /// The index of the bone called `name`.
    #[must_use]
    pub fn bone_index(&self, name: &str) -> Option<usize> {
        self.bones.iter().position(|bone| bone.name == name)
    }

    /// Bone names from the root down to `bone` (its path, as Bevy's `AnimationTargetId` takes it).
    ///
    /// # Panics
    /// If `bone` is not below the bone count.
    #[must_use]
    pub fn bone_path(&self, bone: usize) -> Vec<&str> {
        let mut path = vec![self.bones[bone].name.as_str()];
        let mut at = bone;
        while let Some(parent) = self.bones[at].parent {
            at = usize::from(parent);
            path.push(self.bones[at].name.as_str());
        }
        path.reverse();
        path
    }
}

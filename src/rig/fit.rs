//! Making a model's [`Rig`] from a rig description: skin weights cut to four influences and the
//! joint regressor fitted to exact joints (least squares in coefficient space) or derived from
//! the rig's vertex rules.

use thiserror::Error;

use crate::model::{
    BodyModel, BodyModelError, Bone, JointRegressor, MAX_BONES, MAX_INFLUENCES, PointFitError, Rig,
    RigError, SkinInfluences, TrainingPoints, fit_points,
};

/// A rig as a file describes it (e.g. MakeHuman's `game_engine.json`, read by
/// [`crate::io::read_rig_source`]): bones placed by vertex rules, and skin weights.
#[derive(Clone, Debug, PartialEq)]
pub struct RigSource {
    /// The bones, parents first.
    pub bones: Vec<BoneSource>,
    /// Joint positions as weighted sums of vertices; bones name them by index.
    pub joint_rules: Vec<JointRule>,
    /// Per model vertex, its `(bone, weight)` influences (any number; the four largest are kept).
    pub skin: Vec<Vec<(usize, f32)>>,
}

/// One bone of a [`RigSource`].
#[derive(Clone, Debug, PartialEq)]
pub struct BoneSource {
    /// The bone's name.
    pub name: String,
    /// Its parent's index (`None` for the root).
    pub parent: Option<usize>,
    /// The joint rule placing its head.
    pub head: usize,
    /// The joint rule placing its tail.
    pub tail: usize,
    /// Roll about head → tail, radians (Blender's).
    pub roll: f32,
}

/// A joint at `Σ weights[k] · v[vertices[k]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointRule {
    /// Model vertices.
    pub vertices: Vec<u32>,
    /// Their weights (summing to 1 for a point).
    pub weights: Vec<f32>,
}

/// The exact joints of one training body, for fitting the regressor to them.
#[derive(Clone, Copy, Debug)]
pub struct TrainingJoints<'a> {
    /// The body's vertices, `[n]`.
    pub body: &'a [[f32; 3]],
    /// Its bones' heads and tails, `[2b]` (head then tail per bone).
    pub joints: &'a [[f32; 3]],
}

/// Why a rig could not be made for a model.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RigFitError {
    /// A joint rule names a vertex the model does not have, or has mismatched lists.
    #[error("joint rule {rule}: {reason}")]
    BadRule {
        /// The rule.
        rule: usize,
        /// What is wrong.
        reason: String,
    },
    /// A bone names a joint rule or parent that does not exist.
    #[error("bone {bone} ({name}): {reason}")]
    BadBone {
        /// The bone.
        bone: usize,
        /// Its name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// A vertex has no skin influence, or one naming a missing bone.
    #[error("skin of vertex {vertex}: {reason}")]
    BadSkin {
        /// The vertex.
        vertex: usize,
        /// What is wrong.
        reason: String,
    },
    /// Skin weights for another vertex count.
    #[error("the rig has skin weights for {found} vertices, the model has {expected}")]
    SkinLength {
        /// Vertices with weights.
        found: usize,
        /// Model vertices.
        expected: usize,
    },
    /// A training body's joints have the wrong count or are not finite.
    #[error("training body {body}: {reason}")]
    BadTrainingJoints {
        /// The body.
        body: usize,
        /// What is wrong.
        reason: String,
    },
    /// Too few training bodies for a least-squares fit of `m + 1` unknowns per coordinate.
    #[error("{found} training bodies with exact joints, at least {needed} are needed")]
    TooFewBodies {
        /// Bodies given.
        found: usize,
        /// Bodies needed (components + 1).
        needed: usize,
    },
    /// A training body could not be projected onto the model.
    #[error("training body {body}: {source}")]
    Projection {
        /// The body.
        body: usize,
        /// Why.
        source: BodyModelError,
    },
    /// The result does not validate.
    #[error(transparent)]
    Rig(#[from] RigError),
}

/// Makes the rig of `model` from `source`.
///
/// With `training` (exact joints of training bodies, e.g. MakeHuman's helper-based joints), the
/// regressor is the least-squares fit of `[1, c]` → joints over the bodies' projected
/// coefficients. Without, it applies the rig's sparse vertex rules to the mean (`J̄`) and to each
/// component at one σ (`σᵢ Jᵢ`): exact for the rules, but the rules themselves are off by
/// millimetres to centimetres (convex vertex means cannot follow joints inside the body).
pub fn fit_rig(
    model: &BodyModel,
    source: &RigSource,
    training: Option<&[TrainingJoints<'_>]>,
) -> Result<Rig, RigFitError> {
    let n = model.vertex_count();
    let m = model.component_count();
    let bones = bones(source)?;
    let b = bones.len();
    for (rule, joint) in source.joint_rules.iter().enumerate() {
        let bad = |reason: String| Err(RigFitError::BadRule { rule, reason });
        if joint.vertices.is_empty() || joint.vertices.len() != joint.weights.len() {
            return bad(format!(
                "{} vertices and {} weights",
                joint.vertices.len(),
                joint.weights.len()
            ));
        }
        if let Some(&v) = joint.vertices.iter().find(|&&v| v as usize >= n) {
            return bad(format!("vertex {v} is out of range ({n} vertices)"));
        }
        if joint.weights.iter().any(|w| !w.is_finite()) {
            return bad("a weight is not finite".into());
        }
    }
    let skin = skin(source, n, b)?;
    let joints = match training {
        Some(training) => fit_to_exact(model, b, training)?,
        None => from_vertex_rules(model, source),
    };
    let rig = Rig {
        bones,
        skin,
        joints,
    };
    rig.validate(n, m)?;
    Ok(rig)
}

fn bones(source: &RigSource) -> Result<Vec<Bone>, RigFitError> {
    let count = source.bones.len();
    if count == 0 || count > MAX_BONES {
        return Err(RigError::BoneCount(count).into());
    }
    let rules = source.joint_rules.len();
    source
        .bones
        .iter()
        .enumerate()
        .map(|(bone, s)| {
            let bad = |reason: String| RigFitError::BadBone {
                bone,
                name: s.name.clone(),
                reason,
            };
            if s.head >= rules || s.tail >= rules {
                return Err(bad(format!(
                    "head {} or tail {} is not one of the {rules} joint rules",
                    s.head, s.tail
                )));
            }
            let parent = match s.parent {
                None => None,
                Some(p) if p < bone => Some(p as u16), // p < bone < MAX_BONES fits u16
                Some(p) => return Err(bad(format!("parent {p} does not come before it"))),
            };
            Ok(Bone {
                name: s.name.clone(),
                parent,
                roll: s.roll,
            })
        })
        .collect()
}

fn skin(source: &RigSource, n: usize, b: usize) -> Result<Vec<SkinInfluences>, RigFitError> {
    if source.skin.len() != n {
        return Err(RigFitError::SkinLength {
            found: source.skin.len(),
            expected: n,
        });
    }
    skin_influences(&source.skin, b)
}

/// Per vertex, its four largest `(bone, weight)` influences normalised to sum 1, for a rig of
/// `bones` bones (weights read by [`crate::io::read_rig_source`] or
/// [`crate::io::read_bone_weights`]).
pub fn skin_influences(
    weights: &[Vec<(usize, f32)>],
    bones: usize,
) -> Result<Vec<SkinInfluences>, RigFitError> {
    let b = bones;
    weights
        .iter()
        .enumerate()
        .map(|(vertex, influences)| {
            let bad = |reason: String| RigFitError::BadSkin { vertex, reason };
            if let Some(&(bone, _)) = influences.iter().find(|(bone, _)| *bone >= b) {
                return Err(bad(format!("bone {bone} is out of range ({b} bones)")));
            }
            if influences
                .iter()
                .any(|(_, w)| !(w.is_finite() && *w >= 0.0))
            {
                return Err(bad("a weight is negative or not finite".into()));
            }
            let mut sorted = influences.clone();
            sorted.sort_by(|x, y| y.1.total_cmp(&x.1));
            sorted.truncate(MAX_INFLUENCES);
            let total: f32 = sorted.iter().map(|(_, w)| w).sum();
            if total <= 0.0 {
                return Err(bad("no influence with a positive weight".into()));
            }
            let mut out = SkinInfluences {
                bones: [0; MAX_INFLUENCES],
                weights: [0.0; MAX_INFLUENCES],
            };
            for (slot, (bone, weight)) in sorted.into_iter().enumerate() {
                out.bones[slot] = bone as u16; // bone < b <= MAX_BONES fits u16
                out.weights[slot] = weight / total;
            }
            Ok(out)
        })
        .collect()
}

/// `Σ w v` of a rule over `positions`.
fn apply_rule(rule: &JointRule, positions: &[[f32; 3]]) -> [f32; 3] {
    let mut p = [0.0f64; 3];
    for (&v, &w) in rule.vertices.iter().zip(&rule.weights) {
        for a in 0..3 {
            p[a] += f64::from(w) * f64::from(positions[v as usize][a]);
        }
    }
    p.map(|x| x as f32)
}

fn from_vertex_rules(model: &BodyModel, source: &RigSource) -> JointRegressor {
    let points = |positions: &[[f32; 3]]| -> Vec<[f32; 3]> {
        source
            .bones
            .iter()
            .flat_map(|bone| {
                [
                    apply_rule(&source.joint_rules[bone.head], positions),
                    apply_rule(&source.joint_rules[bone.tail], positions),
                ]
            })
            .collect()
    };
    let mean = points(model.mean());
    let mut directions = Vec::with_capacity(model.component_count() * mean.len() * 3);
    for i in 0..model.component_count() {
        // the displacement of coefficient i = 1, i.e. σᵢ uᵢ
        let component = model.full_component(i, model.std_devs()[i]);
        directions.extend_from_slice(points(&component).as_flattened());
    }
    JointRegressor {
        mean,
        directions,
        source: "vertex rules".into(),
        training_mean_error: None,
        training_max_error: None,
    }
}

fn fit_to_exact(
    model: &BodyModel,
    b: usize,
    training: &[TrainingJoints<'_>],
) -> Result<JointRegressor, RigFitError> {
    let points: Vec<TrainingPoints> = training
        .iter()
        .map(|t| TrainingPoints {
            body: t.body,
            points: t.joints,
        })
        .collect();
    fit_points(model, 2 * b, &points, "exact joints").map_err(|e| match e {
        PointFitError::BadPoints { body, reason } => RigFitError::BadTrainingJoints {
            body,
            reason: format!("{reason} (head and tail of {b} bones)"),
        },
        PointFitError::TooFewBodies { found, needed } => {
            RigFitError::TooFewBodies { found, needed }
        }
        PointFitError::Projection { body, source } => RigFitError::Projection { body, source },
    })
}

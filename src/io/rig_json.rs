//! Rig descriptions in MakeHuman's JSON layout (`makehuman-body-rig/1`: bones with head/tail
//! joint rules, sparse vertex rules, skin weights) and exact joint files (`heads`/`tails` per
//! body file name), read into [`RigSource`] and per-body joints.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;

use crate::rig::{BoneSource, JointRule, RigSource};

/// Why a rig or joints file could not be read.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RigFileError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not JSON of the expected layout.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// Where and why.
        source: serde_json::Error,
    },
    /// The layout is right but a value is not.
    #[error("{path}: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

#[derive(Deserialize)]
struct RigFile {
    bones: Vec<BoneEntry>,
    joints: Vec<JointEntry>,
    skin: SkinEntry,
}

#[derive(Deserialize)]
struct BoneEntry {
    name: String,
    parent: i64,
    head: usize,
    tail: usize,
    roll_blender: f32,
}

#[derive(Deserialize)]
struct JointEntry {
    vertices: Vec<u32>,
    weights: Vec<f32>,
}

#[derive(Deserialize)]
struct SkinEntry {
    bones: Vec<Vec<usize>>,
    weights: Vec<Vec<f32>>,
}

#[derive(Deserialize)]
struct JointsFile {
    bones: Vec<String>,
    bodies: HashMap<String, BodyJoints>,
}

#[derive(Deserialize)]
struct BodyJoints {
    heads: Vec<[f32; 3]>,
    tails: Vec<[f32; 3]>,
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, RigFileError> {
    let bytes = std::fs::read(path).map_err(|source| RigFileError::Io {
        path: path.into(),
        source,
    })?;
    serde_json::from_slice(&bytes).map_err(|source| RigFileError::Json {
        path: path.into(),
        source,
    })
}

/// Reads a rig description (MakeHuman's `game_engine.json` layout). Its vertex indices and bone
/// references are checked against a model by [`crate::rig::fit_rig`].
pub fn read_rig_source(path: &Path) -> Result<RigSource, RigFileError> {
    let file: RigFile = read_json(path)?;
    let invalid = |reason: String| RigFileError::Invalid {
        path: path.into(),
        reason,
    };
    let bones = file
        .bones
        .into_iter()
        .enumerate()
        .map(|(i, b)| {
            let parent = match b.parent {
                -1 => None,
                p if p >= 0 => Some(p as usize),
                p => return Err(invalid(format!("bone {i} ({}) has parent {p}", b.name))),
            };
            Ok(BoneSource {
                name: b.name,
                parent,
                head: b.head,
                tail: b.tail,
                roll: b.roll_blender,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    if file.skin.bones.len() != file.skin.weights.len() {
        return Err(invalid(format!(
            "skin has bones for {} vertices and weights for {}",
            file.skin.bones.len(),
            file.skin.weights.len()
        )));
    }
    let skin = file
        .skin
        .bones
        .into_iter()
        .zip(file.skin.weights)
        .enumerate()
        .map(|(v, (bones, weights))| {
            if bones.len() != weights.len() {
                return Err(invalid(format!(
                    "vertex {v} has {} skin bones and {} weights",
                    bones.len(),
                    weights.len()
                )));
            }
            Ok(bones.into_iter().zip(weights).collect())
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(RigSource {
        bones,
        joint_rules: file
            .joints
            .into_iter()
            .map(|j| JointRule {
                vertices: j.vertices,
                weights: j.weights,
            })
            .collect(),
        skin,
    })
}

/// Exact joints per body file name (e.g. `body_000.obj`): `[2b]` points, head then tail per bone,
/// in the order of `bones` (which must be the rig's bone names, in its order).
pub fn read_exact_joints(
    path: &Path,
    bones: &[&str],
) -> Result<HashMap<String, Vec<[f32; 3]>>, RigFileError> {
    let file: JointsFile = read_json(path)?;
    let invalid = |reason: String| RigFileError::Invalid {
        path: path.into(),
        reason,
    };
    if file.bones != bones {
        return Err(invalid(format!(
            "its bones ({} names) are not the rig's ({} names) in the rig's order",
            file.bones.len(),
            bones.len()
        )));
    }
    file.bodies
        .into_iter()
        .map(|(name, body)| {
            if body.heads.len() != bones.len() || body.tails.len() != bones.len() {
                return Err(invalid(format!(
                    "{name} has {} heads and {} tails for {} bones",
                    body.heads.len(),
                    body.tails.len(),
                    bones.len()
                )));
            }
            let points: Vec<[f32; 3]> = body
                .heads
                .into_iter()
                .zip(body.tails)
                .flat_map(|(h, t)| [h, t])
                .collect();
            // (JSON has no NaN, but a value past f32's range reads as infinite)
            if let Some(k) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
                return Err(invalid(format!(
                    "{name}: the {} of bone {} is not a finite f32",
                    if k % 2 == 0 { "head" } else { "tail" },
                    bones[k / 2]
                )));
            }
            Ok((name, points))
        })
        .collect()
}

#[derive(Deserialize)]
struct WeightsFile {
    weights: HashMap<String, Vec<(usize, f32)>>,
}

/// Skin weights in MPFB2's layout (`{"weights": {bone: [[vertex, weight], …]}}`, e.g.
/// `weights.game_engine.json` over all 19158 hm08 vertices, helpers included), per vertex as
/// `(bone index in bones, weight)`, `[1 + largest vertex]`. A bone the file names with weights
/// must be one of `bones`.
pub fn read_bone_weights(
    path: &Path,
    bones: &[&str],
) -> Result<Vec<Vec<(usize, f32)>>, RigFileError> {
    let file: WeightsFile = read_json(path)?;
    let invalid = |reason: String| RigFileError::Invalid {
        path: path.into(),
        reason,
    };
    let count = file
        .weights
        .values()
        .flatten()
        .map(|(v, _)| v + 1)
        .max()
        .unwrap_or(0);
    if count > 1 << 24 {
        return Err(invalid(format!(
            "vertex {} is implausibly large",
            count - 1
        )));
    }
    let mut out = vec![Vec::new(); count];
    let mut names: Vec<&String> = file.weights.keys().collect();
    names.sort(); // a stable order for the influences of each vertex
    for name in names {
        let entries = &file.weights[name];
        if entries.is_empty() {
            continue;
        }
        let bone = bones
            .iter()
            .position(|b| b == name)
            .ok_or_else(|| invalid(format!("bone {name:?} is not one of the rig's")))?;
        for &(vertex, weight) in entries {
            out[vertex].push((bone, weight));
        }
    }
    Ok(out)
}

//! Animations in glTF 2.0 binaries (GLB) read into [`SourceClip`]s for
//! [`crate::rig::retarget`]: a `.glb` of this crate's export edited in Blender, or another
//! humanoid's (Mixamo's, a Blender rig's).
//!
//! **What is read.** The skeleton is the first skin's joints (parents first; nodes between two
//! joints and the root joint's ancestors, an `Armature` node with a scale or a turn, are folded in
//! at their rest transforms). Each animation becomes one clip: the rotation channels of the
//! joints, and the root joint's translation channel, sampled on the animation's own key times
//! when they are evenly spaced (a clip this crate exported keeps its keys), else at 60 per
//! second; `LINEAR` (slerp for rotations), `STEP` and `CUBICSPLINE` samplers. Translations of
//! other joints, scales and morph weights are not used (a retarget keeps the body's own bone
//! lengths). A closed loop, whose last key repeats the first, loses the repeated key.
//!
//! **The rest pose is the reference.** A glTF joint rests at its node's rotation, not at zero
//! rotation as a BVH joint does; the reader re-expresses every joint in frames that are
//! identity at the rest pose (offsets in the rest pose's world axes), so
//! [`SourceReference::Rest`](crate::rig::SourceReference::Rest) is the file's rest pose, as for
//! a BVH.

use std::path::Path;

use glam::{Affine3A, Quat, Vec3};
use gltf_json as json;
use thiserror::Error;

use crate::rig::{SourceClip, SourceFrame, SourceSkeleton};

/// Why the animations of a glTF file could not be read: the file and what is wrong in it.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{file}: {kind}")]
pub struct GltfClipError {
    /// The file (or the name given for bytes).
    pub file: String,
    /// What is wrong.
    pub kind: GltfClipErrorKind,
}

/// What is wrong in a [`GltfClipError`].
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum GltfClipErrorKind {
    /// The file could not be read.
    #[error("{0}")]
    Io(String),
    /// Not a GLB (a binary glTF 2.0): its header or chunks are wrong or cut short.
    #[error("not a glTF 2.0 binary (GLB): {0}")]
    NotGlb(String),
    /// The JSON chunk is not a glTF document.
    #[error("its JSON is not a glTF document: {0}")]
    Json(String),
    /// No skin, so no skeleton to animate.
    #[error("it has no skin (no skeleton whose joints an animation could move)")]
    NoSkin,
    /// No animation moves a joint of the skin.
    #[error("none of its animations moves a joint of its skin")]
    NoAnimation,
    /// The joints do not form one tree.
    #[error("its skin's joints are not one tree: {0}")]
    Hierarchy(String),
    /// An accessor, buffer view or buffer that cannot be read as glTF says.
    #[error("accessor {accessor}: {why}")]
    Accessor {
        /// The accessor's index.
        accessor: usize,
        /// What is wrong.
        why: String,
    },
    /// A sampler whose key times are not increasing, or whose output count does not fit them.
    #[error("animation {animation:?}, channel {channel}: {why}")]
    Sampler {
        /// The animation's name.
        animation: String,
        /// The channel's index.
        channel: usize,
        /// What is wrong.
        why: String,
    },
    /// A value that is not finite (a node transform or a key).
    #[error("{0} is not finite")]
    NonFinite(String),
}

/// The animations of the GLB at `path`, one [`SourceClip`] each (named after the animation, or
/// the file stem and its index when it has no name).
///
/// # Errors
/// [`GltfClipError`], naming the file: unreadable, not a GLB, no skin, no animation of its
/// joints, an accessor that cannot be read, a sampler that does not fit its keys, a NaN.
pub fn read_gltf_clips(path: &Path) -> Result<Vec<SourceClip>, GltfClipError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| GltfClipError {
        file: file.clone(),
        kind: GltfClipErrorKind::Io(e.to_string()),
    })?;
    let stem = path
        .file_stem()
        .map_or_else(|| "clip".into(), |s| s.to_string_lossy().into_owned());
    parse_gltf_clips(&bytes, &file, &stem)
}

/// [`read_gltf_clips`] of GLB `bytes`; `file` names them in errors, `stem` names clips whose
/// animation has no name.
///
/// # Errors
/// As [`read_gltf_clips`].
pub fn parse_gltf_clips(
    bytes: &[u8],
    file: &str,
    stem: &str,
) -> Result<Vec<SourceClip>, GltfClipError> {
    let error = |kind| GltfClipError {
        file: file.to_string(),
        kind,
    };
    let (document, bin) = split_glb(bytes).map_err(|why| error(GltfClipErrorKind::NotGlb(why)))?;
    let root = json::Root::from_slice(document)
        .map_err(|e| error(GltfClipErrorKind::Json(e.to_string())))?;
    let reader = Reader { root: &root, bin };
    let skeleton = Joints::of(&root).map_err(error)?;
    let mut clips = Vec::new();
    for (a, animation) in root.animations.iter().enumerate() {
        let name = animation
            .name
            .clone()
            .unwrap_or_else(|| format!("{stem}_{a}"));
        if let Some(clip) = skeleton.clip(&reader, animation, &name).map_err(error)? {
            clips.push(clip);
        }
    }
    if clips.is_empty() {
        return Err(error(GltfClipErrorKind::NoAnimation));
    }
    Ok(clips)
}

/// The JSON and BIN chunks of a GLB.
fn split_glb(bytes: &[u8]) -> Result<(&[u8], &[u8]), String> {
    let word = |at: usize| -> Result<u32, String> {
        bytes
            .get(at..at + 4)
            .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
            .ok_or_else(|| format!("cut short at byte {at} of {}", bytes.len()))
    };
    if bytes.get(..4) != Some(b"glTF") {
        return Err("it does not start with \"glTF\"".into());
    }
    if word(4)? != 2 {
        return Err(format!("version {}, not 2", word(4)?));
    }
    let total = word(8)? as usize;
    if total > bytes.len() {
        return Err(format!(
            "its header says {total} bytes, the file has {}",
            bytes.len()
        ));
    }
    let mut at = 12;
    let (mut json_chunk, mut bin_chunk) = (None, &[][..]);
    while at + 8 <= total {
        let length = word(at)? as usize;
        let kind = word(at + 4)?;
        let body = bytes
            .get(at + 8..at + 8 + length)
            .filter(|_| at + 8 + length <= total)
            .ok_or_else(|| format!("a chunk of {length} bytes at byte {at} runs past the end"))?;
        match kind {
            0x4E4F_534A if json_chunk.is_none() => json_chunk = Some(body),
            0x004E_4942 => bin_chunk = body,
            _ => {}
        }
        at += 8 + length;
    }
    Ok((json_chunk.ok_or("it has no JSON chunk")?, bin_chunk))
}

/// Reads accessors of a document whose buffer 0 is the GLB's BIN chunk.
struct Reader<'a> {
    root: &'a json::Root,
    bin: &'a [u8],
}

impl Reader<'_> {
    /// Accessor `index` as `count` rows of `width` floats (normalised integers scaled to ±1).
    fn floats(&self, index: usize, width: usize) -> Result<Vec<f32>, GltfClipErrorKind> {
        use json::accessor::ComponentType as C;
        let bad = |why: String| GltfClipErrorKind::Accessor {
            accessor: index,
            why,
        };
        let accessor = self
            .root
            .accessors
            .get(index)
            .ok_or_else(|| bad("there is no such accessor".into()))?;
        if accessor.sparse.is_some() {
            return Err(bad("sparse accessors are not read".into()));
        }
        let columns = match accessor.type_ {
            json::validation::Checked::Valid(t) => t.multiplicity(),
            json::validation::Checked::Invalid => return Err(bad("its type is not known".into())),
        };
        if columns != width {
            return Err(bad(format!("{columns} values a row, {width} wanted")));
        }
        let component = match accessor.component_type {
            json::validation::Checked::Valid(json::accessor::GenericComponentType(c)) => c,
            json::validation::Checked::Invalid => {
                return Err(bad("its component type is not known".into()));
            }
        };
        let size = match component {
            C::I8 | C::U8 => 1,
            C::I16 | C::U16 => 2,
            C::U32 | C::F32 => 4,
        };
        if component != C::F32 && !accessor.normalized {
            return Err(bad("integer values that are not normalised".into()));
        }
        let count = usize::try_from(accessor.count.0).map_err(|_| bad("too many rows".into()))?;
        let view_index = accessor
            .buffer_view
            .ok_or_else(|| bad("it has no buffer view".into()))?;
        let view = self
            .root
            .buffer_views
            .get(view_index.value())
            .ok_or_else(|| bad("its buffer view is not there".into()))?;
        if view.buffer.value() != 0 || self.root.buffers.first().is_none_or(|b| b.uri.is_some()) {
            return Err(bad("its data is not in the GLB's binary chunk".into()));
        }
        let start = view.byte_offset.map_or(0, |o| o.0) + accessor.byte_offset.map_or(0, |o| o.0);
        let start = usize::try_from(start).map_err(|_| bad("its offset is too large".into()))?;
        let stride = view.byte_stride.map_or(size * width, |s| s.0);
        let row = size * width;
        let needed = if count == 0 {
            0
        } else {
            (count - 1)
                .checked_mul(stride)
                .and_then(|n| n.checked_add(row))
                .ok_or_else(|| bad("too large".into()))?
        };
        let end = start
            .checked_add(needed)
            .filter(|&end| end <= self.bin.len() && needed <= view.byte_length.0 as usize)
            .ok_or_else(|| bad("it runs past its buffer view or the binary chunk".into()))?;
        let data = &self.bin[start..end];
        let mut out = Vec::with_capacity(count * width);
        for r in 0..count {
            for c in 0..width {
                let at = r * stride + c * size;
                let b = &data[at..at + size];
                out.push(match component {
                    C::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                    C::U8 => f32::from(b[0]) / 255.0,
                    C::I8 => (f32::from(b[0] as i8) / 127.0).max(-1.0),
                    C::U16 => f32::from(u16::from_le_bytes([b[0], b[1]])) / 65535.0,
                    C::I16 => (f32::from(i16::from_le_bytes([b[0], b[1]])) / 32767.0).max(-1.0),
                    C::U32 => return Err(bad("u32 values are not animation data".into())),
                });
            }
        }
        Ok(out)
    }
}

/// A node's local rest transform.
fn node_transform(node: &json::Node) -> Affine3A {
    if let Some(m) = node.matrix {
        return Affine3A::from_mat4(glam::Mat4::from_cols_array(&m));
    }
    Affine3A::from_scale_rotation_translation(
        Vec3::from(node.scale.unwrap_or([1.0; 3])),
        node.rotation
            .map_or(Quat::IDENTITY, |q| Quat::from_array(q.0).normalize()),
        Vec3::from(node.translation.unwrap_or([0.0; 3])),
    )
}

/// The skin's joints, parents first, with what turns their local transforms into the source
/// skeleton's rest-is-identity frames.
struct Joints {
    /// Node index of each joint, parents first.
    nodes: Vec<usize>,
    skeleton: SourceSkeleton,
    /// Each joint's rest local rotation and translation (with folded-in nodes), `[j]`.
    rest_rotation: Vec<Quat>,
    rest_translation: Vec<Vec3>,
    /// What sits above each joint's local transform: for the root, the folded ancestors'
    /// transform; for the others, the nodes folded between the joint and its parent.
    above: Vec<Affine3A>,
    /// Each joint's world rotation at rest, `[j]`.
    rest_world: Vec<Quat>,
}

impl Joints {
    fn of(root: &json::Root) -> Result<Self, GltfClipErrorKind> {
        let skin = root.skins.first().ok_or(GltfClipErrorKind::NoSkin)?;
        let n_nodes = root.nodes.len();
        let mut parent_of = vec![None; n_nodes];
        for (p, node) in root.nodes.iter().enumerate() {
            for child in node.children.iter().flatten() {
                let c = child.value();
                if c >= n_nodes || parent_of[c].is_some() || c == p {
                    return Err(GltfClipErrorKind::Hierarchy(format!(
                        "node {c} is a child twice, or not a node"
                    )));
                }
                parent_of[c] = Some(p);
            }
        }
        let joint_nodes: Vec<usize> = skin.joints.iter().map(|j| j.value()).collect();
        if joint_nodes.iter().any(|&j| j >= n_nodes) {
            return Err(GltfClipErrorKind::Hierarchy("a joint is not a node".into()));
        }
        let is_joint = |n: usize| joint_nodes.contains(&n);
        // each joint's nearest joint ancestor, and the nodes between (folded at rest)
        let mut parent_joint = Vec::with_capacity(joint_nodes.len());
        let mut between = Vec::with_capacity(joint_nodes.len());
        for &j in &joint_nodes {
            let mut fold = Affine3A::IDENTITY;
            let mut at = parent_of[j];
            let mut steps = 0;
            while let Some(p) = at {
                if is_joint(p) {
                    break;
                }
                fold = node_transform(&root.nodes[p]) * fold;
                at = parent_of[p];
                steps += 1;
                if steps > n_nodes {
                    return Err(GltfClipErrorKind::Hierarchy(
                        "the nodes form a cycle".into(),
                    ));
                }
            }
            parent_joint.push(at);
            between.push(fold);
        }
        let roots: Vec<usize> = (0..joint_nodes.len())
            .filter(|&j| parent_joint[j].is_none())
            .collect();
        if roots.len() != 1 {
            return Err(GltfClipErrorKind::Hierarchy(format!(
                "{} root joints",
                roots.len()
            )));
        }
        // parents first: depth-first from the root
        let mut order = vec![roots[0]];
        let mut k = 0;
        while k < order.len() {
            let node = joint_nodes[order[k]];
            for (j, p) in parent_joint.iter().enumerate() {
                if *p == Some(node) {
                    order.push(j);
                }
            }
            k += 1;
        }
        if order.len() != joint_nodes.len() {
            return Err(GltfClipErrorKind::Hierarchy(
                "a joint is listed twice".into(),
            ));
        }
        let slot_of = |node: usize| order.iter().position(|&j| joint_nodes[j] == node);
        let nodes: Vec<usize> = order.iter().map(|&j| joint_nodes[j]).collect();
        let names: Vec<String> = nodes
            .iter()
            .map(|&n| {
                root.nodes[n]
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("node{n}"))
            })
            .collect();
        let parents: Vec<Option<usize>> = order
            .iter()
            .map(|&j| parent_joint[j].and_then(slot_of))
            .collect();
        let above: Vec<Affine3A> = order.iter().map(|&j| between[j]).collect();
        let (scale, _, _) = above[0].to_scale_rotation_translation();
        if !scale.is_finite()
            || (scale.x - scale.y).abs() > 1e-3 * scale.x.abs().max(1e-9)
            || (scale.x - scale.z).abs() > 1e-3 * scale.x.abs().max(1e-9)
            || scale.x <= 0.0
        {
            return Err(GltfClipErrorKind::Hierarchy(format!(
                "the root joint's ancestors scale it by {scale} (a uniform positive scale is read)"
            )));
        }
        let mut rest_rotation = Vec::with_capacity(nodes.len());
        let mut rest_translation = Vec::with_capacity(nodes.len());
        for &n in &nodes {
            let (_, r, t) = node_transform(&root.nodes[n]).to_scale_rotation_translation();
            if !(r.is_finite() && t.is_finite()) {
                return Err(GltfClipErrorKind::NonFinite(format!(
                    "node {n}'s transform"
                )));
            }
            rest_rotation.push(r);
            rest_translation.push(t);
        }
        let mut rest_world = vec![Quat::IDENTITY; nodes.len()];
        let mut offsets = vec![Vec3::ZERO; nodes.len()];
        for j in 0..nodes.len() {
            let (_, fold_r, _) = above[j].to_scale_rotation_translation();
            match parents[j] {
                None => {
                    rest_world[j] = (fold_r * rest_rotation[j]).normalize();
                    offsets[j] = above[j].transform_point3(rest_translation[j]);
                }
                Some(p) => {
                    let local = above[j]
                        * Affine3A::from_rotation_translation(
                            rest_rotation[j],
                            rest_translation[j],
                        );
                    let (_, r, t) = local.to_scale_rotation_translation();
                    rest_world[j] = (rest_world[p] * r).normalize();
                    offsets[j] = scale.x * (rest_world[p] * t);
                }
            }
        }
        Ok(Self {
            nodes,
            skeleton: SourceSkeleton {
                names,
                parents,
                offsets,
                end_sites: vec![None; order.len()],
            },
            rest_rotation,
            rest_translation,
            above,
            rest_world,
        })
    }

    /// `animation` as a clip, or `None` when it moves none of the joints.
    fn clip(
        &self,
        reader: &Reader<'_>,
        animation: &json::Animation,
        name: &str,
    ) -> Result<Option<SourceClip>, GltfClipErrorKind> {
        let n = self.nodes.len();
        let mut rotations: Vec<Option<Track>> = vec![None; n];
        let mut root_translation: Option<Track> = None;
        for (c, channel) in animation.channels.iter().enumerate() {
            let Some(j) = self
                .nodes
                .iter()
                .position(|&n| n == channel.target.node.value())
            else {
                continue;
            };
            let path = match channel.target.path {
                json::validation::Checked::Valid(p) => p,
                json::validation::Checked::Invalid => continue,
            };
            let width = match path {
                json::animation::Property::Rotation => 4,
                json::animation::Property::Translation if j == 0 => 3,
                _ => continue,
            };
            let sampler_error = |why: String| GltfClipErrorKind::Sampler {
                animation: name.to_string(),
                channel: c,
                why,
            };
            let sampler = animation
                .samplers
                .get(channel.sampler.value())
                .ok_or_else(|| sampler_error("its sampler is not there".into()))?;
            let track = Track::read(reader, sampler, width).map_err(|e| match e {
                TrackError::Kind(k) => k,
                TrackError::Sampler(why) => sampler_error(why),
            })?;
            if width == 4 {
                rotations[j] = Some(track);
            } else {
                root_translation = Some(track);
            }
        }
        if rotations.iter().all(Option::is_none) && root_translation.is_none() {
            return Ok(None);
        }
        let tracks = rotations.iter().flatten().chain(&root_translation);
        let (start, end) = tracks
            .clone()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(s, e), t| {
                (
                    s.min(t.times[0]),
                    e.max(*t.times.last().expect("a track has keys")),
                )
            });
        // the keys' own spacing when every track shares even keys, else 60 a second
        let reference = tracks
            .clone()
            .max_by_key(|t| t.times.len())
            .expect("a track");
        let even = reference.times.len() >= 2 && {
            let d = (end - start) / (reference.times.len() - 1) as f32;
            d > 0.0
                && tracks.clone().all(|t| {
                    t.times.iter().all(|&x| {
                        let k = ((x - start) / d).round();
                        (x - (start + k * d)).abs() <= 1e-4 * d.max(1e-3)
                    })
                })
        };
        let (count, frame_time) = if even {
            let count = reference.times.len();
            (count, (end - start) / (count - 1) as f32)
        } else if end > start {
            let count = ((end - start) * 60.0).round() as usize + 1;
            (count, (end - start) / (count - 1) as f32)
        } else {
            (1, 1.0 / 30.0)
        };
        let mut frames = Vec::with_capacity(count);
        for i in 0..count {
            let t = start + i as f32 * frame_time;
            let mut locals = Vec::with_capacity(n);
            for (j, track) in rotations.iter().enumerate() {
                let r = track
                    .as_ref()
                    .map_or(self.rest_rotation[j], |track| track.rotation(t));
                locals.push(r);
            }
            let t_root = root_translation
                .as_ref()
                .map_or(self.rest_translation[0], |track| track.vec3(t));
            frames.push(self.frame(&locals, t_root));
        }
        for (i, f) in frames.iter().enumerate() {
            if !(f.root_position.is_finite() && f.rotations.iter().all(|q| q.is_finite())) {
                return Err(GltfClipErrorKind::NonFinite(format!(
                    "animation {name:?} at {:.4} s",
                    start + i as f32 * frame_time
                )));
            }
        }
        // a closed loop repeats its first key last: one frame of it
        if frames.len() > 2 {
            let (first, last) = (&frames[0], &frames[frames.len() - 1]);
            let same = first.root_position.distance(last.root_position) <= 1e-6
                && first
                    .rotations
                    .iter()
                    .zip(&last.rotations)
                    .all(|(a, b)| a.dot(*b).abs() >= 1.0 - 1e-7);
            if same {
                frames.pop();
            }
        }
        Ok(Some(SourceClip {
            name: name.to_string(),
            skeleton: self.skeleton.clone(),
            frame_time,
            frames,
        }))
    }

    /// One frame in rest-is-identity frames: `local' = W_parent_rest · local · W_rest⁻¹`.
    fn frame(&self, locals: &[Quat], root_translation: Vec3) -> SourceFrame {
        let rotations = (0..locals.len())
            .map(|j| {
                let (_, fold, _) = self.above[j].to_scale_rotation_translation();
                let parent_rest =
                    self.skeleton.parents[j].map_or(Quat::IDENTITY, |p| self.rest_world[p]);
                (parent_rest * fold * locals[j] * self.rest_world[j].inverse()).normalize()
            })
            .collect();
        SourceFrame {
            rotations,
            root_position: self.above[0].transform_point3(root_translation),
        }
    }
}

/// One sampler's keys.
#[derive(Clone, Debug)]
struct Track {
    times: Vec<f32>,
    /// `width` values a key; for `CUBICSPLINE`, in-tangent, value, out-tangent a key.
    values: Vec<f32>,
    width: usize,
    interpolation: json::animation::Interpolation,
}

enum TrackError {
    Kind(GltfClipErrorKind),
    Sampler(String),
}

impl Track {
    fn read(
        reader: &Reader<'_>,
        sampler: &json::animation::Sampler,
        width: usize,
    ) -> Result<Self, TrackError> {
        use json::animation::Interpolation as I;
        let interpolation = match sampler.interpolation {
            json::validation::Checked::Valid(i) => i,
            json::validation::Checked::Invalid => {
                return Err(TrackError::Sampler("its interpolation is not known".into()));
            }
        };
        let times = reader
            .floats(sampler.input.value(), 1)
            .map_err(TrackError::Kind)?;
        let values = reader
            .floats(sampler.output.value(), width)
            .map_err(TrackError::Kind)?;
        if times.is_empty() {
            return Err(TrackError::Sampler("it has no keys".into()));
        }
        if times.iter().any(|t| !t.is_finite()) || values.iter().any(|v| !v.is_finite()) {
            return Err(TrackError::Sampler(
                "a key time or value is not finite".into(),
            ));
        }
        if times.windows(2).any(|w| w[1] <= w[0]) {
            return Err(TrackError::Sampler(
                "its key times are not increasing".into(),
            ));
        }
        let per_key = if interpolation == I::CubicSpline {
            3
        } else {
            1
        };
        if values.len() != times.len() * width * per_key {
            return Err(TrackError::Sampler(format!(
                "{} output values for {} keys of {}",
                values.len() / width,
                times.len(),
                width * per_key / width
            )));
        }
        Ok(Self {
            times,
            values,
            width,
            interpolation,
        })
    }

    /// The key before `t`, the one after and the fraction between (clamped at the ends).
    fn span(&self, t: f32) -> (usize, usize, f32, f32) {
        let last = self.times.len() - 1;
        if t <= self.times[0] {
            return (0, 0, 0.0, 0.0);
        }
        if t >= self.times[last] {
            return (last, last, 0.0, 0.0);
        }
        let after = self.times.partition_point(|&x| x <= t).min(last);
        let before = after - 1;
        let dt = self.times[after] - self.times[before];
        (before, after, (t - self.times[before]) / dt, dt)
    }

    /// Component row `k` of the value (`part` 0, 1, 2: in-tangent, value, out-tangent for a
    /// cubic spline; the value otherwise).
    fn row(&self, k: usize, part: usize) -> &[f32] {
        let at = if self.interpolation == json::animation::Interpolation::CubicSpline {
            (3 * k + part) * self.width
        } else {
            k * self.width
        };
        &self.values[at..at + self.width]
    }

    fn sample<const N: usize>(&self, t: f32) -> [f32; N] {
        use json::animation::Interpolation as I;
        let (a, b, s, dt) = self.span(t);
        let mut out = [0.0; N];
        let value = |k: usize| -> [f32; N] {
            let mut v = [0.0; N];
            v.copy_from_slice(self.row(k, 1));
            v
        };
        if a == b {
            return value(a);
        }
        match self.interpolation {
            I::Step => value(a),
            I::Linear => {
                let (va, vb) = (value(a), value(b));
                for i in 0..N {
                    out[i] = va[i] + (vb[i] - va[i]) * s;
                }
                out
            }
            I::CubicSpline => {
                let (s2, s3) = (s * s, s * s * s);
                let (h00, h10, h01, h11) = (
                    2.0 * s3 - 3.0 * s2 + 1.0,
                    s3 - 2.0 * s2 + s,
                    -2.0 * s3 + 3.0 * s2,
                    s3 - s2,
                );
                let (pa, ma, pb, mb) = (
                    self.row(a, 1),
                    self.row(a, 2),
                    self.row(b, 1),
                    self.row(b, 0),
                );
                for i in 0..N {
                    out[i] = h00 * pa[i] + h10 * dt * ma[i] + h01 * pb[i] + h11 * dt * mb[i];
                }
                out
            }
        }
    }

    fn vec3(&self, t: f32) -> Vec3 {
        Vec3::from(self.sample::<3>(t))
    }

    fn rotation(&self, t: f32) -> Quat {
        let (a, b, s, _) = self.span(t);
        if self.interpolation == json::animation::Interpolation::Linear && a != b {
            let q = |k: usize| {
                let r = self.row(k, 1);
                Quat::from_xyzw(r[0], r[1], r[2], r[3]).normalize()
            };
            return q(a).slerp(q(b), s);
        }
        Quat::from_array(self.sample::<4>(t)).normalize()
    }
}

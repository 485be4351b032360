//! BVH (Biovision hierarchy) motion files: the reader into a [`SourceClip`] for
//! [`crate::rig::retarget`], and a writer of a model's own clips.
//!
//! A small reader of our own: the crates on crates.io are `bvh_anim` (alpha by its own README, no
//! release since 2020) and `bvh_anim_parser` (built on `cargo`, `regex` and Bevy 0.13); neither
//! names the line of an error. The format: `HIERARCHY`, then `ROOT`/`JOINT name { OFFSET x y z
//! CHANNELS n …  … }` blocks with `End Site { OFFSET … }` tips; then `MOTION`, `Frames: N`,
//! `Frame Time: t` and one line of values per frame, in the order the channels were declared.
//! Rotation channels are degrees, applied in the listed order (`Zrotation Yrotation Xrotation`:
//! `R = Rz · Ry · Rx`); each joint's order is its own. Position channels are read for the root
//! (its position in the file's frame) and ignored elsewhere (a retarget keeps our bone lengths).
//! CRLF and LF line ends are both read.

use std::path::Path;

use glam::{EulerRot, Quat, Vec3};
use thiserror::Error;

use crate::core::write_atomically;
use crate::model::BodyModel;
use crate::rig::{Clip, SkeletonError, SourceClip, SourceFrame, SourceSkeleton};

/// Why a BVH file could not be read: the file, the line (1-based; 0 when there is none) and
/// what is wrong there.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{file}:{line}: {kind}")]
pub struct BvhError {
    /// The file (or the name given for a text).
    pub file: String,
    /// The line.
    pub line: usize,
    /// What is wrong.
    pub kind: BvhErrorKind,
}

/// What is wrong in a [`BvhError`].
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum BvhErrorKind {
    /// The file could not be read.
    #[error("{0}")]
    Io(String),
    /// A keyword or value was expected and something else found.
    #[error("expected {expected}, found {found:?}")]
    Expected {
        /// What the grammar wants there.
        expected: &'static str,
        /// What is there (`end of file` at the end).
        found: String,
    },
    /// A channel name that is not one of the six.
    #[error("unknown channel {0:?} (Xposition Yposition Zposition Xrotation Yrotation Zrotation)")]
    UnknownChannel(String),
    /// A joint name used twice.
    #[error("joint {0:?} is declared twice")]
    DuplicateJoint(String),
    /// A number that is not finite (NaN, inf, or past f32).
    #[error("{0:?} is not a finite number")]
    NonFinite(String),
    /// A frame line with another count of values than the hierarchy's channels.
    #[error("a frame of {found} values, the hierarchy has {expected} channels")]
    FrameValues {
        /// Values on the line.
        found: usize,
        /// Channels declared.
        expected: usize,
    },
    /// The motion section ends before its declared frame count.
    #[error("the motion section is truncated: {found} of the {declared} frames declared")]
    Truncated {
        /// Frames declared.
        declared: usize,
        /// Frames present.
        found: usize,
    },
    /// More frame lines than declared.
    #[error("more frames than the {0} declared")]
    ExtraFrames(usize),
    /// `Frames:` of 0, or a frame time that is not positive.
    #[error("{0}")]
    BadMotionHeader(&'static str),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Channel {
    Position(usize),
    Rotation(usize),
}

/// Whitespace-separated words with their line numbers.
struct Words<'a> {
    words: Vec<(usize, &'a str)>,
    at: usize,
    file: &'a str,
}

impl<'a> Words<'a> {
    fn new(text: &'a str, file: &'a str) -> Self {
        let words = text
            .lines()
            .enumerate()
            .flat_map(|(i, line)| line.split_whitespace().map(move |w| (i + 1, w)))
            .collect();
        Self { words, at: 0, file }
    }

    fn error(&self, line: usize, kind: BvhErrorKind) -> BvhError {
        BvhError {
            file: self.file.to_string(),
            line,
            kind,
        }
    }

    /// The line of the next word (or of the last, at the end).
    fn line(&self) -> usize {
        self.words
            .get(self.at)
            .or(self.words.last())
            .map_or(0, |w| w.0)
    }

    fn next(&mut self, expected: &'static str) -> Result<(usize, &'a str), BvhError> {
        let word = self.words.get(self.at).copied().ok_or_else(|| {
            self.error(
                self.line(),
                BvhErrorKind::Expected {
                    expected,
                    found: "end of file".into(),
                },
            )
        })?;
        self.at += 1;
        Ok(word)
    }

    fn keyword(&mut self, keyword: &'static str) -> Result<usize, BvhError> {
        let (line, word) = self.next(keyword)?;
        if word != keyword {
            return Err(self.error(
                line,
                BvhErrorKind::Expected {
                    expected: keyword,
                    found: word.into(),
                },
            ));
        }
        Ok(line)
    }

    fn number(&mut self, expected: &'static str) -> Result<f32, BvhError> {
        let (line, word) = self.next(expected)?;
        parse_number(word).map_err(|kind| self.error(line, kind))
    }

    /// The three numbers after an `OFFSET`.
    fn offset(&mut self) -> Result<Vec3, BvhError> {
        Ok(Vec3::new(
            self.number("an offset")?,
            self.number("an offset")?,
            self.number("an offset")?,
        ))
    }

    fn count(&mut self, expected: &'static str) -> Result<usize, BvhError> {
        let (line, word) = self.next(expected)?;
        word.parse().map_err(|_| {
            self.error(
                line,
                BvhErrorKind::Expected {
                    expected,
                    found: word.into(),
                },
            )
        })
    }
}

fn parse_number(word: &str) -> Result<f32, BvhErrorKind> {
    match word.parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(BvhErrorKind::NonFinite(word.into())),
        Err(_) => Err(BvhErrorKind::Expected {
            expected: "a number",
            found: word.into(),
        }),
    }
}

/// Reads the BVH file at `path` (its stem names the clip).
///
/// # Errors
/// [`BvhError`] naming the file and line: unreadable, a syntax error, an unknown channel, a
/// frame of the wrong length, a non-finite value, a truncated motion section.
pub fn read_bvh(path: &Path) -> Result<SourceClip, BvhError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| BvhError {
        file: file.clone(),
        line: 0,
        kind: BvhErrorKind::Io(e.to_string()),
    })?;
    let name = path
        .file_stem()
        .map_or_else(|| "clip".into(), |s| s.to_string_lossy().into_owned());
    parse_bvh(&text, &file, &name)
}

/// Parses BVH `text`; `file` names it in errors, `name` names the clip.
///
/// # Errors
/// As [`read_bvh`].
pub fn parse_bvh(text: &str, file: &str, name: &str) -> Result<SourceClip, BvhError> {
    let mut words = Words::new(text, file);
    words.keyword("HIERARCHY")?;
    words.keyword("ROOT")?;
    let mut skeleton = SourceSkeleton {
        names: Vec::new(),
        parents: Vec::new(),
        offsets: Vec::new(),
        end_sites: Vec::new(),
    };
    let mut channels: Vec<(usize, Channel)> = Vec::new();
    let mut open: Vec<Option<usize>> = Vec::new(); // joint of each open brace; None: an end site
    let mut pending = Some(None::<usize>); // a joint to declare, with its parent
    loop {
        if let Some(parent) = pending.take() {
            let (line, joint_name) = words.next("a joint name")?;
            if skeleton.names.iter().any(|n| n == joint_name) {
                return Err(words.error(line, BvhErrorKind::DuplicateJoint(joint_name.into())));
            }
            words.keyword("{")?;
            words.keyword("OFFSET")?;
            let offset = words.offset()?;
            words.keyword("CHANNELS")?;
            let n = words.count("a channel count")?;
            let j = skeleton.names.len();
            for _ in 0..n {
                let (line, channel) = words.next("a channel name")?;
                let channel = match channel {
                    "Xposition" => Channel::Position(0),
                    "Yposition" => Channel::Position(1),
                    "Zposition" => Channel::Position(2),
                    "Xrotation" => Channel::Rotation(0),
                    "Yrotation" => Channel::Rotation(1),
                    "Zrotation" => Channel::Rotation(2),
                    other => {
                        return Err(words.error(line, BvhErrorKind::UnknownChannel(other.into())));
                    }
                };
                channels.push((j, channel));
            }
            skeleton.names.push(joint_name.to_string());
            skeleton.parents.push(parent);
            skeleton.offsets.push(offset);
            skeleton.end_sites.push(None);
            open.push(Some(j));
            continue;
        }
        let (line, word) = words.next("JOINT, End Site or }")?;
        match word {
            "JOINT" => pending = Some(open.iter().rev().find_map(|o| *o)),
            "End" => {
                words.keyword("Site")?;
                words.keyword("{")?;
                words.keyword("OFFSET")?;
                let end = words.offset()?;
                if let Some(Some(j)) = open.last() {
                    skeleton.end_sites[*j] = Some(end);
                }
                open.push(None);
            }
            "}" => {
                open.pop();
                if open.is_empty() {
                    break;
                }
            }
            other => {
                return Err(words.error(
                    line,
                    BvhErrorKind::Expected {
                        expected: "JOINT, End Site or }",
                        found: other.into(),
                    },
                ));
            }
        }
    }
    words.keyword("MOTION")?;
    words.keyword("Frames:")?;
    let declared = words.count("a frame count")?;
    let line = words.line();
    if declared == 0 {
        return Err(words.error(line, BvhErrorKind::BadMotionHeader("no frames")));
    }
    words.keyword("Frame")?;
    words.keyword("Time:")?;
    let line = words.line();
    let frame_time = words.number("a frame time")?;
    if frame_time <= 0.0 {
        return Err(words.error(
            line,
            BvhErrorKind::BadMotionHeader("the frame time is not positive"),
        ));
    }
    // one frame per line, from the line after the frame time
    let first = words.at;
    let mut frames = Vec::with_capacity(declared);
    let mut at = first;
    let n = skeleton.names.len();
    while at < words.words.len() {
        let line = words.words[at].0;
        let end = words.words[at..]
            .iter()
            .position(|w| w.0 != line)
            .map_or(words.words.len(), |k| at + k);
        let values: Vec<f32> = words.words[at..end]
            .iter()
            .map(|&(line, w)| parse_number(w).map_err(|kind| words.error(line, kind)))
            .collect::<Result<_, _>>()?;
        if values.len() != channels.len() {
            return Err(words.error(
                line,
                BvhErrorKind::FrameValues {
                    found: values.len(),
                    expected: channels.len(),
                },
            ));
        }
        if frames.len() == declared {
            return Err(words.error(line, BvhErrorKind::ExtraFrames(declared)));
        }
        let mut rotations = vec![Quat::IDENTITY; n];
        let mut root_position = skeleton.offsets[0];
        let mut root_moved = [false; 3];
        for (&(j, channel), &value) in channels.iter().zip(&values) {
            match channel {
                Channel::Rotation(axis) => {
                    let angle = value.to_radians();
                    let r = match axis {
                        0 => Quat::from_rotation_x(angle),
                        1 => Quat::from_rotation_y(angle),
                        _ => Quat::from_rotation_z(angle),
                    };
                    rotations[j] *= r;
                }
                Channel::Position(axis) if j == 0 => {
                    if !root_moved[axis] {
                        root_position[axis] = 0.0;
                        root_moved[axis] = true;
                    }
                    root_position[axis] += value;
                }
                Channel::Position(_) => {}
            }
        }
        for r in &mut rotations {
            *r = r.normalize();
        }
        frames.push(SourceFrame {
            rotations,
            root_position,
        });
        at = end;
    }
    if frames.len() < declared {
        return Err(words.error(
            words.line(),
            BvhErrorKind::Truncated {
                declared,
                found: frames.len(),
            },
        ));
    }
    Ok(SourceClip {
        name: name.to_string(),
        skeleton,
        frame_time,
        frames,
    })
}

/// `clip` on the body with `coefficients` as BVH text: the model's bones as joints (offsets from
/// the body's rest joints, so the zero pose is the rest pose), the root with positions and every
/// joint with `Zrotation Yrotation Xrotation` in degrees, one frame per key at the clip's key
/// rate; model units and axes (+Y up, facing +Z).
///
/// # Errors
/// [`SkeletonError`] for a model without a rig or a clip that does not fit it.
pub fn write_bvh(
    model: &BodyModel,
    coefficients: &[f32],
    clip: &Clip,
) -> Result<String, SkeletonError> {
    use std::fmt::Write;
    let rig = model.rig().ok_or(SkeletonError::NoRig)?;
    let rest = model.rest_skeleton(coefficients)?;
    let rest_world = rig.rest_rotations();
    let b = rig.bones.len();
    let mut text = String::from("HIERARCHY\n");
    let children = |p: usize| -> Vec<usize> {
        (0..b)
            .filter(|&c| rig.bones[c].parent == Some(p as u16))
            .collect()
    };
    fn joint(
        text: &mut String,
        bone: usize,
        depth: usize,
        rig: &crate::model::Rig,
        heads: &[Vec3],
        tails: &[Vec3],
        children: &dyn Fn(usize) -> Vec<usize>,
    ) {
        let pad = "\t".repeat(depth);
        let (keyword, offset, channels) = match rig.bones[bone].parent {
            None => (
                "ROOT",
                heads[bone],
                "6 Xposition Yposition Zposition Zrotation Yrotation Xrotation",
            ),
            Some(p) => (
                "JOINT",
                heads[bone] - heads[usize::from(p)],
                "3 Zrotation Yrotation Xrotation",
            ),
        };
        let _ = writeln!(text, "{pad}{keyword} {}", rig.bones[bone].name);
        let _ = writeln!(text, "{pad}{{");
        let _ = writeln!(text, "{pad}\tOFFSET {} {} {}", offset.x, offset.y, offset.z);
        let _ = writeln!(text, "{pad}\tCHANNELS {channels}");
        let kids = children(bone);
        if kids.is_empty() {
            let end = tails[bone] - heads[bone];
            let _ = writeln!(
                text,
                "{pad}\tEnd Site\n{pad}\t{{\n{pad}\t\tOFFSET {} {} {}\n{pad}\t}}",
                end.x, end.y, end.z
            );
        }
        for c in kids {
            joint(text, c, depth + 1, rig, heads, tails, children);
        }
        let _ = writeln!(text, "{pad}}}");
    }
    // the ground offset lifts the body as the plugin does
    let lift = Vec3::Y * rest.ground_offset;
    let heads: Vec<Vec3> = rest.heads.iter().map(|h| *h + lift).collect();
    let tails: Vec<Vec3> = rest.tails.iter().map(|t| *t + lift).collect();
    joint(&mut text, 0, 0, rig, &heads, &tails, &children);
    // the joints in the order they were written (depth first), which the values follow
    let mut order = Vec::with_capacity(b);
    let mut stack = vec![0usize];
    while let Some(k) = stack.pop() {
        order.push(k);
        stack.extend(children(k).into_iter().rev());
    }
    let keys = clip.keys();
    let _ = writeln!(
        text,
        "MOTION\nFrames: {}\nFrame Time: {}",
        keys.len(),
        clip.duration() / keys.len() as f32
    );
    let mut world = vec![glam::Affine3A::IDENTITY; b];
    for pose in keys {
        pose.check(b)?;
        rest.posed_world(rig, pose, &mut world);
        // each joint's world rotation relative to its rest, made local to its parent's
        let delta: Vec<Quat> = (0..b)
            .map(|k| {
                let (_, r, _) = world[k].to_scale_rotation_translation();
                (r * rest_world[k].inverse()).normalize()
            })
            .collect();
        let mut line = Vec::with_capacity(3 + 3 * b);
        let root = world[0].translation;
        line.extend([root.x, root.y, root.z]);
        for &k in &order {
            let local = match rig.bones[k].parent {
                None => delta[k],
                Some(p) => delta[usize::from(p)].inverse() * delta[k],
            };
            let (z, y, x) = local.to_euler(EulerRot::ZYX);
            line.extend([z.to_degrees(), y.to_degrees(), x.to_degrees()]);
        }
        let values: Vec<String> = line.iter().map(|v| format!("{v}")).collect();
        let _ = writeln!(text, "{}", values.join(" "));
    }
    Ok(text)
}

/// Why a clip could not be written as a BVH file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BvhWriteError {
    /// The model has no rig, or the clip does not fit it.
    #[error(transparent)]
    Skeleton(#[from] SkeletonError),
    /// The file could not be written (nothing was: the write is atomic).
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// [`write_bvh`] to `path`, atomically.
///
/// # Errors
/// [`BvhWriteError`]; on any error the file is as it was.
pub fn save_bvh(
    path: &Path,
    model: &BodyModel,
    coefficients: &[f32],
    clip: &Clip,
) -> Result<(), BvhWriteError> {
    let text = write_bvh(model, coefficients, clip)?;
    write_atomically(path, |w| std::io::Write::write_all(w, text.as_bytes())).map_err(|source| {
        BvhWriteError::Io {
            path: path.into(),
            source,
        }
    })
}

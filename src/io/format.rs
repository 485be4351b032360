//! The `.pcabody` file: a small chunked container with postcard-encoded chunks.
//!
//! ```text
//! magic    8 bytes   b"PCABODY\0"
//! version  u32 LE    format version (currently 1)
//! count    u32 LE    number of chunks
//! chunk    tag [u8; 4], length u64 LE, payload (postcard; f32 as 4 little-endian bytes)
//! ```
//!
//! Chunks: `MESH` (mean positions, faces as in the input with their arities, UVs with their own
//! index), `PCA ` (standard deviations, explained variance, training body count, sample vertex
//! indices, unit basis over the samples), `UPSM` (upsampling map and its build figures; only in
//! sampled models), `SEMA` (measurement landmarks, density and the feature regression; only in
//! models built with semantics; added without a version change, see below), `RIG ` (bones, skin
//! weights and the joint regressor; only in models built with a rig; added the same way), `HELP`
//! (helper points that follow the shape, e.g. MakeHuman's helper geometry, with their skin
//! weights; only in models built with helpers; added the same way), `SUMS` (the integrity
//! check, written last: per chunk before it, its tag and the CRC-32 of its payload, 8 bytes
//! each; added the same way). `MESH` and `PCA ` are required.
//!
//! **Integrity.** A reader checks every chunk `SUMS` lists against its checksum before decoding
//! anything: a changed byte, or a listed chunk that is gone (a damaged tag), is
//! [`FormatError::Checksum`] naming the chunk. Files written before `SUMS` existed have none and
//! are read as before, unchecked (structure and values are still validated); older readers skip
//! it. A chunk `SUMS` does not list (one added by another writer) is read unchecked.
//!
//! **Version rule.** New data is added as new chunks without changing the version: readers skip
//! chunks they do not know, so older readers open newer files and every file written since
//! version 1 keeps loading. The version is raised only for a change that old readers must not
//! misread, and readers keep decoding every earlier version.
//!
//! Loading validates every length against the bytes actually present before allocating and then
//! validates the whole model ([`BodyModel::from_parts`]); writing is atomic.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::core::{MeshTopology, crc32, write_atomically};
use crate::model::{
    BodyModel, BodyModelError, BodyModelParts, HelperPoints, Rig, Semantics, UpsamplingInfo,
    UpsamplingMap,
};

/// First bytes of every `.pcabody` file.
pub const MAGIC: [u8; 8] = *b"PCABODY\0";
/// The format version this crate writes.
pub const FORMAT_VERSION: u32 = 1;

const TAG_MESH: [u8; 4] = *b"MESH";
const TAG_PCA: [u8; 4] = *b"PCA ";
const TAG_UPSAMPLING: [u8; 4] = *b"UPSM";
const TAG_SEMANTICS: [u8; 4] = *b"SEMA";
const TAG_RIG: [u8; 4] = *b"RIG ";
const TAG_HELPERS: [u8; 4] = *b"HELP";
const TAG_SUMS: [u8; 4] = *b"SUMS";
/// More chunks than this is a corrupt count.
const MAX_CHUNKS: u32 = 1024;

/// Why a `.pcabody` file could not be read or written.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FormatError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file does not start with the `.pcabody` magic bytes.
    #[error("not a .pcabody file (wrong magic bytes)")]
    BadMagic,
    /// The file was written by a newer, incompatible format version.
    #[error("format version {found} is not supported (this build reads versions 1 to {supported})")]
    UnsupportedVersion {
        /// The file's version.
        found: u32,
        /// The newest version this build reads.
        supported: u32,
    },
    /// The file ends before a header, chunk header or chunk payload does.
    #[error("truncated file: {what} needs {needed} bytes but only {available} remain")]
    Truncated {
        /// What was being read.
        what: String,
        /// Bytes needed.
        needed: u64,
        /// Bytes left in the file.
        available: u64,
    },
    /// The chunk count is implausible.
    #[error("corrupt chunk count {0}")]
    ChunkCount(u32),
    /// A chunk appears twice.
    #[error("chunk {0:?} appears twice")]
    DuplicateChunk(String),
    /// A required chunk is missing.
    #[error("required chunk {0:?} is missing")]
    MissingChunk(String),
    /// A chunk's payload does not decode, or is longer than its content.
    #[error("chunk {chunk:?} is corrupt: {reason}")]
    Corrupt {
        /// The chunk tag.
        chunk: String,
        /// What is wrong with it.
        #[source]
        reason: ChunkDamage,
    },
    /// A chunk the file's `SUMS` lists is changed (its CRC-32 differs) or gone: the file is
    /// damaged.
    #[error(
        "chunk {chunk:?} is damaged: its checksum does not match the file's (or it is missing)"
    )]
    Checksum {
        /// The chunk tag.
        chunk: String,
    },
    /// Bytes follow the last chunk.
    #[error("{0} unexpected bytes after the last chunk")]
    TrailingBytes(usize),
    /// The decoded model is inconsistent (sizes, indices, values).
    #[error("invalid model: {0}")]
    Invalid(#[from] BodyModelError),
}

#[derive(Serialize, Deserialize)]
struct MeshChunk {
    mean: Vec<[f32; 3]>,
    topology: MeshTopology,
}

#[derive(Serialize, Deserialize)]
struct PcaChunk {
    std_devs: Vec<f32>,
    explained_variance: Vec<f32>,
    training_bodies: u32,
    samples: Vec<u32>,
    basis: Vec<f32>,
}

#[derive(Serialize, Deserialize)]
struct UpsamplingChunk {
    map: UpsamplingMap,
    info: UpsamplingInfo,
}

fn tag_name(tag: [u8; 4]) -> String {
    String::from_utf8_lossy(&tag).into_owned()
}

/// Encodes a model as `.pcabody` bytes.
#[must_use]
pub fn to_bytes(model: &BodyModel) -> Vec<u8> {
    let p = model.parts();
    let mut chunks: Vec<([u8; 4], Vec<u8>)> = vec![
        (
            TAG_MESH,
            encode(&MeshChunk {
                mean: p.mean.clone(),
                topology: p.topology.clone(),
            }),
        ),
        (
            TAG_PCA,
            encode(&PcaChunk {
                std_devs: p.std_devs.clone(),
                explained_variance: p.explained_variance.clone(),
                training_bodies: p.training_bodies,
                samples: p.samples.clone(),
                basis: p.basis.clone(),
            }),
        ),
    ];
    if let Some((map, info)) = &p.upsampling {
        chunks.push((
            TAG_UPSAMPLING,
            encode(&UpsamplingChunk {
                map: map.clone(),
                info: info.clone(),
            }),
        ));
    }
    if let Some(semantics) = &p.semantics {
        chunks.push((TAG_SEMANTICS, encode(semantics)));
    }
    if let Some(rig) = &p.rig {
        chunks.push((TAG_RIG, encode(rig)));
    }
    if let Some(helpers) = &p.helpers {
        chunks.push((TAG_HELPERS, encode(helpers)));
    }
    let sums: Vec<u8> = chunks
        .iter()
        .flat_map(|(tag, payload)| tag.iter().copied().chain(crc32(payload).to_le_bytes()))
        .collect();
    chunks.push((TAG_SUMS, sums));
    write_container(FORMAT_VERSION, &chunks)
}

fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    postcard::to_stdvec(value).expect("postcard encodes plain data into a Vec without failing")
}

/// Lays out a container from raw chunks (also used by tests to write other versions).
fn write_container(version: u32, chunks: &[([u8; 4], Vec<u8>)]) -> Vec<u8> {
    let mut out = Vec::with_capacity(16 + chunks.iter().map(|c| 12 + c.1.len()).sum::<usize>());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(chunks.len() as u32).to_le_bytes());
    for (tag, payload) in chunks {
        out.extend_from_slice(tag);
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(payload);
    }
    out
}

/// A cursor that checks every read against what is left.
struct Input<'a> {
    bytes: &'a [u8],
}

impl<'a> Input<'a> {
    fn take(&mut self, len: u64, what: impl FnOnce() -> String) -> Result<&'a [u8], FormatError> {
        let available = self.bytes.len() as u64;
        if len > available {
            return Err(FormatError::Truncated {
                what: what(),
                needed: len,
                available,
            });
        }
        let (head, tail) = self.bytes.split_at(len as usize);
        self.bytes = tail;
        Ok(head)
    }

    fn u32(&mut self, what: &str) -> Result<u32, FormatError> {
        let b = self.take(4, || what.to_string())?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
}

/// Decodes and validates a model from `.pcabody` bytes. Never panics on any input; allocations
/// are bounded by the input's size.
pub fn from_bytes(bytes: &[u8]) -> Result<BodyModel, FormatError> {
    let mut input = Input { bytes };
    if input.bytes.len() < MAGIC.len() || input.bytes[..MAGIC.len()] != MAGIC {
        return Err(FormatError::BadMagic);
    }
    input.take(MAGIC.len() as u64, String::new)?;
    let version = input.u32("the format version")?;
    if version == 0 || version > FORMAT_VERSION {
        return Err(FormatError::UnsupportedVersion {
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let count = input.u32("the chunk count")?;
    if count > MAX_CHUNKS {
        return Err(FormatError::ChunkCount(count));
    }
    // the chunks' places first, then their checksums, then their contents
    let mut chunks: Vec<([u8; 4], &[u8])> = Vec::with_capacity(count as usize);
    for index in 0..count {
        let header = input.take(12, || format!("the header of chunk {index}"))?;
        let tag = [header[0], header[1], header[2], header[3]];
        let len = header[4..12]
            .iter()
            .rev()
            .fold(0u64, |len, &b| (len << 8) | u64::from(b)); // little-endian
        let payload = input.take(len, || format!("chunk {:?}", tag_name(tag)))?;
        chunks.push((tag, payload));
    }
    if !input.bytes.is_empty() {
        return Err(FormatError::TrailingBytes(input.bytes.len()));
    }
    check_sums(&chunks)?;
    let (mut mesh, mut pca, mut upsampling, mut semantics, mut rig, mut helpers) =
        (None, None, None, None, None, None);
    for (tag, payload) in chunks {
        match tag {
            TAG_MESH => set_once(&mut mesh, decode::<MeshChunk>(tag, payload)?, tag)?,
            TAG_PCA => set_once(&mut pca, decode::<PcaChunk>(tag, payload)?, tag)?,
            TAG_UPSAMPLING => set_once(
                &mut upsampling,
                decode::<UpsamplingChunk>(tag, payload)?,
                tag,
            )?,
            TAG_SEMANTICS => set_once(&mut semantics, decode::<Semantics>(tag, payload)?, tag)?,
            TAG_RIG => set_once(&mut rig, decode::<Rig>(tag, payload)?, tag)?,
            TAG_HELPERS => set_once(&mut helpers, decode::<HelperPoints>(tag, payload)?, tag)?,
            // SUMS, checked above, and chunks added by a later version: skipped (see the
            // version rule)
            _ => {}
        }
    }
    let mesh = mesh.ok_or_else(|| FormatError::MissingChunk(tag_name(TAG_MESH)))?;
    let pca = pca.ok_or_else(|| FormatError::MissingChunk(tag_name(TAG_PCA)))?;
    let parts = BodyModelParts {
        mean: mesh.mean,
        topology: mesh.topology,
        std_devs: pca.std_devs,
        explained_variance: pca.explained_variance,
        training_bodies: pca.training_bodies,
        samples: pca.samples,
        basis: pca.basis,
        upsampling: upsampling.map(|u| (u.map, u.info)),
        semantics,
        rig,
        helpers,
    };
    Ok(BodyModel::from_parts(parts)?)
}

/// Checks every chunk the `SUMS` chunk lists (if the file has one; a second one is damage)
/// against its CRC-32, matching each entry to the first chunk of its tag not matched yet.
fn check_sums(chunks: &[([u8; 4], &[u8])]) -> Result<(), FormatError> {
    let mut sums = chunks.iter().filter(|(tag, _)| *tag == TAG_SUMS);
    let Some((_, sums_payload)) = sums.next() else {
        return Ok(()); // a file from before the checksums: read unchecked
    };
    if sums.next().is_some() {
        return Err(FormatError::DuplicateChunk(tag_name(TAG_SUMS)));
    }
    if !sums_payload.len().is_multiple_of(8) {
        return Err(FormatError::Corrupt {
            chunk: tag_name(TAG_SUMS),
            reason: ChunkDamage::TrailingBytes(sums_payload.len() % 8),
        });
    }
    let mut matched = vec![false; chunks.len()];
    for entry in sums_payload.chunks_exact(8) {
        let tag = [entry[0], entry[1], entry[2], entry[3]];
        let sum = u32::from_le_bytes([entry[4], entry[5], entry[6], entry[7]]);
        let found = chunks
            .iter()
            .enumerate()
            .position(|(i, (t, _))| *t == tag && tag != TAG_SUMS && !matched[i]);
        match found {
            Some(i) if crc32(chunks[i].1) == sum => matched[i] = true,
            _ => {
                return Err(FormatError::Checksum {
                    chunk: tag_name(tag),
                });
            }
        }
    }
    Ok(())
}

fn set_once<T>(slot: &mut Option<T>, value: T, tag: [u8; 4]) -> Result<(), FormatError> {
    if slot.is_some() {
        return Err(FormatError::DuplicateChunk(tag_name(tag)));
    }
    *slot = Some(value);
    Ok(())
}

fn decode<'a, T: Deserialize<'a>>(tag: [u8; 4], payload: &'a [u8]) -> Result<T, FormatError> {
    let corrupt = |reason: ChunkDamage| FormatError::Corrupt {
        chunk: tag_name(tag),
        reason,
    };
    let (value, rest) =
        postcard::take_from_bytes(payload).map_err(|e| corrupt(ChunkDamage::Undecodable(e)))?;
    if !rest.is_empty() {
        return Err(corrupt(ChunkDamage::TrailingBytes(rest.len())));
    }
    Ok(value)
}

/// What is wrong with a chunk's payload, in a [`FormatError::Corrupt`].
#[derive(Debug, Error)]
pub enum ChunkDamage {
    /// The payload does not decode as the chunk's content.
    #[error("{0}")]
    Undecodable(#[from] postcard::Error),
    /// Bytes are left after the chunk's content.
    #[error("{0} bytes left after its content")]
    TrailingBytes(usize),
}

/// Reads a `.pcabody` file.
pub fn read_model(path: &Path) -> Result<BodyModel, FormatError> {
    let bytes = std::fs::read(path).map_err(|source| FormatError::Io {
        path: path.into(),
        source,
    })?;
    from_bytes(&bytes)
}

/// Writes a `.pcabody` file atomically (temporary file + rename): a failure leaves any existing
/// file as it was.
pub fn write_model(path: &Path, model: &BodyModel) -> Result<(), FormatError> {
    let bytes = to_bytes(model);
    write_atomically(path, |w| w.write_all(&bytes)).map_err(|source| FormatError::Io {
        path: path.into(),
        source,
    })
}

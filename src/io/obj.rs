//! Reading registered OBJ sets with tobj and writing OBJ files.
//!
//! tobj (`single_index: false`) keeps one position per model vertex but numbers vertices in the
//! order the faces first use them; [`read_obj`] puts them back in the file's own order, so vertex
//! `i` of the model is the `i`-th `v` line of the file (the shared data and marker files rely on it).

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use thiserror::Error;

use crate::core::{MeshTopology, TopologyError, parallel_map, write_atomically};
use crate::model::RegisteredSet;

/// One mesh read from an OBJ file.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjMesh {
    /// Vertex positions in file order, `[vertices]`, in the file's units.
    pub positions: Vec<[f32; 3]>,
    /// Faces and UVs.
    pub topology: MeshTopology,
}

/// Why an OBJ file or a registered set could not be read.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ObjError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// tobj rejected the file.
    #[error("{path}: not a valid OBJ file: {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// Why.
        source: tobj::LoadError,
    },
    /// The file holds no faces.
    #[error("{path}: no faces")]
    NoGeometry {
        /// The file.
        path: PathBuf,
    },
    /// The file holds several objects or groups; a registered mesh is one object.
    #[error("{path}: {count} objects/groups, a registered mesh must be a single object")]
    MultipleObjects {
        /// The file.
        path: PathBuf,
        /// Objects and groups in the file.
        count: usize,
    },
    /// A line of a points file is malformed.
    #[error("{path}:{line}: {reason}")]
    BadLine {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A coordinate is NaN or infinite.
    #[error("{path}: vertex {vertex} has a non-finite coordinate")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The vertex index.
        vertex: usize,
    },
    /// The faces are inconsistent.
    #[error("{path}: {source}")]
    Topology {
        /// The file.
        path: PathBuf,
        /// Why.
        source: TopologyError,
    },
    /// No input files were given or a folder holds no `.obj` file.
    #[error("no OBJ files in the input{}", if .0.is_empty() { String::new() } else { format!(" ({})", .0) })]
    NoInputs(String),
    /// A mesh has a different vertex count than the first of the set.
    #[error("{path}: {found} vertices, but {reference} has {expected}")]
    VertexCountMismatch {
        /// The file.
        path: PathBuf,
        /// The first file of the set, whose topology every other file must match.
        reference: PathBuf,
        /// The reference file's value.
        expected: usize,
        /// This file's value.
        found: usize,
    },
    /// A mesh has a different face count than the first of the set.
    #[error("{path}: {found} faces, but {reference} has {expected}")]
    FaceCountMismatch {
        /// The file.
        path: PathBuf,
        /// The first file of the set, whose topology every other file must match.
        reference: PathBuf,
        /// The reference file's value.
        expected: usize,
        /// This file's value.
        found: usize,
    },
    /// A face differs from the same face of the first mesh of the set.
    #[error("{path}: face {face} is {found:?}, but in {reference} it is {expected:?}")]
    FaceMismatch {
        /// The file.
        path: PathBuf,
        /// The first file of the set, whose topology every other file must match.
        reference: PathBuf,
        /// The face index.
        face: usize,
        /// The reference file's value.
        expected: Vec<u32>,
        /// This file's value.
        found: Vec<u32>,
    },
}

/// Reads the `v` lines of an OBJ file that may have no faces (e.g. the per-body helper files of
/// the shared data), in file order; other lines are skipped.
pub fn read_obj_points(path: &Path) -> Result<Vec<[f32; 3]>, ObjError> {
    let text = std::fs::read_to_string(path).map_err(|source| ObjError::Io {
        path: path.into(),
        source,
    })?;
    let mut points = Vec::new();
    for (at, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if words.next() != Some("v") {
            continue;
        }
        let coordinates: Vec<&str> = words.collect();
        let bad = |reason: String| ObjError::BadLine {
            path: path.into(),
            line: at + 1,
            reason,
        };
        if !(3..=4).contains(&coordinates.len()) {
            return Err(bad(format!("a `v` line has {} values", coordinates.len())));
        }
        let mut p = [0.0f32; 3];
        for (slot, word) in p.iter_mut().zip(&coordinates) {
            *slot = word
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad(format!("{word:?} is not a finite number")))?;
        }
        points.push(p);
    }
    Ok(points)
}

/// Reads one OBJ file, keeping the file's vertex order.
pub fn read_obj(path: &Path) -> Result<ObjMesh, ObjError> {
    let bytes = std::fs::read(path).map_err(|source| ObjError::Io {
        path: path.into(),
        source,
    })?;
    read_obj_bytes(&bytes, path)
}

/// Reads an OBJ file already in memory; `path` only names it in errors.
pub fn read_obj_bytes(bytes: &[u8], path: &Path) -> Result<ObjMesh, ObjError> {
    let options = tobj::LoadOptions {
        single_index: false,
        triangulate: false,
        ignore_points: true,
        ignore_lines: true,
    };
    // tobj reads lines as UTF-8: a stray byte (in a comment, a name) would fail the whole file
    // with no line, so invalid bytes become U+FFFD first (numbers are ASCII either way)
    let text = String::from_utf8_lossy(bytes);
    let (models, _materials) = tobj::load_obj_buf(&mut text.as_bytes(), &options, |_| {
        Err(tobj::LoadError::GenericFailure)
    })
    .map_err(|source| ObjError::Parse {
        path: path.into(),
        source,
    })?;
    let mut models: Vec<tobj::Model> = models
        .into_iter()
        .filter(|m| !m.mesh.indices.is_empty())
        .collect();
    match models.len() {
        0 => return Err(ObjError::NoGeometry { path: path.into() }),
        1 => {}
        count => {
            return Err(ObjError::MultipleObjects {
                path: path.into(),
                count,
            });
        }
    }
    let mesh = models.pop().map(|m| m.mesh).unwrap_or_default();
    let tobj_count = mesh.positions.len() / 3;
    // tobj's vertex j is the file's vertex first_use[j]; renumber by ascending file index.
    let first_use =
        first_use_order(text.as_bytes(), mesh.indices.len()).ok_or_else(|| ObjError::Parse {
            path: path.into(),
            source: tobj::LoadError::FaceParseError,
        })?;
    if first_use.len() != tobj_count {
        return Err(ObjError::Parse {
            path: path.into(),
            source: tobj::LoadError::FaceVertexOutOfBounds,
        });
    }
    let mut by_file_index: Vec<(usize, usize)> = first_use
        .iter()
        .copied()
        .enumerate()
        .map(|(j, f)| (f, j))
        .collect();
    by_file_index.sort_unstable();
    let mut new_index = vec![0u32; tobj_count];
    let mut positions = Vec::with_capacity(tobj_count);
    for (new, &(_, j)) in by_file_index.iter().enumerate() {
        new_index[j] = new as u32;
        let p = [
            mesh.positions[3 * j],
            mesh.positions[3 * j + 1],
            mesh.positions[3 * j + 2],
        ];
        if !p.iter().all(|c| c.is_finite()) {
            return Err(ObjError::NonFinite {
                path: path.into(),
                vertex: new,
            });
        }
        positions.push(p);
    }
    let face_arities = if mesh.face_arities.is_empty() {
        vec![3; mesh.indices.len() / 3]
    } else {
        mesh.face_arities
    };
    let topology = MeshTopology {
        face_arities,
        indices: mesh
            .indices
            .iter()
            .map(|&j| new_index[j as usize])
            .collect(),
        uvs: mesh
            .texcoords
            .chunks_exact(2)
            .map(|t| [t[0], t[1]])
            .collect(),
        uv_indices: if mesh.texcoords.is_empty() {
            Vec::new()
        } else {
            mesh.texcoord_indices
        },
    };
    topology
        .validate(positions.len())
        .map_err(|source| ObjError::Topology {
            path: path.into(),
            source,
        })?;
    Ok(ObjMesh {
        positions,
        topology,
    })
}

/// File vertex index (0-based) of each distinct vertex in the order the `f` lines first use it,
/// which is the order tobj numbers them in. `None` when a face index does not parse or is out of
/// range (tobj would have rejected the file already).
fn first_use_order(bytes: &[u8], corner_hint: usize) -> Option<Vec<usize>> {
    let mut vertex_lines = 0usize;
    let mut seen: Vec<bool> = Vec::new();
    let mut order = Vec::with_capacity(corner_hint / 3);
    for line in bytes.split(|&b| b == b'\n') {
        let line = std::str::from_utf8(line).ok()?.trim_start();
        if line.starts_with("v ") || line.starts_with("v\t") {
            vertex_lines += 1;
        } else if line.starts_with("f ") || line.starts_with("f\t") {
            for token in line[1..].split_whitespace() {
                let v: i64 = token.split('/').next()?.parse().ok()?;
                let index = if v > 0 {
                    v - 1
                } else {
                    vertex_lines as i64 + v
                };
                let index = usize::try_from(index).ok().filter(|&i| i < vertex_lines)?;
                if seen.len() <= index {
                    seen.resize(index + 1, false);
                }
                if !seen[index] {
                    seen[index] = true;
                    order.push(index);
                }
            }
        }
    }
    Some(order)
}

/// Expands inputs (files and folders) to a sorted list of OBJ files, optionally only the first
/// `limit`. A folder contributes its `*.obj` files (not recursive); a file reached twice (a
/// symbolic link beside its target, a folder given twice) is listed once.
pub fn collect_obj_paths(
    inputs: &[PathBuf],
    limit: Option<usize>,
) -> Result<Vec<PathBuf>, ObjError> {
    let mut paths = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let entries = std::fs::read_dir(input).map_err(|source| ObjError::Io {
                path: input.clone(),
                source,
            })?;
            for entry in entries {
                let entry = entry.map_err(|source| ObjError::Io {
                    path: input.clone(),
                    source,
                })?;
                let path = entry.path();
                if path.is_file()
                    && path
                        .extension()
                        .is_some_and(|e| e.eq_ignore_ascii_case("obj"))
                {
                    paths.push(path);
                }
            }
        } else {
            paths.push(input.clone());
        }
    }
    paths.sort();
    // a file reached twice (a symbolic link beside its target, a folder given twice) counts once
    let mut seen = std::collections::HashSet::new();
    paths.retain(|p| seen.insert(p.canonicalize().unwrap_or_else(|_| p.clone())));
    if let Some(limit) = limit {
        paths.truncate(limit);
    }
    if paths.is_empty() {
        let names: Vec<String> = inputs.iter().map(|p| p.display().to_string()).collect();
        return Err(ObjError::NoInputs(names.join(", ")));
    }
    Ok(paths)
}

/// Reads a registered set: every file of `inputs` (see [`collect_obj_paths`]), on all cores,
/// checking that each has the vertex count and faces of the first. `progress(done, total)` is
/// called from the reading threads after each file.
///
/// # Panics
/// If `progress` panics on a reading thread (the panic is passed on).
pub fn read_registered_set(
    inputs: &[PathBuf],
    limit: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<RegisteredSet, ObjError> {
    let paths = collect_obj_paths(inputs, limit)?;
    let total = paths.len();
    // the first file through the full reader; its lines are the template of the others
    let reference = &paths[0];
    let first_bytes = std::fs::read(reference).map_err(|source| ObjError::Io {
        path: reference.clone(),
        source,
    })?;
    let first = read_obj_bytes(&first_bytes, reference)?;
    let template = SetTemplate::new(&first_bytes, first.positions.len());
    progress(1, total);
    let done = AtomicUsize::new(1);
    let results = parallel_map(&paths[1..], |_, path| {
        let body = read_registered_body(path, reference, &first, &template);
        progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
        body
    });
    let mut bodies = Vec::with_capacity(total);
    bodies.push(first.positions.clone());
    for body in results {
        bodies.push(body?);
    }
    Ok(RegisteredSet {
        paths,
        topology: first.topology,
        bodies,
    })
}

/// The data lines of a set's first file that are not vertex positions (faces, UVs, names):
/// another file whose other data lines are these, byte for byte, has the same topology, and only
/// its vertex lines need parsing (comments may differ).
struct SetTemplate<'a> {
    lines: Vec<&'a [u8]>,
    vertices: usize,
}

impl<'a> SetTemplate<'a> {
    fn new(bytes: &'a [u8], vertices: usize) -> Self {
        Self {
            lines: obj_lines(bytes)
                .filter(|line| !is_vertex_line(line))
                .collect(),
            vertices,
        }
    }

    /// The vertex positions of `bytes` when every other line is the template's and each vertex
    /// line holds three finite numbers; `None` otherwise (then the full reader decides).
    fn positions(&self, bytes: &[u8]) -> Option<Vec<[f32; 3]>> {
        let mut positions = Vec::with_capacity(self.vertices);
        let mut others = self.lines.iter();
        for line in obj_lines(bytes) {
            if is_vertex_line(line) {
                let mut numbers = std::str::from_utf8(&line[2..])
                    .ok()?
                    .split_ascii_whitespace();
                let mut p = [0.0f32; 3];
                for c in &mut p {
                    *c = numbers.next()?.parse().ok()?;
                }
                if numbers.next().is_some() || !p.iter().all(|c| c.is_finite()) {
                    return None;
                }
                positions.push(p);
            } else if others.next() != Some(&line) {
                return None;
            }
        }
        (others.next().is_none() && positions.len() == self.vertices).then_some(positions)
    }
}

/// The lines of an OBJ file that carry data, without their line ends (`\n` or `\r\n`):
/// comments and blank lines left out.
fn obj_lines(bytes: &[u8]) -> impl Iterator<Item = &[u8]> {
    bytes
        .split(|&b| b == b'\n')
        .map(|line| line.strip_suffix(b"\r").unwrap_or(line))
        .filter(|line| !(line.is_empty() || line.starts_with(b"#")))
}

/// A vertex position line (`v x y z`), as the set fast path reads them.
fn is_vertex_line(line: &[u8]) -> bool {
    line.starts_with(b"v ") || line.starts_with(b"v\t")
}

/// One more body of a registered set: the fast path when its lines match the first file's
/// template, else the full reader and the topology check against the first mesh.
fn read_registered_body(
    path: &Path,
    reference: &Path,
    first: &ObjMesh,
    template: &SetTemplate<'_>,
) -> Result<Vec<[f32; 3]>, ObjError> {
    let bytes = std::fs::read(path).map_err(|source| ObjError::Io {
        path: path.into(),
        source,
    })?;
    if let Some(positions) = template.positions(&bytes) {
        return Ok(positions);
    }
    let mesh = read_obj_bytes(&bytes, path)?;
    check_same_topology(
        reference,
        first.positions.len(),
        &first.topology,
        path,
        &mesh,
    )?;
    Ok(mesh.positions)
}

/// The first difference between `mesh` and the set's reference mesh, as an error.
fn check_same_topology(
    reference: &Path,
    vertex_count: usize,
    topology: &MeshTopology,
    path: &Path,
    mesh: &ObjMesh,
) -> Result<(), ObjError> {
    let (reference, path) = (reference.to_path_buf(), path.to_path_buf());
    if mesh.positions.len() != vertex_count {
        return Err(ObjError::VertexCountMismatch {
            path,
            reference,
            expected: vertex_count,
            found: mesh.positions.len(),
        });
    }
    if mesh.topology.face_count() != topology.face_count() {
        return Err(ObjError::FaceCountMismatch {
            path,
            reference,
            expected: topology.face_count(),
            found: mesh.topology.face_count(),
        });
    }
    for (face, ((a_first, a_arity), (b_first, b_arity))) in
        topology.faces().zip(mesh.topology.faces()).enumerate()
    {
        let expected = &topology.indices[a_first..a_first + a_arity];
        let found = &mesh.topology.indices[b_first..b_first + b_arity];
        if expected != found {
            return Err(ObjError::FaceMismatch {
                path,
                reference,
                face,
                expected: expected.iter().map(|i| i + 1).collect(),
                found: found.iter().map(|i| i + 1).collect(),
            });
        }
    }
    Ok(())
}

/// Writes `positions` with `topology`'s faces and UVs as an OBJ file (atomically), with an
/// optional comment header.
pub fn write_obj(
    path: &Path,
    positions: &[[f32; 3]],
    topology: &MeshTopology,
    comment: &str,
) -> Result<(), ObjError> {
    write_atomically(path, |w| write_obj_to(w, positions, topology, comment)).map_err(|source| {
        ObjError::Io {
            path: path.into(),
            source,
        }
    })
}

/// Writes an OBJ document to any writer. Positions with 6 decimals (µm in metres).
pub fn write_obj_to(
    w: &mut dyn Write,
    positions: &[[f32; 3]],
    topology: &MeshTopology,
    comment: &str,
) -> io::Result<()> {
    let mut text = String::with_capacity(positions.len() * 40 + topology.indices.len() * 14);
    for line in comment.lines() {
        let _ = writeln!(text, "# {line}");
    }
    for p in positions {
        let _ = writeln!(text, "v {:.6} {:.6} {:.6}", p[0], p[1], p[2]);
    }
    for uv in &topology.uvs {
        let _ = writeln!(text, "vt {:.6} {:.6}", uv[0], uv[1]);
    }
    for (first, arity) in topology.faces() {
        text.push('f');
        for corner in first..first + arity {
            let v = topology.indices[corner] + 1;
            match topology.uv_indices.get(corner) {
                Some(t) => {
                    let _ = write!(text, " {v}/{}", t + 1);
                }
                None => {
                    let _ = write!(text, " {v}");
                }
            }
        }
        text.push('\n');
    }
    w.write_all(text.as_bytes())
}

//! MakeHuman's item files: `.mhclo` / `.proxy` (the references, read as MakeHuman reads them),
//! `.mhmat` (the material), and the item's `.obj` (its faces and UVs), into a
//! [`Proxy`]; and writing a `.mhclo`.
//!
//! A line whose first word is a known key is a header statement wherever it stands (some files
//! put `material` or `tag` after `verts 0`); other lines are data of the section opened last
//! (`verts`, `delete_verts`, the obsolete `weights`). Errors name the file and the line.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::core::write_atomically;
use crate::proxy::{
    DECIMETRE, DEFAULT_Z_DEPTH, Proxy, ProxyError, ProxyMaterial, ProxyParts, ProxyRef, ScaleRef,
};

use super::obj::{ObjError, read_obj_bytes};

/// The most base vertices one `a - b` range of `delete_verts` may name.
const MAX_RANGE: u32 = 1 << 20;

/// Why an item file could not be read or written.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ProxyFileError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A line is malformed.
    #[error("{path}:{line}: {reason}")]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The `.mhclo` names no `obj_file`.
    #[error("{0}: no obj_file line (the item's mesh)")]
    NoObjFile(PathBuf),
    /// The item's mesh could not be read.
    #[error(transparent)]
    Obj(#[from] ObjError),
    /// The file's content is not a valid item (a count mismatch, bad faces, …).
    #[error("{path}: {source}")]
    Invalid {
        /// The `.mhclo` file.
        path: PathBuf,
        /// Why.
        source: ProxyError,
    },
}

/// A `.mhclo` / `.proxy` file's statements, before its mesh and material are read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MhcloFile {
    /// `name` (the file stem when absent).
    pub name: String,
    /// `uuid`.
    pub uuid: Option<String>,
    /// `tag` lines.
    pub tags: Vec<String>,
    /// `obj_file`, relative to the `.mhclo`.
    pub obj_file: Option<String>,
    /// `material`, relative to the `.mhclo`.
    pub material: Option<String>,
    /// `vertexboneweights_file` (MakeHuman's default-rig weights; not used by this crate).
    pub vertex_bone_weights_file: Option<String>,
    /// `x_scale`, `y_scale`, `z_scale`.
    pub scale: [Option<ScaleRef>; 3],
    /// `z_depth` ([`DEFAULT_Z_DEPTH`] when absent).
    pub z_depth: i32,
    /// `delete_verts`, ranges expanded, in file order.
    pub delete_verts: Vec<u32>,
    /// The `verts` data lines, `[v]`.
    pub refs: Vec<ProxyRef>,
}

#[derive(Clone, Copy, PartialEq)]
enum Section {
    None,
    Verts,
    Delete,
    Weights,
}

/// Header keys MakeHuman knows that change nothing this crate evaluates.
const IGNORED_KEYS: &[&str] = &[
    "basemesh",
    "description",
    "version",
    "max_pole",
    "author",
    "license",
    "homepage",
];

/// Parses a `.mhclo` / `.proxy` file's text; `path` names it in errors (and gives the default name).
pub fn parse_mhclo(text: &str, path: &Path) -> Result<MhcloFile, ProxyFileError> {
    let mut file = MhcloFile {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        z_depth: DEFAULT_Z_DEPTH,
        ..MhcloFile::default()
    };
    let mut section = Section::None;
    for (at, raw) in text.lines().enumerate() {
        let line = at + 1;
        let bad = |reason: String| ProxyFileError::Line {
            path: path.into(),
            line,
            reason,
        };
        let words: Vec<&str> = raw.split_whitespace().collect();
        let Some(&key) = words.first() else { continue };
        if key.starts_with('#') {
            continue;
        }
        let rest = &words[1..];
        let text_value = || {
            let value = raw.trim_start()[key.len()..].trim();
            if value.is_empty() {
                Err(bad(format!("`{key}` needs a value")))
            } else {
                Ok(value.to_string())
            }
        };
        if key.starts_with(|c: char| c.is_ascii_alphabetic()) {
            match key {
                "name" => file.name = text_value()?,
                "uuid" => file.uuid = Some(text_value()?),
                "tag" => file.tags.push(text_value()?),
                "obj_file" => file.obj_file = Some(text_value()?),
                "material" => file.material = Some(text_value()?),
                "vertexboneweights_file" => file.vertex_bone_weights_file = Some(text_value()?),
                "z_depth" => file.z_depth = number(rest, 0, key).map_err(bad)?,
                "x_scale" | "y_scale" | "z_scale" => {
                    if rest.len() != 3 {
                        return Err(bad(format!(
                            "`{key}` takes two vertices and a distance, got {} values",
                            rest.len()
                        )));
                    }
                    let axis = usize::from(key.as_bytes()[0] - b'x');
                    let reference: f32 = number(rest, 2, key).map_err(bad)?;
                    if !(reference.is_finite() && reference > 0.0) {
                        return Err(bad(format!(
                            "`{key}`'s distance {reference} is not a positive number"
                        )));
                    }
                    file.scale[axis] = Some(ScaleRef {
                        a: number(rest, 0, key).map_err(bad)?,
                        b: number(rest, 1, key).map_err(bad)?,
                        reference,
                    });
                }
                "verts" => section = Section::Verts,
                "delete_verts" => section = Section::Delete,
                "weights" => section = Section::Weights,
                k if k.contains("shear") || k == "special_pose" || k == "uvLayer" => {
                    return Err(bad(format!(
                        "`{k}` is not supported (shears, special poses and extra UV layers)"
                    )));
                }
                k if IGNORED_KEYS.contains(&k) => {}
                k => return Err(bad(format!("unknown statement `{k}`"))),
            }
            continue;
        }
        match section {
            Section::None => {
                return Err(bad(
                    "a data line before any `verts` or `delete_verts` section".into(),
                ));
            }
            Section::Weights => {}
            Section::Verts => file.refs.push(reference_line(&words).map_err(bad)?),
            Section::Delete => delete_line(&words, &mut file.delete_verts).map_err(bad)?,
        }
    }
    Ok(file)
}

/// The `index`-th value of `words`, named by `key` in the error.
fn number<T: std::str::FromStr>(words: &[&str], index: usize, key: &str) -> Result<T, String> {
    let word = words
        .get(index)
        .ok_or_else(|| format!("`{key}` needs at least {} values", index + 1))?;
    word.parse()
        .map_err(|_| format!("`{key}`: {word:?} is not a valid number here"))
}

/// One `verts` data line: `i`, `i j k wi wj wk`, or `i j k wi wj wk dx dy dz`.
fn reference_line(words: &[&str]) -> Result<ProxyRef, String> {
    let index = |k: usize| -> Result<u32, String> {
        words[k]
            .parse()
            .map_err(|_| format!("{:?} is not a vertex index", words[k]))
    };
    let real = |k: usize| -> Result<f32, String> {
        let x: f32 = words[k]
            .parse()
            .map_err(|_| format!("{:?} is not a number", words[k]))?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("{:?} is not a finite number", words[k]))
        }
    };
    match words.len() {
        1 => Ok(ProxyRef::copy_of(index(0)?)),
        6 | 9 => Ok(ProxyRef {
            vertices: [index(0)?, index(1)?, index(2)?],
            weights: [real(3)?, real(4)?, real(5)?],
            offset: if words.len() == 9 {
                [real(6)?, real(7)?, real(8)?]
            } else {
                [0.0; 3]
            },
        }),
        n => Err(format!(
            "a vertex line has 1, 6 or 9 values (index; three indices and weights; and offsets), got {n}"
        )),
    }
}

/// One `delete_verts` data line: indices and `a - b` ranges.
fn delete_line(words: &[&str], out: &mut Vec<u32>) -> Result<(), String> {
    let index = |w: &str| -> Result<u32, String> {
        w.parse()
            .map_err(|_| format!("{w:?} is not a vertex index"))
    };
    let mut k = 0;
    while k < words.len() {
        let a = index(words[k])?;
        if words.get(k + 1) == Some(&"-") {
            let b = index(words.get(k + 2).ok_or("a range `a -` without its end")?)?;
            if b < a || b - a >= MAX_RANGE {
                return Err(format!(
                    "the range {a} - {b} is reversed or longer than {MAX_RANGE}"
                ));
            }
            out.extend(a..=b);
            k += 3;
        } else {
            out.push(a);
            k += 1;
        }
    }
    Ok(())
}

/// Parses a `.mhmat` file's text; texture paths are returned relative to the material file.
/// Unknown keys (shader settings) are skipped.
pub fn parse_mhmat(text: &str, path: &Path) -> Result<ProxyMaterial, ProxyFileError> {
    let mut material = ProxyMaterial::default();
    for (at, raw) in text.lines().enumerate() {
        let bad = |reason: String| ProxyFileError::Line {
            path: path.into(),
            line: at + 1,
            reason,
        };
        let words: Vec<&str> = raw.split_whitespace().collect();
        let Some((&key, rest)) = words.split_first() else {
            continue;
        };
        let colour = || -> Result<[f32; 3], ProxyFileError> {
            let mut c = [0.0f32; 3];
            for (k, slot) in c.iter_mut().enumerate() {
                *slot = number(rest, k, key).map_err(bad)?;
                if !slot.is_finite() {
                    return Err(bad(format!("`{key}` is not finite")));
                }
            }
            Ok(c)
        };
        let flag = || match rest.first().map(|w| w.to_ascii_lowercase()) {
            Some(w) if w == "true" => Ok(true),
            Some(w) if w == "false" => Ok(false),
            _ => Err(bad(format!("`{key}` takes True or False"))),
        };
        let unit = || -> Result<f32, ProxyFileError> {
            let x: f32 = number(rest, 0, key).map_err(bad)?;
            if x.is_finite() {
                Ok(x.clamp(0.0, 1.0))
            } else {
                Err(bad(format!("`{key}` is not finite")))
            }
        };
        let text = || rest.join(" ");
        match key {
            "name" => material.name = Some(text()),
            "diffuseColor" => material.diffuse_color = colour()?,
            "specularColor" => material.specular_color = colour()?,
            "shininess" => material.shininess = unit()?,
            "opacity" => material.opacity = unit()?,
            "transparent" => material.transparent = flag()?,
            "backfaceCull" => material.backface_cull = flag()?,
            "diffuseTexture" => material.diffuse_texture = Some(text()),
            "normalmapTexture" => material.normal_texture = Some(text()),
            _ => {}
        }
    }
    Ok(material)
}

/// Makes the [`Proxy`] of a parsed `.mhclo` at `path`, its mesh's bytes (`obj_path` names them
/// in errors) and its material (texture paths relative to the `.mhclo`'s folder).
pub fn proxy_from_parts(
    file: MhcloFile,
    path: &Path,
    obj_bytes: &[u8],
    obj_path: &Path,
    material: Option<ProxyMaterial>,
) -> Result<Proxy, ProxyFileError> {
    let mesh = read_obj_bytes(obj_bytes, obj_path)?;
    let invalid = |source| ProxyFileError::Invalid {
        path: path.into(),
        source,
    };
    if mesh.positions.len() != file.refs.len() {
        return Err(invalid(ProxyError::CountMismatch {
            references: file.refs.len(),
            mesh: mesh.positions.len(),
        }));
    }
    Proxy::new(ProxyParts {
        name: file.name,
        uuid: file.uuid,
        tags: file.tags,
        refs: file.refs,
        scale: file.scale,
        offset_unit: DECIMETRE,
        delete_verts: file.delete_verts,
        z_depth: file.z_depth,
        topology: mesh.topology,
        material,
    })
    .map_err(invalid)
}

/// The path of `relative` (as written in a file at `file`), relative to the file's folder.
#[must_use]
pub fn beside(file: &Path, relative: &str) -> PathBuf {
    file.parent().unwrap_or(Path::new("")).join(relative)
}

/// Reads an item: its `.mhclo` (or `.proxy`), the `obj_file` it names, and its `material`.
pub fn read_proxy(path: &Path) -> Result<Proxy, ProxyFileError> {
    let read = |path: &Path| {
        std::fs::read(path).map_err(|source| ProxyFileError::Io {
            path: path.into(),
            source,
        })
    };
    let text = String::from_utf8_lossy(&read(path)?).into_owned();
    let file = parse_mhclo(&text, path)?;
    let obj = file
        .obj_file
        .clone()
        .ok_or_else(|| ProxyFileError::NoObjFile(path.into()))?;
    let obj_path = beside(path, &obj);
    let obj_bytes = read(&obj_path)?;
    let material = match &file.material {
        Some(relative) => {
            let material_path = beside(path, relative);
            let text = String::from_utf8_lossy(&read(&material_path)?).into_owned();
            let mut material = parse_mhmat(&text, &material_path)?;
            let folder = Path::new(relative).parent().unwrap_or(Path::new(""));
            let resolve = |t: &mut Option<String>| {
                if let Some(texture) = t {
                    *texture = folder.join(&*texture).to_string_lossy().into_owned();
                }
            };
            resolve(&mut material.diffuse_texture);
            resolve(&mut material.normal_texture);
            Some(material)
        }
        None => None,
    };
    proxy_from_parts(file, path, &obj_bytes, &obj_path, material)
}

/// The `.mhclo` text of `proxy`, naming `obj_file` as its mesh (relative to the `.mhclo`).
/// Numbers are written so they read back to the same f32; MakeHuman reads the file as well.
#[must_use]
pub fn mhclo_text(proxy: &Proxy, obj_file: &str) -> String {
    let p = proxy.parts();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# written by bevy_pca_body {}",
        env!("CARGO_PKG_VERSION")
    );
    out.push_str("basemesh hm08\n");
    let _ = writeln!(out, "name {}", p.name);
    if let Some(uuid) = &p.uuid {
        let _ = writeln!(out, "uuid {uuid}");
    }
    for tag in &p.tags {
        let _ = writeln!(out, "tag {tag}");
    }
    let _ = writeln!(out, "obj_file {obj_file}");
    for (axis, scale) in ["x", "y", "z"].into_iter().zip(&p.scale) {
        if let Some(s) = scale {
            let _ = writeln!(out, "{axis}_scale {} {} {}", s.a, s.b, s.reference);
        }
    }
    let _ = writeln!(out, "z_depth {}", p.z_depth);
    if !p.delete_verts.is_empty() {
        out.push_str("delete_verts\n");
        let mut runs = Vec::new();
        let mut k = 0;
        while k < p.delete_verts.len() {
            let start = p.delete_verts[k];
            let mut end = start;
            while k + 1 < p.delete_verts.len() && p.delete_verts[k + 1] == end + 1 {
                k += 1;
                end += 1;
            }
            runs.push(if end > start {
                format!("{start} - {end}")
            } else {
                start.to_string()
            });
            k += 1;
        }
        for line in runs.chunks(8) {
            let _ = writeln!(out, "{}", line.join(" "));
        }
    }
    out.push_str("verts 0\n");
    for r in &p.refs {
        if r.is_copy() {
            let _ = writeln!(out, "{}", r.vertices[0]);
        } else {
            let [i, j, k] = r.vertices;
            let [wi, wj, wk] = r.weights;
            let [dx, dy, dz] = r.offset;
            let _ = writeln!(out, "{i} {j} {k} {wi} {wj} {wk} {dx} {dy} {dz}");
        }
    }
    out
}

/// Writes `proxy` as a `.mhclo` at `path` (atomically), naming `obj_file` as its mesh.
pub fn write_proxy(path: &Path, proxy: &Proxy, obj_file: &str) -> Result<(), ProxyFileError> {
    let text = mhclo_text(proxy, obj_file);
    write_atomically(path, |w| w.write_all(text.as_bytes())).map_err(|source| ProxyFileError::Io {
        path: path.into(),
        source,
    })
}

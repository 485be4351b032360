//! `--wear`: items (`.mhclo`) written next to each body, in the body's pose, with the body's
//! faces they hide left out.

use std::path::{Path, PathBuf};

use bevy_pca_body::core::MeshTopology;
use bevy_pca_body::io::{read_proxy, write_obj};
use bevy_pca_body::model::{BodyModel, SkinInfluences};
use bevy_pca_body::proxy::{OutfitMask, Proxy, base_skin, outfit_mask, penetration};
use bevy_pca_body::rig::{Pose, skin_vertices};
use serde::Serialize;

use crate::common::err;

/// The items a body wears, read once for all bodies.
pub(crate) struct Wardrobe {
    items: Vec<Proxy>,
    /// Per item, its skin weights (empty when nothing is posed).
    skins: Vec<Vec<SkinInfluences>>,
    mask: OutfitMask,
    /// The body's faces left to draw.
    body: MeshTopology,
    /// Each item's faces left to draw.
    item_faces: Vec<MeshTopology>,
}

/// What `--json` reports per item of one body.
#[derive(Serialize)]
pub(crate) struct ItemReport {
    item: String,
    file: PathBuf,
    vertices: usize,
    hidden_body_faces: usize,
    hidden_item_faces: usize,
    /// Share of its vertices inside the body, against all of the body's faces.
    inside_share: f32,
    /// Share inside a drawn body face (skin that shows through).
    inside_drawn_share: f32,
    /// The deepest of those, metres.
    deepest_drawn: f32,
}

impl Wardrobe {
    /// Reads the items at `paths` for `model`; `posed` prepares their skin weights.
    pub(crate) fn load(model: &BodyModel, paths: &[PathBuf], posed: bool) -> Result<Self, String> {
        let base = model.base_vertex_count();
        let mut items = Vec::with_capacity(paths.len());
        for path in paths {
            let item = read_proxy(path).map_err(err)?;
            item.check_base(base)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            if items
                .iter()
                .any(|other: &Proxy| other.name() == item.name())
            {
                return Err(format!(
                    "{}: a second item called {:?} (the output files are named after the items)",
                    path.display(),
                    item.name()
                ));
            }
            items.push(item);
        }
        let skins = if posed {
            let skin = base_skin(model).ok_or("--pose needs a model with a rig")?;
            items
                .iter()
                .map(|item| item.skin(&skin).map_err(err))
                .collect::<Result<_, _>>()?
        } else {
            Vec::new()
        };
        let worn: Vec<&Proxy> = items.iter().collect();
        let mask = outfit_mask(model.topology(), base, &worn);
        let body = model.topology().retain_faces(&mask.body_faces);
        let item_faces = items
            .iter()
            .zip(&mask.item_faces)
            .map(|(item, drawn)| item.topology().retain_faces(drawn))
            .collect();
        Ok(Self {
            items,
            skins,
            mask,
            body,
            item_faces,
        })
    }

    /// The body's faces left to draw.
    pub(crate) fn body_topology(&self) -> &MeshTopology {
        &self.body
    }

    /// `<body stem>.<item name>.obj` beside `body_path`.
    fn item_path(body_path: &Path, item: &Proxy) -> PathBuf {
        let stem = body_path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        body_path.with_file_name(format!("{stem}.{}.obj", item.name()))
    }

    /// Every output file of the body at `body_path` (the body's own excluded).
    pub(crate) fn outputs(&self, body_path: &Path) -> Vec<PathBuf> {
        self.items
            .iter()
            .map(|item| Self::item_path(body_path, item))
            .collect()
    }

    /// Writes the items of the body with `coefficients` (whose drawn vertices, posed or not,
    /// are `body`) next to `body_path`, in `pose` when given; returns what `--json` reports.
    pub(crate) fn write(
        &self,
        model: &BodyModel,
        coefficients: &[f32],
        body: &[[f32; 3]],
        pose: Option<&Pose>,
        body_path: &Path,
    ) -> Result<Vec<ItemReport>, String> {
        let base = model.evaluate_base(coefficients).map_err(err)?;
        let matrices = match pose {
            Some(pose) => Some(
                model
                    .skinning_matrices(coefficients, &base[..model.vertex_count()], pose)
                    .map_err(err)?,
            ),
            None => None,
        };
        let mut reports = Vec::with_capacity(self.items.len());
        for (k, item) in self.items.iter().enumerate() {
            let rest = item.evaluate_to_vec(&base).map_err(err)?;
            let positions = match &matrices {
                Some(matrices) => {
                    let mut posed = vec![[0.0; 3]; rest.len()];
                    skin_vertices(&rest, &self.skins[k], matrices, &mut posed);
                    posed
                }
                None => rest,
            };
            let path = Self::item_path(body_path, item);
            let comment = format!("{} worn by {}", item.name(), body_path.display());
            write_obj(&path, &positions, &self.item_faces[k], &comment).map_err(err)?;
            let figures = penetration(
                body,
                model.topology(),
                &self.mask.body_faces,
                &positions,
                0.0,
            );
            reports.push(ItemReport {
                item: item.name().to_string(),
                file: path,
                vertices: figures.vertices,
                hidden_body_faces: self.mask.hidden_body_faces(),
                hidden_item_faces: self.mask.hidden_item_faces(k),
                inside_share: figures.inside_share(),
                inside_drawn_share: figures.inside_drawn_share(),
                deepest_drawn: figures.deepest_drawn,
            });
        }
        Ok(reports)
    }
}

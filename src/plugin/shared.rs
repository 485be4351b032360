//! The shared-mesh render path: one mesh per model and level of detail whose morph targets are the
//! model's components, drawn by every body of that model with its own morph weights (its
//! coefficients). A reshape writes m floats instead of a mesh; the GPU blends positions exactly
//! and normals linearised ([`MorphTargets`]).

use std::collections::HashMap;

use bevy::asset::{AssetId, Assets, Handle, RenderAssetUsages};
use bevy::camera::primitives::Aabb;
use bevy::ecs::prelude::*;
use bevy::math::Vec3;
use bevy::mesh::Mesh;
use bevy::mesh::morph::{MAX_MORPH_WEIGHTS, MorphAttributes};
use thiserror::Error;

use crate::model::{BodyModel, MorphTargets};

use super::components::BodyShapeMesh;
use super::layout::{BodyModelLayouts, ModelLayout};
use super::lod::{BodyLodMeshes, detach_body};
use super::render::BodyRender;
use super::settings::BodyModelSettings;

/// Why a model's shared meshes could not be made (its bodies then get their own meshes).
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum SharedMeshError {
    /// More components than a mesh may have morph targets.
    #[error("{targets} components, but a mesh has at most {max} morph targets")]
    TooManyTargets {
        /// The model's components.
        targets: usize,
        /// Bevy's limit ([`MAX_MORPH_WEIGHTS`]).
        max: usize,
    },
    /// The morph targets of one level are larger than a storage buffer binding may be on common
    /// GPUs (the WebGPU default limit, 128 MiB).
    #[error("level {level}: {bytes} bytes of morph targets, more than the {limit} a GPU binds")]
    TooLarge {
        /// The level of detail.
        level: usize,
        /// Its morph target bytes.
        bytes: usize,
        /// [`MAX_MORPH_BYTES`].
        limit: usize,
    },
}

/// The largest morph target data of one mesh the shared path makes: WebGPU's default
/// `max_storage_buffer_binding_size` (lavapipe's too). Bevy packs meshes into slabs that it
/// binds whole; keep `MeshAllocatorSettings::max_slab_size` at or below the device's limit when
/// several models share the GPU.
pub const MAX_MORPH_BYTES: usize = 128 << 20;

/// The shared meshes of each model that has shared bodies, one per level of detail (made when
/// its first shared body is built, dropped when the model changes).
#[derive(Resource, Default)]
pub(super) struct SharedBodyMeshes {
    meshes: HashMap<AssetId<BodyModel>, Result<SharedLevels, SharedMeshError>>,
}

/// A model's shared meshes, per level: without skin attributes (bodies without a skeleton: a
/// skinned mesh needs a `SkinnedMesh` on every entity that draws it) and, once a body with a
/// skeleton asks for them, with them.
#[derive(Clone, Debug)]
pub(super) struct SharedLevels {
    plain: Vec<Handle<Mesh>>,
    skinned: Option<Vec<Handle<Mesh>>>,
}

impl SharedLevels {
    /// The meshes for bodies with a skeleton (`skinned`, when made) or without.
    pub(super) fn levels(&self, skinned: bool) -> &[Handle<Mesh>] {
        match (&self.skinned, skinned) {
            (Some(levels), true) => levels,
            _ => &self.plain,
        }
    }

    /// The meshes with skin attributes, once made.
    pub(super) fn skinned(&self) -> Option<&[Handle<Mesh>]> {
        self.skinned.as_deref()
    }
}

impl SharedBodyMeshes {
    /// The shared meshes of `model` for bodies with a skeleton (`skinned`) or without, made now
    /// if they are not yet (a model that does not fit is reported once). A model without a rig
    /// has only the plain ones.
    pub(super) fn get_or_make(
        &mut self,
        id: AssetId<BodyModel>,
        model: &BodyModel,
        layout: &ModelLayout,
        meshes: &mut Assets<Mesh>,
        skinned: bool,
    ) -> Result<&[Handle<Mesh>], &SharedMeshError> {
        let made = self.meshes.entry(id).or_insert_with(|| {
            let made = shared_meshes(model, layout)
                .map(|levels| levels.into_iter().map(|mesh| meshes.add(mesh)).collect());
            levels_or_warning(made)
        });
        let levels = match made {
            Ok(levels) => levels,
            Err(err) => return Err(err),
        };
        if skinned && levels.skinned.is_none() && layout.skin.is_some() {
            let skinned: Option<Vec<Handle<Mesh>>> = levels
                .plain
                .iter()
                .enumerate()
                .map(|(level, plain)| {
                    let mut mesh = meshes.get(plain)?.clone();
                    layout.insert_skin(&mut mesh, level);
                    Some(meshes.add(mesh))
                })
                .collect();
            levels.skinned = skinned;
        }
        Ok(levels.levels(skinned))
    }

    /// Takes the shared meshes the loader made for `model`.
    pub(super) fn insert(
        &mut self,
        id: AssetId<BodyModel>,
        made: Result<Vec<Handle<Mesh>>, SharedMeshError>,
    ) {
        self.meshes.insert(id, levels_or_warning(made));
    }

    /// The meshes made for `model`, if any.
    pub(super) fn get(&self, id: AssetId<BodyModel>) -> Option<&SharedLevels> {
        self.meshes.get(&id)?.as_ref().ok()
    }

    /// Forgets `model`'s meshes (its asset changed).
    pub(super) fn forget(&mut self, id: AssetId<BodyModel>) {
        self.meshes.remove(&id);
    }
}

/// A model's plain shared meshes, or the reason it has none (said once, here).
fn levels_or_warning(
    made: Result<Vec<Handle<Mesh>>, SharedMeshError>,
) -> Result<SharedLevels, SharedMeshError> {
    if let Err(err) = &made {
        bevy::log::warn!("shared body meshes: {err}; these bodies get their own meshes");
    }
    made.map(|plain| SharedLevels {
        plain,
        skinned: None,
    })
}

/// Every level's shared mesh: the mean body with the m components as morph targets (one σ each,
/// so a weight is a coefficient).
///
/// # Errors
/// [`SharedMeshError`] when the targets do not fit: more than Bevy's morph weights, or more than
/// [`MAX_MORPH_BYTES`] of target data in one level.
pub(super) fn shared_meshes(
    model: &BodyModel,
    layout: &ModelLayout,
) -> Result<Vec<Mesh>, SharedMeshError> {
    shared_meshes_within(model, layout, MAX_MORPH_BYTES)
}

/// [`shared_meshes`] with at most `limit` bytes of morph target data per level.
fn shared_meshes_within(
    model: &BodyModel,
    layout: &ModelLayout,
    limit: usize,
) -> Result<Vec<Mesh>, SharedMeshError> {
    let m = model.component_count();
    if m > MAX_MORPH_WEIGHTS {
        return Err(SharedMeshError::TooManyTargets {
            targets: m,
            max: MAX_MORPH_WEIGHTS,
        });
    }
    for level in 0..layout.level_count() {
        let bytes = m * layout.level_render(level).vertex_count() * size_of::<MorphAttributes>();
        if bytes > limit {
            return Err(SharedMeshError::TooLarge {
                level,
                bytes,
                limit,
            });
        }
    }
    let full = model
        .morph_targets(&[], m)
        .expect("m targets around the mean body are within the model");
    let names: Vec<String> = (1..=m).map(|i| format!("PC{i}")).collect();
    Ok((0..layout.level_count())
        .map(|level| {
            let targets = match level {
                0 => full.clone(),
                k => {
                    let lod = &layout.levels[k - 1].mesh;
                    full.at_vertices(&lod.model_vertices, &lod.normals)
                }
            };
            // the mean body's mesh (the targets' base), with the base's normals
            let render = layout.level_render(level);
            let mut mesh = layout.level_mesh(model, level, RenderAssetUsages::default());
            let mut normals = vec![[0.0; 3]; render.vertex_count()];
            render.scatter(&targets.base_normals, &mut normals);
            mesh.insert_attribute(Mesh::ATTRIBUTE_NORMAL, normals);
            mesh.set_morph_targets(morph_attributes(&targets, &render.render_to_model));
            mesh.set_morph_target_names(names.clone());
            mesh
        })
        .collect())
}

/// Target-major morph attributes (`[t * r + v]`) at the render vertices.
pub(super) fn morph_attributes(
    targets: &MorphTargets,
    render_to_model: &[u32],
) -> Vec<MorphAttributes> {
    targets
        .position_deltas
        .iter()
        .zip(&targets.normal_deltas)
        .flat_map(|(dp, dn)| {
            render_to_model.iter().map(|&v| {
                let v = v as usize;
                MorphAttributes::new(Vec3::from(dp[v]), Vec3::from(dn[v]), Vec3::ZERO)
            })
        })
        .collect()
}

/// Bounds for any body of a model (its shared mesh's own bounds are the mean body's, and the GPU
/// moves the vertices): the layout's bounding sphere as a box.
pub(super) fn shared_bounds(layout: &ModelLayout) -> Aabb {
    let (centre, radius) = layout.bounding_sphere;
    Aabb::from_min_max(centre - Vec3::splat(radius), centre + Vec3::splat(radius))
}

/// The body's morph weights for `coefficients` (validated by the caller): the coefficients,
/// zero beyond them, `[m]`.
pub(super) fn write_weights(weights: &mut [f32], coefficients: &[f32]) {
    weights.fill(0.0);
    for (w, &c) in weights.iter_mut().zip(coefficients) {
        *w = c;
    }
}

/// Whether a body with this (optional) [`BodyRender`] is drawn through the shared mesh.
pub(super) fn wants_shared(render: Option<&BodyRender>, default: BodyRender) -> bool {
    render.copied().unwrap_or(default) == BodyRender::SharedMesh
}

/// Takes apart built bodies whose [`BodyRender`] changed to the other path, and shared bodies
/// whose model changed (their shared meshes are made again): the plugin builds them again.
pub(super) fn reset_changed_render(
    mut commands: Commands,
    changed: Query<Entity, (Changed<BodyRender>, With<BodyShapeMesh>)>,
    mut removed: RemovedComponents<BodyRender>,
    bodies: Query<(
        Entity,
        Option<&BodyRender>,
        &BodyShapeMesh,
        Option<&BodyLodMeshes>,
    )>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
) {
    let mut detach = |entity: Entity| {
        if let Ok((entity, render, body, levels)) = bodies.get(entity)
            && (body.shared != wants_shared(render, settings.render)
                || (body.shared && layouts.reloaded(body.model)))
        {
            detach_body(&mut commands, entity, levels);
        }
    };
    // after a model (re)load, every built body is looked at: its shared meshes are gone
    let reloaded = layouts
        .any_reloaded()
        .then(|| bodies.iter().map(|(entity, ..)| entity))
        .into_iter()
        .flatten();
    for entity in changed.iter().chain(removed.read()).chain(reloaded) {
        detach(entity);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> BodyModel {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/bodies/makehuman.pcabody"
        );
        crate::io::read_model(path.as_ref()).unwrap()
    }

    #[test]
    fn the_byte_limit_counts_the_target_data_the_meshes_carry_and_refuses_past_it() {
        let model = shipped();
        let layout = ModelLayout::new(&model, &crate::geometry::DEFAULT_LOD_RATIOS);
        let meshes = shared_meshes(&model, &layout).expect("the shipped model fits");
        // what the check counts is what each level's mesh holds (so the limit is the real size)
        let sizes: Vec<usize> = meshes
            .iter()
            .map(|mesh| {
                let targets = mesh.get_morph_targets().expect("targets");
                std::mem::size_of_val(targets)
            })
            .collect();
        let m = model.component_count();
        for (level, &bytes) in sizes.iter().enumerate() {
            let expected =
                m * layout.level_render(level).vertex_count() * size_of::<MorphAttributes>();
            assert_eq!(bytes, expected, "level {level}");
        }
        // 10.5 MB at full detail: under a limit one byte smaller, level 0 is refused with its
        // size; at the size itself it fits
        let full = sizes[0];
        assert!(full > 10_000_000, "{full}");
        match shared_meshes_within(&model, &layout, full - 1) {
            Err(SharedMeshError::TooLarge {
                level: 0,
                bytes,
                limit,
            }) => assert_eq!((bytes, limit), (full, full - 1)),
            other => panic!("{other:?}"),
        }
        assert!(shared_meshes_within(&model, &layout, full).is_ok());
    }
}

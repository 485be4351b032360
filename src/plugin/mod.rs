//! The Bevy plugin: `.pcabody` files as assets, a [`BodyShape`] per entity, and a system that
//! rewrites each entity's own mesh in place through the model's upsampling map.
//!
//! Data flow each frame, all in [`PostUpdate`] inside [`BodyShapeSystems`] (which runs before
//! [`AssetEventSystems`], so the meshes' bounds are refreshed in the same frame):
//! 1. model asset events refresh the per-model render layout (UV-seam split, triangles);
//! 2. bodies that need work (new ones whose model has loaded, changed [`BodyShape`]s, changed or
//!    reloaded models) join a queue, and this frame's share of it is taken within the
//!    [`ReshapeBudget`] (oldest first, bodies in view before the others; the rest is reported in
//!    [`BodyReshapeBacklog`]);
//! 3. new bodies in the share get their own mesh ([`BodyShapeMesh`]), or the model's shared mesh
//!    and their `MorphWeights` ([`BodyRender::SharedMesh`]), and every own-mesh body in it
//!    borrows its mesh's position and normal buffers (a `Vec` swap, no copy);
//! 4. they are evaluated in parallel (model positions through the upsampling map, welded
//!    normals) straight into those buffers, in place, two bodies of one model and level at a
//!    time where they can be (the same bits as one at a time); a shared-mesh body's weights are
//!    its coefficients;
//! 5. the buffers go back to the meshes, and a [`BodyShapeMeshRebuilt`] message is written for
//!    each reshaped entity;
//! 6. entities with a [`BodySkeleton`] get their joint entities, skin attributes and
//!    `SkinnedMesh` once, and after each reshape their joints' rest translations and inverse bind
//!    poses follow the new shape (still before transform propagation, so the same frame shows
//!    mesh and skeleton together);
//! 7. after animation ([`AnimationSystems`]), each root joint's translation is set from the
//!    body's ground offset and its [`BodyRootMotion`].

use bevy::app::{AnimationSystems, App, Plugin, PostUpdate};
use bevy::asset::{AssetApp, AssetEventSystems, RenderAssetUsages};
use bevy::ecs::prelude::*;
use bevy::transform::TransformSystems;

use crate::geometry::DEFAULT_LOD_RATIOS;
use crate::model::BodyModel;

mod animation;
mod budget;
mod components;
mod layout;
mod loader;
mod lod;
mod shared;
mod skeleton;
mod systems;

pub use animation::animation_clip;
pub use budget::{BodyReshapeBacklog, ReshapeBudget, UNSEEN_DELAY_FRAMES};
pub use components::{BodyShape, BodyShapeMesh, BodyShapeMeshRebuilt};
pub use loader::{BodyModelAssetLabel, BodyModelLoader, BodyModelLoaderError};
#[cfg(feature = "pbr")]
pub use lod::BodyLodMaterialPlugin;
pub use lod::{BodyLod, BodyLodMeshes};
pub use shared::{BodyRender, MAX_MORPH_BYTES, SharedMeshError};
pub use skeleton::{BodyRootMotion, BodySkeleton, BodySkeletonJoints};

use budget::{ReshapeQueue, measure_reshapes, queue_reshapes};
use lod::reset_changed_lods;
use shared::{SharedBodyMeshes, reset_changed_render};
use skeleton::{apply_root_motion, attach_skeletons, update_skeletons};
use systems::{
    BodyModelLayouts, attach_body_meshes, compute_body_shapes, lend_mesh_buffers, refresh_layouts,
    return_mesh_buffers,
};

/// Adds the [`BodyModel`] asset, its `.pcabody` loader and the [`BodyShape`] systems.
///
/// ```no_run
/// use bevy::prelude::*;
/// use bevy_pca_body::prelude::*;
/// App::new().add_plugins((DefaultPlugins, BodyModelPlugin::default()));
/// ```
#[derive(Clone, Debug)]
pub struct BodyModelPlugin {
    /// Recompute vertex normals whenever positions change (default `true`). Turn off only when
    /// the material does not use normals.
    pub normals: bool,
    /// Render asset usages of the per-entity meshes; always includes `MAIN_WORLD`, which the
    /// in-place rewrite needs (default: main and render world).
    pub mesh_usages: RenderAssetUsages,
    /// How many bodies are built or reshaped per frame (default: all that wait); the rest wait
    /// for the next frames, oldest first and bodies in view before the others, and
    /// [`BodyReshapeBacklog`] reports them.
    pub reshape_budget: ReshapeBudget,
    /// The coarser levels of detail made for each model on load, as fractions of its triangles
    /// (decreasing; default [`DEFAULT_LOD_RATIOS`]: 25 %, 8 %, 2.5 %); [`BodyLod`] picks among
    /// them. Empty: none (saves their simplification and baking on load: about 40 ms and 9 ms
    /// for the shipped model, release build).
    pub lod_ratios: Vec<f32>,
    /// How bodies without a [`BodyRender`] are drawn (default [`BodyRender::OwnMesh`]).
    pub render: BodyRender,
}

impl Default for BodyModelPlugin {
    fn default() -> Self {
        Self {
            normals: true,
            mesh_usages: RenderAssetUsages::default(),
            reshape_budget: ReshapeBudget::Unlimited,
            lod_ratios: DEFAULT_LOD_RATIOS.to_vec(),
            render: BodyRender::OwnMesh,
        }
    }
}

impl BodyModelPlugin {
    /// Whether normals are recomputed with positions.
    #[must_use]
    pub fn with_normals(mut self, normals: bool) -> Self {
        self.normals = normals;
        self
    }

    /// Render asset usages of the per-entity meshes (`MAIN_WORLD` is always added).
    #[must_use]
    pub fn with_mesh_usages(mut self, usages: RenderAssetUsages) -> Self {
        self.mesh_usages = usages | RenderAssetUsages::MAIN_WORLD;
        self
    }

    /// The coarser levels of detail made for each model (see [`Self::lod_ratios`]).
    #[must_use]
    pub fn with_lod_ratios(mut self, ratios: impl Into<Vec<f32>>) -> Self {
        self.lod_ratios = ratios.into();
        self
    }

    /// How bodies without a [`BodyRender`] are drawn (see [`Self::render`]).
    #[must_use]
    pub fn with_render(mut self, render: BodyRender) -> Self {
        self.render = render;
        self
    }

    /// How many bodies are built or reshaped per frame (see [`ReshapeBudget`]).
    #[must_use]
    pub fn with_reshape_budget(mut self, budget: ReshapeBudget) -> Self {
        self.reshape_budget = budget;
        self
    }
}

/// The plugin's settings as a resource (written by [`BodyModelPlugin`]).
#[derive(Resource, Clone, Debug)]
pub struct BodyModelSettings {
    /// See [`BodyModelPlugin::normals`].
    pub normals: bool,
    /// See [`BodyModelPlugin::mesh_usages`].
    pub mesh_usages: RenderAssetUsages,
    /// See [`BodyModelPlugin::reshape_budget`] (may be changed while the app runs).
    pub reshape_budget: ReshapeBudget,
    /// See [`BodyModelPlugin::lod_ratios`] (a change applies to models loaded afterwards).
    pub lod_ratios: Vec<f32>,
    /// See [`BodyModelPlugin::render`] (a change applies to bodies built afterwards).
    pub render: BodyRender,
}

impl Plugin for BodyModelPlugin {
    fn build(&self, app: &mut App) {
        #[cfg(feature = "pbr")]
        app.add_plugins(BodyLodMaterialPlugin::<bevy::pbr::StandardMaterial>::default());
        app.init_asset::<BodyModel>()
            .init_asset_loader::<BodyModelLoader>()
            .register_type::<BodyShape>()
            .register_type::<BodySkeleton>()
            .register_type::<BodyRootMotion>()
            .register_type::<BodyLod>()
            .register_type::<BodyRender>()
            .add_message::<BodyShapeMeshRebuilt>()
            .insert_resource(BodyModelSettings {
                normals: self.normals,
                mesh_usages: self.mesh_usages | RenderAssetUsages::MAIN_WORLD,
                reshape_budget: self.reshape_budget,
                lod_ratios: self.lod_ratios.clone(),
                render: self.render,
            })
            .init_resource::<SharedBodyMeshes>()
            .init_resource::<BodyModelLayouts>()
            .init_resource::<ReshapeQueue>()
            .init_resource::<BodyReshapeBacklog>()
            .configure_sets(
                PostUpdate,
                BodyShapeSystems
                    .before(AssetEventSystems)
                    .before(TransformSystems::Propagate),
            )
            .add_systems(
                PostUpdate,
                (
                    refresh_layouts,
                    reset_changed_lods,
                    reset_changed_render,
                    queue_reshapes,
                    attach_body_meshes,
                    lend_mesh_buffers,
                    compute_body_shapes,
                    return_mesh_buffers,
                    attach_skeletons,
                    update_skeletons,
                    measure_reshapes,
                )
                    .chain()
                    .in_set(BodyShapeSystems),
            )
            .add_systems(
                PostUpdate,
                apply_root_motion
                    .after(AnimationSystems)
                    .after(BodyShapeSystems)
                    .before(TransformSystems::Propagate),
            );
    }
}

/// The systems that reshape body meshes, in [`PostUpdate`], before [`AssetEventSystems`].
/// Order systems that edit [`BodyShape`] before this set (for example in `Update`) to see the
/// result in the same frame; read [`BodyShapeMeshRebuilt`] after it.
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub struct BodyShapeSystems;

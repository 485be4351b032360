//! The Bevy plugin: `.pcabody` files as assets, a [`BodyShape`] per entity, and a system that
//! rewrites each entity's own mesh in place through the model's upsampling map.
//!
//! Data flow each frame, all in [`PostUpdate`] inside [`BodyShapeSystems`] (which runs before
//! [`AssetEventSystems`], so the meshes' bounds are refreshed in the same frame):
//! 1. model asset events refresh the per-model render layout (UV-seam split, triangles);
//! 2. entities whose model has loaded get their own mesh ([`BodyShapeMesh`]);
//! 3. entities whose [`BodyShape`] changed, or whose model was (re)loaded, borrow their mesh's
//!    position and normal buffers (a `Vec` swap, no copy);
//! 4. they are evaluated in parallel (model positions through the upsampling map, welded
//!    normals) and scattered into those buffers, in place;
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

use crate::model::BodyModel;

mod animation;
mod components;
mod layout;
mod loader;
mod skeleton;
mod systems;

pub use animation::animation_clip;
pub use components::{BodyShape, BodyShapeMesh, BodyShapeMeshRebuilt};
pub use loader::{BodyModelAssetLabel, BodyModelLoader, BodyModelLoaderError};
pub use skeleton::{BodyRootMotion, BodySkeleton, BodySkeletonJoints};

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
}

impl Default for BodyModelPlugin {
    fn default() -> Self {
        Self {
            normals: true,
            mesh_usages: RenderAssetUsages::default(),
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
}

/// The plugin's settings as a resource (written by [`BodyModelPlugin`]).
#[derive(Resource, Clone, Debug)]
pub struct BodyModelSettings {
    /// See [`BodyModelPlugin::normals`].
    pub normals: bool,
    /// See [`BodyModelPlugin::mesh_usages`].
    pub mesh_usages: RenderAssetUsages,
}

impl Plugin for BodyModelPlugin {
    fn build(&self, app: &mut App) {
        app.init_asset::<BodyModel>()
            .init_asset_loader::<BodyModelLoader>()
            .register_type::<BodyShape>()
            .register_type::<BodySkeleton>()
            .register_type::<BodyRootMotion>()
            .add_message::<BodyShapeMeshRebuilt>()
            .insert_resource(BodyModelSettings {
                normals: self.normals,
                mesh_usages: self.mesh_usages | RenderAssetUsages::MAIN_WORLD,
            })
            .init_resource::<BodyModelLayouts>()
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
                    attach_body_meshes,
                    lend_mesh_buffers,
                    compute_body_shapes,
                    return_mesh_buffers,
                    attach_skeletons,
                    update_skeletons,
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

//! A body's lifecycle as entity events (Bevy observers): [`BodyBuilt`] when its meshes hold its
//! shape, [`BodySkeletonReady`] when its joints are bound, [`BodyDressed`] when its items are on, [`BodyModelFailed`] when its model
//! could not be loaded. Each is triggered on the body entity, so both a global observer
//! (`app.add_observer`) and one watching that body (`commands.entity(body).observe(..)`) see it.
//!
//! ```
//! # #[cfg(feature = "bevy")] {
//! use bevy::prelude::*;
//! use bevy_pca_body::plugin::{BodyBuilt, BodyModelFailed};
//!
//! let mut app = App::new();
//! app.add_observer(|built: On<BodyBuilt>| info!("{} is ready to draw", built.entity));
//! app.add_observer(|failed: On<BodyModelFailed>| error!("{}: {}", failed.entity, failed.error));
//! # }
//! ```

use std::sync::Arc;

use bevy::asset::{AssetId, AssetLoadError, AssetPath};
use bevy::ecs::prelude::*;
use bevy::mesh::Mesh;

use crate::model::BodyModel;

/// Triggered on a body entity once its meshes hold its shape: after its first build, and again
/// after each rebuild (a change of [`BodyLod`](super::BodyLod) or
/// [`BodyRender`](super::BodyRender), a reload of its model that changed the shared meshes or
/// the topology). Each later reshape of the same meshes writes a
/// [`BodyShapeMeshRebuilt`](super::BodyShapeMeshRebuilt) message instead.
#[derive(EntityEvent, Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub struct BodyBuilt {
    /// The entity with the [`BodyShape`](super::BodyShape).
    pub entity: Entity,
    /// Its mesh (its own, or its model's shared one).
    pub mesh: AssetId<Mesh>,
    /// `false` for the body's first build, `true` for a rebuild.
    pub rebuilt: bool,
}

/// Triggered on a body entity with a [`BodySkeleton`](super::BodySkeleton) once its joints are
/// bound to its mesh ([`BodySkeletonJoints`](super::BodySkeletonJoints) is there to read), and
/// again after each rebuild of the body.
#[derive(EntityEvent, Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub struct BodySkeletonReady {
    /// The entity with the [`BodySkeleton`](super::BodySkeleton).
    pub entity: Entity,
    /// Whether the joint entities are the ones it had before (a rebuild with the same rig:
    /// everything parented to them stayed where it was). `false` for new joints: the first
    /// ones, or those of another rig, to which the old joints' other children were moved by
    /// bone name.
    pub kept_joints: bool,
}

/// Triggered on a body entity with a [`BodyOutfit`](super::BodyOutfit) each time it is dressed:
/// when its outfit changes, when an item of it loads, and after a rebuild of the body. The item
/// entities ([`BodyItemOf`](super::BodyItemOf)) exist by then, so an observer can give them
/// materials of its own.
#[derive(EntityEvent, Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub struct BodyDressed {
    /// The body.
    pub entity: Entity,
    /// Its item entities, in the order of the loaded items of its outfit.
    pub items: Vec<Entity>,
    /// The item entities' children that draw the items' coarser levels of detail (each with
    /// its [`BodyItemOf`](super::BodyItemOf)): a material given to an item entity belongs on
    /// these too.
    pub levels: Vec<Entity>,
    /// Items of the outfit not worn yet (still loading, failed, or not fitting the model).
    pub missing: usize,
}

/// Triggered on a body entity whose model failed to load (once per entity and model); the body
/// waits, without a mesh, until its [`BodyShape`](super::BodyShape) names a model that loads.
#[derive(EntityEvent, Clone, Debug)]
#[non_exhaustive]
pub struct BodyModelFailed {
    /// The entity with the [`BodyShape`](super::BodyShape).
    pub entity: Entity,
    /// The model asset that failed.
    pub model: AssetId<BodyModel>,
    /// Its path, when it was loaded from one.
    pub path: Option<AssetPath<'static>>,
    /// Why (a [`BodyModelLoaderError`](super::BodyModelLoaderError) inside, for a damaged file).
    pub error: Arc<AssetLoadError>,
}

//! The `.pcabody` asset loader and its labeled sub-assets.

use std::collections::HashMap;
use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use bevy::asset::io::Reader;
use bevy::asset::{AssetLoader, AssetPath, Handle, LoadContext, RenderAssetUsages};
use bevy::ecs::prelude::*;
use bevy::mesh::Mesh;
use bevy::reflect::TypePath;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::{DEFAULT_LOD_RATIOS, NormalScratch};
use crate::io::{FormatError, from_bytes};
use crate::model::BodyModel;
use crate::rig::{Motion, SkeletonError};

use super::animation::animation_clip;
use super::layout::ModelLayout;
use super::render::BodyRender;
use super::settings::BodyModelSettings;
use super::shared::{SharedMeshError, shared_meshes};

/// The labeled sub-assets of a `.pcabody` asset (like bevy_gltf's `GltfAssetLabel`).
///
/// ```
/// use bevy_pca_body::plugin::BodyModelAssetLabel;
/// let path = BodyModelAssetLabel::Mesh.from_asset("bodies/makehuman.pcabody");
/// assert_eq!(path.to_string(), "bodies/makehuman.pcabody#Mesh");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum BodyModelAssetLabel {
    /// The mean body as a render [`Mesh`] (UV seams split, welded normals): `model.pcabody#Mesh`.
    Mesh,
    /// A built-in motion as a looping `AnimationClip` for bodies with a
    /// [`BodySkeleton`](super::BodySkeleton) (see [`animation_clip`]): `model.pcabody#Clip/walk`.
    /// Only for a model with a rig, in an app with Bevy's `AnimationPlugin`.
    Clip(Motion),
    /// The shared mesh of a level of detail (the mean body with the components as morph targets,
    /// see [`BodyRender::SharedMesh`]): `model.pcabody#SharedMesh/0`. Only for a load whose
    /// render path is the shared mesh ([`BodyModelLoaderSettings::render`]).
    SharedMesh(usize),
}

impl BodyModelAssetLabel {
    /// The path of this sub-asset of the model at `path`.
    #[must_use]
    pub fn from_asset(self, path: impl Into<AssetPath<'static>>) -> AssetPath<'static> {
        path.into().with_label(self.to_string())
    }
}

impl fmt::Display for BodyModelAssetLabel {
    /// The label as it appears after `#` in an asset path.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Mesh => f.write_str("Mesh"),
            Self::Clip(motion) => write!(f, "Clip/{}", motion.name()),
            Self::SharedMesh(level) => write!(f, "SharedMesh/{level}"),
        }
    }
}

/// Loads `.pcabody` files as [`BodyModel`] assets, with the mean body as the labeled
/// sub-asset [`BodyModelAssetLabel::Mesh`] (`model.pcabody#Mesh`) and, for a model with a rig and
/// an app with Bevy's `AnimationPlugin`, the built-in clips as
/// [`BodyModelAssetLabel::Clip`] (`model.pcabody#Clip/walk`).
///
/// Everything the plugin derives once per model (the render layout with its UV-seam split, the
/// normal solver, the skin attributes, the levels of detail, and for the shared-mesh render path
/// the shared meshes with their morph targets, [`BodyModelAssetLabel::SharedMesh`]) is made here,
/// on Bevy's asset threads, not in a frame.
#[derive(TypePath)]
pub struct BodyModelLoader {
    /// The levels of detail made unless the load's settings say otherwise.
    lod_ratios: Vec<f32>,
    /// The render path prepared for unless the load's settings say otherwise.
    render: BodyRender,
    /// Whether `AnimationClip` is an asset type of the app (the clips are made only then).
    clips: ClipAssets,
    /// Layouts made by loads, taken by the plugin when the model asset arrives.
    layouts: LoadedLayouts,
}

impl FromWorld for BodyModelLoader {
    /// The loader [`BodyModelPlugin`](super::BodyModelPlugin) registers, for
    /// `init_asset_loader::<BodyModelLoader>()`: it shares the plugin's state when the plugin was
    /// added first (its levels of detail, clips and the layouts it takes), else the default
    /// levels of detail and no clips.
    fn from_world(world: &mut World) -> Self {
        let (lod_ratios, render) = world.get_resource::<BodyModelSettings>().map_or_else(
            || (DEFAULT_LOD_RATIOS.to_vec(), BodyRender::default()),
            |s| (s.lod_ratios.clone(), s.render),
        );
        Self::new(
            lod_ratios,
            render,
            world.get_resource_or_init::<ClipAssets>().clone(),
            world.get_resource_or_init::<LoadedLayouts>().clone(),
        )
    }
}

impl BodyModelLoader {
    pub(super) fn new(
        lod_ratios: Vec<f32>,
        render: BodyRender,
        clips: ClipAssets,
        layouts: LoadedLayouts,
    ) -> Self {
        Self {
            lod_ratios,
            render,
            clips,
            layouts,
        }
    }
}

/// The asset path of the model shipped inside the crate (feature `embedded-model`, on by
/// default): MakeHuman's body shape space, 120 bodies, with its 53-bone rig. Load it like any
/// asset, `asset_server.load(DEFAULT_MODEL)`; a game needs no `assets/` folder for it.
pub const DEFAULT_MODEL: &str = "embedded://bevy_pca_body/bodies/makehuman.pcabody";

/// Per-load settings of [`BodyModelLoader`] (a `.meta` file, or
/// `asset_server.load_builder().with_settings(..)`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct BodyModelLoaderSettings {
    /// The coarser levels of detail to make, as fractions of the triangles (decreasing); `None`:
    /// the plugin's [`BodyModelPlugin::lod_ratios`](super::BodyModelPlugin::lod_ratios).
    pub lod_ratios: Option<Vec<f32>>,
    /// The render path to prepare for: with [`BodyRender::SharedMesh`] the loader makes the
    /// shared meshes ([`BodyModelAssetLabel::SharedMesh`]) that bodies drawn that way use;
    /// `None`: the plugin's [`BodyModelPlugin::render`](super::BodyModelPlugin::render). (The
    /// shared meshes of any other load are made in the frame its first shared body is built.)
    pub render: Option<BodyRender>,
}

/// Whether the app has `AnimationClip` assets, shared by the plugin (which learns it) and the
/// loader (which makes the clips only then).
#[derive(Resource, Clone, Default)]
pub(super) struct ClipAssets(Arc<AtomicBool>);

impl ClipAssets {
    pub(super) fn set(&self, exist: bool) {
        self.0.store(exist, Ordering::Relaxed);
    }

    fn get(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// What the loader made for a model that the plugin takes when the model asset arrives.
pub(super) struct LoadedModel {
    /// The render layout and levels of detail.
    pub(super) layout: Arc<ModelLayout>,
    /// The shared meshes, one a level, when the load prepared the shared-mesh path.
    pub(super) shared: Option<Result<Vec<Handle<Mesh>>, SharedMeshError>>,
}

/// What loads made, by asset path, until the plugin takes it (a model's `AssetEvent::Added` or
/// `Modified`).
#[derive(Resource, Clone, Default)]
pub(super) struct LoadedLayouts(Arc<Mutex<HashMap<AssetPath<'static>, LoadedModel>>>);

impl LoadedLayouts {
    fn put(&self, path: AssetPath<'static>, loaded: LoadedModel) {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .insert(path, loaded);
    }

    /// What the loader made for the model at `path`, if it made anything since last asked.
    pub(super) fn take(&self, path: &AssetPath<'_>) -> Option<LoadedModel> {
        let mut layouts = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        layouts.remove(&path.clone_owned())
    }

    /// Drops the layouts of loads nobody waits for any more (`loaded(path)` false: every handle
    /// to the model was dropped before it arrived).
    pub(super) fn forget_unless(&self, loaded: impl Fn(&AssetPath<'static>) -> bool) {
        let mut layouts = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        if !layouts.is_empty() {
            layouts.retain(|path, _| loaded(path));
        }
    }

    /// The paths whose layouts wait to be taken.
    #[cfg(all(test, feature = "embedded-model"))]
    fn paths(&self) -> Vec<AssetPath<'static>> {
        let layouts = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        layouts.keys().cloned().collect()
    }
}

/// Why a `.pcabody` asset failed to load.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BodyModelLoaderError {
    /// The asset source could not be read.
    #[error("could not read the model file: {0}")]
    Io(#[from] std::io::Error),
    /// The bytes are not a valid model.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// A built-in clip could not be made for the model's rig.
    #[error("the built-in clip {clip} does not fit the model's rig: {error}")]
    Clip {
        /// The clip's name.
        clip: &'static str,
        /// Why.
        error: SkeletonError,
    },
}

impl AssetLoader for BodyModelLoader {
    type Asset = BodyModel;
    type Settings = BodyModelLoaderSettings;
    type Error = BodyModelLoaderError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        settings: &BodyModelLoaderSettings,
        ctx: &mut LoadContext<'_>,
    ) -> Result<BodyModel, Self::Error> {
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes).await?;
        let model = from_bytes(&bytes)?;
        let ratios = settings.lod_ratios.as_deref().unwrap_or(&self.lod_ratios);
        let layout = ModelLayout::new(&model, ratios);
        let mean = model.mean().to_vec();
        let mut normals = vec![[0.0; 3]; mean.len()];
        layout
            .normals
            .compute(&mean, &mut NormalScratch::default(), &mut normals);
        ctx.add_labeled_asset(
            BodyModelAssetLabel::Mesh.to_string(),
            layout.mesh(&mean, &normals, RenderAssetUsages::default()),
        );
        if self.clips.get() && model.rig().is_some() {
            for motion in Motion::ALL {
                let clip = motion
                    .clip(&model)
                    .and_then(|clip| animation_clip(&model, &clip));
                // a rig of other bone names has no built-in clips (they move bones by name)
                if let Err(error @ crate::rig::SkeletonError::MissingBones { .. }) = &clip {
                    bevy::log::warn!("{}: no {} clip: {error}", ctx.path(), motion.name());
                    continue;
                }
                let clip = clip.map_err(|error| BodyModelLoaderError::Clip {
                    clip: motion.name(),
                    error,
                })?;
                ctx.add_labeled_asset(BodyModelAssetLabel::Clip(motion).to_string(), clip);
            }
        }
        let shared =
            (settings.render.unwrap_or(self.render) == BodyRender::SharedMesh).then(|| {
                shared_meshes(&model, &layout).map(|levels| {
                    let label = |level| BodyModelAssetLabel::SharedMesh(level).to_string();
                    let levels = levels.into_iter().enumerate();
                    levels
                        .map(|(level, mesh)| ctx.add_labeled_asset(label(level), mesh))
                        .collect()
                })
            });
        let layout = Arc::new(layout);
        self.layouts
            .put(ctx.path().clone_owned(), LoadedModel { layout, shared });
        Ok(model)
    }

    fn extensions(&self) -> &[&str] {
        &["pcabody"]
    }
}

#[cfg(all(test, feature = "embedded-model"))]
mod tests {
    use bevy::asset::{AssetPlugin, AssetServer};
    use bevy::prelude::*;

    use super::*;
    use crate::plugin::{BodyModelPlugin, DEFAULT_MODEL};

    /// The layout of a load nobody waits for is dropped, a load's own is taken: none is left.
    #[test]
    fn layouts_of_dropped_loads_are_not_kept() {
        let mut app = App::new();
        app.add_plugins((
            MinimalPlugins,
            AssetPlugin::default(),
            bevy::mesh::MeshPlugin,
            TransformPlugin,
            BodyModelPlugin::default(),
        ));
        let bytes = include_bytes!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/bodies/makehuman.pcabody"
        ));
        let model = from_bytes(bytes).unwrap();
        let layouts = app.world().resource::<LoadedLayouts>().clone();
        let orphan = AssetPath::from("bodies/nobody-loads-this.pcabody");
        let layout = Arc::new(ModelLayout::new(&model, &[]));
        layouts.put(
            orphan.clone(),
            LoadedModel {
                layout,
                shared: None,
            },
        );
        let handle: Handle<BodyModel> = app.world().resource::<AssetServer>().load(DEFAULT_MODEL);
        app.update();
        assert!(
            !layouts.paths().contains(&orphan),
            "the orphan layout was kept"
        );
        for _ in 0..2000 {
            app.update();
            if app
                .world()
                .resource::<Assets<BodyModel>>()
                .contains(&handle)
            {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        app.update();
        assert!(
            app.world()
                .resource::<Assets<BodyModel>>()
                .contains(&handle)
        );
        assert_eq!(
            layouts.paths(),
            vec![],
            "the loaded model's layout was not taken"
        );
    }
}

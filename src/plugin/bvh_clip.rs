//! `.bvh` files as Bevy `AnimationClip`s for a model: read, retargeted onto the model's rig once,
//! on the asset loader's thread (see [`crate::rig::retarget`]), and played like the built-in
//! clips by any body of that model with a [`super::BodySkeleton`], on both render paths.
//!
//! ```no_run
//! # use bevy::prelude::*;
//! # use bevy_pca_body::plugin::BvhClipSettings;
//! # fn system(assets: Res<AssetServer>) {
//! // for the embedded default model
//! let walk: Handle<AnimationClip> = assets.load("motion/cmu_131_01_walk.bvh");
//! // for a model of your own, and a bone map of your choice
//! let run: Handle<AnimationClip> = assets
//!     .load_builder()
//!     .with_settings(|s: &mut BvhClipSettings| {
//!         s.model = "bodies/mine.pcabody".into();
//!         s.map = Some("mixamo".into());
//!     })
//!     .load("motion/run.bvh");
//! # }
//! ```

use bevy::animation::AnimationClip;
use bevy::asset::io::Reader;
use bevy::asset::{AssetLoader, LoadContext};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::io::{BvhError, from_bytes, parse_bvh};
use crate::rig::{
    BoneMap, BonePreset, RetargetError, RetargetOptions, SkeletonError, SourceReference,
};

use super::animation::animation_clip;

/// Per-load settings of [`BvhClipLoader`] (a `.meta` file, or `load_builder().with_settings`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BvhClipSettings {
    /// The model whose rig the clip is retargeted onto, an asset path (default
    /// [`DEFAULT_MODEL`](super::loader::DEFAULT_MODEL)).
    pub model: String,
    /// A bone-name preset (`game_engine`, `unreal`, `cmu`, `cmu_3dsmax`, `mixamo`, `makehuman`);
    /// `None`: the one the joint names match.
    pub map: Option<String>,
    /// Measure the motion from the first frame instead of the zero pose.
    pub first_frame_reference: bool,
    /// Keys per second (default 30).
    pub rate: f32,
    /// Put the feet on the ground (default `true`).
    pub ground: bool,
    /// Plant the stance feet (default `true`).
    pub feet: bool,
}

impl Default for BvhClipSettings {
    fn default() -> Self {
        let options = RetargetOptions::default();
        Self {
            model: super::loader::DEFAULT_MODEL.to_string(),
            map: None,
            first_frame_reference: false,
            rate: options.rate,
            ground: options.ground,
            feet: options.feet,
        }
    }
}

/// Why a `.bvh` file did not load as a clip.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BvhClipLoaderError {
    /// The file could not be read.
    #[error("could not read the clip: {0}")]
    Io(#[from] std::io::Error),
    /// The file is not valid BVH (the error names the line).
    #[error(transparent)]
    Bvh(#[from] BvhError),
    /// The model named in the settings could not be read.
    #[error("the model {path}: {reason}")]
    Model {
        /// Its asset path.
        path: String,
        /// Why.
        reason: String,
    },
    /// The clip could not be carried onto the model's rig.
    #[error(transparent)]
    Retarget(#[from] RetargetError),
    /// The retargeted clip does not fit the rig as a Bevy clip.
    #[error(transparent)]
    Skeleton(#[from] SkeletonError),
    /// An unknown bone-name preset.
    #[error(transparent)]
    Preset(#[from] crate::core::UnknownName),
}

/// Loads `.bvh` files as `AnimationClip`s retargeted onto a model's rig (registered by
/// [`BodyModelPlugin`](super::BodyModelPlugin) when the app has `AnimationClip` assets).
#[derive(Default, bevy::reflect::TypePath)]
pub struct BvhClipLoader;

impl AssetLoader for BvhClipLoader {
    type Asset = AnimationClip;
    type Settings = BvhClipSettings;
    type Error = BvhClipLoaderError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        settings: &BvhClipSettings,
        ctx: &mut LoadContext<'_>,
    ) -> Result<AnimationClip, Self::Error> {
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes).await?;
        let text = String::from_utf8_lossy(&bytes);
        let path = ctx.path().to_string();
        let name = ctx
            .path()
            .path()
            .file_stem()
            .map_or_else(|| "clip".into(), |s| s.to_string_lossy().into_owned());
        let source = parse_bvh(&text, &path, &name)?;
        // the model's bytes, read (not loaded as an asset: no meshes are made for it here)
        let model_error = |reason: String| BvhClipLoaderError::Model {
            path: settings.model.clone(),
            reason,
        };
        let model_bytes = ctx
            .read_asset_bytes(settings.model.clone())
            .await
            .map_err(|e| model_error(e.to_string()))?;
        let model = from_bytes(&model_bytes).map_err(|e| model_error(e.to_string()))?;
        let map = match &settings.map {
            Some(name) => BoneMap::Preset(Some(BonePreset::from_name(name)?)),
            None => BoneMap::Preset(None),
        };
        let options = RetargetOptions::default()
            .map(map)
            .reference(if settings.first_frame_reference {
                SourceReference::FirstFrame
            } else {
                SourceReference::Rest
            })
            .rate(settings.rate)
            .ground(settings.ground)
            .feet(settings.feet);
        let (clip, _) = crate::rig::retarget(&model, &source, &options)?;
        Ok(animation_clip(&model, &clip)?)
    }

    fn extensions(&self) -> &[&str] {
        &["bvh"]
    }
}

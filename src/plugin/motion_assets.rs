//! Captured and authored motion as Bevy assets for a model: a `.bvh` file loads as one
//! `AnimationClip`, a `.glb` file's animations as a [`GltfClips`] asset (Bevy's own glTF loader
//! keeps the `.glb` extension: ask for `GltfClips` by type). Each clip is retargeted onto the
//! model's rig once, on the asset loader's thread (see [`crate::rig::retarget`]), and played
//! like the built-in clips by any body of that model with a [`super::BodySkeleton`], on both
//! render paths. Each load also holds the clip as a [`BodyClip`] for the crowd animation path
//! ([`super::BodyClipPlayer`]): a `.bvh` file's `#BodyClip`, [`GltfClips::body_clips`].
//!
//! ```no_run
//! # use bevy::prelude::*;
//! # use bevy_pca_body::plugin::{GltfClips, RetargetSettings};
//! # fn system(assets: Res<AssetServer>) {
//! // for the embedded default model
//! let walk: Handle<AnimationClip> = assets.load("motion/cmu_131_01_walk.bvh");
//! // for a model of your own, and a bone map of your choice
//! let run: Handle<AnimationClip> = assets
//!     .load_builder()
//!     .with_settings(|s: &mut RetargetSettings| {
//!         s.model = "bodies/mine.pcabody".into();
//!         s.map = Some("mixamo".into());
//!     })
//!     .load("motion/run.bvh");
//! // a GLB's animations (made in Blender on an exported body, or another humanoid's):
//! // `GltfClips::named["Dance"]` once it is loaded
//! let dances: Handle<GltfClips> = assets.load("motion/dances.glb");
//! # }
//! ```

use std::collections::HashMap;

use bevy::animation::AnimationClip;
use bevy::asset::io::Reader;
use bevy::asset::{Asset, AssetLoader, Handle, LoadContext};
use bevy::reflect::TypePath;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::io::{BvhError, from_bytes, parse_bvh};
use crate::model::BodyModel;
use crate::rig::{
    BoneMap, BonePreset, Clip, RetargetError, RetargetOptions, SkeletonError, SourceClip,
    SourceReference, SourceUp,
};

use super::animation::animation_clip;

/// Per-load settings of [`BvhClipLoader`] and [`GltfClipsLoader`] (a `.meta` file, or
/// `load_builder().with_settings`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RetargetSettings {
    /// The model whose rig the clip is retargeted onto, an asset path (default
    /// [`DEFAULT_MODEL`](super::loader::DEFAULT_MODEL)).
    pub model: String,
    /// A bone-name preset (`game_engine`, `unreal`, `cmu`, `cmu_3dsmax`, `mixamo`, `makehuman`);
    /// `None`: the one the joint names match.
    pub map: Option<String>,
    /// Measure the motion from the first frame instead of the rest pose (a BVH's zero pose, a
    /// glTF skeleton's node rest).
    pub first_frame_reference: bool,
    /// Keys per second (default 30).
    pub rate: f32,
    /// Put the feet on the ground (default `true`).
    pub ground: bool,
    /// Plant the stance feet (default `true`).
    pub feet: bool,
    /// Walk on the spot: the root's travel taken out (default `false`).
    pub in_place: bool,
    /// The source's up axis, `y` or `z`; `None`: found from its rest pose.
    pub up: Option<String>,
}

impl Default for RetargetSettings {
    fn default() -> Self {
        let options = RetargetOptions::default();
        Self {
            model: super::loader::DEFAULT_MODEL.to_string(),
            map: None,
            first_frame_reference: false,
            rate: options.rate,
            ground: options.ground,
            feet: options.feet,
            in_place: options.in_place,
            up: None,
        }
    }
}

/// Why a `.bvh` or `.glb` file did not load as clips.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ClipLoaderError {
    /// The file could not be read.
    #[error("could not read the clip: {0}")]
    Io(#[from] std::io::Error),
    /// The file is not valid BVH (the error names the line).
    #[error(transparent)]
    Bvh(#[from] BvhError),
    /// The file's animations could not be read (the error names what is wrong).
    #[cfg(feature = "gltf")]
    #[error(transparent)]
    Gltf(#[from] crate::io::GltfClipError),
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

impl RetargetSettings {
    fn options(&self) -> Result<RetargetOptions, ClipLoaderError> {
        let map = match &self.map {
            Some(name) => BoneMap::Preset(Some(BonePreset::from_name(name)?)),
            None => BoneMap::Preset(None),
        };
        Ok(RetargetOptions::default()
            .map(map)
            .reference(if self.first_frame_reference {
                SourceReference::FirstFrame
            } else {
                SourceReference::Rest
            })
            .rate(self.rate)
            .ground(self.ground)
            .feet(self.feet)
            .in_place(self.in_place)
            .up(self.up.as_deref().map(SourceUp::from_name).transpose()?))
    }

    /// The model the settings name, read (not loaded as an asset: no meshes are made for it).
    async fn model(&self, ctx: &mut LoadContext<'_>) -> Result<BodyModel, ClipLoaderError> {
        let model_error = |reason: String| ClipLoaderError::Model {
            path: self.model.clone(),
            reason,
        };
        let bytes = ctx
            .read_asset_bytes(self.model.clone())
            .await
            .map_err(|e| model_error(e.to_string()))?;
        from_bytes(&bytes).map_err(|e| model_error(e.to_string()))
    }

    /// `source` retargeted onto `model`, as a Bevy clip and as itself.
    fn clip(
        &self,
        model: &BodyModel,
        source: &SourceClip,
    ) -> Result<(AnimationClip, BodyClip), ClipLoaderError> {
        let (clip, _) = crate::rig::retarget(model, source, &self.options()?)?;
        Ok((animation_clip(model, &clip)?, BodyClip(clip)))
    }
}

/// The stem of the file being loaded (names a clip that has no name of its own).
fn file_stem(ctx: &LoadContext<'_>) -> String {
    ctx.path()
        .path()
        .file_stem()
        .map_or_else(|| "clip".into(), |s| s.to_string_lossy().into_owned())
}

/// Loads `.bvh` files as `AnimationClip`s retargeted onto a model's rig (registered by
/// [`BodyModelPlugin`](super::BodyModelPlugin) when the app has `AnimationClip` assets).
#[derive(Default, bevy::reflect::TypePath)]
pub struct BvhClipLoader;

impl AssetLoader for BvhClipLoader {
    type Asset = AnimationClip;
    type Settings = RetargetSettings;
    type Error = ClipLoaderError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        settings: &RetargetSettings,
        ctx: &mut LoadContext<'_>,
    ) -> Result<AnimationClip, Self::Error> {
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes).await?;
        let text = String::from_utf8_lossy(&bytes);
        let source = parse_bvh(&text, &ctx.path().to_string(), &file_stem(ctx))?;
        let model = settings.model(ctx).await?;
        let (clip, body_clip) = settings.clip(&model, &source)?;
        ctx.add_labeled_asset(BODY_CLIP_LABEL.to_string(), body_clip);
        Ok(clip)
    }

    fn extensions(&self) -> &[&str] {
        &["bvh"]
    }
}

/// The animations of a `.glb` file, each retargeted onto a model's rig (see the module docs):
/// what [`GltfClipsLoader`] makes. Its clips are sub-assets of it (labels `Clip0`, `Clip1`, …,
/// and `BodyClip0`, … for the crowd path); reach them through these handles, since a labelled
/// path (`x.glb#Clip0`) goes to Bevy's glTF loader, which owns the extension.
#[derive(Asset, TypePath, Debug)]
pub struct GltfClips {
    /// The clips, in the file's order.
    pub clips: Vec<Handle<AnimationClip>>,
    /// The clips by their animation's name.
    pub named: HashMap<String, Handle<AnimationClip>>,
    /// The same clips for the crowd path ([`super::BodyClipPlayer`]), in the file's order.
    pub body_clips: Vec<Handle<BodyClip>>,
}

/// A clip retargeted onto a model's rig, for bodies on the crowd path
/// ([`super::BodyClipPlayer`]): a `.bvh` file's sub-asset `#BodyClip`
/// (`assets.load("motion/walk.bvh#BodyClip")`), [`GltfClips::body_clips`], or any
/// [`Clip`] of the model's bone count added by hand (a built-in [`crate::rig::Motion`]'s).
#[derive(Asset, TypePath, Clone, Debug, PartialEq)]
pub struct BodyClip(Clip);

impl BodyClip {
    /// `clip` as an asset (for a model of its bone count).
    #[must_use]
    pub fn new(clip: Clip) -> Self {
        Self(clip)
    }

    /// The clip.
    #[must_use]
    pub fn clip(&self) -> &Clip {
        &self.0
    }
}

/// The label of a `.bvh` file's [`BodyClip`].
pub const BODY_CLIP_LABEL: &str = "BodyClip";

/// Loads a `.glb` file's animations as [`GltfClips`] retargeted onto a model's rig (registered
/// by [`BodyModelPlugin`](super::BodyModelPlugin) when the app has `AnimationClip` assets).
/// It claims no extension, so Bevy's glTF loader keeps `.glb` for scenes: load by type,
/// `assets.load::<GltfClips>("motion/dances.glb")`.
#[cfg(feature = "gltf")]
#[derive(Default, bevy::reflect::TypePath)]
pub struct GltfClipsLoader;

#[cfg(feature = "gltf")]
impl AssetLoader for GltfClipsLoader {
    type Asset = GltfClips;
    type Settings = RetargetSettings;
    type Error = ClipLoaderError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        settings: &RetargetSettings,
        ctx: &mut LoadContext<'_>,
    ) -> Result<GltfClips, Self::Error> {
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes).await?;
        let sources =
            crate::io::parse_gltf_clips(&bytes, &ctx.path().to_string(), &file_stem(ctx))?;
        let model = settings.model(ctx).await?;
        let mut clips = Vec::with_capacity(sources.len());
        let mut body_clips = Vec::with_capacity(sources.len());
        let mut named = HashMap::new();
        for (i, source) in sources.iter().enumerate() {
            let (clip, body_clip) = settings.clip(&model, source)?;
            body_clips.push(ctx.add_labeled_asset(format!("{BODY_CLIP_LABEL}{i}"), body_clip));
            let clip = ctx.add_labeled_asset(format!("Clip{i}"), clip);
            named
                .entry(source.name.clone())
                .or_insert_with(|| clip.clone());
            clips.push(clip);
        }
        Ok(GltfClips {
            clips,
            named,
            body_clips,
        })
    }

    fn extensions(&self) -> &[&str] {
        &[]
    }
}

//! The `.pcabody` asset loader and its labeled sub-assets.

use std::fmt;

use bevy::asset::io::Reader;
use bevy::asset::{AssetLoader, AssetPath, LoadContext, RenderAssetUsages};
use bevy::reflect::TypePath;
use thiserror::Error;

use crate::geometry::NormalScratch;
use crate::io::{FormatError, from_bytes};
use crate::model::BodyModel;

use super::layout::ModelLayout;

/// The labeled sub-assets of a `.pcabody` asset (like bevy_gltf's `GltfAssetLabel`).
///
/// ```
/// use bevy_pca_body::plugin::BodyModelAssetLabel;
/// let path = BodyModelAssetLabel::Mesh.from_asset("bodies/makehuman.pcabody");
/// assert_eq!(path.to_string(), "bodies/makehuman.pcabody#Mesh");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BodyModelAssetLabel {
    /// The mean body as a render [`Mesh`](bevy::mesh::Mesh) (UV seams split, welded normals): `model.pcabody#Mesh`.
    Mesh,
}

impl BodyModelAssetLabel {
    /// The label as it appears after `#` in an asset path.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Mesh => "Mesh",
        }
    }

    /// The path of this sub-asset of the model at `path`.
    #[must_use]
    pub fn from_asset(self, path: impl Into<AssetPath<'static>>) -> AssetPath<'static> {
        path.into().with_label(self.as_str())
    }
}

impl fmt::Display for BodyModelAssetLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Loads `.pcabody` files as [`BodyModel`] assets, with the mean body as the labeled
/// sub-asset [`BodyModelAssetLabel::Mesh`] (`model.pcabody#Mesh`).
#[derive(Default, TypePath)]
pub struct BodyModelLoader;

/// Why a `.pcabody` asset failed to load.
#[derive(Debug, Error)]
pub enum BodyModelLoaderError {
    /// The asset source could not be read.
    #[error("could not read the model file: {0}")]
    Io(#[from] std::io::Error),
    /// The bytes are not a valid model.
    #[error(transparent)]
    Format(#[from] FormatError),
}

impl AssetLoader for BodyModelLoader {
    type Asset = BodyModel;
    type Settings = ();
    type Error = BodyModelLoaderError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _: &(),
        ctx: &mut LoadContext<'_>,
    ) -> Result<BodyModel, Self::Error> {
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes).await?;
        let model = from_bytes(&bytes)?;
        let layout = ModelLayout::new(&model, &[]);
        let mean = model.mean().to_vec();
        let mut normals = vec![[0.0; 3]; mean.len()];
        layout
            .normals
            .compute(&mean, &mut NormalScratch::default(), &mut normals);
        ctx.add_labeled_asset(
            BodyModelAssetLabel::Mesh.to_string(),
            layout.mesh(&mean, &normals, RenderAssetUsages::default()),
        );
        Ok(model)
    }

    fn extensions(&self) -> &[&str] {
        &["pcabody"]
    }
}

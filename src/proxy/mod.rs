//! Items that follow the body — clothes, hair, eyebrows, eyes, teeth, proxy meshes — as
//! MakeHuman ties them to its base mesh (`.mhclo`, `.proxy`): each item vertex a weighted sum of
//! three base vertices plus an offset scaled to the body, the base mesh being the body's vertices
//! followed by its helper points ([`crate::model::HelperPoints`]). Evaluation, skin weights,
//! the layers that hide what lies under an item, and binding any mesh modelled around the mean
//! body. Reading and writing the files is in [`crate::io`]. Builds on [`crate::model`].

mod bind;
mod item;
mod lod;
mod mask;
mod morph;
mod penetration;
mod skin;

pub use bind::{BindError, BindOptions, bind};
pub use item::{
    DECIMETRE, DEFAULT_Z_DEPTH, Proxy, ProxyError, ProxyMaterial, ProxyParts, ProxyRef, ScaleRef,
};
pub use lod::ItemLodError;
pub use mask::{CoverBand, OutfitMask, covered_skin, outfit_mask, outfit_mask_with};
pub use penetration::{
    BodySurface, Penetration, PushOut, SHARED_PUSH_BODIES, SHARED_PUSH_CLIP, penetration,
};
pub use skin::{base_skin, surface_skin};

//! What a body wears: [`BodyOutfit`] (user-written) and its plugin-written state, the items'
//! child entities ([`BodyItemOf`]) with their own meshes.

use bevy::asset::{AssetId, Handle};
use bevy::ecs::prelude::*;
use bevy::mesh::Mesh;
use bevy::prelude::ReflectDefault;
use bevy::reflect::Reflect;

use std::collections::HashMap;
use std::sync::Arc;

use crate::geometry::NormalScratch;
use crate::model::{BodyModel, BodyModelScratch, SkinInfluences};
use crate::proxy::{Proxy, PushOut, base_skin};

use super::items::BodyItem;

/// The items a body wears (clothes, hair, eyebrows, eyes, teeth: [`BodyItem`] assets loaded
/// from `.mhclo` files). Each becomes a child entity ([`BodyItemOf`]) with its own mesh, shaped
/// in the same frame as the body, skinned by the body's joints when it has a
/// [`BodySkeleton`](super::BodySkeleton); the body faces the items cover are not drawn
/// (MakeHuman's `delete_verts` and `z_depth` layers). Items that are still loading join when they
/// have loaded.
///
/// ```
/// # #[cfg(feature = "bevy")] {
/// use bevy::prelude::*;
/// use bevy_pca_body::plugin::{BodyOutfit, BodyShape, DEFAULT_MODEL};
///
/// fn spawn(mut commands: Commands, assets: Res<AssetServer>) {
///     commands.spawn((
///         BodyShape::mean(assets.load(DEFAULT_MODEL)),
///         BodyOutfit::new([
///             assets.load("items/clothes/male_worksuit01/male_worksuit01.mhclo"),
///             assets.load("items/hair/short02/short02.mhclo"),
///         ]),
///     ));
/// }
/// # }
/// ```
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default)]
pub struct BodyOutfit {
    /// The items, in any order (their layers come from each item's `z_depth`).
    pub items: Vec<Handle<BodyItem>>,
    /// On a body with its own mesh, the garments (items that hide skin: a `delete_verts` list)
    /// are pushed this far (metres) in front of the skin that is still drawn wherever their fit
    /// dips behind it, so no skin shows through them at rest (MakeHuman's fit leaves up to a few
    /// percent of a suit's vertices inside). `None`: MakeHuman's fit exactly, as the shared-mesh
    /// path always draws it. Default 2 mm.
    pub push_out: Option<f32>,
}

/// [`BodyOutfit::push_out`]'s default, metres.
pub const DEFAULT_PUSH_OUT: f32 = 0.002;

impl Default for BodyOutfit {
    fn default() -> Self {
        Self {
            items: Vec::new(),
            push_out: Some(DEFAULT_PUSH_OUT),
        }
    }
}

impl BodyOutfit {
    /// An outfit of `items`, garments pushed out of the skin by [`DEFAULT_PUSH_OUT`].
    #[must_use]
    pub fn new(items: impl IntoIterator<Item = Handle<BodyItem>>) -> Self {
        Self {
            items: items.into_iter().collect(),
            ..Self::default()
        }
    }

    /// The same outfit with `push_out` (see the field).
    #[must_use]
    pub fn with_push_out(mut self, push_out: Option<f32>) -> Self {
        self.push_out = push_out;
        self
    }
}

/// On each item entity of a dressed body (plugin-written): whose item it is.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct BodyItemOf {
    /// The body wearing it.
    pub body: Entity,
    /// The item.
    pub item: AssetId<BodyItem>,
}

/// Plugin-written: a dressed body's item entities and the buffers their shapes are made in.
#[derive(Component, Debug, Default)]
pub struct BodyOutfitMeshes {
    pub(super) worn: Vec<WornItem>,
    /// The items of the [`BodyOutfit`] when it was last dressed, loaded or not.
    pub(super) dressed_from: Vec<AssetId<BodyItem>>,
    /// The body mesh whose faces were hidden (a rebuilt body has a new one).
    pub(super) masked: Option<AssetId<Mesh>>,
    /// The items need their shape written (just dressed).
    pub(super) needs_shape: bool,
    /// The buffers hold a shape not yet written into the meshes.
    pub(super) fresh: bool,
    /// Dressed for a body on the shared-mesh path.
    pub(super) shared: bool,
    /// Per body face, whether it is drawn under the outfit.
    pub(super) drawn_body: Vec<bool>,
    /// The body's base mesh (vertices, then helper points), `[n + h]`.
    pub(super) base: Vec<[f32; 3]>,
    pub(super) scratch: BodyModelScratch,
    pub(super) normal: NormalScratch,
}

impl BodyOutfitMeshes {
    /// The item entities, in the order of the loaded items of the [`BodyOutfit`].
    pub fn entities(&self) -> impl Iterator<Item = Entity> + '_ {
        self.worn.iter().map(|w| w.entity)
    }
}

/// One item entity of a dressed body.
#[derive(Debug)]
pub(super) struct WornItem {
    pub(super) item: AssetId<BodyItem>,
    pub(super) entity: Entity,
    pub(super) mesh: Handle<Mesh>,
    /// Per item face, whether it is drawn (not hidden under an outer item).
    pub(super) drawn: Vec<bool>,
    /// Item vertex positions and normals, `[v]`.
    pub(super) positions: Vec<[f32; 3]>,
    pub(super) normals: Vec<[f32; 3]>,
    /// Whether the item hides skin (a garment: pushed out of what is drawn).
    pub(super) garment: bool,
    /// For a garment on its own mesh: its push-out binding on this model.
    pub(super) push: Option<Arc<PushOut>>,
    /// Skin weights per item vertex, for a model with a rig.
    pub(super) skin: Option<Arc<Vec<SkinInfluences>>>,
    /// Whether the entity is bound to the body's current joints.
    pub(super) skinned: bool,
    /// Drawn through the item's shared mesh (morph targets weighted by the body's weights).
    pub(super) shared: bool,
}

/// What is made once per item and model: one shared mesh per skinning (the item on the mean body
/// with the model's components as morph targets,
/// [`Proxy::morph_targets`](crate::proxy::Proxy::morph_targets)), the garments' push-out
/// bindings, and the shared body meshes without what a set of items hides.
#[derive(Resource, Default)]
pub(super) struct SharedItemMeshes {
    pub(super) meshes: HashMap<(AssetId<BodyItem>, AssetId<BodyModel>, bool), Handle<Mesh>>,
    /// Copies of shared body meshes without the faces a set of items hides, per shared mesh and
    /// (sorted) hiding items.
    pub(super) masked_bodies: HashMap<MaskedBody, Handle<Mesh>>,
    /// The push-out binding of each garment on each model.
    pub(super) push_outs: HashMap<(AssetId<BodyItem>, AssetId<BodyModel>), Arc<PushOut>>,
    /// Each item's skin weights on each model (`None`: the model has no rig, or the item does
    /// not fit it).
    skins: HashMap<(AssetId<BodyItem>, AssetId<BodyModel>), Option<SharedSkin>>,
    /// Each model's base skin weights ([`base_skin`]), while items are weighted from them.
    base_skins: HashMap<AssetId<BodyModel>, Option<SharedSkin>>,
}

/// Skin weights made once and shared by every body that uses them.
pub(super) type SharedSkin = Arc<Vec<SkinInfluences>>;

/// A shared body mesh and the (sorted) items whose hidden faces a copy of it leaves out.
pub(super) type MaskedBody = (AssetId<Mesh>, Vec<AssetId<BodyItem>>);

impl SharedItemMeshes {
    /// Forgets the meshes made with a changed item.
    pub(super) fn forget_item(&mut self, item: AssetId<BodyItem>) {
        self.meshes.retain(|(i, _, _), _| *i != item);
        self.masked_bodies
            .retain(|(_, hiders), _| !hiders.contains(&item));
        self.push_outs.retain(|(i, _), _| *i != item);
        self.skins.retain(|(i, _), _| *i != item);
    }

    /// The skin weights of `item` (asset `item_id`) on `model` (asset `model_id`), made once:
    /// the body's through the item's references (MakeHuman's rule).
    pub(super) fn item_skin(
        &mut self,
        item_id: AssetId<BodyItem>,
        item: &Proxy,
        model_id: AssetId<BodyModel>,
        model: &BodyModel,
    ) -> Option<Arc<Vec<SkinInfluences>>> {
        let base_skins = &mut self.base_skins;
        self.skins
            .entry((item_id, model_id))
            .or_insert_with(|| {
                let base = base_skins
                    .entry(model_id)
                    .or_insert_with(|| base_skin(model).map(Arc::new));
                base.as_ref()
                    .and_then(|skin| item.skin(skin).ok())
                    .map(Arc::new)
            })
            .clone()
    }

    /// Forgets the copies of shared body meshes that only this cache holds.
    pub(super) fn forget_unused_copies(&mut self) {
        self.masked_bodies.retain(|_, copy| match copy {
            Handle::Strong(strong) => Arc::strong_count(strong) > 1,
            Handle::Uuid(..) => true,
        });
    }

    /// Forgets the item meshes of a changed model (its bodies' shared meshes are new ones).
    pub(super) fn forget_model(&mut self, model: AssetId<BodyModel>) {
        self.meshes.retain(|(_, m, _), _| *m != model);
        self.push_outs.retain(|(_, m), _| *m != model);
        self.skins.retain(|(_, m), _| *m != model);
        self.base_skins.remove(&model);
        self.masked_bodies.clear(); // (copies of meshes that may be gone; remade on demand)
    }
}

//! What a body wears: [`BodyOutfit`] (user-written) and its plugin-written state, the items'
//! child entities ([`BodyItemOf`]) with their own meshes.

use bevy::asset::{AssetId, Handle};
use bevy::ecs::prelude::*;
use bevy::mesh::Mesh;
use bevy::prelude::ReflectDefault;
use bevy::reflect::Reflect;

use std::collections::HashMap;
use std::sync::Arc;

use crate::geometry::{LodMesh, NormalScratch, RenderLayout};
use crate::model::{BodyModel, BodyModelScratch, SkinInfluences};
use crate::proxy::{CoverBand, Proxy, PushOut, base_skin, covered_skin};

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
    /// The garments (items that hide skin: a `delete_verts` list) are pushed this far (metres)
    /// in front of the skin that is still drawn wherever their fit dips behind it, so no skin
    /// shows through them at rest (MakeHuman's fit leaves up to a few percent of a suit's
    /// vertices inside). A body with its own mesh is pushed in its own shape; the shared-mesh
    /// path's garment carries one correction made over a set of bodies
    /// ([`PushOut::shared_correction`](crate::proxy::PushOut::shared_correction)).
    /// `None`: MakeHuman's fit exactly. Default 2 mm.
    pub push_out: Option<f32>,
    /// Garments also hide the skin they cover closely on the mean body
    /// ([`CoverBand::GARMENT`](crate::proxy::CoverBand::GARMENT)), not only their
    /// `delete_verts`: skin a tight suit nearly touches at rest would otherwise show through it
    /// once the body moves (docs/results.md, "Skin through clothes"). `false`: MakeHuman's
    /// hiding exactly. Default `true`.
    pub hide_covered: bool,
}

/// [`BodyOutfit::push_out`]'s default, metres.
pub const DEFAULT_PUSH_OUT: f32 = 0.002;

impl Default for BodyOutfit {
    fn default() -> Self {
        Self {
            items: Vec::new(),
            push_out: Some(DEFAULT_PUSH_OUT),
            hide_covered: true,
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

    /// The same outfit with `hide_covered` (see the field).
    #[must_use]
    pub fn with_hide_covered(mut self, hide_covered: bool) -> Self {
        self.hide_covered = hide_covered;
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
    /// Per coarse level of the body, per level triangle, whether it is drawn under the outfit.
    pub(super) drawn_levels: Vec<Vec<bool>>,
    /// The body's base mesh (vertices, then helper points), `[n + h]`.
    pub(super) base: Vec<[f32; 3]>,
    /// The body at each coarse level's vertices, while its garments' levels are pushed out of
    /// it, `[levels][level vertices]`.
    pub(super) level_bodies: Vec<Vec<[f32; 3]>>,
    pub(super) scratch: BodyModelScratch,
    pub(super) normal: NormalScratch,
}

impl BodyOutfitMeshes {
    /// The item entities, in the order of the loaded items of the [`BodyOutfit`].
    pub fn entities(&self) -> impl Iterator<Item = Entity> + '_ {
        self.worn.iter().map(|w| w.entity)
    }

    /// The item entities' children that draw the items' coarser levels of detail (a body with
    /// a [`BodyLod`](super::BodyLod) drawing several levels), each with its [`BodyItemOf`].
    pub fn level_entities(&self) -> impl Iterator<Item = Entity> + '_ {
        self.worn
            .iter()
            .flat_map(|w| w.levels.iter().filter_map(|l| l.child))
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
    /// For a garment on its own mesh: its push-out binding on this model (a shared mesh is
    /// pushed when it is made).
    pub(super) push: Option<Arc<PushOut>>,
    /// Skin weights per item vertex, for a model with a rig.
    pub(super) skin: Option<Arc<Vec<SkinInfluences>>>,
    /// Whether the entity is bound to the body's current joints.
    pub(super) skinned: bool,
    /// Drawn through the item's shared mesh (morph targets weighted by the body's weights).
    pub(super) shared: bool,
    /// The level of detail the item entity's own mesh is drawn at (the body's first drawn one).
    pub(super) first: usize,
    /// The item's coarser levels drawn, each its own child entity (with the body's).
    pub(super) levels: Vec<WornLevel>,
    /// The item's levels of detail on the body's model, when the body draws coarse levels.
    pub(super) item_levels: Option<Arc<ItemLevels>>,
}

impl WornItem {
    /// The item's entities with a mesh, its own first: the levels beyond the first are children.
    pub(super) fn entities(&self) -> impl Iterator<Item = Entity> + '_ {
        std::iter::once(self.entity).chain(self.levels.iter().filter_map(|l| l.child))
    }

    /// Forgets the item's coarse levels, despawning the child entities that drew them.
    pub(super) fn despawn_levels(&mut self, commands: &mut Commands) {
        for level in self.levels.drain(..) {
            if let Some(child) = level.child {
                commands.entity(child).try_despawn();
            }
        }
    }
}

/// One coarse level of detail of a worn item: its mesh and, on the own-mesh path, the buffers
/// its shape is made in.
#[derive(Debug)]
pub(super) struct WornLevel {
    /// The level (≥ 1), the body's and the item's.
    pub(super) level: usize,
    /// The entity drawing it: a child of the item entity, or `None` when it is the item entity
    /// itself (the body's first drawn level is a coarse one).
    pub(super) child: Option<Entity>,
    pub(super) mesh: Handle<Mesh>,
    /// The level's vertex positions and normals, `[level vertices]`.
    pub(super) positions: Vec<[f32; 3]>,
    pub(super) normals: Vec<[f32; 3]>,
}

/// An item's levels of detail on one model, one per coarse level of the body: each level's mesh
/// (its vertices a subset of the item's) and its push-out binding against the body's level.
#[derive(Debug)]
pub(super) struct ItemLevels {
    /// `levels[k - 1]` is level k.
    pub(super) levels: Vec<ItemLevel>,
}

/// One level of an item's [`ItemLevels`].
#[derive(Debug)]
pub(super) struct ItemLevel {
    pub(super) mesh: LodMesh,
    /// The item level's vertices bound to the body level's triangles (fan order of its welded
    /// triangles), on the mean body.
    pub(super) push: PushOut,
}

/// What is made once per item and model: one shared mesh per skinning (the item on the mean body
/// with the model's components as morph targets,
/// [`Proxy::morph_targets`](crate::proxy::Proxy::morph_targets)), the garments' push-out
/// bindings, and the shared body meshes without what a set of items hides.
#[derive(Resource, Default)]
pub(super) struct SharedItemMeshes {
    pub(super) meshes: HashMap<SharedItem, Handle<Mesh>>,
    /// Copies of shared body meshes without the faces a set of items hides, per shared mesh and
    /// (sorted) hiding items.
    pub(super) masked_bodies: HashMap<MaskedBody, Handle<Mesh>>,
    /// The push-out binding of each garment on each model.
    push_outs: HashMap<ItemOnModel, Arc<PushOut>>,
    /// Each item's levels of detail on each model (`None`: they could not be made, the item is
    /// drawn whole at every level).
    item_levels: HashMap<ItemOnModel, Option<Arc<ItemLevels>>>,
    /// Shared meshes of items' coarse levels, per shared item mesh and level.
    pub(super) level_meshes: HashMap<(SharedItem, usize), Handle<Mesh>>,
    /// The skin each garment covers on each model's mean body ([`covered_skin`]).
    covers: HashMap<ItemOnModel, Arc<Vec<u32>>>,
    /// Each item's skin weights on each model (`None`: the model has no rig, or the item does
    /// not fit it).
    skins: HashMap<ItemOnModel, Option<SharedSkin>>,
    /// Each model's base skin weights ([`base_skin`]), while items are weighted from them.
    base_skins: HashMap<AssetId<BodyModel>, Option<SharedSkin>>,
}

/// An item on a model: the key of what is made once per item and model.
pub(super) type ItemOnModel = (AssetId<BodyItem>, AssetId<BodyModel>);

/// Skin weights made once and shared by every body that uses them.
pub(super) type SharedSkin = Arc<Vec<SkinInfluences>>;

/// A shared body mesh, the (sorted) items whose hidden faces a copy of it leaves out, and
/// whether they hide the skin they cover ([`BodyOutfit::hide_covered`]).
pub(super) type MaskedBody = (AssetId<Mesh>, Vec<AssetId<BodyItem>>, bool);

/// What a shared item mesh is made for: the item, the model, whether it is skinned, the
/// push-out margin's bits (`None`: not pushed) and whether the skin it covers is hidden (which
/// changes what it is pushed out of).
pub(super) type SharedItem = (
    AssetId<BodyItem>,
    AssetId<BodyModel>,
    bool,
    Option<u32>,
    bool,
);

impl SharedItemMeshes {
    /// Forgets the meshes made with a changed item.
    pub(super) fn forget_item(&mut self, item: AssetId<BodyItem>) {
        self.meshes.retain(|(i, ..), _| *i != item);
        self.masked_bodies
            .retain(|(_, hiders, _), _| !hiders.contains(&item));
        self.push_outs.retain(|(i, _), _| *i != item);
        self.covers.retain(|(i, _), _| *i != item);
        self.item_levels.retain(|(i, _), _| *i != item);
        self.level_meshes.retain(|((i, ..), _), _| *i != item);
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

    /// The push-out binding of the garment `item` (asset `item_id`) on `model` (asset
    /// `model_id`), made once: each vertex tied to the body triangles around it on the mean body.
    pub(super) fn push_out(
        &mut self,
        item_id: AssetId<BodyItem>,
        item: &Proxy,
        model_id: AssetId<BodyModel>,
        model: &BodyModel,
    ) -> Arc<PushOut> {
        self.push_outs
            .entry((item_id, model_id))
            .or_insert_with(|| {
                let fit = on_mean(item, model);
                Arc::new(PushOut::new(model.mean(), model.topology(), &fit))
            })
            .clone()
    }

    /// The body vertices the garment `item` covers on `model`'s mean body
    /// ([`CoverBand::GARMENT`]), made once.
    pub(super) fn cover(
        &mut self,
        item_id: AssetId<BodyItem>,
        item: &Proxy,
        model_id: AssetId<BodyModel>,
        model: &BodyModel,
    ) -> Arc<Vec<u32>> {
        self.covers
            .entry((item_id, model_id))
            .or_insert_with(|| {
                let fit = on_mean(item, model);
                Arc::new(covered_skin(
                    model.mean(),
                    &fit,
                    item.topology(),
                    CoverBand::GARMENT,
                ))
            })
            .clone()
    }

    /// The levels of detail of `item` (asset `item_id`, render layout `render`) on `model`
    /// (asset `model_id`, whose coarse levels are `body_levels`), made once at the body's ratios
    /// (`ratios`, as many as the body has levels); `None` (with a warning, once) when they
    /// cannot be made.
    #[expect(
        clippy::too_many_arguments,
        reason = "the item, the model and its levels"
    )]
    pub(super) fn item_levels(
        &mut self,
        item_id: AssetId<BodyItem>,
        item: &Proxy,
        render: &RenderLayout,
        model_id: AssetId<BodyModel>,
        model: &BodyModel,
        body_levels: &[&LodMesh],
        ratios: &[f32],
    ) -> Option<Arc<ItemLevels>> {
        self.item_levels
            .entry((item_id, model_id))
            .or_insert_with(|| {
                let ratios = &ratios[..body_levels.len().min(ratios.len())];
                let meshes = match item.levels_of_detail(model, render, ratios) {
                    Ok(meshes) if meshes.len() == body_levels.len() => meshes,
                    Ok(_) => return None, // (the body has levels the plugin's ratios do not name)
                    Err(err) => {
                        bevy::log::warn!(
                            "item {:?}: no levels of detail ({err}), drawn whole at every level",
                            item.name()
                        );
                        return None;
                    }
                };
                let on_mean = on_mean(item, model);
                let levels = meshes
                    .into_iter()
                    .zip(body_levels)
                    .map(|(mesh, body)| ItemLevel {
                        push: PushOut::new(
                            &body.gather(model.mean()),
                            &body.welded_topology(),
                            &mesh.gather(&on_mean),
                        ),
                        mesh,
                    })
                    .collect();
                Some(Arc::new(ItemLevels { levels }))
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
        self.meshes.retain(|(_, m, ..), _| *m != model);
        self.push_outs.retain(|(_, m), _| *m != model);
        self.covers.retain(|(_, m), _| *m != model);
        self.item_levels.retain(|(_, m), _| *m != model);
        self.level_meshes.retain(|((_, m, ..), _), _| *m != model);
        self.skins.retain(|(_, m), _| *m != model);
        self.base_skins.remove(&model);
        self.masked_bodies.clear(); // (copies of meshes that may be gone; remade on demand)
    }
}

/// `item` (checked against the model's base mesh) on `model`'s mean body.
fn on_mean(item: &Proxy, model: &BodyModel) -> Vec<[f32; 3]> {
    let base = model
        .evaluate_base(&[])
        .expect("a validated model evaluates its mean body");
    item.evaluate_to_vec(&base)
        .expect("an item is checked against the base before it is worn")
}

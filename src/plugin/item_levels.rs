//! A worn item at the body's levels of detail: the item entity draws the body's first drawn
//! level, a child entity each further one, with the body's `VisibilityRange`s, so body and item
//! hand over together. Each coarse level is the item simplified at the body's ratio
//! ([`Proxy::levels_of_detail`](crate::proxy::Proxy::levels_of_detail)) and pushed out of the
//! body's level (a coarse body cuts the chords of the full one: a full-detail garment on it
//! lets skin through, docs/results.md "Items at the levels of detail").

use bevy::asset::{AssetId, Assets, Handle, RenderAssetUsages};
use bevy::camera::visibility::{NoAutoAabb, VisibilityRange};
use bevy::ecs::name::Name;
use bevy::ecs::prelude::*;
use bevy::mesh::morph::MeshMorphWeights;
use bevy::mesh::{Indices, Mesh, Mesh3d, PrimitiveTopology, VertexAttributeValues};

use crate::geometry::{LodMesh, NormalScratch};
use crate::model::{BodyModel, MorphTargets, SkinInfluences};

use super::items::BodyItem;
use super::layout::{FROZEN_FINGERS_LEVEL, ModelLayout, bevy_uvs};
use super::outfit::{BodyItemOf, ItemLevels, SharedItem, SharedItemMeshes, WornItem, WornLevel};
use super::shared::{morph_attributes, shared_bounds};

/// A shared item's push-out at its levels: per coarse body level the level's triangles the item
/// alone leaves drawn, and the margin (`None`: not pushed).
pub(super) type LevelPush<'a> = Option<(&'a [Vec<bool>], f32)>;

/// What the levels of one worn item are made from.
pub(super) struct LevelsOf<'a> {
    pub(super) body: Entity,
    pub(super) item_id: AssetId<BodyItem>,
    pub(super) item: &'a BodyItem,
    pub(super) model: &'a BodyModel,
    pub(super) layout: &'a ModelLayout,
    pub(super) levels: &'a ItemLevels,
    /// Per item face, whether it is drawn (not hidden under an outer item).
    pub(super) drawn: &'a [bool],
    /// The item's skin weights, for a skinned body.
    pub(super) skin: Option<&'a [SkinInfluences]>,
    /// On the shared path: the shared item mesh's key, and per coarse body level the body
    /// level's triangles the item alone leaves drawn with the push-out margin (`None`: no push).
    pub(super) shared: Option<(SharedItem, LevelPush<'a>)>,
    pub(super) usages: RenderAssetUsages,
}

/// Gives `worn` its coarse levels among `drawn` (the body's drawn levels, finest first, with
/// their ranges; `None` when it draws one level): the item entity gets the first one's mesh
/// when that is coarse, a child entity each further one. The item's old level entities go.
pub(super) fn dress_levels(
    commands: &mut Commands,
    meshes: &mut Assets<Mesh>,
    shared_items: &mut SharedItemMeshes,
    worn: &mut WornItem,
    drawn: &[(usize, Option<VisibilityRange>)],
    of: &LevelsOf,
) {
    worn.despawn_levels(commands);
    // (the item's targets, for the shared path's levels: made once for all of them)
    let mut targets = None;
    for (k, (level, range)) in drawn.iter().enumerate() {
        // (a level beyond the first is a child of the item entity)
        let mut entity = match k {
            0 => commands.entity(worn.entity),
            _ => commands.spawn((
                Name::new(format!("item {} LOD{level}", of.item.proxy().name())),
                BodyItemOf {
                    body: of.body,
                    item: of.item_id,
                },
                ChildOf(worn.entity),
            )),
        };
        match range {
            Some(range) => entity.insert(range.clone()),
            None => entity.remove::<VisibilityRange>(),
        };
        if *level == 0 {
            continue; // the item's own mesh
        }
        let mesh = match &of.shared {
            Some((key, push)) => {
                let at = (*key, *level);
                shared_level_mesh(meshes, shared_items, at, *push, &mut targets, of)
            }
            None => Some(meshes.add(own_level_mesh(of, *level))),
        };
        let Some(mesh) = mesh else {
            continue;
        };
        entity.insert(Mesh3d(mesh.clone()));
        if of.shared.is_some() {
            entity.insert((
                MeshMorphWeights::Reference(of.body),
                shared_bounds(of.layout),
                NoAutoAabb,
            ));
        }
        let child = (k > 0).then(|| entity.id());
        if k == 0 {
            worn.mesh = mesh.clone();
            worn.first = *level;
        }
        let vertices = of.levels.levels[level - 1].mesh.model_vertices.len();
        worn.levels.push(WornLevel {
            level: *level,
            child,
            mesh,
            positions: vec![[0.0; 3]; vertices],
            normals: vec![[0.0; 3]; vertices],
        });
    }
}

/// Takes `worn`'s coarse levels away (an item without levels of detail): the item entity draws
/// the whole item, in `drawn`'s one range.
pub(super) fn clear_levels(
    commands: &mut Commands,
    worn: &mut WornItem,
    drawn: &[(usize, Option<VisibilityRange>)],
) {
    worn.despawn_levels(commands);
    let mut entity = commands.entity(worn.entity);
    match drawn.first().and_then(|(_, range)| range.clone()) {
        Some(range) => entity.insert(range),
        None => entity.remove::<VisibilityRange>(),
    };
}

/// Level `level`'s triangles (render vertex indices) with a corner on a drawn item face.
fn level_indices(of: &LevelsOf, level: usize) -> Indices {
    let lod = &of.levels.levels[level - 1].mesh;
    let topology = of.item.proxy().topology();
    let mut visible = vec![false; of.item.proxy().vertex_count()];
    for ((start, arity), _) in topology.faces().zip(of.drawn).filter(|(_, d)| **d) {
        for &v in &topology.indices[start..start + arity] {
            visible[v as usize] = true;
        }
    }
    let item_vertex = |r: u32| lod.model_vertices[lod.render.render_to_model[r as usize] as usize];
    Indices::U32(
        lod.render
            .triangles
            .iter()
            .filter(|t| t.iter().any(|&r| visible[item_vertex(r) as usize]))
            .flatten()
            .copied()
            .collect(),
    )
}

/// A level's render mesh with zero positions (written by the item's reshape), its UVs, drawn
/// triangles and, for a skinned body, its skin.
fn own_level_mesh(of: &LevelsOf, level: usize) -> Mesh {
    let lod = &of.levels.levels[level - 1].mesh;
    let r = lod.render.vertex_count();
    let mut mesh = Mesh::new(PrimitiveTopology::TriangleList, of.usages)
        .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, vec![[0.0f32; 3]; r])
        .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, vec![[0.0f32, 1.0, 0.0]; r]);
    if !lod.render.uvs.is_empty() {
        mesh.insert_attribute(Mesh::ATTRIBUTE_UV_0, bevy_uvs(&lod.render.uvs));
    }
    mesh.insert_indices(level_indices(of, level));
    if let Some(skin) = of.skin {
        insert_level_skin(&mut mesh, lod, level, skin, of.layout);
    }
    mesh
}

/// The shared mesh of an item's level (made once per shared item and level, `(key, level)`):
/// the item's targets (`full`, made here when `None`) at the level's vertices, pushed out of the
/// body's level by one correction made over a set of bodies when `push` says so.
fn shared_level_mesh(
    meshes: &mut Assets<Mesh>,
    shared_items: &mut SharedItemMeshes,
    (key, level): (SharedItem, usize),
    push: LevelPush,
    full: &mut Option<MorphTargets>,
    of: &LevelsOf,
) -> Option<Handle<Mesh>> {
    if let Some(mesh) = shared_items.level_meshes.get(&(key, level)) {
        return Some(mesh.clone());
    }
    let item_level = &of.levels.levels[level - 1];
    let lod = &item_level.mesh;
    if full.is_none() {
        match of.item.proxy().morph_targets(of.model) {
            Ok(targets) => *full = Some(targets),
            Err(err) => {
                bevy::log::warn!("item {:?}: no shared mesh, {err}", of.item.proxy().name());
                return None;
            }
        }
    }
    let full = full.as_ref()?;
    let mut targets = full.at_vertices(&lod.model_vertices, &lod.normals);
    if let Some((drawn, margin)) = push {
        let body = &of.layout.levels[level - 1].mesh;
        let at = Some((
            body.model_vertices.as_slice(),
            lod.model_vertices.as_slice(),
        ));
        let correction = item_level
            .push
            .shared_correction_at(of.item.proxy(), of.model, at, &drawn[level - 1], margin)
            .ok()?;
        for (p, d) in targets.base_positions.iter_mut().zip(&correction) {
            *p = std::array::from_fn(|a| p[a] + d[a]);
        }
        lod.normals.compute(
            &targets.base_positions,
            &mut NormalScratch::default(),
            &mut targets.base_normals,
        );
    }
    let mesh = meshes.add(shared_mesh_of(of, level, &targets));
    shared_items.level_meshes.insert((key, level), mesh.clone());
    Some(mesh)
}

/// A level's shared render mesh from its targets (every triangle: the index buffer is every
/// body's).
fn shared_mesh_of(of: &LevelsOf, level: usize, targets: &MorphTargets) -> Mesh {
    let lod = &of.levels.levels[level - 1].mesh;
    let render = &lod.render;
    let mut positions = vec![[0.0; 3]; render.vertex_count()];
    let mut normals = vec![[0.0; 3]; render.vertex_count()];
    render.scatter(&targets.base_positions, &mut positions);
    render.scatter(&targets.base_normals, &mut normals);
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, normals);
    if !render.uvs.is_empty() {
        mesh.insert_attribute(Mesh::ATTRIBUTE_UV_0, bevy_uvs(&render.uvs));
    }
    mesh.insert_indices(Indices::U32(
        render.triangles.iter().flatten().copied().collect(),
    ));
    mesh.set_morph_targets(morph_attributes(targets, &render.render_to_model));
    let names = (1..=targets.position_deltas.len()).map(|i| format!("PC{i}"));
    mesh.set_morph_target_names(names.collect());
    if let Some(skin) = of.skin {
        insert_level_skin(&mut mesh, lod, level, skin, of.layout);
    }
    mesh
}

/// The skin attributes of an item level's render vertices (`skin` per item vertex); from
/// [`FROZEN_FINGERS_LEVEL`] on the fingers ride on their hands, as the body's levels do.
pub(super) fn insert_level_skin(
    mesh: &mut Mesh,
    lod: &LodMesh,
    level: usize,
    skin: &[SkinInfluences],
    layout: &ModelLayout,
) {
    let item_vertex = |r: &u32| lod.model_vertices[*r as usize] as usize;
    let frozen = layout
        .skin
        .as_ref()
        .filter(|_| level >= FROZEN_FINGERS_LEVEL);
    let bones: Vec<[u16; 4]> = lod
        .render
        .render_to_model
        .iter()
        .map(|r| {
            let bones = skin[item_vertex(r)].bones;
            frozen.map_or(bones, |s| s.on_hands(bones))
        })
        .collect();
    let weights: Vec<[f32; 4]> = lod
        .render
        .render_to_model
        .iter()
        .map(|r| skin[item_vertex(r)].weights)
        .collect();
    mesh.insert_attribute(
        Mesh::ATTRIBUTE_JOINT_INDEX,
        VertexAttributeValues::Uint16x4(bones),
    );
    mesh.insert_attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT, weights);
}

/// The body's drawn levels, finest first, with their ranges when it draws more than one.
pub(super) fn drawn_levels(
    lod: Option<&super::lod::BodyLod>,
    first: usize,
    layout: &ModelLayout,
) -> Vec<(usize, Option<VisibilityRange>)> {
    let drawn = lod.map_or_else(Vec::new, |lod| lod.drawn(layout.level_count()));
    if drawn.len() < 2 {
        return vec![(first, None)];
    }
    drawn.into_iter().map(|(l, r)| (l, Some(r))).collect()
}

/// Per coarse level of the body, per level triangle, whether it is drawn under `hidden` (per
/// base vertex, [`level_triangles_drawn`]).
pub(super) fn drawn_body_levels(layout: &ModelLayout, hidden: &[bool]) -> Vec<Vec<bool>> {
    layout
        .levels
        .iter()
        .map(|level| level_triangles_drawn(&level.mesh, hidden))
        .collect()
}

/// Per triangle of the body's level `lod`, whether it is drawn under `hidden` (per base vertex):
/// a coarse triangle is when any of its corners is not hidden.
pub(super) fn level_triangles_drawn(lod: &LodMesh, hidden: &[bool]) -> Vec<bool> {
    lod.welded_triangles()
        .iter()
        .map(|t| {
            t.iter().any(|&v| {
                !hidden
                    .get(lod.model_vertices[v as usize] as usize)
                    .copied()
                    .unwrap_or(false)
            })
        })
        .collect()
}

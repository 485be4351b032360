//! What the plugin derives once per model: the render layout, the normal solver, the skin
//! attributes and the levels of detail.

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use bevy::asset::AssetId;
use bevy::asset::RenderAssetUsages;
use bevy::ecs::resource::Resource;
use bevy::log::warn;
use bevy::math::{Quat, Vec3};
use bevy::mesh::{Indices, Mesh, PrimitiveTopology, VertexAttributeValues};

use crate::geometry::{LodMesh, NormalSolver, RenderLayout};
use crate::model::{BodyModel, SubsetModel};
use crate::rig::ContactPoints;

/// Render layouts of the loaded models, refreshed on their asset events.
#[derive(Resource, Default)]
pub(super) struct BodyModelLayouts {
    layouts: HashMap<AssetId<BodyModel>, Arc<ModelLayout>>,
    /// Models (re)loaded this frame: their entities are reshaped.
    reloaded: HashSet<AssetId<BodyModel>>,
}

impl BodyModelLayouts {
    /// The layout of a loaded model.
    pub(super) fn get(&self, id: AssetId<BodyModel>) -> Option<&ModelLayout> {
        self.layouts.get(&id).map(|l| &**l)
    }

    /// Whether the model was (re)loaded this frame.
    pub(super) fn reloaded(&self, id: AssetId<BodyModel>) -> bool {
        self.reloaded.contains(&id)
    }

    /// Whether any model was (re)loaded this frame.
    pub(super) fn any_reloaded(&self) -> bool {
        !self.reloaded.is_empty()
    }

    /// A new frame: no model (re)loaded yet.
    pub(super) fn start_frame(&mut self) {
        self.reloaded.clear();
    }

    /// A (re)loaded model's layout.
    pub(super) fn insert(&mut self, id: AssetId<BodyModel>, layout: Arc<ModelLayout>) {
        self.layouts.insert(id, layout);
        self.reloaded.insert(id);
    }

    /// Forgets a removed model.
    pub(super) fn remove(&mut self, id: AssetId<BodyModel>) {
        self.layouts.remove(&id);
    }
}

/// What the plugin derives once per model.
#[derive(Debug)]
pub(super) struct ModelLayout {
    pub(super) render: RenderLayout,
    /// Triangle `t` of `render` belongs to face `face_of_triangle[t]` of the model.
    pub(super) face_of_triangle: Vec<u32>,
    pub(super) normals: NormalSolver,
    /// For a model with a rig.
    pub(super) skin: Option<SkinLayout>,
    /// For a model with a rig: where its posed bodies can touch the ground.
    pub(super) contacts: Option<ContactPoints>,
    /// The coarser levels of detail: `levels[k - 1]` is level k (level 0 is the full mesh).
    pub(super) levels: Vec<LevelLayout>,
    /// The model at the vertices near the mean body's soles (the lowest 1 % of its height): where
    /// any body's lowest vertex is, for bodies whose full shape is not evaluated on the CPU.
    pub(super) sole: Option<SubsetModel>,
    /// A sphere around every body of the model (centre and radius, metres, in the entity's
    /// frame): the mean body's bounding box, its half diagonal grown by half for extreme shapes.
    pub(super) bounding_sphere: (Vec3, f32),
}

/// What skeleton entities of a rigged model share.
#[derive(Debug)]
pub(super) struct SkinLayout {
    /// The rig's rest rotations (the same for every body).
    pub(super) rest_rotations: Vec<Quat>,
    /// Bone names, in the rig's order.
    pub(super) names: Arc<[String]>,
    /// Each bone's parent bone, in the rig's order.
    pub(super) parents: Arc<[Option<u16>]>,
    /// `JOINT_INDEX` per render vertex.
    pub(super) joint_indices: Vec<[u16; 4]>,
    /// `JOINT_WEIGHT` per render vertex.
    pub(super) joint_weights: Vec<[f32; 4]>,
    /// Per bone: the hand it lies below (a finger bone), else itself. From level
    /// [`FROZEN_FINGERS_LEVEL`] on, the meshes are skinned to the hands instead of the fingers.
    pub(super) hand_of: Vec<u16>,
}

/// The coarsest levels of detail, from this one on, draw the fingers rigid on their hands (at
/// rest): their skin is moved from the finger bones to the hand, so the crowd path need not
/// animate the 30 bones below the hands there (at a level-2 distance a finger is under a pixel).
pub const FROZEN_FINGERS_LEVEL: usize = 2;

/// The bones called `hand_l` and `hand_r` (the shipped rig's names).
const HANDS: [&str; 2] = ["hand_l", "hand_r"];

/// Per bone of a rig (`names`, `parents` in the rig's order, parents first): the hand it lies
/// below, else itself.
fn hands_of(names: &[String], parents: &[Option<u16>]) -> Vec<u16> {
    let mut hand_of: Vec<u16> = (0..names.len() as u16).collect();
    for b in 0..names.len() {
        if let Some(p) = parents[b] {
            let p = usize::from(p);
            if HANDS.contains(&names[p].as_str()) {
                hand_of[b] = p as u16;
            } else if hand_of[p] as usize != p {
                hand_of[b] = hand_of[p];
            }
        }
    }
    hand_of
}

impl SkinLayout {
    /// A vertex's bones with its fingers' moved to their hands (as the levels from
    /// [`FROZEN_FINGERS_LEVEL`] on are skinned).
    pub(super) fn on_hands(&self, bones: [u16; 4]) -> [u16; 4] {
        bones.map(|b| self.hand_of[usize::from(b)])
    }

    /// Per bone: whether it lies below a hand (a finger bone).
    pub(super) fn fingers(&self) -> Vec<bool> {
        self.hand_of
            .iter()
            .enumerate()
            .map(|(b, &h)| usize::from(h) != b)
            .collect()
    }
}

/// A coarser level of detail: its mesh layout and the model baked at its vertices.
#[derive(Debug)]
pub(super) struct LevelLayout {
    pub(super) mesh: LodMesh,
    pub(super) shape: SubsetModel,
}

impl ModelLayout {
    /// The layout of `model`, with levels of detail at `lod_ratios` of its triangles (none for
    /// an empty list, or when they cannot be made: then a warning says why).
    pub(super) fn new(model: &BodyModel, lod_ratios: &[f32]) -> Self {
        let render = RenderLayout::new(model.topology());
        let normals = NormalSolver::new(model.topology());
        let skin = model.rig().map(|rig| SkinLayout {
            rest_rotations: rig.rest_rotations(),
            names: rig.bones.iter().map(|b| b.name.clone()).collect(),
            parents: rig.bones.iter().map(|b| b.parent).collect(),
            hand_of: hands_of(
                &rig.bones.iter().map(|b| b.name.clone()).collect::<Vec<_>>(),
                &rig.bones.iter().map(|b| b.parent).collect::<Vec<_>>(),
            ),
            joint_indices: render
                .render_to_model
                .iter()
                .map(|&v| rig.skin[v as usize].bones)
                .collect(),
            joint_weights: render
                .render_to_model
                .iter()
                .map(|&v| rig.skin[v as usize].weights)
                .collect(),
        });
        let levels = if lod_ratios.is_empty() {
            Vec::new()
        } else {
            match model.levels_of_detail(&render, lod_ratios) {
                Ok(meshes) => meshes
                    .into_iter()
                    .filter_map(|mesh| {
                        let shape = model.subset(&mesh.model_vertices).ok()?;
                        Some(LevelLayout { mesh, shape })
                    })
                    .collect(),
                Err(err) => {
                    warn!("no levels of detail: {err}");
                    Vec::new()
                }
            }
        };
        let (min, max) = model.mean().iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(min, max), &p| (min.min(p.into()), max.max(p.into())),
        );
        let sole_vertices: Vec<u32> = (0..model.vertex_count() as u32)
            .filter(|&v| model.mean()[v as usize][1] <= min.y + 0.01 * (max.y - min.y))
            .collect();
        let face_of_triangle = model.topology().triangle_faces();
        Self {
            normals,
            render,
            face_of_triangle,
            contacts: skin.as_ref().and_then(|_| ContactPoints::new(model).ok()),
            skin,
            levels,
            sole: model.subset(&sole_vertices).ok(),
            bounding_sphere: ((min + max) / 2.0, 0.75 * (max - min).length()),
        }
    }

    /// Number of levels of detail, the full mesh included.
    pub(super) fn level_count(&self) -> usize {
        1 + self.levels.len()
    }

    /// The render layout of `level` (0: the full mesh).
    pub(super) fn level_render(&self, level: usize) -> &RenderLayout {
        match level {
            0 => &self.render,
            k => &self.levels[k - 1].mesh.render,
        }
    }

    /// The normal solver of `level` (0: the full mesh), over that level's vertices.
    pub(super) fn level_normals(&self, level: usize) -> &NormalSolver {
        match level {
            0 => &self.normals,
            k => &self.levels[k - 1].mesh.normals,
        }
    }

    /// A render mesh for a shape at the model's vertices (the full mesh).
    pub(super) fn mesh(
        &self,
        positions: &[[f32; 3]],
        normals: &[[f32; 3]],
        usages: RenderAssetUsages,
    ) -> Mesh {
        render_mesh(&self.render, positions, normals, usages)
    }

    /// A render mesh of `level` at the mean body, its normals +Y until the body's shape is
    /// written (in the same frame).
    pub(super) fn level_mesh(
        &self,
        model: &BodyModel,
        level: usize,
        usages: RenderAssetUsages,
    ) -> Mesh {
        let placeholder = vec![[0.0, 1.0, 0.0]; model.vertex_count()];
        match level {
            0 => self.mesh(model.mean(), &placeholder, usages),
            k => {
                let lod = &self.levels[k - 1].mesh;
                let positions = lod.gather(model.mean());
                render_mesh(
                    &lod.render,
                    &positions,
                    &placeholder[..positions.len()],
                    usages,
                )
            }
        }
    }

    /// Adds the skin attributes of `level` to its mesh (nothing without a rig).
    pub(super) fn insert_skin(&self, mesh: &mut Mesh, level: usize) {
        let Some(skin) = &self.skin else {
            return;
        };
        let (mut indices, weights): (Vec<[u16; 4]>, Vec<[f32; 4]>) = match level {
            0 => (skin.joint_indices.clone(), skin.joint_weights.clone()),
            k => {
                let full = &self.levels[k - 1].mesh.full_render_vertices;
                (
                    full.iter()
                        .map(|&r| skin.joint_indices[r as usize])
                        .collect(),
                    full.iter()
                        .map(|&r| skin.joint_weights[r as usize])
                        .collect(),
                )
            }
        };
        if level >= FROZEN_FINGERS_LEVEL {
            // the fingers ride on their hands, at rest
            for bones in &mut indices {
                *bones = skin.on_hands(*bones);
            }
        }
        mesh.insert_attribute(
            Mesh::ATTRIBUTE_JOINT_INDEX,
            VertexAttributeValues::Uint16x4(indices),
        );
        mesh.insert_attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT, weights);
    }
}

/// A triangle mesh in `render`'s layout for positions and normals at its model vertices.
fn render_mesh(
    render: &RenderLayout,
    positions: &[[f32; 3]],
    normals: &[[f32; 3]],
    usages: RenderAssetUsages,
) -> Mesh {
    let mut render_positions = vec![[0.0; 3]; render.vertex_count()];
    let mut render_normals = vec![[0.0; 3]; render.vertex_count()];
    render.scatter(positions, &mut render_positions);
    render.scatter(normals, &mut render_normals);
    let mut mesh = Mesh::new(PrimitiveTopology::TriangleList, usages)
        .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, render_positions)
        .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, render_normals);
    if !render.uvs.is_empty() {
        mesh.insert_attribute(Mesh::ATTRIBUTE_UV_0, bevy_uvs(&render.uvs));
    }
    mesh.insert_indices(Indices::U32(
        render.triangles.iter().flatten().copied().collect(),
    ));
    mesh
}

/// OBJ texture coordinates (v up from the image's bottom, as the model stores them) in Bevy's
/// convention (v down from the top, as glTF's).
pub(super) fn bevy_uvs(uvs: &[[f32; 2]]) -> Vec<[f32; 2]> {
    uvs.iter().map(|&[u, v]| [u, 1.0 - v]).collect()
}

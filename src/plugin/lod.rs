//! Levels of detail in Bevy: [`BodyLod`] (opt-in, written by users) draws a body at coarser
//! levels as the camera moves away, each level a mesh of its own switched by Bevy's
//! `VisibilityRange` (with its cross-fade); [`BodyLodMeshes`] (written by the plugin) keeps the
//! level entities. Every drawn level is reshaped with the body; a body drawn only at a coarse
//! level costs in proportion to that level's vertices.

use std::ops::Range;

use bevy::asset::Handle;
use bevy::camera::primitives::Aabb;
use bevy::camera::visibility::NoAutoAabb;
use bevy::camera::visibility::VisibilityRange;
use bevy::ecs::prelude::*;
use bevy::mesh::Mesh;
use bevy::mesh::morph::{MeshMorphWeights, MorphWeights};
use bevy::mesh::skinning::SkinnedMesh;
use bevy::reflect::prelude::{ReflectDeserialize, ReflectSerialize};
use bevy::reflect::{Reflect, std_traits::ReflectDefault};

use super::components::BodyShapeMesh;
use super::sets::{BodySchedule, BodySystems};

/// Opt-in, next to a [`BodyShape`](super::BodyShape): which levels of detail draw the body and at
/// which camera distances they hand over. Level 0 is the full mesh; levels 1, 2, … are the
/// model's coarser ones ([`BodyModelPlugin::lod_ratios`](super::BodyModelPlugin::lod_ratios)).
/// The body entity's own mesh is level [`Self::first`]; each further level is a child entity.
/// Changing it rebuilds the body's meshes.
#[derive(Component, Reflect, Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[reflect(Component, Default, Serialize, Deserialize)]
pub struct BodyLod {
    /// The finest level drawn.
    pub first: usize,
    /// Camera distances (metres, increasing) at which each drawn level hands over to the next:
    /// level `first + k` is drawn from `switch[k - 1]` to `switch[k]`; the last one to any
    /// distance. Empty: level `first` only. Levels beyond the model's are not drawn.
    pub switch: Vec<f32>,
    /// Width of the cross-fade around each switch distance (metres).
    pub fade: f32,
}

impl Default for BodyLod {
    /// Full detail to 8 m, then levels 1, 2 and 3 to 20 m, 45 m and beyond, 2 m cross-fades.
    fn default() -> Self {
        Self {
            first: 0,
            switch: vec![8.0, 20.0, 45.0],
            fade: 2.0,
        }
    }
}

impl BodyLod {
    /// Always level `level` (no switching): the cheapest way to draw far crowds.
    #[must_use]
    pub fn fixed(level: usize) -> Self {
        Self {
            first: level,
            switch: Vec::new(),
            fade: 0.0,
        }
    }

    /// The levels drawn for a model of `available` levels (at least 1): `(level, camera
    /// distances)`, finest first. A first level beyond the model's draws its coarsest.
    #[must_use]
    pub fn drawn(&self, available: usize) -> Vec<(usize, VisibilityRange)> {
        let fade = self.fade.max(0.0) / 2.0;
        // a first level beyond the model's draws its coarsest
        let first = self.first.min(available.saturating_sub(1));
        let count = (self.switch.len() + 1).min(available - first);
        let margin = |d: f32| (d - fade).max(0.0)..d + fade;
        let far = f32::MAX..f32::MAX;
        (0..count)
            .map(|k| {
                let start: Range<f32> = if k == 0 {
                    0.0..0.0
                } else {
                    margin(self.switch[k - 1])
                };
                // the last level drawn (the last asked for, or the model's coarsest) has no end
                let end = if k + 1 == count {
                    far.clone()
                } else {
                    margin(self.switch[k])
                };
                (
                    first + k,
                    VisibilityRange {
                        start_margin: start,
                        end_margin: end,
                        use_aabb: false,
                    },
                )
            })
            .collect()
    }
}

impl BodyLod {
    /// The finest level drawn at camera `distance` (metres) for a model of `available` levels
    /// (at least 1): the one the distance falls in, or the finer of two in a cross-fade.
    #[must_use]
    pub fn finest_drawn(&self, distance: f32, available: usize) -> usize {
        let coarsest = available.saturating_sub(1);
        let first = self.first.min(coarsest);
        let fade = self.fade.max(0.0) / 2.0;
        let passed = self.switch.iter().filter(|&&d| distance > d + fade).count();
        (first + passed).min(coarsest)
    }
}

/// Written by the plugin on a body with [`BodyLod`] that draws more than one level: the child
/// entities of its coarser levels, each with its own mesh.
#[derive(Component, Debug, Default)]
pub struct BodyLodMeshes {
    pub(super) levels: Vec<LevelMesh>,
}

impl BodyLodMeshes {
    /// The level entities (children of the body), finest first, with their level.
    pub fn entities(&self) -> impl Iterator<Item = (usize, Entity)> + '_ {
        self.levels.iter().map(|l| (l.level, l.entity))
    }
}

/// One coarser level's entity and mesh, and the mesh's buffers while they are lent.
#[derive(Debug)]
pub(super) struct LevelMesh {
    pub(super) level: usize,
    pub(super) entity: Entity,
    pub(super) mesh: Handle<Mesh>,
    pub(super) render_positions: Vec<[f32; 3]>,
    pub(super) render_normals: Vec<[f32; 3]>,
}

/// Bodies whose [`BodyLod`] changed or went away since they were built lose their meshes and
/// level entities, so they are built again (within the reshape budget) as asked.
pub(super) fn reset_changed_lods(
    mut commands: Commands,
    changed: Query<Entity, (Changed<BodyLod>, With<BodyShapeMesh>)>,
    mut removed: RemovedComponents<BodyLod>,
    bodies: Query<Option<&BodyLodMeshes>, With<BodyShapeMesh>>,
) {
    for entity in changed.iter().chain(removed.read()) {
        if let Ok(levels) = bodies.get(entity) {
            detach_body(&mut commands, entity, levels);
        }
    }
}

/// Takes a built body's meshes apart (its meshes, level entities, visibility range, morph weights
/// and its skin's binding), so the plugin builds them again from scratch. Its joint entities and
/// [`BodySkeletonJoints`](super::BodySkeletonJoints) stay: the next build binds the same joints
/// again (or, for another rig, moves what hangs on them to the new joints of the same names), so
/// whatever a game parented to a joint survives.
pub(super) fn detach_body(commands: &mut Commands, entity: Entity, levels: Option<&BodyLodMeshes>) {
    for level in levels.iter().flat_map(|l| &l.levels) {
        commands.entity(level.entity).try_despawn();
    }
    commands.entity(entity).remove::<(
        BodyShapeMesh,
        BodyLodMeshes,
        SkinnedMesh,
        VisibilityRange,
        (MorphWeights, MeshMorphWeights, Aabb, NoAutoAabb),
    )>();
}

/// Dresses the level entities of every body with [`BodyLodMeshes`] in the body's
/// `MeshMaterial3d<M>` (when the levels are made, and when the body's material changes).
/// [`BodyModelPlugin`](super::BodyModelPlugin) adds it for `StandardMaterial`; add one per other
/// material your bodies wear.
#[cfg(feature = "pbr")]
pub struct BodyLodMaterialPlugin<M>(std::marker::PhantomData<M>);

#[cfg(feature = "pbr")]
impl<M> Default for BodyLodMaterialPlugin<M> {
    fn default() -> Self {
        Self(std::marker::PhantomData)
    }
}

#[cfg(feature = "pbr")]
impl<M: bevy::pbr::Material> bevy::app::Plugin for BodyLodMaterialPlugin<M> {
    fn build(&self, app: &mut bevy::app::App) {
        // the main plugin's schedule when it was added first (it adds the StandardMaterial one)
        let schedule = app.world().get_resource::<BodySchedule>().map_or_else(
            || bevy::ecs::schedule::ScheduleLabel::intern(&bevy::app::PostUpdate),
            |s| s.0,
        );
        app.add_systems(
            schedule,
            copy_lod_materials::<M>.in_set(BodySystems::LodMaterials),
        );
    }
}

/// Copies each body's material to its level entities.
#[cfg(feature = "pbr")]
#[expect(
    clippy::type_complexity,
    reason = "a system's parameters are its data access"
)]
fn copy_lod_materials<M: bevy::pbr::Material>(
    mut commands: Commands,
    bodies: Query<
        (&bevy::pbr::MeshMaterial3d<M>, &BodyLodMeshes),
        Or<(Changed<bevy::pbr::MeshMaterial3d<M>>, Added<BodyLodMeshes>)>,
    >,
) {
    for (material, levels) in &bodies {
        for level in &levels.levels {
            commands.entity(level.entity).try_insert(material.clone());
        }
    }
}

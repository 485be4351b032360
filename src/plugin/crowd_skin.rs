//! The crowd path's hand-over to Bevy's skinning: each body's [`BodyCrowdSkin`] matrices are
//! copied into Bevy's skin staging buffer ([`SkinUniforms`]) in the render world's extraction,
//! right after Bevy's `extract_skins` has allocated the visible skins and written the joints
//! that changed (on the crowd path none, unless something hangs on one).
//!
//! Bevy keeps a skin's slot while it stays visible and uploads the whole staging buffer each
//! frame, so a body's matrices are copied when they change, and into a skin that Bevy has just
//! allocated (it became visible, or its `SkinnedMesh` changed) whatever they are: Bevy filled
//! that slot from the joint entities, which the crowd path does not write.

use bevy::asset::prelude::AssetChanged;
use bevy::camera::visibility::ViewVisibility;
use bevy::ecs::prelude::*;
use bevy::math::Mat4;
use bevy::mesh::skinning::SkinnedMesh;
use bevy::pbr::SkinUniforms;
use bevy::render::Extract;
use bevy::render::sync_world::MainEntity;

use super::crowd::{BodyCrowdSkin, CrowdAnimationSettings};
use super::lod::BodyLodMeshes;
use super::outfit::BodyOutfitMeshes;
use super::skeleton::BodyJoint;

/// The crowd bodies, as the upload reads them.
type CrowdSkins<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        Ref<'static, BodyCrowdSkin>,
        Option<&'static BodyLodMeshes>,
        Option<&'static BodyOutfitMeshes>,
    ),
>;

/// The skins Bevy (re)allocates this frame: the filter of its `extract_skins`.
type AllocatedSkins<'w, 's> = Query<
    'w,
    's,
    (Entity, &'static SkinnedMesh),
    Or<(
        Changed<ViewVisibility>,
        Changed<SkinnedMesh>,
        AssetChanged<SkinnedMesh>,
    )>,
>;

/// Copies the crowd bodies' skinning matrices into Bevy's skin staging buffer (see the module
/// docs): every skin of a body whose matrices changed, and every skin just allocated.
pub(super) fn upload_crowd_skins(
    uniforms: Option<ResMut<SkinUniforms>>,
    settings: Extract<Option<Res<CrowdAnimationSettings>>>,
    bodies: Extract<CrowdSkins>,
    allocated: Extract<AllocatedSkins>,
    skins: Extract<Query<&SkinnedMesh>>,
    joints: Extract<Query<&BodyJoint>>,
) {
    let (Some(mut uniforms), Some(settings)) = (uniforms, settings.as_ref()) else {
        return;
    };
    if settings.writes_joints() {
        return; // (Bevy reads the joints)
    }
    let uniforms = &mut *uniforms;
    for (body, skin, levels, outfit) in &bodies {
        if !skin.is_changed() || skin.matrices().is_empty() {
            continue;
        }
        let worn = outfit.into_iter().flat_map(|o| o.worn.iter());
        let targets = std::iter::once(body)
            .chain(
                levels
                    .into_iter()
                    .flat_map(|l| l.entities().map(|(_, e)| e)),
            )
            .chain(worn.filter(|w| w.skinned).flat_map(|w| w.entities()));
        for entity in targets {
            if let Ok(skinned) = skins.get(entity) {
                copy_skin(uniforms, entity, skinned, skin.matrices());
            }
        }
    }
    for (entity, skinned) in &allocated {
        let Some(joint) = skinned.joints.first().and_then(|&j| joints.get(j).ok()) else {
            continue;
        };
        if let Ok((_, skin, ..)) = bodies.get(joint.body) {
            copy_skin(uniforms, entity, skinned, skin.matrices());
        }
    }
}

/// Writes `matrices` into the slot of skin `entity` (`skinned`), if Bevy allocated it one (it
/// is visible) and it is skinned by as many joints (a mesh bound to other joints is left to
/// Bevy).
fn copy_skin(
    uniforms: &mut SkinUniforms,
    entity: Entity,
    skinned: &SkinnedMesh,
    matrices: &[Mat4],
) {
    if skinned.joints.len() != matrices.len() {
        return;
    }
    let Some(offset) = uniforms.skin_index(MainEntity::from(entity)) else {
        return;
    };
    let offset = offset as usize;
    if let Some(slots) = uniforms
        .current_staging_buffer
        .get_mut(offset..offset + matrices.len())
    {
        slots.copy_from_slice(matrices);
    }
}

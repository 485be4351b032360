//! Which render path draws a body: its own mesh or its model's shared mesh.

use bevy::ecs::prelude::*;
use bevy::reflect::prelude::{ReflectDeserialize, ReflectSerialize};
use bevy::reflect::{Reflect, std_traits::ReflectDefault};

/// How a body is drawn (written by users; a body without it is drawn as
/// [`BodyModelPlugin::render`](super::BodyModelPlugin::render) says). Changing it rebuilds the
/// body.
#[derive(
    Component,
    Reflect,
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
)]
#[reflect(Component, Default, Serialize, Deserialize)]
pub enum BodyRender {
    /// Its own mesh, rewritten on the CPU at each reshape (exact normals; about 1 MB of vertex
    /// data a body at full detail). Right for a character creator and for hundreds of bodies.
    #[default]
    OwnMesh,
    /// The model's shared mesh, with the components as morph targets and the body's
    /// coefficients as its morph weights: a reshape costs m floats, and thousands of bodies batch
    /// into one draw. Normals are linearised (see [`MorphTargets::normal_error`](crate::model::MorphTargets::normal_error)). A model that
    /// does not fit ([`SharedMeshError`](super::SharedMeshError)) falls back to [`Self::OwnMesh`] with a warning.
    SharedMesh,
}

//! The plugin's settings: the resource written by the plugin and read by its systems, and the
//! reshape budget it holds.

use bevy::asset::RenderAssetUsages;
use bevy::ecs::prelude::*;
use bevy::reflect::Reflect;
use std::time::Duration;

use bevy::reflect::prelude::{ReflectDeserialize, ReflectSerialize};
use bevy::reflect::std_traits::ReflectDefault;
use serde::{Deserialize, Serialize};

use super::render::BodyRender;

/// The plugin's settings as a resource (written by [`BodyModelPlugin`](super::BodyModelPlugin); reflected and
/// serialisable, so a game can save and restore them).
#[derive(Resource, Reflect, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[reflect(Resource, Clone, Serialize, Deserialize)]
#[non_exhaustive]
pub struct BodyModelSettings {
    /// See [`BodyModelPlugin::normals`](super::BodyModelPlugin::normals).
    pub normals: bool,
    /// See [`BodyModelPlugin::mesh_usages`](super::BodyModelPlugin::mesh_usages).
    pub mesh_usages: RenderAssetUsages,
    /// See [`BodyModelPlugin::reshape_budget`](super::BodyModelPlugin::reshape_budget) (may be changed while the app runs).
    pub reshape_budget: ReshapeBudget,
    /// See [`BodyModelPlugin::lod_ratios`](super::BodyModelPlugin::lod_ratios). The loader takes them when the app starts; a change
    /// here applies to models added to `Assets<BodyModel>` by hand afterwards (their layout is
    /// made in the frame they arrive).
    pub lod_ratios: Vec<f32>,
    /// See [`BodyModelPlugin::render`](super::BodyModelPlugin::render) (a change applies to bodies built afterwards).
    pub render: BodyRender,
}

/// How much building and reshaping the plugin does per frame (a setting of
/// [`BodyModelPlugin`](super::BodyModelPlugin), changeable at run time in
/// [`BodyModelSettings`]). At least one waiting body is done each frame whatever the budget.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    bevy::reflect::Reflect,
    serde::Serialize,
    serde::Deserialize,
)]
#[reflect(Default, Clone, Serialize, Deserialize)]
pub enum ReshapeBudget {
    /// Every waiting body, this frame (the default).
    #[default]
    Unlimited,
    /// At most this many bodies a frame (0 counts as 1).
    Bodies(usize),
    /// About this much wall time a frame: as many bodies as the measured cost per body of the
    /// last frames allows (one in the first frame, before anything was measured).
    Time(Duration),
}

//! The Bevy plugin: `.pcabody` files as assets, a [`BodyShape`] per entity, and a system that
//! rewrites each entity's own mesh in place through the model's upsampling map.
//!
//! Data flow each frame, all in [`PostUpdate`] inside [`BodyShapeSystems`] (which runs before
//! [`AssetEventSystems`], so the meshes' bounds are refreshed in the same frame):
//! 1. model asset events refresh the per-model render layout (UV-seam split, triangles);
//! 2. entities whose model has loaded get their own mesh ([`BodyShapeMesh`]);
//! 3. entities whose [`BodyShape`] changed, or whose model was (re)loaded, borrow their mesh's
//!    position and normal buffers (a `Vec` swap, no copy);
//! 4. they are evaluated in parallel (model positions through the upsampling map, welded
//!    normals) and scattered into those buffers, in place;
//! 5. the buffers go back to the meshes, and a [`BodyShapeMeshRebuilt`] message is written for
//!    each reshaped entity.

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use bevy::app::{App, Plugin, PostUpdate};
use bevy::asset::io::Reader;
use bevy::asset::{
    AssetApp, AssetEvent, AssetEventSystems, AssetId, AssetLoader, AssetServer, Assets, Handle,
    LoadContext, RenderAssetUsages,
};
use bevy::camera::visibility::Visibility;
use bevy::ecs::prelude::*;
use bevy::log::{error, warn};
use bevy::mesh::{Indices, Mesh, Mesh3d, PrimitiveTopology, VertexAttributeValues};
use bevy::reflect::{Reflect, TypePath, std_traits::ReflectDefault};
use bevy::transform::components::Transform;
use bevy::utils::Parallel;
use thiserror::Error;

use crate::format::{self, FormatError};
use crate::measure::{Measurement, Measurements};
use crate::model::{BodyModel, BodyModelScratch, interpolate_coefficients};
use crate::normals::NormalSolver;
use crate::random::NormalRng;
use crate::render_mesh::RenderLayout;
use crate::semantic::{Target, TargetError, TargetOptions};

/// Adds the [`BodyModel`] asset, its `.pcabody` loader and the [`BodyShape`] systems.
///
/// ```no_run
/// use bevy::prelude::*;
/// use bevy_pca_body::plugin::BodyModelPlugin;
/// App::new().add_plugins((DefaultPlugins, BodyModelPlugin::default()));
/// ```
#[derive(Clone, Debug)]
pub struct BodyModelPlugin {
    /// Recompute vertex normals whenever positions change (default `true`). Turn off only when
    /// the material does not use normals.
    pub normals: bool,
    /// Render asset usages of the per-entity meshes; always includes `MAIN_WORLD`, which the
    /// in-place rewrite needs (default: main and render world).
    pub mesh_usages: RenderAssetUsages,
}

impl Default for BodyModelPlugin {
    fn default() -> Self {
        Self {
            normals: true,
            mesh_usages: RenderAssetUsages::default(),
        }
    }
}

impl BodyModelPlugin {
    /// Whether normals are recomputed with positions.
    pub fn with_normals(mut self, normals: bool) -> Self {
        self.normals = normals;
        self
    }

    /// Render asset usages of the per-entity meshes (`MAIN_WORLD` is always added).
    pub fn with_mesh_usages(mut self, usages: RenderAssetUsages) -> Self {
        self.mesh_usages = usages | RenderAssetUsages::MAIN_WORLD;
        self
    }
}

/// The plugin's settings as a resource (written by [`BodyModelPlugin`]).
#[derive(Resource, Clone, Debug)]
pub struct BodyModelSettings {
    /// See [`BodyModelPlugin::normals`].
    pub normals: bool,
    /// See [`BodyModelPlugin::mesh_usages`].
    pub mesh_usages: RenderAssetUsages,
}

impl Plugin for BodyModelPlugin {
    fn build(&self, app: &mut App) {
        app.init_asset::<BodyModel>()
            .init_asset_loader::<BodyModelLoader>()
            .register_type::<BodyShape>()
            .add_message::<BodyShapeMeshRebuilt>()
            .insert_resource(BodyModelSettings {
                normals: self.normals,
                mesh_usages: self.mesh_usages | RenderAssetUsages::MAIN_WORLD,
            })
            .init_resource::<BodyModelLayouts>()
            .configure_sets(PostUpdate, BodyShapeSystems.before(AssetEventSystems))
            .add_systems(
                PostUpdate,
                (
                    refresh_layouts,
                    attach_body_meshes,
                    lend_mesh_buffers,
                    compute_body_shapes,
                    return_mesh_buffers,
                )
                    .chain()
                    .in_set(BodyShapeSystems),
            );
    }
}

/// The systems that reshape body meshes, in [`PostUpdate`], before [`AssetEventSystems`].
/// Order systems that edit [`BodyShape`] before this set (for example in `Update`) to see the
/// result in the same frame; read [`BodyShapeMeshRebuilt`] after it.
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub struct BodyShapeSystems;

/// The component users write: which model, and the body's coefficients in standard deviations
/// (c ~ N(0, 1) over the training population; fewer than the model's components means the rest
/// are zero). Spawning it alone gives a renderable entity; add a material of your choice.
#[derive(Component, Reflect, Clone, Debug, Default, PartialEq)]
#[reflect(Component, Default, Clone)]
#[require(Mesh3d, Transform, Visibility)]
pub struct BodyShape {
    /// The model asset.
    pub model: Handle<BodyModel>,
    /// Coefficients in standard deviations.
    pub coefficients: Vec<f32>,
}

impl BodyShape {
    /// A body of `model` with these coefficients.
    pub fn new(model: Handle<BodyModel>, coefficients: impl Into<Vec<f32>>) -> Self {
        Self {
            model,
            coefficients: coefficients.into(),
        }
    }

    /// The mean body of `model`.
    pub fn mean(model: Handle<BodyModel>) -> Self {
        Self {
            model,
            coefficients: Vec::new(),
        }
    }

    /// A random body: `components` values from N(0, 1), reproducible for `seed`, clamped to
    /// ±`clip` standard deviations when given (use no more components than the model has).
    pub fn random(
        model: Handle<BodyModel>,
        components: usize,
        seed: u64,
        clip: Option<f32>,
    ) -> Self {
        Self {
            model,
            coefficients: NormalRng::new(seed).coefficients(components, clip),
        }
    }

    /// The source report's interpolation `α a + (1 − α) b` of two bodies' coefficients (the model
    /// of `a` is kept; missing values are zero).
    pub fn interpolate(a: &BodyShape, b: &BodyShape, alpha: f32) -> Self {
        Self {
            model: a.model.clone(),
            coefficients: interpolate_coefficients(&a.coefficients, &b.coefficients, alpha),
        }
    }

    /// This body's measurements; `model` is the loaded asset of [`Self::model`] (from
    /// `Res<Assets<BodyModel>>`).
    pub fn measure(&self, model: &BodyModel) -> Result<Measurements, TargetError> {
        model.measure(&self.coefficients)
    }

    /// Moves this body to the nearest one whose measured values equal `targets` ("1.80 m,
    /// 75 kg"; see [`BodyModel::fit_targets`]); the mesh follows on the next update. On error the
    /// coefficients are left as they were.
    pub fn apply_targets(
        &mut self,
        model: &BodyModel,
        targets: &[Target],
        options: &TargetOptions,
    ) -> Result<(), TargetError> {
        self.coefficients = model.fit_targets(&self.coefficients, targets, options)?;
        Ok(())
    }

    /// Sets one measurement while stature, mass and the girths keep their values (a slider in
    /// real units; see [`BodyModel::edit_measurement`]). On error nothing changes.
    pub fn set_measurement(
        &mut self,
        model: &BodyModel,
        measurement: Measurement,
        value: f32,
        options: &TargetOptions,
    ) -> Result<(), TargetError> {
        self.coefficients =
            model.edit_measurement(&self.coefficients, measurement, value, options)?;
        Ok(())
    }
}

/// Written by the plugin, not by users: the entity's own mesh and the buffers it is
/// recomputed in (so an update allocates nothing after the first).
#[derive(Component, Debug)]
pub struct BodyShapeMesh {
    mesh: Handle<Mesh>,
    model: AssetId<BodyModel>,
    /// The mesh's own position and normal data while lent to the parallel step (empty otherwise).
    render_positions: Vec<[f32; 3]>,
    render_normals: Vec<[f32; 3]>,
    /// Marked for reshaping this frame.
    pending: bool,
    /// The render buffers above are the mesh's, to be handed back.
    lent: bool,
    /// A new shape was computed this frame.
    dirty: bool,
}

impl BodyShapeMesh {
    /// The entity's own mesh (also in its [`Mesh3d`]).
    pub fn mesh(&self) -> &Handle<Mesh> {
        &self.mesh
    }

    /// The model the mesh was last shaped by.
    pub fn model(&self) -> AssetId<BodyModel> {
        self.model
    }
}

/// Written after an entity's body mesh has been built or reshaped (read it after
/// [`BodyShapeSystems`] to attach things to the new shape).
#[derive(Message, Clone, Debug, PartialEq, Eq)]
pub struct BodyShapeMeshRebuilt {
    /// The entity with the [`BodyShape`].
    pub entity: Entity,
    /// Its mesh.
    pub mesh: AssetId<Mesh>,
}

/// Loads `.pcabody` files as [`BodyModel`] assets, with the mean body as the labeled
/// sub-asset `"Mesh"` (`model.pcabody#Mesh`).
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
        let model = format::from_bytes(&bytes)?;
        let layout = ModelLayout::new(&model);
        let mean = model.mean().to_vec();
        let mut normals = vec![[0.0; 3]; mean.len()];
        layout.normals.compute(&mean, &mut normals);
        ctx.add_labeled_asset(
            "Mesh".to_string(),
            layout.mesh(&mean, &normals, RenderAssetUsages::default()),
        );
        Ok(model)
    }

    fn extensions(&self) -> &[&str] {
        &["pcabody"]
    }
}

/// What the plugin derives once per model: the render layout and the normal solver.
#[derive(Debug)]
struct ModelLayout {
    render: RenderLayout,
    normals: NormalSolver,
}

impl ModelLayout {
    fn new(model: &BodyModel) -> Self {
        Self {
            render: RenderLayout::new(model.topology()),
            normals: NormalSolver::new(model.topology()),
        }
    }

    /// A render mesh for a shape at the model's vertices.
    fn mesh(
        &self,
        positions: &[[f32; 3]],
        normals: &[[f32; 3]],
        usages: RenderAssetUsages,
    ) -> Mesh {
        let r = &self.render;
        let mut render_positions = vec![[0.0; 3]; r.vertex_count()];
        let mut render_normals = vec![[0.0; 3]; r.vertex_count()];
        r.scatter(positions, &mut render_positions);
        r.scatter(normals, &mut render_normals);
        let mut mesh = Mesh::new(PrimitiveTopology::TriangleList, usages)
            .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, render_positions)
            .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, render_normals);
        if !r.uvs.is_empty() {
            mesh.insert_attribute(Mesh::ATTRIBUTE_UV_0, r.uvs.clone());
        }
        mesh.insert_indices(Indices::U32(
            r.triangles.iter().flatten().copied().collect(),
        ));
        mesh
    }
}

/// Render layouts of the loaded models, refreshed on their asset events.
#[derive(Resource, Default)]
struct BodyModelLayouts {
    layouts: HashMap<AssetId<BodyModel>, Arc<ModelLayout>>,
    /// Models (re)loaded this frame: their entities are reshaped.
    reloaded: HashSet<AssetId<BodyModel>>,
}

fn refresh_layouts(
    mut events: MessageReader<AssetEvent<BodyModel>>,
    models: Res<Assets<BodyModel>>,
    mut layouts: ResMut<BodyModelLayouts>,
) {
    layouts.reloaded.clear();
    for event in events.read() {
        match *event {
            AssetEvent::Added { id } | AssetEvent::Modified { id } => {
                if let Some(model) = models.get(id) {
                    layouts
                        .layouts
                        .insert(id, Arc::new(ModelLayout::new(model)));
                    layouts.reloaded.insert(id);
                }
            }
            AssetEvent::Removed { id } => {
                layouts.layouts.remove(&id);
            }
            _ => {}
        }
    }
}

/// Gives entities whose model has loaded their own mesh; reports failed loads once per entity.
#[allow(clippy::too_many_arguments)] // a system's parameters are its data access
fn attach_body_meshes(
    mut commands: Commands,
    shapes: Query<(Entity, &BodyShape), Without<BodyShapeMesh>>,
    models: Res<Assets<BodyModel>>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
    asset_server: Res<AssetServer>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut reported: Local<HashSet<(Entity, AssetId<BodyModel>)>>,
) {
    for (entity, shape) in &shapes {
        let id = shape.model.id();
        let (Some(model), Some(layout)) = (models.get(id), layouts.layouts.get(&id)) else {
            if let Some(bevy::asset::LoadState::Failed(err)) = asset_server.get_load_state(id)
                && reported.insert((entity, id))
            {
                {
                    let path = shape
                        .model
                        .path()
                        .map_or_else(|| format!("{id:?}"), |p| p.to_string());
                    error!("{entity}: body model {path} failed to load: {err}");
                }
            }
            continue;
        };
        let normals = vec![[0.0, 1.0, 0.0]; model.vertex_count()];
        let mesh = meshes.add(layout.mesh(model.mean(), &normals, settings.mesh_usages));
        commands.entity(entity).insert((
            Mesh3d(mesh.clone()),
            BodyShapeMesh {
                mesh,
                model: id,
                render_positions: Vec::new(),
                render_normals: Vec::new(),
                pending: false,
                lent: false,
                dirty: false,
            },
        ));
    }
}

/// Marks the bodies to reshape (their [`BodyShape`] changed, their mesh is new, or their model
/// was (re)loaded) and lends them their mesh's position and normal buffers, so the parallel step
/// writes straight into the mesh data (moving a `Vec` out and back costs nothing).
fn lend_mesh_buffers(
    mut shapes: Query<(Ref<BodyShape>, &mut BodyShapeMesh)>,
    layouts: Res<BodyModelLayouts>,
    mut meshes: ResMut<Assets<Mesh>>,
) {
    for (shape, mut body) in &mut shapes {
        let id = shape.model.id();
        let needed = shape.is_changed()
            || body.is_added()
            || body.model != id
            || layouts.reloaded.contains(&id);
        if !needed || !layouts.layouts.contains_key(&id) {
            continue; // nothing to do, or the new model is not loaded yet: keep the current shape
        }
        let body = &mut *body;
        body.pending = true;
        if let Some(mesh) = meshes.get_mut_untracked(&body.mesh) {
            body.lent =
                swap_render_buffers(mesh, &mut body.render_positions, &mut body.render_normals);
        }
    }
}

/// Swaps the mesh's position and normal data with `positions` and `normals`; false when the mesh
/// has no main-world data or lacks either attribute (then nothing is swapped).
fn swap_render_buffers(
    mesh: &mut Mesh,
    positions: &mut Vec<[f32; 3]>,
    normals: &mut Vec<[f32; 3]>,
) -> bool {
    let Ok(attributes) = mesh.try_attributes_mut() else {
        return false;
    };
    let (mut p, mut n) = (None, None);
    for (attribute, values) in attributes {
        if let VertexAttributeValues::Float32x3(data) = values {
            if attribute.id == Mesh::ATTRIBUTE_POSITION.id {
                p = Some(data);
            } else if attribute.id == Mesh::ATTRIBUTE_NORMAL.id {
                n = Some(data);
            }
        }
    }
    let (Some(p), Some(n)) = (p, n) else {
        return false;
    };
    std::mem::swap(p, positions);
    std::mem::swap(n, normals);
    true
}

/// Per-thread buffers of the parallel step: shapes are computed where they stay in cache, and
/// nothing is allocated once every thread has seen the largest model.
#[derive(Default)]
struct ShapeScratch {
    /// Positions at the model's vertices, `[n]`.
    positions: Vec<[f32; 3]>,
    /// Welded normals, `[n]`.
    normals: Vec<[f32; 3]>,
    model: BodyModelScratch,
}

/// Evaluates the marked bodies in parallel: positions through the model (its upsampling map),
/// welded normals, then both scattered into the lent render buffers. A body whose coefficients
/// are rejected keeps its last good shape and gets a warning naming the entity.
fn compute_body_shapes(
    mut shapes: Query<(Entity, &BodyShape, &mut BodyShapeMesh)>,
    models: Res<Assets<BodyModel>>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
    scratch: Local<Parallel<ShapeScratch>>,
) {
    shapes.par_iter_mut().for_each(|(entity, shape, mut body)| {
        if !body.pending {
            return;
        }
        let id = shape.model.id();
        let (Some(model), Some(layout)) = (models.get(id), layouts.layouts.get(&id)) else {
            return;
        };
        let body = &mut *body;
        let render_vertices = layout.render.vertex_count();
        if body.render_positions.len() != render_vertices
            || body.render_normals.len() != render_vertices
        {
            return; // not lent, or a new topology: handled when the buffers are handed back
        }
        let mut scratch = scratch.borrow_local_mut();
        let ShapeScratch {
            positions,
            normals,
            model: model_scratch,
        } = &mut *scratch;
        positions.resize(model.vertex_count(), [0.0; 3]);
        if let Err(err) = model.evaluate(&shape.coefficients, model_scratch, positions) {
            warn!("{entity}: body shape not updated, {err}");
            return; // the lent buffers still hold the last good shape
        }
        layout.render.scatter(positions, &mut body.render_positions);
        if settings.normals {
            normals.resize(model.vertex_count(), [0.0; 3]);
            layout.normals.compute(positions, normals);
            layout.render.scatter(normals, &mut body.render_normals);
        }
        body.model = id;
        body.dirty = true;
    });
}

/// Hands the lent buffers back to the meshes; a reshaped mesh is marked modified (one
/// `AssetEvent::Modified` per reshaped entity) and announced with [`BodyShapeMeshRebuilt`].
/// A body whose model changed topology (hot reload of a different file) gets a fresh mesh here.
#[allow(clippy::too_many_arguments)] // a system's parameters are its data access
fn return_mesh_buffers(
    mut shapes: Query<(Entity, &BodyShape, &mut BodyShapeMesh)>,
    models: Res<Assets<BodyModel>>,
    layouts: Res<BodyModelLayouts>,
    settings: Res<BodyModelSettings>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut rebuilt: MessageWriter<BodyShapeMeshRebuilt>,
) {
    for (entity, shape, mut body) in &mut shapes {
        if !body.pending {
            continue;
        }
        let body = &mut *body;
        body.pending = false;
        let (dirty, lent) = (
            std::mem::take(&mut body.dirty),
            std::mem::take(&mut body.lent),
        );
        if lent {
            let mesh = if dirty {
                meshes.get_mut(&body.mesh).map(|m| m.into_inner())
            } else {
                meshes.get_mut_untracked(&body.mesh)
            };
            if let Some(mesh) = mesh {
                swap_render_buffers(mesh, &mut body.render_positions, &mut body.render_normals);
            }
        }
        if dirty {
            rebuilt.write(BodyShapeMeshRebuilt {
                entity,
                mesh: body.mesh.id(),
            });
            continue;
        }
        let id = shape.model.id();
        let (Some(model), Some(layout)) = (models.get(id), layouts.layouts.get(&id)) else {
            continue;
        };
        let fits = meshes
            .get(&body.mesh)
            .is_some_and(|m| m.count_vertices() == layout.render.vertex_count());
        if fits {
            continue; // rejected coefficients: the mesh keeps its last good shape
        }
        // A new topology: a fresh mesh in the same handle (rare, so it may allocate).
        let positions = match model.evaluate_to_vec(&shape.coefficients) {
            Ok(p) => p,
            Err(err) => {
                warn!("{entity}: body shape not updated, {err}");
                model.mean().to_vec()
            }
        };
        let mut normals = vec![[0.0; 3]; positions.len()];
        layout.normals.compute(&positions, &mut normals);
        if meshes
            .insert(
                &body.mesh,
                layout.mesh(&positions, &normals, settings.mesh_usages),
            )
            .is_err()
        {
            warn!("{entity}: its body mesh could not be replaced");
            continue;
        }
        body.model = id;
        rebuilt.write(BodyShapeMeshRebuilt {
            entity,
            mesh: body.mesh.id(),
        });
    }
}

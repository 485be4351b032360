//! PCA body-shape spaces (Allen, Curless & Popović 2003, "The space of human body shapes") as a
//! small geometry library and a Bevy plugin.
//!
//! A [`BodyModel`] is a mean body, principal components ordered by variance and their standard
//! deviations, built from registered meshes (same vertices and faces) by [`build_model`]. A body
//! is `mean + Σ cᵢ σᵢ uᵢ` with coefficients `c` in standard deviations. A model may run its PCA
//! on a subset of sample vertices and carry the result to every vertex through a cached
//! [`UpsamplingMap`] (K neighbours, least-squares weights, never across a gap between body parts).
//!
//! Semantic controls ([`measure`], [`semantic`]) measure a body — stature, volume and mass,
//! chest, waist and hip girths, inseam — and find the body nearest to a given one with measured
//! values such as "1.80 m, 75 kg" ([`BodyModel::fit_targets`]). Template fitting ([`fit`]) turns
//! a range scan and its markers into a mesh in the model's topology.
//!
//! # Quick start: the library
//!
//! ```
//! use bevy_pca_body::{BodyModelScratch, read_model};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/bodies/makehuman.pcabody");
//! let model = read_model(path.as_ref())?;
//! let coefficients = model.sample(7, 1, Some(3.0)).remove(0); // a random body within ±3 σ
//! let mut body = vec![[0.0f32; 3]; model.vertex_count()];
//! let mut scratch = BodyModelScratch::default();
//! model.evaluate(&coefficients, &mut scratch, &mut body)?; // allocation-free after the first call
//! let projection = model.project(&body)?; // back to coefficients
//! assert!(projection.max_error < 1e-4);
//!
//! // 1.80 m and 75 kg, measured on the mesh, starting from the mean body
//! use bevy_pca_body::{Measurement, Target, TargetOptions};
//! let targets = [Target::new(Measurement::Stature, 1.80), Target::new(Measurement::Mass, 75.0)];
//! let tall = model.fit_targets(&[], &targets, &TargetOptions::default())?;
//! let measured = model.measure(&tall)?;
//! assert!((measured.stature - 1.80).abs() < 1e-3 && (measured.mass - 75.0).abs() < 0.1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Quick start: the Bevy plugin
//!
//! ```
//! # #[cfg(feature = "bevy")] {
//! use bevy::prelude::*;
//! use bevy_pca_body::plugin::{BodyModelPlugin, BodyShape, BodyShapeMesh};
//!
//! let mut app = App::new();
//! app.add_plugins((
//!     MinimalPlugins, // DefaultPlugins in a game
//!     AssetPlugin { file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/assets").into(), ..default() },
//!     bevy::mesh::MeshPlugin,
//!     BodyModelPlugin::default(),
//! ));
//! let model = app.world().resource::<AssetServer>().load("bodies/makehuman.pcabody");
//! // Spawning the shape alone gives Mesh3d, Transform and Visibility; add a material of your choice.
//! let body = app.world_mut().spawn(BodyShape::new(model, vec![1.5, -1.0, 0.5])).id();
//! while app.world().get::<BodyShapeMesh>(body).is_none() {
//!     app.update(); // the entity waits for its model, then gets its own mesh
//! }
//! // Change the coefficients and that entity's mesh is rewritten in place in PostUpdate.
//! app.world_mut().get_mut::<BodyShape>(body).unwrap().coefficients[0] = -2.0;
//! app.update();
//! # }
//! ```
// One measured exception, bounds-check-free neighbour loads in `upsample::accumulate_row`
// (see its comment); everything else is safe code.
#![deny(unsafe_code)]

mod atomic;
pub mod build;
pub mod fit;
pub mod format;
pub mod measure;
pub mod model;
pub mod nicp;
pub mod normals;
pub mod obj;
mod pca;
pub mod random;
pub mod render_mesh;
pub mod sampling;
pub mod semantic;
pub mod surface;
pub mod topology;
pub mod upsample;

#[cfg(feature = "bevy")]
pub mod plugin;

pub use build::{BuildError, BuildOptions, BuildStage, ComponentSelection, build_model};
pub use fit::{FitError, FitOptions, Marker, ScanFit, fit_scan, read_markers};
pub use format::{FormatError, read_model, write_model};
pub use measure::{Landmarks, MeasureError, Measurement, Measurements, Measurer};
pub use model::{
    BodyModel, BodyModelError, BodyModelParts, BodyModelScratch, Projection, UpsamplingInfo,
};
pub use obj::{ObjError, ObjMesh, RegisteredSet, read_obj, read_registered_set, write_obj};
pub use sampling::SamplingMethod;
pub use semantic::{
    FeatureRegression, SemanticError, Semantics, Target, TargetError, TargetOptions,
};
pub use topology::MeshTopology;
pub use upsample::{UpsamplingMap, WeightScheme};

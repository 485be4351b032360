//! PCA body-shape spaces (Allen, Curless & Popović 2003, "The space of human body shapes") as a
//! small geometry library and a Bevy plugin.
#![forbid(unsafe_code)]

mod atomic;
pub mod build;
pub mod format;
pub mod model;
pub mod normals;
pub mod obj;
mod pca;
pub mod random;
pub mod render_mesh;
pub mod sampling;
pub mod topology;
pub mod upsample;

#[cfg(feature = "bevy")]
pub mod plugin;

pub use build::{BuildError, BuildOptions, BuildStage, ComponentSelection, build_model};
pub use format::{FormatError, read_model, write_model};
pub use model::{BodyModel, BodyModelError, BodyModelParts, BodyModelScratch, Projection, UpsamplingInfo};
pub use obj::{ObjError, ObjMesh, RegisteredSet, read_obj, read_registered_set, write_obj};
pub use sampling::SamplingMethod;
pub use topology::MeshTopology;
pub use upsample::{UpsamplingMap, WeightScheme};

//! Geometry over a mesh in the model's topology: vertex normals, closest points on a surface,
//! the render layout (UV seams split) and body measurements. Builds on [`crate::core`].

mod lod;
mod measure;
mod normals;
mod quad_strips;
mod render_layout;
mod surface;

pub use lod::{DEFAULT_LOD_RATIOS, LodDeviation, LodError, LodMesh, lod_deviation};
pub use measure::{
    DEFAULT_DENSITY, Landmarks, MeasureError, Measurement, Measurements, Measurer, convex_perimeter,
};
pub use normals::{NormalScratch, NormalSolver, RenderBuffers};
pub use render_layout::{RenderLayout, scatter_lanes};
pub use surface::{Closest, Surface, closest_on_triangle};

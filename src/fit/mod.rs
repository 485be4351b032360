//! Template fitting to range scans: marker alignment, the model fit and the non-rigid
//! refinement. Builds on [`crate::io`] and below.

mod refine;
mod scan;

pub use refine::{Affine, AffineSystem, IDENTITY, SolveError};
pub use scan::{FitError, FitOptions, MIN_SCAN_VERTICES, Marker, ScanFit, fit_scan, read_markers};

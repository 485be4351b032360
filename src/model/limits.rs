//! The bounds every model keeps to, so that any accepted input evaluates to finite numbers.

/// The largest |coefficient| a model evaluates, in standard deviations (bodies beyond ±6 σ are
/// already far outside any training population; the bound exists so that every accepted input
/// has a finite body).
pub const MAX_COEFFICIENT: f32 = 1000.0;

/// The largest coordinate, in model units, that any body within ±[`MAX_COEFFICIENT`] σ may
/// reach; [`BodyModel::from_parts`](super::BodyModel::from_parts) refuses models whose bound is larger, so every evaluation
/// is finite with a wide margin (f32 reaches 3.4e38).
pub const MAX_EXTENT: f64 = 1e9;

/// The largest |value| of `values`, in f64 (0 for none).
pub(crate) fn max_abs(values: &[f32]) -> f64 {
    values.iter().fold(0.0f64, |m, v| m.max(f64::from(v.abs())))
}

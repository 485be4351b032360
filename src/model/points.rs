//! Points that follow the shape without being drawn: `P(c) = P̄ + Σᵢ cᵢ σᵢ Pᵢ`, fitted by least
//! squares to their exact positions in the training bodies. A rig's joints are such points, and
//! so are MakeHuman's helper vertices ([`HelperPoints`](super::HelperPoints): the tights, hair cap, eyes, lashes,
//! teeth and tongue that clothes and hair are tied to).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::limits::{MAX_COEFFICIENT, MAX_EXTENT, max_abs};

/// Points linear in the coefficients: `P(c) = mean + Σᵢ cᵢ σᵢ Pᵢ` (`[p]` points, model units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointRegressor {
    /// Points at `c = 0`, `[p]`.
    pub mean: Vec<[f32; 3]>,
    /// Point displacement per σ of each component, component-major: `[m × p × 3]`.
    pub directions: Vec<f32>,
    /// How it was made, e.g. `"exact joints"`, `"exact helpers"` (least squares on the
    /// training bodies' exact points) or `"vertex rules"`.
    pub source: String,
    /// Mean distance from the training bodies' exact points, model units (`None` when there
    /// were none to compare with).
    pub training_mean_error: Option<f32>,
    /// Worst distance from the training bodies' exact points, model units.
    pub training_max_error: Option<f32>,
}

/// Why a [`PointRegressor`] does not fit its model.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum PointsError {
    /// `mean` or `directions` has the wrong length.
    #[error("{array} has {found} values, expected {expected}")]
    Length {
        /// `mean` or `directions`.
        array: &'static str,
        /// Values stored.
        found: usize,
        /// Values expected.
        expected: usize,
    },
    /// A value is NaN or infinite.
    #[error("{0} has a value that is not finite")]
    NonFinite(&'static str),
    /// Some point of a body within ±[`MAX_COEFFICIENT`] σ would leave ±[`MAX_EXTENT`].
    #[error(
        "points reach {bound:e} model units within the coefficients' range, beyond the ±{limit:e} a model may reach"
    )]
    Unbounded {
        /// The largest coordinate a point can reach.
        bound: f64,
        /// The largest allowed.
        limit: f64,
    },
    /// A point of the mean body lies far outside it (other units, an outlier).
    #[error(
        "point {point} at {at:?} is {distance:.3} model units outside the mean body's bounding box (at most {limit:.3}: half its diagonal)"
    )]
    OutsideBody {
        /// The point.
        point: usize,
        /// Where it is.
        at: [f32; 3],
        /// How far outside the box.
        distance: f32,
        /// The accepted distance.
        limit: f32,
    },
}

impl PointRegressor {
    /// Number of points, p.
    #[must_use]
    pub fn point_count(&self) -> usize {
        self.mean.len()
    }

    /// Checks the lengths against `points` points and `components` components, and the values.
    pub fn check(&self, points: usize, components: usize) -> Result<(), PointsError> {
        let length = |array, found, expected| {
            if found == expected {
                Ok(())
            } else {
                Err(PointsError::Length {
                    array,
                    found,
                    expected,
                })
            }
        };
        length("mean", self.mean.len(), points)?;
        length("directions", self.directions.len(), components * points * 3)?;
        if self.mean.as_flattened().iter().any(|v| !v.is_finite()) {
            return Err(PointsError::NonFinite("mean"));
        }
        if self.directions.iter().any(|v| !v.is_finite()) {
            return Err(PointsError::NonFinite("directions"));
        }
        Ok(())
    }

    /// Checks that the points stay where bodies are: every point of every body within
    /// ±[`MAX_COEFFICIENT`] σ within ±[`MAX_EXTENT`], and every point of the mean body within
    /// half the diagonal of `body`'s bounding box from that box. Call after [`Self::check`].
    pub fn check_reach(&self, body: &[[f32; 3]]) -> Result<(), PointsError> {
        let points = self.mean.len();
        let mut bound = 0.0f64;
        for (p, at) in self.mean.iter().enumerate() {
            let spread: f64 = self
                .directions
                .chunks_exact(3 * points.max(1))
                .map(|dir| max_abs(&dir[3 * p..3 * p + 3]))
                .sum();
            bound = bound.max(max_abs(at) + f64::from(MAX_COEFFICIENT) * spread);
        }
        if bound.is_nan() || bound > MAX_EXTENT {
            return Err(PointsError::Unbounded {
                bound,
                limit: MAX_EXTENT,
            });
        }
        let (lo, hi) = body.iter().fold(
            ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
            |(lo, hi), p| {
                (
                    std::array::from_fn(|k| lo[k].min(p[k])),
                    std::array::from_fn(|k| hi[k].max(p[k])),
                )
            },
        );
        let limit = 0.5 * (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f32>().sqrt();
        for (point, at) in self.mean.iter().enumerate() {
            let distance = (0..3)
                .map(|k| (lo[k] - at[k]).max(at[k] - hi[k]).max(0.0).powi(2))
                .sum::<f32>()
                .sqrt();
            if distance > limit {
                return Err(PointsError::OutsideBody {
                    point,
                    at: *at,
                    distance,
                    limit,
                });
            }
        }
        Ok(())
    }

    /// The points for `coefficients` (trusted: checked by the caller, at most `m`), written to
    /// `out` `[p]`. Costs `3p × m` multiply-adds and allocates nothing.
    ///
    /// # Panics
    /// If `out` is not `[p]` or `coefficients` is longer than the model's components.
    pub fn evaluate_into(&self, coefficients: &[f32], out: &mut [[f32; 3]]) {
        out.copy_from_slice(&self.mean);
        let stride = out.len() * 3;
        for (i, &c) in coefficients.iter().enumerate() {
            if c == 0.0 {
                continue;
            }
            let direction = &self.directions[i * stride..(i + 1) * stride];
            for (o, d) in out.as_flattened_mut().iter_mut().zip(direction) {
                *o += c * d;
            }
        }
    }
}

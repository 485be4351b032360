//! Points that follow the shape without being drawn: `P(c) = P̄ + Σᵢ cᵢ σᵢ Pᵢ`, fitted by least
//! squares to their exact positions in the training bodies. A rig's joints are such points, and
//! so are MakeHuman's helper vertices ([`HelperPoints`]: the tights, hair cap, eyes, lashes,
//! teeth and tongue that clothes and hair are tied to).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::body_model::{BodyModel, BodyModelError, MAX_COEFFICIENT, MAX_EXTENT};
use super::rig::SkinInfluences;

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
    #[error("points reach {bound:e} model units within the coefficients' range, beyond the ±{limit:e} a model may reach")]
    Unbounded {
        /// The largest coordinate a point can reach.
        bound: f64,
        /// The largest allowed.
        limit: f64,
    },
    /// A point of the mean body lies far outside it (other units, an outlier).
    #[error("point {point} at {at:?} is {distance:.3} model units outside the mean body's bounding box (at most {limit:.3}: half its diagonal)")]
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

/// The largest |value| of `values`, in f64 (0 for none).
pub(crate) fn max_abs(values: &[f32]) -> f64 {
    values.iter().fold(0.0f64, |m, v| m.max(f64::from(v.abs())))
}

/// MakeHuman's helper geometry as points of the model: helper `i` is base-mesh vertex `n + i`
/// (`n` the model's vertex count; hm08's helpers 13380…19157 for the shipped model), so a proxy
/// (`.mhclo`) indexes the body's vertices and then these.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HelperPoints {
    /// The helper positions as functions of the coefficients, `[h]`.
    pub points: PointRegressor,
    /// Skin weights of each helper for the model's rig, `[h]`; `None` without them (an item
    /// tied to helpers then takes the weights of the body vertices nearest to it).
    pub skin: Option<Vec<SkinInfluences>>,
}

/// Why stored [`HelperPoints`] do not fit their model.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum HelperError {
    /// No helper points.
    #[error("no helper points")]
    Empty,
    /// The regressor does not fit.
    #[error(transparent)]
    Points(#[from] PointsError),
    /// Helper skin weights in a model without a rig.
    #[error("the helpers have skin weights but the model has no rig")]
    SkinWithoutRig,
    /// Skin weights for another helper count.
    #[error("skin weights for {found} helpers, there are {expected}")]
    SkinLength {
        /// Helpers with weights.
        found: usize,
        /// Helpers.
        expected: usize,
    },
    /// A helper's influences are invalid.
    #[error("helper {helper}'s skin weights are invalid: {reason}")]
    BadSkin {
        /// The helper.
        helper: usize,
        /// What is wrong.
        reason: &'static str,
    },
}

impl HelperPoints {
    /// Number of helper points, h.
    #[must_use]
    pub fn len(&self) -> usize {
        self.points.point_count()
    }

    /// Whether there are none (never true for a validated model's helpers).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks the helpers against a model with mean body `body`, `components` components and
    /// `bones` rig bones (`None` without a rig).
    pub fn validate(
        &self,
        body: &[[f32; 3]],
        components: usize,
        bones: Option<usize>,
    ) -> Result<(), HelperError> {
        let h = self.len();
        if h == 0 {
            return Err(HelperError::Empty);
        }
        self.points.check(h, components)?;
        self.points.check_reach(body)?;
        if let Some(skin) = &self.skin {
            let bones = bones.ok_or(HelperError::SkinWithoutRig)?;
            if skin.len() != h {
                return Err(HelperError::SkinLength {
                    found: skin.len(),
                    expected: h,
                });
            }
            for (helper, influences) in skin.iter().enumerate() {
                influences
                    .check(bones)
                    .map_err(|reason| HelperError::BadSkin { helper, reason })?;
            }
        }
        Ok(())
    }
}

/// One training body and the exact positions of its points, for [`fit_points`].
#[derive(Clone, Copy, Debug)]
pub struct TrainingPoints<'a> {
    /// The body's vertices, `[n]`.
    pub body: &'a [[f32; 3]],
    /// Its points, `[p]`.
    pub points: &'a [[f32; 3]],
}

/// Why [`fit_points`] failed.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum PointFitError {
    /// A training body's points have the wrong count or are not finite.
    #[error("training body {body}: {reason}")]
    BadPoints {
        /// The body.
        body: usize,
        /// What is wrong.
        reason: String,
    },
    /// Too few training bodies for a least-squares fit of `m + 1` unknowns per coordinate.
    #[error("{found} training bodies with exact points, at least {needed} are needed")]
    TooFewBodies {
        /// Bodies given.
        found: usize,
        /// Bodies needed (components + 1).
        needed: usize,
    },
    /// A training body could not be projected onto the model.
    #[error("training body {body}: {source}")]
    Projection {
        /// The body.
        body: usize,
        /// Why.
        source: BodyModelError,
    },
}

/// Fits `P(c)` for `count` points to their exact positions in `training`: the least-squares fit
/// of `[1, c]` → points over the bodies' projected coefficients `c` (in f64, through the SVD).
/// `source` names the result (see [`PointRegressor::source`]).
pub fn fit_points(
    model: &BodyModel,
    count: usize,
    training: &[TrainingPoints<'_>],
    source: &str,
) -> Result<PointRegressor, PointFitError> {
    let m = model.component_count();
    let k = training.len();
    if k < m + 1 {
        return Err(PointFitError::TooFewBodies {
            found: k,
            needed: m + 1,
        });
    }
    let p = count * 3;
    let mut design = DMatrix::<f64>::zeros(k, m + 1);
    let mut targets = DMatrix::<f64>::zeros(k, p);
    let projector = model
        .projector()
        .map_err(|source| PointFitError::Projection { body: 0, source })?;
    for (body, t) in training.iter().enumerate() {
        let bad = |reason: String| Err(PointFitError::BadPoints { body, reason });
        if t.points.len() != count {
            return bad(format!("{} points, expected {count}", t.points.len()));
        }
        if t.points.as_flattened().iter().any(|x| !x.is_finite()) {
            return bad("a point is not finite".into());
        }
        let projection = projector
            .project(t.body)
            .map_err(|source| PointFitError::Projection { body, source })?;
        design[(body, 0)] = 1.0;
        for (i, &c) in projection.coefficients.iter().enumerate() {
            design[(body, 1 + i)] = f64::from(c);
        }
        for (j, &x) in t.points.as_flattened().iter().enumerate() {
            targets[(body, j)] = f64::from(x);
        }
    }
    // The design is well conditioned: PCA coefficients of the training bodies are uncorrelated
    // with unit variance.
    let solution = design
        .clone()
        .svd(true, true)
        .solve(&targets, 1e-12)
        .expect("the SVD was computed with both U and V");
    let residual = &design * &solution - &targets;
    let (mut total, mut worst) = (0.0f64, 0.0f64);
    for body in 0..k {
        for point in 0..count {
            let e = (0..3)
                .map(|a| residual[(body, point * 3 + a)].powi(2))
                .sum::<f64>()
                .sqrt();
            total += e;
            worst = worst.max(e);
        }
    }
    let mean = (0..count)
        .map(|point| std::array::from_fn(|a| solution[(0, point * 3 + a)] as f32))
        .collect();
    let directions = (0..m)
        .flat_map(|i| (0..p).map(move |j| (i, j)))
        .map(|(i, j)| solution[(1 + i, j)] as f32)
        .collect();
    Ok(PointRegressor {
        mean,
        directions,
        source: source.into(),
        training_mean_error: Some((total / (k * count).max(1) as f64) as f32),
        training_max_error: Some(worst as f32),
    })
}

//! Fitting points that follow the shape ([`PointRegressor`]) to their exact positions in the
//! training bodies.

use nalgebra::DMatrix;
use thiserror::Error;

use super::body_model::{BodyModel, BodyModelError};
use super::points::PointRegressor;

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
///
/// # Panics
/// Never: the SVD is computed with both of its factors, which its solve needs.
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

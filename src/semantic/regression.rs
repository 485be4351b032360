//! The feature regression (Allen et al. 2003, feature analysis): a linear map between body
//! features (measurements, plus any generating parameters the data has) and coefficients, fitted
//! by least squares on the training bodies, and its uses: prediction both ways and Allen's edit
//! ([`FeatureRegression::edit`]: one feature moved along the regression, the others held).
//!
//! The data ([`FeatureRegression`], [`Semantics`]) lives in [`crate::model`], which stores it.

use nalgebra::DMatrix;
use thiserror::Error;

use crate::core::parallel_map;
use crate::geometry::{Landmarks, MeasureError, Measurement, Measurer};
use crate::model::{BodyModel, BodyModelError, FeatureRegression, Semantics};

/// Why a regression could not be fitted, or a feature is unknown.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SemanticError {
    /// Fewer bodies than features + 2.
    #[error("{bodies} bodies cannot fit a regression of {features} features")]
    TooFewBodies {
        /// k.
        bodies: usize,
        /// p.
        features: usize,
    },
    /// A row of features or coefficients has the wrong length, or the row counts differ.
    #[error("{what} has {found} values, expected {expected}")]
    Length {
        /// Which input (`feature rows`, `a feature row`, `a coefficient row`, a column's name).
        what: String,
        /// Values given.
        found: usize,
        /// Values expected.
        expected: usize,
    },
    /// No coefficients to regress on.
    #[error("the coefficient rows are empty")]
    NoCoefficients,
    /// A feature is the same for every body.
    #[error("feature {0:?} does not vary over the training bodies")]
    ConstantFeature(String),
    /// A value is NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// A measurement failed.
    #[error(transparent)]
    Measure(#[from] MeasureError),
    /// A training body could not be projected onto the model.
    #[error("body {body}: {source}")]
    Projection {
        /// Index of the body.
        body: usize,
        /// Why.
        #[source]
        source: BodyModelError,
    },
    /// An unknown feature name.
    #[error("the model has no feature {name:?} (it has: {known})")]
    UnknownFeature {
        /// The name asked for.
        name: String,
        /// The model's feature names, comma-separated.
        known: String,
    },
}

impl FeatureRegression {
    /// Fits both directions by least squares (a 1e-6 ridge keeps it defined), from `features`
    /// `[k][p]` and `coefficients` `[k][m]` of the same k bodies.
    pub fn fit(
        names: Vec<String>,
        features: &[Vec<f64>],
        coefficients: &[Vec<f64>],
    ) -> Result<Self, SemanticError> {
        let (k, p) = (features.len(), names.len());
        let m = coefficients.first().map_or(0, Vec::len);
        if coefficients.len() != k {
            return Err(SemanticError::Length {
                what: "the coefficient rows".into(),
                found: coefficients.len(),
                expected: k,
            });
        }
        if let Some(row) = features.iter().find(|r| r.len() != p) {
            return Err(SemanticError::Length {
                what: "a feature row".into(),
                found: row.len(),
                expected: p,
            });
        }
        if m == 0 {
            return Err(SemanticError::NoCoefficients);
        }
        if let Some(row) = coefficients.iter().find(|r| r.len() != m) {
            return Err(SemanticError::Length {
                what: "a coefficient row".into(),
                found: row.len(),
                expected: m,
            });
        }
        if k < p + 2 {
            return Err(SemanticError::TooFewBodies {
                bodies: k,
                features: p,
            });
        }
        if features.iter().flatten().any(|v| !v.is_finite()) {
            return Err(SemanticError::NonFinite("the features"));
        }
        if coefficients.iter().flatten().any(|v| !v.is_finite()) {
            return Err(SemanticError::NonFinite("the coefficients"));
        }
        let mut means = vec![0.0; p];
        let mut scales = vec![0.0; p];
        for j in 0..p {
            let mean = features.iter().map(|r| r[j]).sum::<f64>() / k as f64;
            let var = features.iter().map(|r| (r[j] - mean).powi(2)).sum::<f64>() / (k - 1) as f64;
            if var.sqrt() <= 1e-9 * mean.abs().max(1.0) {
                return Err(SemanticError::ConstantFeature(names[j].clone()));
            }
            means[j] = mean;
            scales[j] = var.sqrt();
        }
        let z = DMatrix::from_fn(k, p + 1, |r, j| {
            if j == 0 {
                1.0
            } else {
                (features[r][j - 1] - means[j - 1]) / scales[j - 1]
            }
        });
        let c = DMatrix::from_fn(
            k,
            m + 1,
            |r, i| {
                if i == 0 { 1.0 } else { coefficients[r][i - 1] }
            },
        );
        let f = DMatrix::from_fn(k, p, |r, j| features[r][j]);
        let c_target = c.columns(1, m).into_owned();
        let to_coefficients = ridge_solve(&z, &c_target);
        let to_features = ridge_solve(&c, &f);
        let flat = |a: DMatrix<f64>| -> Vec<f32> {
            // row-major
            a.transpose().iter().map(|&v| v as f32).collect()
        };
        Ok(Self {
            names,
            feature_means: means.iter().map(|&v| v as f32).collect(),
            feature_scales: scales.iter().map(|&v| v as f32).collect(),
            to_coefficients: flat(to_coefficients),
            to_features: flat(to_features),
            components: m as u32,
        })
    }

    /// Index of a feature by name.
    pub fn feature_index(&self, name: &str) -> Result<usize, SemanticError> {
        self.names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| SemanticError::UnknownFeature {
                name: name.into(),
                known: self.names.join(", "),
            })
    }

    /// Coefficients `[m]` predicted from features `[p]` (their units).
    #[must_use]
    pub fn predict_coefficients(&self, features: &[f32]) -> Vec<f32> {
        let m = self.components as usize;
        let mut c = self.to_coefficients[..m].to_vec();
        for (j, &f) in features.iter().enumerate().take(self.names.len()) {
            let z = (f - self.feature_means[j]) / self.feature_scales[j];
            let row = &self.to_coefficients[(j + 1) * m..(j + 2) * m];
            for (ci, r) in c.iter_mut().zip(row) {
                *ci += z * r;
            }
        }
        c
    }

    /// Features `[p]` (their units) predicted from coefficients (missing ones are zero).
    #[must_use]
    pub fn predict_features(&self, coefficients: &[f32]) -> Vec<f32> {
        let p = self.names.len();
        let mut f = self.to_features[..p].to_vec();
        for (i, &c) in coefficients
            .iter()
            .enumerate()
            .take(self.components as usize)
        {
            let row = &self.to_features[(i + 1) * p..(i + 2) * p];
            for (fj, r) in f.iter_mut().zip(row) {
                *fj += c * r;
            }
        }
        f
    }

    /// Allen's edit: `coefficients` moved along the regression by `delta` (the feature's unit)
    /// of feature `feature`, every other feature held; `[m]`.
    #[must_use]
    pub fn edit(&self, coefficients: &[f32], feature: usize, delta: f32) -> Vec<f32> {
        let m = self.components as usize;
        let row = &self.to_coefficients[(feature + 1) * m..(feature + 2) * m];
        let z = delta / self.feature_scales[feature];
        (0..m)
            .map(|i| coefficients.get(i).copied().unwrap_or(0.0) + z * row[i])
            .collect()
    }
}

/// Least squares `a x ≈ b` with a 1e-6 ridge (relative to the trace), through the normal
/// equations (a has few columns).
fn ridge_solve(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut ata = a.transpose() * a;
    let ridge = 1e-6 * ata.trace() / ata.nrows() as f64;
    for i in 0..ata.nrows() {
        ata[(i, i)] += ridge;
    }
    let atb = a.transpose() * b;
    ata.cholesky()
        .expect("a ridge-regularised Gram matrix is positive definite")
        .solve(&atb)
}

impl Semantics {
    /// Landmarks detected on the model's mean, the training bodies measured and projected, and
    /// the regression fitted from `[measurements…, extra…]` to their coefficients.
    ///
    /// `bodies` `[k][n]` are the training meshes; `extra` holds named columns with one value per
    /// body (e.g. `gender` from a parameter file).
    pub fn build(
        model: &BodyModel,
        bodies: &[Vec<[f32; 3]>],
        extra: &[(String, Vec<f64>)],
        density: f32,
    ) -> Result<Self, SemanticError> {
        let landmarks = Landmarks::detect(model.mean(), model.topology())?;
        let measurer = Measurer::new(model.topology(), model.vertex_count(), landmarks, density)?;
        if let Some((name, values)) = extra.iter().find(|(_, v)| v.len() != bodies.len()) {
            return Err(SemanticError::Length {
                what: format!("column {name:?}"),
                found: values.len(),
                expected: bodies.len(),
            });
        }
        let mut names: Vec<String> = Measurement::ALL.iter().map(|m| m.name().into()).collect();
        names.extend(extra.iter().map(|(name, _)| name.clone()));
        // each body measured and projected on its own, both cores at once
        let projector = model
            .projector()
            .map_err(|source| SemanticError::Projection { body: 0, source })?;
        let rows = parallel_map(bodies, |b, body| -> Result<_, SemanticError> {
            let mut row: Vec<f64> = measurer
                .measure(body)?
                .to_vec()
                .into_iter()
                .map(f64::from)
                .collect();
            row.extend(extra.iter().map(|(_, values)| values[b]));
            let projection = projector
                .project(body)
                .map_err(|source| SemanticError::Projection { body: b, source })?;
            let coefficients: Vec<f64> = projection
                .coefficients
                .iter()
                .map(|&c| f64::from(c))
                .collect();
            Ok((row, coefficients))
        });
        let mut features = Vec::with_capacity(bodies.len());
        let mut coefficients = Vec::with_capacity(bodies.len());
        for row in rows {
            let (f, c) = row?;
            features.push(f);
            coefficients.push(c);
        }
        Ok(Self {
            landmarks,
            density,
            regression: FeatureRegression::fit(names, &features, &coefficients)?,
        })
    }
}

//! Semantic controls (Allen et al. 2003, feature analysis): a linear regression between body
//! features (measurements, plus any generating parameters the data has) and coefficients, and
//! exact targets solved on the real measurements.
//!
//! - [`FeatureRegression`] maps a feature vector to coefficients and back, fitted by least
//!   squares on the training bodies; [`FeatureRegression::edit`] moves one feature along the
//!   regression with the others held (Allen's edit).
//! - [`BodyModel::fit_targets`](crate::BodyModel::fit_targets) finds the body nearest to the
//!   current one (smallest coefficient change) whose *measured* values equal the targets, by
//!   Gauss-Newton steps on the linearised constraints.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::measure::{Landmarks, MeasureError, Measurement, Measurer};
use crate::model::{BodyModel, BodyModelScratch};

/// What the model knows about body features: where to measure, the density, the regression.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Semantics {
    /// Template vertices of the girths and inseam.
    pub landmarks: Landmarks,
    /// kg/m³, volume to mass.
    pub density: f32,
    /// Features ↔ coefficients.
    pub regression: FeatureRegression,
}

/// A linear map between standardised features and coefficients, both ways.
///
/// Features are `[p]` in their units (the measurements' names first, then extra columns such as
/// `gender`); coefficients are `[m]` in standard deviations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeatureRegression {
    /// Feature names, `[p]`.
    pub names: Vec<String>,
    /// Training mean of each feature, `[p]`.
    pub feature_means: Vec<f32>,
    /// Training standard deviation of each feature, `[p]` (positive).
    pub feature_scales: Vec<f32>,
    /// Coefficients from standardised features: row 0 the intercept, row 1 + j feature j;
    /// `(p + 1) × m`, row-major.
    pub to_coefficients: Vec<f32>,
    /// Features (their units) from coefficients: row 0 the intercept, row 1 + i coefficient i;
    /// `(m + 1) × p`, row-major.
    pub to_features: Vec<f32>,
    /// m.
    pub components: u32,
}

/// What is wrong with a regression or its input.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SemanticError {
    /// Fewer bodies than features + 2.
    #[error("{bodies} bodies cannot fit a regression of {features} features")]
    TooFewBodies { bodies: usize, features: usize },
    /// Rows of different lengths, or names that do not match the columns.
    #[error("inconsistent regression input: {0}")]
    Shape(String),
    /// A feature is the same for every body.
    #[error("feature {0:?} does not vary over the training bodies")]
    ConstantFeature(String),
    /// A value is NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// A measurement failed.
    #[error(transparent)]
    Measure(#[from] MeasureError),
    /// The model has no semantics chunk.
    #[error("the model has no semantic data (built with --no-semantics or by an older version)")]
    Missing,
    /// An unknown feature name.
    #[error("the model has no feature {0:?} (it has: {1})")]
    UnknownFeature(String, String),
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
            return Err(SemanticError::Shape(format!(
                "{k} feature rows, {} coefficient rows",
                coefficients.len()
            )));
        }
        if let Some(row) = features.iter().find(|r| r.len() != p) {
            return Err(SemanticError::Shape(format!(
                "a feature row has {} values for {p} names",
                row.len()
            )));
        }
        if coefficients.iter().any(|r| r.len() != m) || m == 0 {
            return Err(SemanticError::Shape(
                "coefficient rows differ in length".into(),
            ));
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

    /// Checks the sizes and values (used after decoding a file).
    pub fn validate(&self, components: usize) -> Result<(), SemanticError> {
        let (p, m) = (self.names.len(), self.components as usize);
        if m != components {
            return Err(SemanticError::Shape(format!(
                "the regression is for {m} components, the model has {components}"
            )));
        }
        if self.feature_means.len() != p
            || self.feature_scales.len() != p
            || self.to_coefficients.len() != (p + 1) * m
            || self.to_features.len() != (m + 1) * p
        {
            return Err(SemanticError::Shape(format!(
                "array lengths do not match {p} features × {m} components"
            )));
        }
        let values = self
            .feature_means
            .iter()
            .chain(&self.to_coefficients)
            .chain(&self.to_features);
        if values.clone().any(|v| !v.is_finite()) {
            return Err(SemanticError::NonFinite("the regression"));
        }
        if self
            .feature_scales
            .iter()
            .any(|s| !(s.is_finite() && *s > 0.0))
        {
            return Err(SemanticError::NonFinite("the feature scales"));
        }
        Ok(())
    }

    /// Index of a feature by name.
    pub fn feature_index(&self, name: &str) -> Result<usize, SemanticError> {
        self.names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| SemanticError::UnknownFeature(name.into(), self.names.join(", ")))
    }

    /// Coefficients `[m]` predicted from features `[p]` (their units).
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

/// A requested measurement value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Target {
    pub measurement: Measurement,
    /// In the measurement's unit (m or kg).
    pub value: f32,
}

impl Target {
    pub fn new(measurement: Measurement, value: f32) -> Self {
        Self { measurement, value }
    }
}

/// How [`BodyModel::fit_targets`](crate::BodyModel::fit_targets) searches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetOptions {
    /// Gauss-Newton steps at most.
    pub max_iterations: usize,
    /// Accepted error for lengths, m.
    pub length_tolerance: f32,
    /// Accepted error for mass, kg.
    pub mass_tolerance: f32,
    /// The largest |coefficient| (in standard deviations) a solution may use: beyond it the body
    /// is outside what the model has seen, and the target counts as unreachable.
    pub coefficient_limit: f32,
}

impl Default for TargetOptions {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            length_tolerance: 2e-4,
            mass_tolerance: 0.02,
            coefficient_limit: 6.0,
        }
    }
}

impl TargetOptions {
    /// The accepted error for one measurement.
    pub fn tolerance(&self, m: Measurement) -> f32 {
        match m {
            Measurement::Mass => self.mass_tolerance,
            _ => self.length_tolerance,
        }
    }
}

/// Why targets could not be met.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TargetError {
    /// NaN, infinite, zero or negative.
    #[error("target {measurement} = {value} is not a positive finite value")]
    BadTarget {
        measurement: Measurement,
        value: f32,
    },
    /// The same measurement twice.
    #[error("target {0} is given twice")]
    Duplicate(Measurement),
    /// The solution would leave the model's range.
    #[error(
        "{measurement} = {requested} {unit} is out of reach: the nearest body the model can make within ±{limit} σ has {reached} {unit}"
    )]
    Unreachable {
        measurement: Measurement,
        requested: f32,
        reached: f32,
        unit: &'static str,
        limit: f32,
    },
    /// The current coefficients are invalid.
    #[error(transparent)]
    Model(#[from] crate::model::BodyModelError),
    /// Measuring failed.
    #[error(transparent)]
    Measure(#[from] MeasureError),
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
            return Err(SemanticError::Shape(format!(
                "column {name:?} has {} values for {} bodies",
                values.len(),
                bodies.len()
            )));
        }
        let mut names: Vec<String> = Measurement::ALL.iter().map(|m| m.name().into()).collect();
        names.extend(extra.iter().map(|(name, _)| name.clone()));
        let mut features = Vec::with_capacity(bodies.len());
        let mut coefficients = Vec::with_capacity(bodies.len());
        for (b, body) in bodies.iter().enumerate() {
            let mut row: Vec<f64> = measurer
                .measure(body)?
                .to_vec()
                .into_iter()
                .map(f64::from)
                .collect();
            row.extend(extra.iter().map(|(_, values)| values[b]));
            features.push(row);
            let projection = model
                .project(body)
                .map_err(|e| SemanticError::Shape(format!("body {b}: {e}")))?;
            coefficients.push(
                projection
                    .coefficients
                    .iter()
                    .map(|&c| f64::from(c))
                    .collect(),
            );
        }
        Ok(Self {
            landmarks,
            density,
            regression: FeatureRegression::fit(names, &features, &coefficients)?,
        })
    }
}

/// The Gauss-Newton search behind [`BodyModel::fit_targets`]: minimise `|c − c₀|` subject to
/// `f(c) = t`, linearising `f` (the measured values) at each step:
/// `c ← c₀ + Jᵀ (J Jᵀ)⁻¹ (t − f(c) + J (c − c₀))`, halving the step while it does not reduce the
/// residual, and clamping to the coefficient limit.
pub(crate) fn solve_targets(
    model: &BodyModel,
    measurer: &Measurer,
    current: &[f32],
    targets: &[Target],
    options: &TargetOptions,
) -> Result<Vec<f32>, TargetError> {
    for (i, t) in targets.iter().enumerate() {
        if !(t.value.is_finite() && t.value > 0.0) {
            return Err(TargetError::BadTarget {
                measurement: t.measurement,
                value: t.value,
            });
        }
        if targets[..i].iter().any(|o| o.measurement == t.measurement) {
            return Err(TargetError::Duplicate(t.measurement));
        }
    }
    let m = model.component_count();
    let mut c0: Vec<f64> = (0..m)
        .map(|i| f64::from(current.get(i).copied().unwrap_or(0.0)))
        .collect();
    let limit = f64::from(options.coefficient_limit);
    for c in &mut c0 {
        *c = c.clamp(-limit, limit);
    }
    if targets.is_empty() {
        return Ok(c0.iter().map(|&c| c as f32).collect());
    }
    let mut body = vec![[0.0f32; 3]; model.vertex_count()];
    let mut scratch = BodyModelScratch::default();
    let mut coefficients32 = vec![0.0f32; m];
    let mut measure = |c: &[f64]| -> Result<Vec<f64>, TargetError> {
        for (o, &v) in coefficients32.iter_mut().zip(c) {
            *o = v as f32;
        }
        model.evaluate(&coefficients32, &mut scratch, &mut body)?;
        let all = measurer.measure(&body)?;
        Ok(targets
            .iter()
            .map(|t| f64::from(all.get(t.measurement)))
            .collect())
    };
    let t: Vec<f64> = targets.iter().map(|t| f64::from(t.value)).collect();
    let tol: Vec<f64> = targets
        .iter()
        .map(|t| f64::from(options.tolerance(t.measurement)))
        .collect();
    // residual in units of the tolerance
    let badness = |f: &[f64]| -> f64 {
        f.iter()
            .zip(&t)
            .zip(&tol)
            .map(|((f, t), tol)| ((t - f) / tol).powi(2))
            .sum()
    };
    // every measured value within its tolerance
    let met = |f: &[f64]| {
        f.iter()
            .zip(&t)
            .zip(&tol)
            .all(|((f, t), tol)| (t - f).abs() <= *tol)
    };
    let p = targets.len();
    let mut c = c0.clone();
    let mut f = measure(&c)?;
    const STEP: f64 = 0.02;
    for _ in 0..options.max_iterations {
        if met(&f) {
            return Ok(c.iter().map(|&v| v as f32).collect());
        }
        let mut jacobian = DMatrix::<f64>::zeros(p, m);
        for i in 0..m {
            let mut probe = c.clone();
            probe[i] += STEP;
            let fi = measure(&probe)?;
            for j in 0..p {
                jacobian[(j, i)] = (fi[j] - f[j]) / STEP;
            }
        }
        let delta = DVector::from_iterator(m, c.iter().zip(&c0).map(|(c, c0)| c - c0));
        let rhs =
            DVector::from_iterator(p, t.iter().zip(&f).map(|(t, f)| t - f)) + &jacobian * delta;
        let mut jjt = &jacobian * jacobian.transpose();
        let ridge = 1e-9 * jjt.trace().max(1e-30);
        for j in 0..p {
            jjt[(j, j)] += ridge;
        }
        let Some(solved) = jjt.cholesky().map(|ch| ch.solve(&rhs)) else {
            break;
        };
        let proposal: Vec<f64> = (jacobian.transpose() * solved)
            .iter()
            .zip(&c0)
            .map(|(d, c0)| (c0 + d).clamp(-limit, limit))
            .collect();
        let before = badness(&f);
        let mut lambda = 1.0;
        let mut improved = false;
        for _ in 0..6 {
            let trial: Vec<f64> = c
                .iter()
                .zip(&proposal)
                .map(|(c, q)| c + lambda * (q - c))
                .collect();
            let ft = measure(&trial)?;
            if badness(&ft) < before {
                c = trial;
                f = ft;
                improved = true;
                break;
            }
            lambda *= 0.5;
        }
        if !improved {
            break;
        }
    }
    if met(&f) {
        return Ok(c.iter().map(|&v| v as f32).collect());
    }
    let worst = (0..p)
        .max_by(|&a, &b| {
            let e = |j: usize| ((t[j] - f[j]) / tol[j]).abs();
            e(a).total_cmp(&e(b))
        })
        .expect("at least one target");
    let measurement = targets[worst].measurement;
    Err(TargetError::Unreachable {
        measurement,
        requested: targets[worst].value,
        reached: f[worst] as f32,
        unit: measurement.unit(),
        limit: options.coefficient_limit,
    })
}

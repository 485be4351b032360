//! Exact targets: the body nearest to a given one (smallest coefficient change) whose *measured*
//! values equal the targets ("1.80 m, 75 kg"), by Gauss-Newton steps on the linearised
//! constraints, and the model's measuring methods, added to [`BodyModel`] here so the model
//! itself knows nothing of targets.

use crate::core::setters;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::{MeasureError, Measurement, Measurements, Measurer};
use crate::model::{BodyModel, BodyModelError, BodyModelScratch};

/// A requested measurement value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Target {
    /// The measurement.
    pub measurement: Measurement,
    /// In the measurement's unit (m or kg).
    pub value: f32,
}

impl Target {
    /// `measurement` = `value`, in the measurement's unit (m or kg).
    #[must_use]
    pub fn new(measurement: Measurement, value: f32) -> Self {
        Self { measurement, value }
    }
}

/// How [`BodyModel::fit_targets`](BodyModel::fit_targets) searches.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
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

setters!(TargetOptions {
    max_iterations: usize,
    length_tolerance: f32,
    mass_tolerance: f32,
    coefficient_limit: f32,
});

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
    #[must_use]
    pub fn tolerance(&self, m: Measurement) -> f32 {
        match m {
            Measurement::Mass => self.mass_tolerance,
            _ => self.length_tolerance,
        }
    }
}

/// Why targets could not be met.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum TargetError {
    /// NaN, infinite, zero or negative.
    #[error("target {measurement} = {value} is not a positive finite value")]
    BadTarget {
        /// The measurement.
        measurement: Measurement,
        /// The value given.
        value: f32,
    },
    /// A value no person has (another unit, a typo): the nearest body would mean nothing.
    #[error(
        "target {measurement} = {value} {unit} is no person's (people: {low} to {high} {unit})"
    )]
    NotAPerson {
        /// The measurement.
        measurement: Measurement,
        /// The value given.
        value: f32,
        /// The measurement's unit (`m` or `kg`).
        unit: &'static str,
        /// The smallest value accepted ([`Measurement::human_range`]).
        low: f32,
        /// The largest.
        high: f32,
    },
    /// The same measurement twice.
    #[error("target {0} is given twice")]
    Duplicate(Measurement),
    /// The solution would leave the model's range.
    #[error(
        "{measurement} = {requested} {unit} is out of reach: the nearest body the model can make within ±{limit} σ has {reached} {unit}"
    )]
    Unreachable {
        /// The measurement.
        measurement: Measurement,
        /// The value asked for.
        requested: f32,
        /// The nearest value the model reaches within the limit.
        reached: f32,
        /// The measurement's unit (`m` or `kg`).
        unit: &'static str,
        /// The coefficient limit, standard deviations.
        limit: f32,
    },
    /// The current coefficients are invalid.
    #[error(transparent)]
    Model(#[from] BodyModelError),
    /// Measuring failed.
    #[error(transparent)]
    Measure(#[from] MeasureError),
}

impl BodyModel {
    /// Measurements of the body with these coefficients.
    pub fn measure(&self, coefficients: &[f32]) -> Result<Measurements, BodyModelError> {
        let body = self.evaluate_to_vec(coefficients)?;
        Ok(self.measurer()?.measure(&body)?)
    }

    /// The body nearest to `current` (smallest change of coefficients) whose measured values
    /// equal `targets`, each within [`TargetOptions::tolerance`]. Gauss-Newton on the measured
    /// values, with forward-difference Jacobians; coefficients stay within
    /// ±[`TargetOptions::coefficient_limit`]. Returns `[m]` coefficients.
    pub fn fit_targets(
        &self,
        current: &[f32],
        targets: &[Target],
        options: &TargetOptions,
    ) -> Result<Vec<f32>, TargetError> {
        self.check_coefficients(current)?;
        let measurer = self.measurer()?;
        solve_targets(self, &measurer, current, targets, options)
    }

    /// Sets one measurement to `value` while stature, mass, chest, waist and hips (the others
    /// among them) keep their current measured values: [`Self::fit_targets`] with those held.
    pub fn edit_measurement(
        &self,
        current: &[f32],
        measurement: Measurement,
        value: f32,
        options: &TargetOptions,
    ) -> Result<Vec<f32>, TargetError> {
        // one measurer for both steps (a model without semantics detects its landmarks each time)
        let measurer = self.measurer()?;
        let now = measurer.measure(&self.evaluate_to_vec(current)?)?;
        let mut targets = vec![Target::new(measurement, value)];
        targets.extend(
            Measurement::HELD
                .iter()
                .filter(|&&m| m != measurement)
                .map(|&m| Target::new(m, now.get(m))),
        );
        solve_targets(self, &measurer, current, &targets, options)
    }
}

/// The Gauss-Newton search behind [`BodyModel::fit_targets`]: minimise `|c − c₀|` subject to
/// `f(c) = t`, linearising `f` (the measured values) at each step:
/// `c ← c₀ + Jᵀ (J Jᵀ)⁻¹ (t − f(c) + J (c − c₀))`, halving the step while it does not reduce the
/// residual, and clamping to the coefficient limit.
fn solve_targets(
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
        let people = t.measurement.human_range();
        if !people.contains(&t.value) {
            return Err(TargetError::NotAPerson {
                measurement: t.measurement,
                value: t.value,
                unit: t.measurement.unit(),
                low: *people.start(),
                high: *people.end(),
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

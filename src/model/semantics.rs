//! What a model stores about body features: where to measure, the density and the feature
//! regression, as plain validated data. Fitting the regression and using it live in
//! [`crate::semantic`].

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::Landmarks;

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

/// Why a stored [`FeatureRegression`] does not fit its model.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum RegressionError {
    /// The regression was fitted for another number of components.
    #[error("the regression is for {regression} components, the model has {model}")]
    ComponentCount {
        /// Components the regression maps to.
        regression: usize,
        /// Components of the model.
        model: usize,
    },
    /// An array's length does not match `features × components`.
    #[error(
        "regression array {array} has {found} values, expected {expected} ({features} features × {components} components)"
    )]
    ArrayLength {
        /// Which array (`feature_means`, `feature_scales`, `to_coefficients`, `to_features`).
        array: &'static str,
        /// Values stored.
        found: usize,
        /// Values expected.
        expected: usize,
        /// p.
        features: usize,
        /// m.
        components: usize,
    },
    /// A value is NaN or infinite, or a feature scale is not positive.
    #[error("regression array {0} holds a non-finite value (or a scale that is not positive)")]
    NonFinite(&'static str),
    /// A feature name is empty or holds a control character (a terminal escape).
    #[error("feature {0} has an empty name or one with a control character")]
    BadName(usize),
}

impl FeatureRegression {
    /// Checks the sizes and values against a model of `components` components (used after
    /// decoding a file and by [`BodyModel::from_parts`](crate::model::BodyModel::from_parts)).
    pub fn validate(&self, components: usize) -> Result<(), RegressionError> {
        let (p, m) = (self.names.len(), self.components as usize);
        if let Some(i) = self
            .names
            .iter()
            .position(|n| n.is_empty() || n.chars().any(char::is_control))
        {
            return Err(RegressionError::BadName(i));
        }
        if m != components {
            return Err(RegressionError::ComponentCount {
                regression: m,
                model: components,
            });
        }
        let arrays = [
            ("feature_means", self.feature_means.len(), p),
            ("feature_scales", self.feature_scales.len(), p),
            ("to_coefficients", self.to_coefficients.len(), (p + 1) * m),
            ("to_features", self.to_features.len(), (m + 1) * p),
        ];
        for (array, found, expected) in arrays {
            if found != expected {
                return Err(RegressionError::ArrayLength {
                    array,
                    found,
                    expected,
                    features: p,
                    components: m,
                });
            }
        }
        let finite = |values: &[f32]| values.iter().all(|v| v.is_finite());
        for (array, values) in [
            ("feature_means", &self.feature_means),
            ("to_coefficients", &self.to_coefficients),
            ("to_features", &self.to_features),
        ] {
            if !finite(values) {
                return Err(RegressionError::NonFinite(array));
            }
        }
        if self
            .feature_scales
            .iter()
            .any(|s| !(s.is_finite() && *s > 0.0))
        {
            return Err(RegressionError::NonFinite("feature_scales"));
        }
        Ok(())
    }
}

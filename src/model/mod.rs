//! The shape space: [`BodyModel`] (evaluate, project, sample, interpolate), how it is built from
//! a [`RegisteredSet`] (PCA, sampling, the upsampling map) and the semantic and rig data it stores.
//! Builds on [`crate::core`] and [`crate::geometry`].

mod body_model;
mod build;
mod helpers;
mod limits;
mod morph;
mod pca;
mod points;
mod points_fit;
mod projector;
mod rig;
mod sampling;
mod semantics;
mod shape_code;
mod subset;
mod upsample;

pub use body_model::{
    BodyModel, BodyModelError, BodyModelParts, BodyModelScratch, Projection, UpsamplingInfo,
    interpolate_coefficients,
};
pub use build::{
    BuildError, BuildOption, BuildOptions, BuildStage, ComponentSelection, RegisteredSet,
    build_model,
};
pub use helpers::{HelperError, HelperPoints};
pub use limits::{MAX_COEFFICIENT, MAX_EXTENT};
pub use morph::{MorphTargets, NormalError};
pub use points::{PointRegressor, PointsError};
pub use points_fit::{PointFitError, TrainingPoints, fit_points};
pub use projector::Projector;
pub use rig::{Bone, JointRegressor, MAX_BONES, MAX_INFLUENCES, Rig, RigError, SkinInfluences};
pub use sampling::{SamplingMethod, farthest_point_samples};
pub use semantics::{FeatureRegression, RegressionError, Semantics};
pub use shape_code::{MAX_CODE_COEFFICIENTS, SHAPE_CODE_RANGE, ShapeCode, ShapeCodeError};
pub use subset::SubsetModel;
pub use upsample::{
    MapInput, TrainingError, UpsamplingMap, UpsamplingMapError, WeightScheme, build_map,
    training_error,
};

//! Semantic controls: the feature regression (fitted at build time, Allen's edit) and exact
//! targets solved on measured values, with the [`BodyModel`](crate::model::BodyModel) methods
//! `measure`, `fit_targets` and `edit_measurement`, and a variety sampler (`sample_variety`). Builds on [`crate::model`].

mod regression;
mod targets;
mod variety;

pub use regression::SemanticError;
pub use targets::{Target, TargetError, TargetOptions};
pub use variety::{Variety, VarietyError, VarietyOptions};

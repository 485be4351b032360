//! [`HelperPoints`]: MakeHuman's helper geometry (tights, hair cap, eyes, lashes, teeth,
//! tongue) stored with a model, the base mesh that clothes and hair are tied to.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::points::{PointRegressor, PointsError};
use super::rig::SkinInfluences;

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

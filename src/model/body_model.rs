//! [`BodyModel`]: the shape space and its pure operations.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use std::borrow::Cow;

use crate::core::{
    InvalidClip, LanePair, MeshTopology, NormalRng, TopologyError, check_clip, first_non_finite,
    vex,
};
use crate::geometry::{DEFAULT_DENSITY, Landmarks, MeasureError, Measurer};

use super::helpers::{HelperError, HelperPoints};
use super::limits::{MAX_COEFFICIENT, MAX_EXTENT, max_abs};
use super::rig::{Rig, RigError};
use super::semantics::{RegressionError, Semantics};
use super::upsample::{UpsamplingMap, UpsamplingMapError};

/// How the upsampling map of a sampled model was made and how well it reproduced the training set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpsamplingInfo {
    /// Weight scheme name (see [`crate::model::WeightScheme`]).
    pub scheme: String,
    /// Sampling method name (see [`crate::model::SamplingMethod`]).
    pub sampling: String,
    /// Mean vertex error when the training bodies' sample displacements are upsampled (model units).
    pub training_mean_error: f32,
    /// Worst vertex error over the training bodies (model units).
    pub training_max_error: f32,
}

/// Everything a [`BodyModel`] is made of, as plain data; [`BodyModel::from_parts`] validates it.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyModelParts {
    /// Mean body, `[vertices]`, model units (metres for the shipped model).
    pub mean: Vec<[f32; 3]>,
    /// Faces and UVs.
    pub topology: MeshTopology,
    /// Standard deviation of each component, `[m]`, decreasing, > 0.
    pub std_devs: Vec<f32>,
    /// Share of the total training variance explained by each component, `[m]`.
    pub explained_variance: Vec<f32>,
    /// Number of bodies the model was built from (k).
    pub training_bodies: u32,
    /// Model vertex of each sample, `[s]`, distinct; `0..vertices` for an unsampled model.
    pub samples: Vec<u32>,
    /// Principal directions over the samples, component-major: `[m × 3s]`, component `i` is
    /// `basis[i*3s..(i+1)*3s]` laid out as `x y z` per sample. They are orthonormal over all
    /// vertices: as they are (unsampled model) or once upsampled (sampled model, whose PCA uses
    /// the inner product of the upsampled displacements).
    pub basis: Vec<f32>,
    /// Sample → vertex map; `None` exactly when the samples are all vertices in order.
    pub upsampling: Option<(UpsamplingMap, UpsamplingInfo)>,
    /// Landmarks, density and the feature regression; `None` for a model built without them.
    pub semantics: Option<Semantics>,
    /// Bones, skin weights and the joint regressor; `None` for a model built without a rig.
    pub rig: Option<Rig>,
    /// Points that follow the shape without being drawn (MakeHuman's helper geometry, which
    /// clothes and hair are tied to); `None` for a model built without them.
    pub helpers: Option<HelperPoints>,
}

/// A PCA body-shape space: `x = mean + Σ_i c_i σ_i u_i`, with coefficients `c` in standard
/// deviations (c ~ N(0, 1) over the training population, like SMPL's betas).
///
/// A sampled model keeps its directions `u_i` over a subset of vertices and carries the result to
/// every vertex through its [`UpsamplingMap`]; an unsampled model keeps them over all vertices.
///
/// # Methods, by what they do and where they live
///
/// Each layer adds the methods of its concern in an `impl BodyModel` block of its own, so
/// `model/` knows nothing of targets or skeletons:
///
/// | what | methods | file |
/// | --- | --- | --- |
/// | make and take apart | [`from_parts`](Self::from_parts), [`with_semantics`](Self::with_semantics), [`with_rig`](Self::with_rig), [`parts`](Self::parts), [`into_parts`](Self::into_parts) | `model/body_model.rs` |
/// | describe | [`vertex_count`](Self::vertex_count), [`component_count`](Self::component_count), [`mean`](Self::mean), [`topology`](Self::topology), [`std_devs`](Self::std_devs), [`explained_variance`](Self::explained_variance), [`upsampling`](Self::upsampling), [`rig`](Self::rig), [`semantics`](Self::semantics), … | `model/body_model.rs` |
/// | shape a body | [`evaluate`](Self::evaluate), [`evaluate_to_vec`](Self::evaluate_to_vec), [`evaluate_padded`](Self::evaluate_padded), [`check_coefficients`](Self::check_coefficients), [`component`](Self::component), [`to_dense`](Self::to_dense) | `model/body_model.rs` |
/// | coefficients | [`project`](Self::project), [`sample`](Self::sample), [`samples`](Self::samples), [`interpolate`](Self::interpolate), [`alpha_to_coefficients`](Self::alpha_to_coefficients) | `model/body_model.rs` |
/// | many meshes, part of the body, the GPU | [`projector`](Self::projector), [`subset`](Self::subset), [`levels_of_detail`](Self::levels_of_detail), [`morph_targets`](Self::morph_targets) | `model/projector.rs`, `model/subset.rs`, `model/morph.rs` |
/// | shape codes | [`fingerprint`](Self::fingerprint) (and [`ShapeCode`](super::ShapeCode)) | `model/shape_code.rs` |
/// | measure and target | [`measure`](Self::measure), [`fit_targets`](Self::fit_targets), [`edit_measurement`](Self::edit_measurement), [`rms_distance`](Self::rms_distance), [`sample_variety`](Self::sample_variety) | `semantic/targets.rs`, `semantic/variety.rs` |
/// | skeleton and pose | [`joints`](Self::joints), [`rest_skeleton`](Self::rest_skeleton), [`pose`](Self::pose) | `rig/skeleton.rs`, `rig/skinning.rs` |
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "bevy", derive(bevy::asset::Asset, bevy::reflect::TypePath))]
pub struct BodyModel {
    parts: BodyModelParts,
    /// Built from `parts.semantics` by [`BodyModel::from_parts`].
    measurer: Option<Measurer>,
}

/// Why a model could not be made or used.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum BodyModelError {
    /// The model has no vertices.
    #[error("the model has no vertices")]
    NoVertices,
    /// The mean has a NaN or infinite coordinate.
    #[error("mean vertex {0} is not finite")]
    NonFiniteMean(usize),
    /// The faces are inconsistent.
    #[error("topology: {0}")]
    Topology(#[from] TopologyError),
    /// A standard deviation is not a positive finite number.
    #[error("standard deviation {index} is {value}, expected a positive finite number")]
    BadStdDev {
        /// The component.
        index: usize,
        /// The value given.
        value: f32,
    },
    /// Per-component arrays disagree in length.
    #[error("{std_devs} standard deviations but {explained} explained-variance entries")]
    ComponentCount {
        /// Standard deviations stored.
        std_devs: usize,
        /// Explained-variance entries stored.
        explained: usize,
    },
    /// The sample list is empty or longer than the vertex list.
    #[error("{samples} samples for {vertices} vertices")]
    SampleCount {
        /// Samples given.
        samples: usize,
        /// The vertex count of the mesh or model.
        vertices: usize,
    },
    /// A vertex is sampled twice.
    #[error("vertex {0} is sampled twice")]
    RepeatedSample(u32),
    /// A sample names a vertex the model does not have.
    #[error("sample vertex {vertex} is out of range ({vertices} vertices)")]
    SampleOutOfRange {
        /// The vertex named.
        vertex: u32,
        /// The vertex count of the mesh or model.
        vertices: usize,
    },
    /// The basis array has the wrong length.
    #[error(
        "the basis has {found} values, expected {expected} ({components} components × 3 × {samples} samples)"
    )]
    BasisLength {
        /// Values stored.
        found: usize,
        /// Values expected.
        expected: usize,
        /// The component count of the model.
        components: usize,
        /// The sample count.
        samples: usize,
    },
    /// The basis holds NaN or infinite values.
    #[error("basis value {0} is not finite")]
    NonFiniteBasis(usize),
    /// A sampled model lacks its upsampling map, or the map is broken.
    #[error("upsampling map: {0}")]
    Upsampling(#[from] UpsamplingMapError),
    /// The upsampling map's build figures are not finite non-negative errors, or its names hold
    /// control characters (they are printed by `pcabody info`).
    #[error("the upsampling map's build figures are damaged: {0}")]
    BadUpsamplingInfo(&'static str),
    /// A sampled model without an upsampling map.
    #[error("the model has {samples} samples of {vertices} vertices but no upsampling map")]
    MissingUpsampling {
        /// The sample count.
        samples: usize,
        /// The vertex count of the mesh or model.
        vertices: usize,
    },
    /// More coefficients than the model has components.
    #[error("{found} coefficients given, but the model has {components} components")]
    TooManyCoefficients {
        /// Coefficients given.
        found: usize,
        /// The component count of the model.
        components: usize,
    },
    /// A coefficient is beyond ±[`MAX_COEFFICIENT`] standard deviations.
    #[error("coefficient {index} is {value}, beyond the ±{MAX_COEFFICIENT} σ a model evaluates")]
    CoefficientOutOfRange {
        /// The coefficient.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// Some body within ±[`MAX_COEFFICIENT`] σ would leave ±[`MAX_EXTENT`] model units (huge
    /// standard deviations, basis values, map weights or mean coordinates).
    #[error(
        "bodies of this model reach {bound:e} model units within ±{MAX_COEFFICIENT} σ, beyond the ±{MAX_EXTENT:e} a model may reach"
    )]
    Unbounded {
        /// The largest coordinate a body within range could have (an upper bound).
        bound: f64,
    },
    /// A NaN or negative clip for random coefficients.
    #[error(transparent)]
    Clip(#[from] InvalidClip),
    /// More random bodies asked for than can be held in memory.
    #[error("{0} bodies cannot be held in memory; draw them one at a time with `samples`")]
    TooManyBodies(usize),
    /// A coefficient is NaN or infinite.
    #[error("coefficient {index} is {value}, not a finite number")]
    NonFiniteCoefficient {
        /// The coefficient.
        index: usize,
        /// The value given.
        value: f32,
    },
    /// A mesh or buffer has a different vertex count than the model.
    #[error("{found} vertices given, but the model has {expected}")]
    VertexCount {
        /// Vertices given.
        found: usize,
        /// Vertices (or samples) of the model.
        expected: usize,
    },
    /// A value given to an operation is NaN or infinite.
    #[error("{0} is not finite")]
    NonFiniteInput(&'static str),
    /// The stored feature regression does not fit the model.
    #[error("feature regression: {0}")]
    Regression(#[from] RegressionError),
    /// The stored rig does not fit the model.
    #[error("rig: {0}")]
    Rig(#[from] RigError),
    /// The stored helper points do not fit the model.
    #[error("helper points: {0}")]
    Helpers(#[from] HelperError),
    /// The stored landmarks or density do not fit the model.
    #[error("semantic landmarks: {0}")]
    Landmarks(#[source] MeasureError),
    /// Measuring a body failed.
    #[error(transparent)]
    Measure(#[from] MeasureError),
    /// The least-squares system of a projection could not be solved (a degenerate basis).
    #[error("the projection's normal equations are singular: {0}")]
    SingularProjection(&'static str),
}

/// The result of [`BodyModel::project`]: the closest body of the model to a mesh.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Projection {
    /// Coefficients in standard deviations, `[m]`.
    pub coefficients: Vec<f32>,
    /// Mean distance between mesh vertices and the reconstruction (model units).
    pub mean_error: f32,
    /// Largest vertex distance (model units).
    pub max_error: f32,
    /// Root mean square vertex distance (model units).
    pub rms_error: f32,
}

/// Reusable buffers for [`BodyModel::evaluate`] on a sampled model; empty until first used.
#[derive(Clone, Debug, Default)]
pub struct BodyModelScratch {
    /// Sample displacements, `[s]`.
    displacements: Vec<[f32; 3]>,
    /// The same padded to four lanes for [`UpsamplingMap::apply_padded`], `[s]`.
    padded: Vec<[f32; 4]>,
    /// Two bodies' padded displacements side by side, `[s]`.
    pair: Vec<LanePair>,
}

impl BodyModel {
    /// Validates `parts` and makes a model.
    pub fn from_parts(parts: BodyModelParts) -> Result<Self, BodyModelError> {
        let n = parts.mean.len();
        if n == 0 {
            return Err(BodyModelError::NoVertices);
        }
        if let Some(v) = first_non_finite(&parts.mean) {
            return Err(BodyModelError::NonFiniteMean(v));
        }
        parts.topology.validate(n)?;
        if let Some((index, &value)) = parts
            .std_devs
            .iter()
            .enumerate()
            .find(|&(_, s)| !(s.is_finite() && *s > 0.0))
        {
            return Err(BodyModelError::BadStdDev { index, value });
        }
        if parts.explained_variance.len() != parts.std_devs.len() {
            return Err(BodyModelError::ComponentCount {
                std_devs: parts.std_devs.len(),
                explained: parts.explained_variance.len(),
            });
        }
        let s = parts.samples.len();
        if s == 0 || s > n {
            return Err(BodyModelError::SampleCount {
                samples: s,
                vertices: n,
            });
        }
        let mut seen = vec![false; n];
        for &v in &parts.samples {
            match seen.get_mut(v as usize) {
                Some(flag) if !*flag => *flag = true,
                Some(_) => return Err(BodyModelError::RepeatedSample(v)),
                None => {
                    return Err(BodyModelError::SampleOutOfRange {
                        vertex: v,
                        vertices: n,
                    });
                }
            }
        }
        let m = parts.std_devs.len();
        let expected = m * 3 * s;
        if parts.basis.len() != expected {
            return Err(BodyModelError::BasisLength {
                found: parts.basis.len(),
                expected,
                components: m,
                samples: s,
            });
        }
        if let Some(i) = parts.basis.iter().position(|b| !b.is_finite()) {
            return Err(BodyModelError::NonFiniteBasis(i));
        }
        let identity = s == n
            && parts
                .samples
                .iter()
                .enumerate()
                .all(|(i, &v)| i == v as usize);
        match &parts.upsampling {
            Some((map, info)) => {
                map.validate(n, s)?;
                let error = |e: f32| e.is_finite() && e >= 0.0;
                if !(error(info.training_mean_error) && error(info.training_max_error)) {
                    return Err(BodyModelError::BadUpsamplingInfo(
                        "a training error is negative, NaN or infinite",
                    ));
                }
                if [&info.scheme, &info.sampling]
                    .iter()
                    .any(|name| name.chars().any(char::is_control))
                {
                    return Err(BodyModelError::BadUpsamplingInfo(
                        "a name holds a control character",
                    ));
                }
            }
            None if !identity => {
                return Err(BodyModelError::MissingUpsampling {
                    samples: s,
                    vertices: n,
                });
            }
            None => {}
        }
        let bound = reach_bound(&parts);
        if bound.is_nan() || bound > MAX_EXTENT {
            return Err(BodyModelError::Unbounded { bound });
        }
        let measurer = match &parts.semantics {
            Some(semantics) => {
                semantics.regression.validate(m)?;
                let measurer =
                    Measurer::new(&parts.topology, n, semantics.landmarks, semantics.density)
                        .map_err(BodyModelError::Landmarks)?;
                Some(measurer)
            }
            None => None,
        };
        if let Some(rig) = &parts.rig {
            rig.validate(n, m)?;
            rig.check_reach(&parts.mean, m)?;
        }
        if let Some(helpers) = &parts.helpers {
            let bones = parts.rig.as_ref().map(|rig| rig.bones.len());
            helpers.validate(&parts.mean, m, bones)?;
        }
        Ok(Self { parts, measurer })
    }

    /// The same model with `semantics` (validated), replacing any it had.
    pub fn with_semantics(self, semantics: Option<Semantics>) -> Result<Self, BodyModelError> {
        Self::from_parts(BodyModelParts {
            semantics,
            ..self.parts
        })
    }

    /// The same model with `rig` (validated), replacing any it had. Without a rig, the helper
    /// points lose their skin weights too (they are weights for the rig's bones).
    pub fn with_rig(self, rig: Option<Rig>) -> Result<Self, BodyModelError> {
        let mut parts = self.parts;
        if rig.is_none()
            && let Some(helpers) = &mut parts.helpers
        {
            helpers.skin = None;
        }
        Self::from_parts(BodyModelParts { rig, ..parts })
    }

    /// The same model with `helpers` (validated), replacing any it had.
    pub fn with_helpers(self, helpers: Option<HelperPoints>) -> Result<Self, BodyModelError> {
        Self::from_parts(BodyModelParts {
            helpers,
            ..self.parts
        })
    }

    /// The helper points, when the model has them.
    #[must_use]
    pub fn helpers(&self) -> Option<&HelperPoints> {
        self.parts.helpers.as_ref()
    }

    /// Vertices of the base mesh that proxies (`.mhclo`) index: the model's `n` vertices, then
    /// its `h` helper points (`n` without helpers).
    #[must_use]
    pub fn base_vertex_count(&self) -> usize {
        self.vertex_count() + self.helpers().map_or(0, HelperPoints::len)
    }

    /// The helper points of the body with `coefficients` (`[≤ m]`, missing ones 0), written to
    /// `out` `[h]` (nothing for a model without helpers, whose `out` must be empty).
    /// Allocation-free.
    pub fn evaluate_helpers(
        &self,
        coefficients: &[f32],
        out: &mut [[f32; 3]],
    ) -> Result<(), BodyModelError> {
        self.check_coefficients(coefficients)?;
        let h = self.helpers().map_or(0, HelperPoints::len);
        if out.len() != h {
            return Err(BodyModelError::VertexCount {
                found: out.len(),
                expected: h,
            });
        }
        if let Some(helpers) = self.helpers() {
            helpers.points.evaluate_into(coefficients, out);
        }
        Ok(())
    }

    /// The whole base mesh of the body with `coefficients`: its vertices followed by its helper
    /// points, `[n + h]` (what a proxy's indices refer to).
    pub fn evaluate_base(&self, coefficients: &[f32]) -> Result<Vec<[f32; 3]>, BodyModelError> {
        let n = self.vertex_count();
        let mut base = self.evaluate_to_vec(coefficients)?;
        base.resize(self.base_vertex_count(), [0.0; 3]);
        self.evaluate_helpers(coefficients, &mut base[n..])?;
        Ok(base)
    }

    /// Bones, skin weights and joint regressor, when the model has them.
    #[must_use]
    pub fn rig(&self) -> Option<&Rig> {
        self.parts.rig.as_ref()
    }

    /// Landmarks, density and feature regression, when the model has them.
    #[must_use]
    pub fn semantics(&self) -> Option<&Semantics> {
        self.parts.semantics.as_ref()
    }

    /// The model's measurer: its stored landmarks, or (for a model without semantics) landmarks
    /// detected on the mean with the default density.
    pub fn measurer(&self) -> Result<Cow<'_, Measurer>, MeasureError> {
        if let Some(measurer) = &self.measurer {
            return Ok(Cow::Borrowed(measurer));
        }
        let landmarks = Landmarks::detect(&self.parts.mean, &self.parts.topology)?;
        Measurer::new(
            &self.parts.topology,
            self.vertex_count(),
            landmarks,
            DEFAULT_DENSITY,
        )
        .map(Cow::Owned)
    }

    /// The model's data.
    #[must_use]
    pub fn parts(&self) -> &BodyModelParts {
        &self.parts
    }

    /// Consumes the model, returning its data.
    #[must_use]
    pub fn into_parts(self) -> BodyModelParts {
        self.parts
    }

    /// Number of vertices, n.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.parts.mean.len()
    }

    /// Number of principal components, m.
    #[must_use]
    pub fn component_count(&self) -> usize {
        self.parts.std_devs.len()
    }

    /// Number of sample vertices, s (n for an unsampled model).
    #[must_use]
    pub fn sample_count(&self) -> usize {
        self.parts.samples.len()
    }

    /// The mean body, `[n]`.
    #[must_use]
    pub fn mean(&self) -> &[[f32; 3]] {
        &self.parts.mean
    }

    /// Faces and UVs.
    #[must_use]
    pub fn topology(&self) -> &MeshTopology {
        &self.parts.topology
    }

    /// Standard deviation of each component, `[m]` (model units).
    #[must_use]
    pub fn std_devs(&self) -> &[f32] {
        &self.parts.std_devs
    }

    /// Share of the total training variance explained by each component, `[m]`.
    #[must_use]
    pub fn explained_variance(&self) -> &[f32] {
        &self.parts.explained_variance
    }

    /// Cumulative explained variance, `[m]`.
    #[must_use]
    pub fn cumulative_variance(&self) -> Vec<f32> {
        let mut sum = 0.0f64;
        self.parts
            .explained_variance
            .iter()
            .map(|&v| {
                sum += f64::from(v);
                sum as f32
            })
            .collect()
    }

    /// Number of training bodies (k).
    #[must_use]
    pub fn training_bodies(&self) -> u32 {
        self.parts.training_bodies
    }

    /// The sample → vertex map and its build figures, `None` for an unsampled model.
    #[must_use]
    pub fn upsampling(&self) -> Option<(&UpsamplingMap, &UpsamplingInfo)> {
        self.parts.upsampling.as_ref().map(|(m, i)| (m, i))
    }

    /// Component `i` over the samples, `[3s]` (`x y z` per sample); see [`BodyModelParts::basis`].
    ///
    /// # Panics
    /// If `i` is not below [`Self::component_count`].
    #[must_use]
    pub fn component(&self, i: usize) -> &[f32] {
        let len = 3 * self.sample_count();
        &self.parts.basis[i * len..(i + 1) * len]
    }

    /// Checks a coefficient vector: at most m values, all finite and within
    /// ±[`MAX_COEFFICIENT`].
    pub fn check_coefficients(&self, coefficients: &[f32]) -> Result<(), BodyModelError> {
        check_coefficients(coefficients, self.component_count())
    }

    /// Checks the coefficients and an output buffer of `found` points against `expected`.
    fn check_call(
        &self,
        coefficients: &[f32],
        found: usize,
        expected: usize,
    ) -> Result<(), BodyModelError> {
        self.check_coefficients(coefficients)?;
        if found != expected {
            return Err(BodyModelError::VertexCount { found, expected });
        }
        Ok(())
    }

    /// Sample displacements from the mean, `out = Σ_i c_i σ_i u_i`, `out: [s]`.
    /// Missing coefficients are zero.
    pub fn sample_displacements(
        &self,
        coefficients: &[f32],
        out: &mut [[f32; 3]],
    ) -> Result<(), BodyModelError> {
        self.check_call(coefficients, out.len(), self.sample_count())?;
        out.fill([0.0; 3]);
        accumulate_components(
            out.as_flattened_mut(),
            &self.parts.basis,
            coefficients,
            &self.parts.std_devs,
        );
        Ok(())
    }

    /// Evaluates a body into `out` (`[n]` positions, model units). Coefficients are in standard
    /// deviations; fewer than m means the rest are zero. Allocation-free once `scratch` has been
    /// used once (an unsampled model does not touch it).
    pub fn evaluate(
        &self,
        coefficients: &[f32],
        scratch: &mut BodyModelScratch,
        out: &mut [[f32; 3]],
    ) -> Result<(), BodyModelError> {
        self.check_call(coefficients, out.len(), self.vertex_count())?;
        self.evaluate_unchecked(coefficients, scratch, out);
        Ok(())
    }

    /// [`Self::evaluate`] into 16-byte lanes (`[n]`): the layout
    /// [`NormalSolver::write_at`](crate::geometry::NormalSolver::write_at) reads fastest (it
    /// writes these positions and their normals to a mesh's render vertices).
    /// The same positions as [`Self::evaluate`], bit for bit.
    pub fn evaluate_padded(
        &self,
        coefficients: &[f32],
        scratch: &mut BodyModelScratch,
        out: &mut [glam::Vec3A],
    ) -> Result<(), BodyModelError> {
        self.check_call(coefficients, out.len(), self.vertex_count())?;
        match &self.parts.upsampling {
            None => {
                let d = &mut scratch.displacements;
                d.resize(self.vertex_count(), [0.0; 3]);
                self.evaluate_dense(coefficients, d);
                for (o, p) in out.iter_mut().zip(d.iter()) {
                    *o = glam::Vec3A::from_array(*p);
                }
            }
            Some((map, _)) => {
                self.padded_sample_displacements(coefficients, scratch);
                map.apply_padded_to_lanes(&self.parts.mean, &scratch.padded, out);
            }
        }
        Ok(())
    }

    #[doc(hidden)] // not part of the API (semver-exempt): the paired fast path, for benchmarks and tests
    /// [`Self::evaluate_padded`] for two bodies at once: `out[v]` holds both bodies' positions
    /// of vertex `v` (see [`LanePair`]), each half the bits [`Self::evaluate_padded`] gives that
    /// body alone. The map's rows are read once for both, and each row's arithmetic is one
    /// 256-bit operation under AVX (for
    /// [`NormalSolver::write_pair_at`](crate::geometry::NormalSolver::write_pair_at)).
    ///
    /// # Errors
    /// As [`Self::evaluate_padded`], for the first of the two whose coefficients are rejected
    /// (nothing is written then).
    pub fn evaluate_pair_padded(
        &self,
        coefficients: [&[f32]; 2],
        scratch: &mut BodyModelScratch,
        out: &mut [LanePair],
    ) -> Result<(), BodyModelError> {
        for c in coefficients {
            self.check_call(c, out.len(), self.vertex_count())?;
        }
        match &self.parts.upsampling {
            None => {
                for (b, c) in coefficients.into_iter().enumerate() {
                    let d = &mut scratch.displacements;
                    d.resize(self.vertex_count(), [0.0; 3]);
                    self.evaluate_dense(c, d);
                    for (o, p) in out.iter_mut().zip(d.iter()) {
                        o.half_mut(b)[..3].copy_from_slice(p);
                    }
                }
            }
            Some((map, _)) => {
                scratch.pair.clear();
                scratch.pair.resize(self.sample_count(), LanePair::ZERO);
                for (b, c) in coefficients.into_iter().enumerate() {
                    self.padded_sample_displacements(c, scratch);
                    for (o, p) in scratch.pair.iter_mut().zip(&scratch.padded) {
                        *o.half_mut(b) = *p;
                    }
                }
                map.apply_pair_to_lanes(&self.parts.mean, &scratch.pair, out);
            }
        }
        Ok(())
    }

    /// `scratch.padded` = the sample displacements of `coefficients` in four lanes, `[s]`.
    fn padded_sample_displacements(&self, coefficients: &[f32], scratch: &mut BodyModelScratch) {
        let d = &mut scratch.displacements;
        d.clear();
        d.resize(self.sample_count(), [0.0; 3]);
        accumulate_components(
            d.as_flattened_mut(),
            &self.parts.basis,
            coefficients,
            &self.parts.std_devs,
        );
        scratch.padded.clear();
        scratch
            .padded
            .extend(d.iter().map(|p| [p[0], p[1], p[2], 0.0]));
    }

    /// [`Self::evaluate`] without its checks: `coefficients` at most m finite values, `out`
    /// `[n]`.
    fn evaluate_unchecked(
        &self,
        coefficients: &[f32],
        scratch: &mut BodyModelScratch,
        out: &mut [[f32; 3]],
    ) {
        match &self.parts.upsampling {
            None => self.evaluate_dense(coefficients, out),
            Some((map, _)) => {
                self.padded_sample_displacements(coefficients, scratch);
                map.apply_padded(&self.parts.mean, &scratch.padded, out);
            }
        }
    }

    /// `out = mean + Σ cᵢ σᵢ uᵢ` over a dense (unsampled) basis, `out: [n]`.
    fn evaluate_dense(&self, coefficients: &[f32], out: &mut [[f32; 3]]) {
        out.copy_from_slice(&self.parts.mean);
        accumulate_components(
            out.as_flattened_mut(),
            &self.parts.basis,
            coefficients,
            &self.parts.std_devs,
        );
    }

    /// Evaluates a body into a new vector (allocates; see [`Self::evaluate`]).
    pub fn evaluate_to_vec(&self, coefficients: &[f32]) -> Result<Vec<[f32; 3]>, BodyModelError> {
        let mut out = vec![[0.0; 3]; self.vertex_count()];
        self.evaluate(coefficients, &mut BodyModelScratch::default(), &mut out)?;
        Ok(out)
    }

    /// Component `i` carried to every vertex (through the upsampling map when sampled), `[n]`,
    /// times `scale` (model units; not limited to ±[`MAX_COEFFICIENT`] σ).
    ///
    /// # Panics
    /// If `i` is not below [`Self::component_count`].
    #[must_use]
    pub fn full_component(&self, i: usize, scale: f32) -> Vec<[f32; 3]> {
        let mut coefficients = vec![0.0; i + 1];
        coefficients[i] = scale / self.parts.std_devs[i];
        let mut out = vec![[0.0; 3]; self.vertex_count()];
        self.evaluate_unchecked(&coefficients, &mut BodyModelScratch::default(), &mut out);
        for (o, m) in out.iter_mut().zip(&self.parts.mean) {
            for a in 0..3 {
                o[a] -= m[a];
            }
        }
        out
    }

    /// The same model with its components baked to full resolution (map × sample basis): no
    /// upsampling map, a dense `m × 3n` basis. Evaluates to the same bodies (to f32 rounding)
    /// and uses `n / s` times the basis memory. For a model that is already dense, a clone.
    ///
    /// # Panics
    /// Never for a model made by [`Self::from_parts`]: baking a valid model gives a valid one
    /// (the `expect` states that invariant).
    #[must_use]
    pub fn to_dense(&self) -> BodyModel {
        if self.parts.upsampling.is_none() {
            return self.clone();
        }
        let mut basis = Vec::with_capacity(self.component_count() * 3 * self.vertex_count());
        for i in 0..self.component_count() {
            basis.extend_from_slice(self.full_component(i, 1.0).as_flattened());
        }
        let parts = BodyModelParts {
            samples: (0..self.vertex_count() as u32).collect(),
            basis,
            upsampling: None,
            ..self.parts.clone()
        };
        BodyModel::from_parts(parts).expect("baking a valid model gives a valid model")
    }

    /// Projects a registered mesh (same vertex order) onto the model: the coefficients whose body
    /// is closest to `positions` in the least-squares sense over all its vertices (through the
    /// upsampled basis for a sampled model), and the reconstruction error. To project many
    /// meshes, make one [`Self::projector`] and reuse it.
    pub fn project(&self, positions: &[[f32; 3]]) -> Result<Projection, BodyModelError> {
        self.projector()?.project(positions)
    }

    /// `count` random coefficient vectors from N(0, 1) per component, reproducible for a `seed`;
    /// with `clip = Some(k)` every value is clamped to ±k standard deviations. For many bodies,
    /// [`Self::samples`] gives the same vectors one at a time, in constant memory.
    ///
    /// # Errors
    /// [`BodyModelError::Clip`] for a NaN or negative clip, [`BodyModelError::TooManyBodies`]
    /// when `count` vectors cannot be allocated.
    pub fn sample(
        &self,
        seed: u64,
        count: usize,
        clip: Option<f32>,
    ) -> Result<Vec<Vec<f32>>, BodyModelError> {
        let bodies = self.samples(seed, clip)?;
        let mut out = Vec::new();
        let bytes = count.checked_mul(4 * self.component_count().max(1) + 24);
        if bytes.is_none_or(|b| b > isize::MAX as usize) || out.try_reserve_exact(count).is_err() {
            return Err(BodyModelError::TooManyBodies(count));
        }
        out.extend(bodies.take(count));
        Ok(out)
    }

    /// The random coefficient vectors of [`Self::sample`] for `seed`, as an endless iterator
    /// (take as many as needed; nothing is allocated ahead).
    ///
    /// # Errors
    /// [`BodyModelError::Clip`] for a NaN or negative clip.
    pub fn samples(
        &self,
        seed: u64,
        clip: Option<f32>,
    ) -> Result<impl Iterator<Item = Vec<f32>> + use<'_>, BodyModelError> {
        let limit = check_clip(clip)?;
        let mut rng = NormalRng::new(seed);
        let m = self.component_count();
        Ok(std::iter::repeat_with(move || rng.clamped(m, limit)))
    }

    /// One random coefficient vector drawn from `rng` (see [`Self::sample`]).
    ///
    /// # Errors
    /// [`BodyModelError::Clip`] for a NaN or negative clip.
    pub fn sample_with(
        &self,
        rng: &mut NormalRng,
        clip: Option<f32>,
    ) -> Result<Vec<f32>, BodyModelError> {
        Ok(rng.coefficients(self.component_count(), clip)?)
    }

    /// The source report's interpolation `α c₁ + (1 − α) c₂` (α = 1 gives `a`, α = 0 gives `b`);
    /// the shorter vector is padded with zeros.
    pub fn interpolate(
        &self,
        a: &[f32],
        b: &[f32],
        alpha: f32,
    ) -> Result<Vec<f32>, BodyModelError> {
        self.check_coefficients(a)?;
        self.check_coefficients(b)?;
        if !alpha.is_finite() {
            return Err(BodyModelError::NonFiniteInput("the interpolation factor"));
        }
        Ok(interpolate_coefficients(a, b, alpha))
    }

    /// The source report's slider parameterisation as coefficients.
    ///
    /// The report scales the projections of the mean body `p̄` (absolute positions) onto the
    /// leading directions: `U_scaledProj(p̄) = Σ_{i≤6} α_i <p̄,u_i> u_i + Σ_{i>6} <p̄,u_i> u_i`.
    /// Since the full set of directions spans the space, that equals
    /// `p̄ + Σ_{i≤6} (α_i − 1) <p̄,u_i> u_i` exactly, which is the model body with
    /// `c_i = (α_i − 1) <p̄,u_i> / σ_i` (the thin basis needs no 3n × 3n matrix for it). `alpha`
    /// may have any length up to m (the report used 6); all α = 1 gives the mean. The
    /// projections are over all vertices (the directions carried to full resolution). Note that
    /// they depend on where the model's origin is, as they did in the report.
    pub fn alpha_to_coefficients(&self, alpha: &[f32]) -> Result<Vec<f32>, BodyModelError> {
        self.check_coefficients(alpha)?;
        let mean = self.parts.mean.as_flattened();
        Ok(alpha
            .iter()
            .enumerate()
            .map(|(i, &a)| {
                let direction = self.full_component(i, 1.0);
                let projection: f64 = direction
                    .as_flattened()
                    .iter()
                    .zip(mean)
                    .map(|(&u, &p)| f64::from(u) * f64::from(p))
                    .sum();
                ((f64::from(a) - 1.0) * projection / f64::from(self.parts.std_devs[i])) as f32
            })
            .collect())
    }

    /// Bytes of the k training meshes stored plainly (each with f32 positions, u32 corner and UV
    /// indices and f32 UVs), the figure [`crate::io`]'s file size is compared with.
    #[must_use]
    pub fn training_set_bytes(&self) -> u64 {
        let t = &self.parts.topology;
        let per_mesh = 12 * self.vertex_count()
            + 4 * t.face_arities.len()
            + 4 * t.indices.len()
            + 8 * t.uvs.len()
            + 4 * t.uv_indices.len();
        u64::from(self.parts.training_bodies) * per_mesh as u64
    }
}

/// An upper bound of |coordinate| over all bodies with |cᵢ| ≤ [`MAX_COEFFICIENT`]:
/// `max|mean| + MAX_COEFFICIENT · Σᵢ σᵢ · max|uᵢ| · W`, W the largest row sum of |weights| of the
/// upsampling map (1 without one). Every partial sum of an evaluation stays below it too.
fn reach_bound(parts: &BodyModelParts) -> f64 {
    let len = 3 * parts.samples.len();
    let spread: f64 = parts
        .std_devs
        .iter()
        .zip(parts.basis.chunks_exact(len.max(1)))
        .map(|(s, row)| f64::from(*s) * max_abs(row))
        .sum();
    let weights = parts.upsampling.as_ref().map_or(1.0, |(map, _)| {
        (0..map.vertex_count())
            .map(|v| {
                map.row_weights(v)
                    .iter()
                    .map(|w| f64::from(w.abs()))
                    .sum::<f64>()
            })
            .fold(0.0, f64::max)
    });
    max_abs(parts.mean.as_flattened()) + f64::from(MAX_COEFFICIENT) * spread * weights
}

/// `out += Σ_i (c_i σ_i) basis_i` with `basis` component-major rows of `out.len()` values.
/// Four components per pass over `out`, so the output is read and written m/4 times, not m.
pub(super) fn accumulate_components(
    out: &mut [f32],
    basis: &[f32],
    coefficients: &[f32],
    std_devs: &[f32],
) {
    vex(
        #[inline(always)]
        || {
            let len = out.len();
            let weights = coefficients.iter().zip(std_devs).map(|(c, s)| c * s);
            let rows = basis.chunks_exact(len);
            let mut pending: [(f32, &[f32]); 4] = [(0.0, &[]); 4];
            let mut count = 0;
            for (w, row) in weights.zip(rows) {
                if w == 0.0 {
                    continue;
                }
                pending[count] = (w, row);
                count += 1;
                if count == 4 {
                    let [(w0, r0), (w1, r1), (w2, r2), (w3, r3)] = pending;
                    for ((((o, a), b), c), d) in out.iter_mut().zip(r0).zip(r1).zip(r2).zip(r3) {
                        *o += w0 * a + w1 * b + w2 * c + w3 * d;
                    }
                    count = 0;
                }
            }
            for &(w, row) in &pending[..count] {
                for (o, a) in out.iter_mut().zip(row) {
                    *o += w * a;
                }
            }
        },
    );
}

/// Checks a coefficient vector for a model of `components` components: at most that many
/// values, all finite and within ±[`MAX_COEFFICIENT`].
pub(super) fn check_coefficients(
    coefficients: &[f32],
    components: usize,
) -> Result<(), BodyModelError> {
    if coefficients.len() > components {
        return Err(BodyModelError::TooManyCoefficients {
            found: coefficients.len(),
            components,
        });
    }
    if let Some((index, &value)) = coefficients
        .iter()
        .enumerate()
        .find(|(_, c)| !c.is_finite())
    {
        return Err(BodyModelError::NonFiniteCoefficient { index, value });
    }
    if let Some((index, &value)) = coefficients
        .iter()
        .enumerate()
        .find(|(_, c)| c.abs() > MAX_COEFFICIENT)
    {
        return Err(BodyModelError::CoefficientOutOfRange { index, value });
    }
    Ok(())
}

/// The source report's interpolation `α a + (1 − α) b` of two coefficient vectors, unchecked;
/// the shorter one is padded with zeros. [`BodyModel::interpolate`] validates its inputs first.
#[must_use]
pub fn interpolate_coefficients(a: &[f32], b: &[f32], alpha: f32) -> Vec<f32> {
    let at = |v: &[f32], i: usize| v.get(i).copied().unwrap_or(0.0);
    (0..a.len().max(b.len()))
        .map(|i| alpha * at(a, i) + (1.0 - alpha) * at(b, i))
        .collect()
}

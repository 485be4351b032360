//! Building a [`BodyModel`] from a registered set: mean, PCA, sampling, upsampling map.

use crate::core::setters;
use nalgebra::DMatrix;
use thiserror::Error;

use std::path::PathBuf;

use crate::core::{MeshTopology, parallel_map};

use super::body_model::{BodyModel, BodyModelError, BodyModelParts, UpsamplingInfo};
use super::pca::thin_pca;
use super::sampling::{SamplingMethod, farthest_point_samples};
use super::upsample::{MapInput, UpsamplingMap, WeightScheme, build_map, training_error};

/// A set of registered meshes: same vertex count, vertex order and faces.
#[derive(Clone, Debug)]
pub struct RegisteredSet {
    /// The files, in the (sorted) order they were read.
    pub paths: Vec<PathBuf>,
    /// The shared faces and UVs (those of the first file).
    pub topology: MeshTopology,
    /// Positions of every body, `[bodies][vertices]`.
    pub bodies: Vec<Vec<[f32; 3]>>,
}

/// How many principal components to keep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ComponentSelection {
    /// The first N (fewer if the data has fewer, at most k − 1).
    Count(usize),
    /// As many as explain at least this fraction (0 < F ≤ 1) of the variance.
    Variance(f64),
}

/// Options of [`build_model`].
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct BuildOptions {
    /// Components to keep.
    pub components: ComponentSelection,
    /// Sample vertices to run the PCA on; `None` means all vertices (no upsampling map).
    pub samples: Option<usize>,
    /// How samples are chosen.
    pub sampling: SamplingMethod,
    /// Neighbours per vertex in the upsampling map (K).
    pub neighbours: usize,
    /// Weights of the upsampling map.
    pub weights: WeightScheme,
}

setters!(BuildOptions {
    components: ComponentSelection,
    samples: Option<usize>,
    sampling: SamplingMethod,
    neighbours: usize,
    weights: WeightScheme,
});

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            components: ComponentSelection::Count(20),
            samples: None,
            sampling: SamplingMethod::default(),
            neighbours: 6,
            weights: WeightScheme::default(),
        }
    }
}

/// A stage of [`build_model`], reported to its progress callback.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuildStage {
    /// Choosing sample vertices; `round` of `rounds` refinement rounds.
    Sampling {
        /// The current refinement round (0 for the initial farthest point sampling).
        round: usize,
        /// Refinement rounds in all.
        rounds: usize,
    },
    /// Solving the PCA.
    Pca,
    /// Building and measuring the upsampling map.
    Upsampling,
}

/// Why a model could not be built.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BuildError {
    /// PCA needs at least two bodies.
    #[error("{found} mesh(es) given, at least 2 are needed to build a shape space")]
    TooFewMeshes {
        /// Meshes given.
        found: usize,
    },
    /// An option is out of range.
    #[error("{option} = {value} is out of range, expected {expected}")]
    InvalidOption {
        /// Which option of [`BuildOptions`].
        option: BuildOption,
        /// The value given.
        value: f64,
        /// The accepted range, in words.
        expected: String,
    },
    /// The bodies are all identical: there is no variation to model.
    #[error("the meshes are all identical, there is no shape variation to model")]
    NoVariation,
    /// The result did not validate (a bug if it happens).
    #[error(transparent)]
    Model(#[from] BodyModelError),
}

/// An option of [`BuildOptions`], as named in a [`BuildError::InvalidOption`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BuildOption {
    /// [`ComponentSelection::Count`].
    Components,
    /// [`ComponentSelection::Variance`].
    Variance,
    /// [`BuildOptions::samples`].
    Samples,
    /// [`BuildOptions::neighbours`].
    Neighbours,
}

impl BuildOption {
    /// The option's name in words (`components`, `variance`, `samples`, `neighbours`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Components => "components",
            Self::Variance => "variance",
            Self::Samples => "samples",
            Self::Neighbours => "neighbours",
        }
    }
}

impl std::fmt::Display for BuildOption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Share of the sample budget chosen by farthest point sampling before error-driven refinement.
const REFINE_FPS_SHARE: f64 = 0.6;
/// Refinement rounds.
const REFINE_ROUNDS: usize = 4;

/// Builds a model from a registered set. `progress` is told about each stage.
pub fn build_model(
    set: &RegisteredSet,
    options: &BuildOptions,
    progress: &mut dyn FnMut(BuildStage),
) -> Result<BodyModel, BuildError> {
    let k = set.bodies.len();
    if k < 2 {
        return Err(BuildError::TooFewMeshes { found: k });
    }
    let n = set.bodies[0].len();
    match options.components {
        ComponentSelection::Count(0) => {
            return Err(BuildError::InvalidOption {
                option: BuildOption::Components,
                value: 0.0,
                expected: "at least 1".into(),
            });
        }
        ComponentSelection::Variance(f) if !(f > 0.0 && f <= 1.0) => {
            return Err(BuildError::InvalidOption {
                option: BuildOption::Variance,
                value: f,
                expected: "a fraction in (0, 1]".into(),
            });
        }
        _ => {}
    }
    if options.neighbours == 0 || options.neighbours > 64 {
        return Err(BuildError::InvalidOption {
            option: BuildOption::Neighbours,
            value: options.neighbours as f64,
            expected: "1..=64".into(),
        });
    }
    let mean = mean_body(&set.bodies);
    let mean32: Vec<[f32; 3]> = mean.iter().map(|p| p.map(|c| c as f32)).collect();
    let sample_count = match options.samples {
        Some(s) if s == 0 || s > n => {
            return Err(BuildError::InvalidOption {
                option: BuildOption::Samples,
                value: s as f64,
                expected: format!("1..={n} (the vertex count)"),
            });
        }
        Some(s) if s < n => Some(s),
        _ => None,
    };
    let (samples, upsampling) = match sample_count {
        None => ((0..n as u32).collect::<Vec<_>>(), None),
        Some(s) => {
            let samples = choose_samples(set, &mean32, s, options, progress);
            progress(BuildStage::Upsampling);
            let input = MapInput {
                mean: &mean32,
                topology: &set.topology,
                samples: &samples,
                bodies: &set.bodies,
            };
            let map = build_map(&input, options.weights, options.neighbours);
            let error = training_error(&map, &mean32, &samples, &set.bodies);
            let info = UpsamplingInfo {
                scheme: options.weights.to_string(),
                sampling: options.sampling.to_string(),
                training_mean_error: error.mean,
                training_max_error: error.max,
            };
            (samples, Some((map, info)))
        }
    };
    progress(BuildStage::Pca);
    let s = samples.len();
    let mut centred = DMatrix::<f64>::zeros(3 * s, k);
    for (b, body) in set.bodies.iter().enumerate() {
        let mut column = centred.column_mut(b);
        for (j, &v) in samples.iter().enumerate() {
            for a in 0..3 {
                column[3 * j + a] = f64::from(body[v as usize][a]) - mean[v as usize][a];
            }
        }
    }
    // The PCA's inner product is that of the full surface: for a sampled model, the Gram matrix
    // of the *upsampled* sample displacements. The data are the sample displacements alone, but
    // the upsampled directions come out orthonormal over all vertices and match the
    // full-resolution PCA wherever the map reproduces the training bodies.
    let gram = match &upsampling {
        None => gram_matrix(&centred),
        Some((map, _)) => gram_matrix(&upsample_columns(map, &centred, n)),
    };
    let selection = options.components;
    let pca = thin_pca(gram, |fractions| match selection {
        ComponentSelection::Count(c) => c,
        ComponentSelection::Variance(f) => {
            let mut cumulative = 0.0;
            fractions
                .iter()
                .position(|x| {
                    cumulative += x;
                    cumulative >= f - 1e-12
                })
                .map_or(fractions.len(), |i| i + 1)
        }
    });
    if pca.variances.is_empty() {
        return Err(BuildError::NoVariation);
    }
    let m = pca.variances.len();
    let fractions: Vec<f64> = pca
        .variances
        .iter()
        .map(|v| v / pca.total_variance)
        .collect();
    let directions = &centred * &pca.combinations;
    drop(centred);
    let mut basis = Vec::with_capacity(m * 3 * s);
    for i in 0..m {
        basis.extend(directions.column(i).iter().map(|&x| x as f32));
    }
    let parts = BodyModelParts {
        mean: mean32,
        topology: set.topology.clone(),
        std_devs: pca.variances[..m].iter().map(|v| v.sqrt() as f32).collect(),
        explained_variance: fractions[..m].iter().map(|&f| f as f32).collect(),
        training_bodies: k as u32,
        samples,
        basis,
        upsampling,
        semantics: None,
        rig: None,
        helpers: None,
    };
    Ok(BodyModel::from_parts(parts)?)
}

/// `xᵀ x` (`k × k`) of a tall `d × k` matrix: each entry of the upper triangle once, as the same
/// column dot product nalgebra's `tr_mul` takes (so the result is the same to the bit), spread
/// over the cores. For the 120 training bodies at 40140 coordinates: 0.55 s for `tr_mul`, about
/// 0.14 s here on two cores.
fn gram_matrix(x: &DMatrix<f64>) -> DMatrix<f64> {
    let k = x.ncols();
    let pairs: Vec<(usize, usize)> = (0..k).flat_map(|i| (i..k).map(move |j| (i, j))).collect();
    let dots = parallel_map(&pairs, |_, &(i, j)| x.column(i).dotc(&x.column(j)));
    let mut gram = DMatrix::<f64>::zeros(k, k);
    for (&(i, j), &dot) in pairs.iter().zip(&dots) {
        gram[(i, j)] = dot;
        gram[(j, i)] = dot;
    }
    gram
}

/// Each column of `samples` (`3s × k`) carried to all `n` vertices by `map`, `3n × k`.
fn upsample_columns(map: &UpsamplingMap, samples: &DMatrix<f64>, n: usize) -> DMatrix<f64> {
    let mut out = DMatrix::<f64>::zeros(3 * n, samples.ncols());
    for (column, mut target) in samples.column_iter().zip(out.column_iter_mut()) {
        for v in 0..n {
            for (&slot, &w) in map.row_indices(v).iter().zip(map.row_weights(v)) {
                for a in 0..3 {
                    target[3 * v + a] += f64::from(w) * column[3 * slot as usize + a];
                }
            }
        }
    }
    out
}

/// The mean of the bodies, `[n]`, accumulated in f64.
fn mean_body(bodies: &[Vec<[f32; 3]>]) -> Vec<[f64; 3]> {
    let mut mean = vec![[0f64; 3]; bodies[0].len()];
    for body in bodies {
        for (m, p) in mean.iter_mut().zip(body) {
            for a in 0..3 {
                m[a] += f64::from(p[a]);
            }
        }
    }
    let k = bodies.len() as f64;
    for m in &mut mean {
        for c in m.iter_mut() {
            *c /= k;
        }
    }
    mean
}

/// Chooses `count` samples by `options.sampling`.
fn choose_samples(
    set: &RegisteredSet,
    mean32: &[[f32; 3]],
    count: usize,
    options: &BuildOptions,
    progress: &mut dyn FnMut(BuildStage),
) -> Vec<u32> {
    match options.sampling {
        SamplingMethod::Fps => {
            progress(BuildStage::Sampling {
                round: 0,
                rounds: 0,
            });
            farthest_point_samples(mean32, count, &[])
        }
        SamplingMethod::Refine => {
            let mut samples = farthest_point_samples(
                mean32,
                ((count as f64) * REFINE_FPS_SHARE).ceil() as usize,
                &[],
            );
            for round in 0..REFINE_ROUNDS {
                progress(BuildStage::Sampling {
                    round: round + 1,
                    rounds: REFINE_ROUNDS,
                });
                let missing = count - samples.len();
                if missing == 0 {
                    break;
                }
                let add = missing.div_ceil(REFINE_ROUNDS - round);
                let input = MapInput {
                    mean: mean32,
                    topology: &set.topology,
                    samples: &samples,
                    bodies: &set.bodies,
                };
                let map = build_map(&input, options.weights, options.neighbours);
                let error = training_error(&map, mean32, &samples, &set.bodies);
                let new = worst_vertices(&map, &samples, &error.per_vertex_max, add);
                samples.extend(new);
            }
            // A round may find fewer separated bad vertices than its share: fill the rest evenly.
            farthest_point_samples(mean32, count, &samples)
        }
    }
}

/// Up to `count` vertices of largest error, skipping any that the map already draws from a vertex
/// chosen in this round (so one bad region does not take the whole round).
fn worst_vertices(map: &UpsamplingMap, samples: &[u32], error: &[f32], count: usize) -> Vec<u32> {
    let mut is_sample = vec![false; error.len()];
    for &s in samples {
        is_sample[s as usize] = true;
    }
    let mut order: Vec<usize> = (0..error.len()).filter(|&v| !is_sample[v]).collect();
    order.sort_by(|&a, &b| error[b].total_cmp(&error[a]));
    let mut blocked = std::collections::HashSet::new();
    let mut chosen = Vec::with_capacity(count);
    for v in order {
        if chosen.len() == count {
            break;
        }
        let row = map.row_indices(v);
        if row.iter().any(|slot| blocked.contains(slot)) {
            continue;
        }
        blocked.extend(row.iter().copied());
        chosen.push(v as u32);
    }
    chosen
}

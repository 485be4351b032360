//! Template fitting to range scans (Allen, Curless & Popović 2003): a scan (any triangle mesh,
//! its own topology, holes, noise, any placement) and its markers become a mesh in the model's
//! topology.
//!
//! 1. **Alignment**: the similarity that best maps the model's mean marker vertices onto the
//!    scan's markers (Umeyama); its rotation and translation place the model (the coefficients
//!    carry the size).
//! 2. **Model fit** (Allen's fitting from sparse markers, and the prior that fills holes): the
//!    coefficients and the rigid pose, alternately, from markers plus point-to-plane closest
//!    points, with robust (Cauchy) weights and a Gaussian prior on the coefficients.
//! 3. **Non-rigid refinement**: one affine transform per template vertex, data + smoothness +
//!    marker terms ([`refine`](crate::fit)), with a smoothness weight that starts stiff and relaxes
//!    (Amberg et al.'s optimal-step non-rigid ICP) and a marker weight that fades with it; each
//!    step's sparse normal equations are solved by faer's sparse Cholesky.
//!
//! Correspondences are rejected where the scan is farther than [`FitOptions::max_distance`] or
//! its normal disagrees by more than [`FitOptions::max_normal_angle`]: holes then follow the
//! smoothness term and the prior instead of being pulled across gaps.

use crate::core::setters;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::Deserialize;
use thiserror::Error;

use crate::core::first_non_finite;
use crate::geometry::{NormalScratch, NormalSolver, Surface};
use crate::io::ObjMesh;
use crate::model::{BodyModel, BodyModelError, BodyModelScratch};

use super::refine::{AffineSystem, IDENTITY, SolveError};

/// A marker: template vertex `vertex` sits at `position` on the scan.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// The marker's name.
    pub name: String,
    /// The template vertex the marker names.
    pub vertex: u32,
    /// Scan units and frame.
    pub position: [f32; 3],
}

#[derive(Deserialize)]
struct MarkerFile {
    markers: Vec<MarkerEntry>,
}

#[derive(Deserialize)]
struct MarkerEntry {
    #[serde(default)]
    name: String,
    vertex: u32,
    position: [f32; 3],
}

/// Reads a marker file: JSON `{"markers": [{"name", "vertex", "position": [x, y, z]}, …]}`
/// (the format of the shared scans; other keys are ignored).
pub fn read_markers(path: &Path) -> Result<Vec<Marker>, FitError> {
    let text = std::fs::read_to_string(path).map_err(|source| FitError::MarkerFile {
        path: path.into(),
        source,
    })?;
    let file: MarkerFile = serde_json::from_str(&text).map_err(|source| FitError::MarkerJson {
        path: path.into(),
        source,
    })?;
    Ok(file
        .markers
        .into_iter()
        .map(|m| Marker {
            name: m.name,
            vertex: m.vertex,
            position: m.position,
        })
        .collect())
}

/// Why a scan could not be fitted.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FitError {
    /// The scan has no vertices or no faces.
    #[error("the scan is empty ({vertices} vertices, {faces} faces)")]
    EmptyScan {
        /// Scan vertices.
        vertices: usize,
        /// Scan faces.
        faces: usize,
    },
    /// A scan coordinate is NaN or infinite.
    #[error("scan vertex {0} has a non-finite coordinate")]
    NonFiniteScan(usize),
    /// A marker names a template vertex the model does not have.
    #[error(
        "marker {name:?} names template vertex {vertex}, but the model has {vertices} vertices"
    )]
    MarkerVertex {
        /// The marker's name.
        name: String,
        /// The template vertex the marker names.
        vertex: u32,
        /// The vertex count of the mesh or model.
        vertices: usize,
    },
    /// A marker position is NaN or infinite.
    #[error("marker {0:?} has a non-finite position")]
    NonFiniteMarker(String),
    /// Alignment needs three markers.
    #[error("{0} markers: the alignment needs at least 3")]
    TooFewMarkers(usize),
    /// The markers (or the model vertices they name) all lie on one line or at one point, so no
    /// rotation follows from them.
    #[error(
        "the {0} markers lie on one line or at one point (or the vertices they name do): the alignment needs 3 that span a plane"
    )]
    MarkersOnALine(usize),
    /// The marker file could not be read.
    #[error("{}: {source}", path.display())]
    MarkerFile {
        /// The marker file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The marker file is not the expected JSON.
    #[error("{}: not a marker file: {source}", path.display())]
    MarkerJson {
        /// The marker file.
        path: PathBuf,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// The markers spread over a much larger or smaller region than the model's marker
    /// vertices: the scan (or its markers) is in other units, e.g. millimetres for a model in
    /// metres.
    #[error(
        "the scan's markers spread {ratio:.3} times as wide as the model's: the scan or its markers are in other units than the model (allowed: 0.5 to 2)"
    )]
    ScaleMismatch {
        /// Marker spread of the scan over that of the model (RMS distance to the centroid).
        ratio: f64,
    },
    /// The markers are not on the scan (markers of another scan, or not moved with it).
    #[error(
        "the markers lie off the scan: their median distance to its surface is {median_distance:.3} model units, more than {limit:.3}"
    )]
    MarkersOffScan {
        /// Median distance of the markers to the scan surface, model units.
        median_distance: f32,
        /// The largest accepted median (a tenth of the markers' spread).
        limit: f32,
    },
    /// The scan covers too little of a body to fit one.
    #[error(
        "the scan is too small to fit a body: {vertices} vertices spanning {coverage:.2} of the body's size (at least {MIN_SCAN_VERTICES} vertices and a quarter of its size)"
    )]
    ScanTooSmall {
        /// Scan vertices.
        vertices: usize,
        /// Bounding-box diagonal of the scan over that of the model's mean at the markers' scale.
        coverage: f64,
    },
    /// The fit ended far from the scan: the result would be nonsense.
    #[error(
        "the fit failed: its mean distance to the scan is {mean_distance:.4} model units, more than {limit:.4}"
    )]
    Failed {
        /// Mean distance from the scan to the fitted surface, model units.
        mean_distance: f32,
        /// The largest accepted ([`FitOptions::model_max_distance`]).
        limit: f32,
    },
    /// The model rejected an evaluation.
    #[error(transparent)]
    Model(#[from] BodyModelError),
    /// The refinement's linear system failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// Fewest scan vertices a fit accepts.
pub const MIN_SCAN_VERTICES: usize = 100;

/// RMS distance of points to their centroid.
fn spread(points: impl Iterator<Item = Vector3<f64>> + Clone) -> f64 {
    let count = points.clone().count().max(1) as f64;
    let centroid = points.clone().sum::<Vector3<f64>>() / count;
    (points.map(|p| (p - centroid).norm_squared()).sum::<f64>() / count).sqrt()
}

/// Bounding-box diagonal of points.
fn diagonal(points: &[[f32; 3]]) -> f64 {
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    for p in points {
        let p = v64(p);
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    }
    (hi - lo).norm()
}

/// The checks that tell a scan the model cannot fit from a hard one: units (marker spread),
/// coverage, markers on the scan.
fn check_scan(
    model: &BodyModel,
    scan: &ObjMesh,
    surface: &Surface,
    markers: &[Marker],
) -> Result<(), FitError> {
    let model_spread = spread(
        markers
            .iter()
            .map(|m| v64(&model.mean()[m.vertex as usize])),
    );
    let scan_spread = spread(markers.iter().map(|m| v64(&m.position)));
    // markers at one point have no spread to compare (and no plane to align by)
    if markers.len() >= 3 && !(scan_spread > 0.0 && model_spread > 0.0) {
        return Err(FitError::MarkersOnALine(markers.len()));
    }
    let ratio = scan_spread / model_spread;
    if !(0.5..=2.0).contains(&ratio) {
        return Err(FitError::ScaleMismatch { ratio });
    }
    let coverage = diagonal(&scan.positions) / (diagonal(model.mean()) * ratio);
    if scan.positions.len() < MIN_SCAN_VERTICES || coverage < 0.25 {
        return Err(FitError::ScanTooSmall {
            vertices: scan.positions.len(),
            coverage,
        });
    }
    let mut distances: Vec<f32> = markers
        .iter()
        .map(|m| {
            surface
                .closest(&m.position, 8)
                .map_or(f32::INFINITY, |c| c.distance)
        })
        .collect();
    distances.sort_by(f32::total_cmp);
    let median_distance = distances[distances.len() / 2];
    let limit = (0.1 * scan_spread) as f32;
    if median_distance.is_nan() || median_distance > limit {
        return Err(FitError::MarkersOffScan {
            median_distance,
            limit,
        });
    }
    Ok(())
}

/// How a scan is fitted; the defaults are tuned on the shared scans (metres).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct FitOptions {
    /// Alternations of coefficients and pose in the model fit.
    pub model_iterations: usize,
    /// Weight of the Gaussian prior `Σ c_i²` against the data term (per data point).
    pub prior_weight: f64,
    /// Weight of one marker against one data point in the model fit.
    pub marker_weight: f64,
    /// Smoothness weights of the refinement, stiff to soft.
    pub stiffness: Vec<f64>,
    /// Correspondence updates per smoothness weight.
    pub iterations_per_stiffness: usize,
    /// Farthest accepted scan point at the end of the model fit (it starts at 8 cm), model units.
    pub model_max_distance: f32,
    /// Farthest accepted scan point in the refinement, model units.
    pub max_distance: f32,
    /// Largest accepted angle between template and scan normals, degrees.
    pub max_normal_angle: f32,
    /// Run the non-rigid refinement (stage 3); without it the result is the model fit.
    pub refine: bool,
}

setters!(FitOptions {
    model_iterations: usize,
    prior_weight: f64,
    marker_weight: f64,
    stiffness: Vec<f64>,
    iterations_per_stiffness: usize,
    model_max_distance: f32,
    max_distance: f32,
    max_normal_angle: f32,
    refine: bool,
});

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            model_iterations: 12,
            prior_weight: 1e-9,
            marker_weight: 2.0,
            stiffness: vec![50.0, 20.0, 10.0, 5.0],
            iterations_per_stiffness: 3,
            model_max_distance: 0.02,
            max_distance: 0.01,
            max_normal_angle: 60.0,
            refine: true,
        }
    }
}

/// A fitted scan.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanFit {
    /// The fitted mesh in the model's topology, in the scan's frame, `[n]`.
    pub positions: Vec<[f32; 3]>,
    /// The model fit (stage 2) in the scan's frame, `[n]`.
    pub model_positions: Vec<[f32; 3]>,
    /// The model fit's coefficients, `[m]`.
    pub coefficients: Vec<f32>,
    /// Model frame → scan frame: `y = R x + t`.
    pub rotation: [[f32; 3]; 3],
    /// Translation of the model into the scan, scan units.
    pub translation: [f32; 3],
    /// Mean distance from the scan's vertices to the fitted surface.
    pub mean_surface_distance: f32,
    /// The same for the model fit.
    pub model_mean_surface_distance: f32,
    /// Wall time of the fit.
    pub seconds: f64,
}

/// A rigid transform, model frame → scan frame.
#[derive(Clone, Copy, Debug)]
struct Pose {
    r: Matrix3<f64>,
    t: Vector3<f64>,
}

impl Pose {
    fn to_scan(self, p: &[f32; 3]) -> [f32; 3] {
        let y = self.r * v64(p) + self.t;
        [y.x as f32, y.y as f32, y.z as f32]
    }

    fn to_model(self, p: &[f32; 3]) -> Vector3<f64> {
        self.r.transpose() * (v64(p) - self.t)
    }
}

fn v64(p: &[f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

/// Fits `model` to a scan with its markers.
pub fn fit_scan(
    model: &BodyModel,
    scan: &ObjMesh,
    markers: &[Marker],
    options: &FitOptions,
) -> Result<ScanFit, FitError> {
    let start = Instant::now();
    let triangles = scan.topology.triangles();
    if scan.positions.is_empty() || triangles.is_empty() {
        return Err(FitError::EmptyScan {
            vertices: scan.positions.len(),
            faces: triangles.len(),
        });
    }
    if let Some(v) = first_non_finite(&scan.positions) {
        return Err(FitError::NonFiniteScan(v));
    }
    let n = model.vertex_count();
    for m in markers {
        if m.vertex as usize >= n {
            return Err(FitError::MarkerVertex {
                name: m.name.clone(),
                vertex: m.vertex,
                vertices: n,
            });
        }
        if !m.position.iter().all(|c| c.is_finite()) {
            return Err(FitError::NonFiniteMarker(m.name.clone()));
        }
    }
    let surface = Surface::new(&scan.positions, &triangles);
    let mut pose = align(model.mean(), markers)?;
    check_scan(model, scan, &surface, markers)?;
    let fitter = Fitter {
        model,
        surface: &surface,
        markers,
        options,
        normals: NormalSolver::new(model.topology()),
    };
    let (coefficients, model_fit) = fitter.model_fit(&mut pose)?;
    let refined = if options.refine {
        fitter.refine(&model_fit, &pose)?
    } else {
        model_fit.clone()
    };
    let to_scan = |x: &[[f32; 3]]| x.iter().map(|p| pose.to_scan(p)).collect::<Vec<_>>();
    let (positions, model_positions) = (to_scan(&refined), to_scan(&model_fit));
    let model_triangles = model.topology().triangles();
    let mean_distance = |fitted: &[[f32; 3]]| {
        let fitted = Surface::new(fitted, &model_triangles);
        let sum: f64 = scan
            .positions
            .iter()
            .map(|p| fitted.closest(p, 4).map_or(0.0, |c| f64::from(c.distance)))
            .sum();
        (sum / scan.positions.len() as f64) as f32
    };
    let r = pose.r.map(|v| v as f32);
    let mean_surface_distance = mean_distance(&positions);
    if mean_surface_distance.is_nan() || mean_surface_distance > options.model_max_distance {
        return Err(FitError::Failed {
            mean_distance: mean_surface_distance,
            limit: options.model_max_distance,
        });
    }
    Ok(ScanFit {
        mean_surface_distance,
        model_mean_surface_distance: mean_distance(&model_positions),
        positions,
        model_positions,
        coefficients,
        rotation: [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ],
        translation: [pose.t.x as f32, pose.t.y as f32, pose.t.z as f32],
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Stage 1: the rotation and translation of the best similarity from the mean's marker vertices
/// to the scan's markers (Umeyama 1991; the rotation does not depend on the scale, which is left
/// to the coefficients): `t = b̄ − R ā`. Fails when the markers do not span a plane.
fn align(mean: &[[f32; 3]], markers: &[Marker]) -> Result<Pose, FitError> {
    if markers.len() < 3 {
        return Err(FitError::TooFewMarkers(markers.len()));
    }
    let on_a_line = FitError::MarkersOnALine(markers.len());
    let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = markers
        .iter()
        .map(|m| (v64(&mean[m.vertex as usize]), v64(&m.position)))
        .collect();
    let count = pairs.len() as f64;
    let ca = pairs.iter().map(|(a, _)| a).sum::<Vector3<f64>>() / count;
    let cb = pairs.iter().map(|(_, b)| b).sum::<Vector3<f64>>() / count;
    let cov: Matrix3<f64> = pairs
        .iter()
        .map(|(a, b)| (b - cb) * (a - ca).transpose())
        .sum();
    let svd = cov.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(on_a_line);
    };
    let sorted = svd.singular_values;
    if sorted[1] <= 1e-12 * sorted[0].max(1e-300) {
        return Err(on_a_line);
    }
    let mut d = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = u * d * v_t;
    Ok(Pose { r, t: cb - r * ca })
}

/// What the model fit and the refinement share.
struct Fitter<'a> {
    model: &'a BodyModel,
    surface: &'a Surface,
    markers: &'a [Marker],
    options: &'a FitOptions,
    normals: NormalSolver,
}

/// An accepted closest-point pair: template vertex, scan point and normal (model frame), weight.
struct Pair {
    vertex: usize,
    point: Vector3<f64>,
    normal: Vector3<f64>,
    weight: f64,
}

impl Fitter<'_> {
    /// Closest scan points of the vertices `x` (model frame) under `pose`, filtered by distance
    /// and normal, with Cauchy weights of scale `robust`.
    fn correspondences(
        &self,
        x: &[[f32; 3]],
        pose: &Pose,
        max_distance: f32,
        robust: f64,
        reject_border: bool,
    ) -> Vec<Pair> {
        let mut normals = vec![[0.0; 3]; x.len()];
        self.normals
            .compute(x, &mut NormalScratch::default(), &mut normals);
        let cos_limit = f64::from(self.options.max_normal_angle.to_radians().cos());
        let mut pairs = Vec::with_capacity(x.len());
        for (i, (p, n)) in x.iter().zip(&normals).enumerate() {
            let Some(hit) = self.surface.closest(&pose.to_scan(p), 4) else {
                continue;
            };
            if hit.distance > max_distance || (reject_border && hit.on_border) {
                continue;
            }
            let scan_normal = pose.r.transpose() * v64(&self.surface.triangle_normal(hit.triangle));
            if scan_normal.dot(&v64(n)) < cos_limit {
                continue;
            }
            let d = f64::from(hit.distance) / robust;
            pairs.push(Pair {
                vertex: i,
                point: pose.to_model(&hit.point),
                normal: scan_normal,
                weight: 1.0 / (1.0 + d * d),
            });
        }
        pairs
    }

    /// Stage 2: coefficients and pose together, by Gauss-Newton on point-to-plane data terms,
    /// markers and the prior (the pose linearised as a small rotation about the body's centre and
    /// a translation). Returns the coefficients and the body in the model frame.
    fn model_fit(&self, pose: &mut Pose) -> Result<(Vec<f32>, Vec<[f32; 3]>), FitError> {
        let model = self.model;
        let m = model.component_count();
        let unknowns = 6 + m;
        // σ_i u_i at every vertex: the body's change per unit coefficient
        let basis: Vec<Vec<[f32; 3]>> = (0..m)
            .map(|i| model.full_component(i, model.std_devs()[i]))
            .collect();
        let mut c = vec![0.0f64; m];
        let mut c32 = vec![0.0f32; m];
        let mut x = model.mean().to_vec();
        let mut scratch = BodyModelScratch::default();
        let iterations = self.options.model_iterations.max(1);
        let mut row = vec![0.0; unknowns];
        for iteration in 0..iterations {
            let t = iteration as f32 / (iterations - 1).max(1) as f32;
            let max_distance = 0.08 + (self.options.model_max_distance - 0.08) * t;
            let robust = 0.02 + (0.005 - 0.02) * f64::from(t);
            let pairs = self.correspondences(&x, pose, max_distance, robust, false);
            let centre = x.iter().fold(Vector3::zeros(), |s, p| s + v64(p)) / x.len() as f64;
            let mut ata = DMatrix::<f64>::zeros(unknowns, unknowns);
            let mut atb = DVector::<f64>::zeros(unknowns);
            let mut add_row = |row: &[f64], b: f64, w: f64| {
                for a in 0..unknowns {
                    if row[a] == 0.0 {
                        continue;
                    }
                    atb[a] += w * row[a] * b;
                    for (k, rk) in row.iter().enumerate() {
                        ata[(a, k)] += w * row[a] * rk;
                    }
                }
            };
            for pair in &pairs {
                let v = pair.vertex;
                let p = v64(&x[v]);
                let arm = (p - centre).cross(&pair.normal);
                row[..3].copy_from_slice(arm.as_slice());
                row[3..6].copy_from_slice(pair.normal.as_slice());
                for k in 0..m {
                    row[6 + k] = pair.normal.dot(&v64(&basis[k][v]));
                }
                add_row(&row, pair.normal.dot(&(pair.point - p)), pair.weight);
            }
            for marker in self.markers {
                let v = marker.vertex as usize;
                let p = v64(&x[v]);
                let target = pose.to_model(&marker.position);
                for axis in 0..3 {
                    let e = Vector3::ith(axis, 1.0);
                    let arm = (p - centre).cross(&e);
                    row[..3].copy_from_slice(arm.as_slice());
                    row[3..6].copy_from_slice(e.as_slice());
                    for k in 0..m {
                        row[6 + k] = f64::from(basis[k][v][axis]);
                    }
                    add_row(&row, target[axis] - p[axis], self.options.marker_weight);
                }
            }
            let prior = self.options.prior_weight * pairs.len().max(1) as f64;
            for k in 0..m {
                ata[(6 + k, 6 + k)] += prior;
                atb[6 + k] -= prior * c[k];
            }
            let Some(step) = ata.cholesky().map(|ch| ch.solve(&atb)) else {
                break;
            };
            for k in 0..m {
                c[k] += step[6 + k];
                c32[k] = c[k] as f32;
            }
            let omega = Vector3::new(step[0], step[1], step[2]);
            let tau = Vector3::new(step[3], step[4], step[5]);
            let rotation = nalgebra::Rotation3::new(omega).into_inner();
            // y = R (Rot (x − g) + g + τ) + t
            *pose = Pose {
                r: pose.r * rotation,
                t: pose.t + pose.r * (centre + tau - rotation * centre),
            };
            model.evaluate(&c32, &mut scratch, &mut x)?;
        }
        Ok((c32, x))
    }

    /// Stage 3: per-vertex affine refinement of `template` (model frame) toward the scan.
    fn refine(&self, template: &[[f32; 3]], pose: &Pose) -> Result<Vec<[f32; 3]>, FitError> {
        let n = template.len();
        // centred, so that the affine transforms' linear and translation parts are balanced
        let centre = template.iter().fold([0.0f64; 3], |mut s, p| {
            for a in 0..3 {
                s[a] += f64::from(p[a]) / n as f64;
            }
            s
        });
        let centred: Vec<[f32; 3]> = template
            .iter()
            .map(|p| std::array::from_fn(|a| (f64::from(p[a]) - centre[a]) as f32))
            .collect();
        let edges = self.model.topology().edges();
        let system = AffineSystem::new(&centred, &edges, 1.0);
        let mut transforms = vec![IDENTITY; n];
        let mut x = template.to_vec();
        let mut deformed = centred.clone();
        let mut weights = vec![0.0; n];
        let mut targets = vec![[0.0; 3]; n];
        let first = self.options.stiffness.first().copied().unwrap_or(1.0);
        for &alpha in &self.options.stiffness {
            let marker_weight = self.options.marker_weight * 0.1 * alpha / first;
            for _ in 0..self.options.iterations_per_stiffness.max(1) {
                let pairs = self.correspondences(
                    &x,
                    pose,
                    self.options.max_distance,
                    f64::from(self.options.max_distance) * 0.25,
                    true,
                );
                weights.fill(0.0);
                for pair in &pairs {
                    let v = pair.vertex;
                    let p = v64(&x[v]);
                    // the foot of the vertex on the scan's tangent plane
                    let foot = p + pair.normal * pair.normal.dot(&(pair.point - p));
                    weights[v] = pair.weight;
                    targets[v] = std::array::from_fn(|a| foot[a] - centre[a]);
                }
                for marker in self.markers {
                    let v = marker.vertex as usize;
                    let goal = pose.to_model(&marker.position);
                    let w = weights[v] + marker_weight;
                    for a in 0..3 {
                        targets[v][a] = (weights[v] * targets[v][a]
                            + marker_weight * (goal[a] - centre[a]))
                            / w;
                    }
                    weights[v] = w;
                }
                system.solve(alpha, &weights, &targets, &mut transforms)?;
                system.apply(&transforms, &mut deformed);
                for (o, d) in x.iter_mut().zip(&deformed) {
                    *o = std::array::from_fn(|a| (f64::from(d[a]) + centre[a]) as f32);
                }
            }
        }
        Ok(x)
    }
}

//! The upsampling map: every vertex as a weighted sum of K sample vertices, applied to
//! displacements from the mean (never to absolute positions).

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fmt;
use std::str::FromStr;

use kiddo::{KdTree, SquaredEuclidean};
use nalgebra::{DMatrix, DVector, Matrix4, Vector4};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use glam::{Vec3A, Vec4};

use crate::core::{
    LanePair, Lanes, MeshTopology, Rows, UnknownName, parse_name, position_key, vex,
};

/// For every model vertex, `neighbours` sample slots and their weights. Row `v` is
/// `indices[v*K..(v+1)*K]` (indices into the model's sample list) and the matching `weights`.
/// Vertex `v` is displaced by `Σ_j weights[v*K+j] · d[indices[v*K+j]]`, with `d` the sample
/// displacements from the mean, so zero displacements give the mean exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MapData", into = "MapData")]
pub struct UpsamplingMap {
    neighbours: u32,
    indices: Vec<u32>,
    weights: Vec<f32>,
    /// One more than the largest index: [`Self::apply_padded`] needs this many displacements.
    index_bound: usize,
}

/// The stored form of an [`UpsamplingMap`] (the file's field order).
#[derive(Clone, Serialize, Deserialize)]
struct MapData {
    neighbours: u32,
    indices: Vec<u32>,
    weights: Vec<f32>,
}

impl From<UpsamplingMap> for MapData {
    fn from(map: UpsamplingMap) -> Self {
        let UpsamplingMap {
            neighbours,
            indices,
            weights,
            ..
        } = map;
        Self {
            neighbours,
            indices,
            weights,
        }
    }
}

impl TryFrom<MapData> for UpsamplingMap {
    type Error = UpsamplingMapError;

    /// Checks what the data alone can tell (K, lengths, weights); the model checks the indices
    /// against its sample count.
    fn try_from(data: MapData) -> Result<Self, Self::Error> {
        let map = Self::from_rows(data.neighbours, data.indices, data.weights);
        let vertices = map.indices.len() / map.neighbours.max(1) as usize;
        map.validate(vertices, map.index_bound)?;
        Ok(map)
    }
}

/// What is inconsistent in an [`UpsamplingMap`].
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum UpsamplingMapError {
    /// K is zero.
    #[error("an upsampling map needs at least one neighbour per vertex")]
    NoNeighbours,
    /// The index or weight array has the wrong length.
    #[error(
        "the upsampling map has {indices} indices and {weights} weights, expected {expected} ({vertices} vertices × {neighbours})"
    )]
    Length {
        /// Neighbour indices stored.
        indices: usize,
        /// Neighbour weights stored.
        weights: usize,
        /// Values expected (vertices × neighbours).
        expected: usize,
        /// The vertex count of the mesh or model.
        vertices: usize,
        /// Neighbours per vertex (K).
        neighbours: u32,
    },
    /// A row names a sample that does not exist.
    #[error(
        "vertex {vertex} of the upsampling map names sample {index}, but there are {samples} samples"
    )]
    SampleOutOfRange {
        /// The vertex whose row is wrong.
        vertex: usize,
        /// The sample index it names.
        index: u32,
        /// The sample count.
        samples: usize,
    },
    /// A weight is NaN or infinite.
    #[error("vertex {vertex} of the upsampling map has a non-finite weight")]
    NonFiniteWeight {
        /// The vertex whose row is wrong.
        vertex: usize,
    },
}

impl UpsamplingMap {
    /// A validated map for `vertices` vertices over `samples` samples.
    pub fn new(
        neighbours: u32,
        indices: Vec<u32>,
        weights: Vec<f32>,
        vertices: usize,
        samples: usize,
    ) -> Result<Self, UpsamplingMapError> {
        let map = Self::from_rows(neighbours, indices, weights);
        map.validate(vertices, samples)?;
        Ok(map)
    }

    /// Unvalidated; computes `index_bound`.
    fn from_rows(neighbours: u32, indices: Vec<u32>, weights: Vec<f32>) -> Self {
        let index_bound = indices.iter().max().map_or(0, |&i| i as usize + 1);
        Self {
            neighbours,
            indices,
            weights,
            index_bound,
        }
    }

    /// Checks lengths, indices and weights (used again after decoding a file).
    pub fn validate(&self, vertices: usize, samples: usize) -> Result<(), UpsamplingMapError> {
        if self.neighbours == 0 {
            return Err(UpsamplingMapError::NoNeighbours);
        }
        let expected = vertices.saturating_mul(self.neighbours as usize);
        if self.indices.len() != expected || self.weights.len() != expected {
            return Err(UpsamplingMapError::Length {
                indices: self.indices.len(),
                weights: self.weights.len(),
                expected,
                vertices,
                neighbours: self.neighbours,
            });
        }
        let k = self.neighbours as usize;
        if let Some(at) = self.indices.iter().position(|&i| i as usize >= samples) {
            return Err(UpsamplingMapError::SampleOutOfRange {
                vertex: at / k,
                index: self.indices[at],
                samples,
            });
        }
        if let Some(at) = self.weights.iter().position(|w| !w.is_finite()) {
            return Err(UpsamplingMapError::NonFiniteWeight { vertex: at / k });
        }
        Ok(())
    }

    /// K, the neighbours per vertex.
    #[must_use]
    pub fn neighbours(&self) -> usize {
        self.neighbours as usize
    }

    /// Number of vertices the map produces.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.indices.len() / self.neighbours.max(1) as usize
    }

    /// Sample slots of vertex `v`, `[K]`.
    #[must_use]
    pub fn row_indices(&self, v: usize) -> &[u32] {
        let k = self.neighbours as usize;
        &self.indices[v * k..(v + 1) * k]
    }

    /// Weights of vertex `v`, `[K]`.
    #[must_use]
    pub fn row_weights(&self, v: usize) -> &[f32] {
        let k = self.neighbours as usize;
        &self.weights[v * k..(v + 1) * k]
    }

    /// `out[v] = base[v] + Σ_j w_vj · displacements[i_vj]` for every vertex. Allocation-free.
    ///
    /// `base` and `out` are `[vertices]`, `displacements` is `[samples]`. This is the plain
    /// reference; [`Self::apply_padded`] is the fast path.
    ///
    /// # Panics
    /// If `out` or `base` is not `[vertices]`, or `displacements` is shorter than the largest
    /// sample index the map names.
    pub fn apply(&self, base: &[[f32; 3]], displacements: &[[f32; 3]], out: &mut [[f32; 3]]) {
        let k = self.neighbours as usize;
        assert_eq!(out.len(), self.vertex_count(), "output length");
        assert_eq!(base.len(), out.len(), "base length");
        for (((o, b), indices), weights) in out
            .iter_mut()
            .zip(base)
            .zip(self.indices.chunks_exact(k))
            .zip(self.weights.chunks_exact(k))
        {
            let mut sum = *b;
            for (&i, &w) in indices.iter().zip(weights) {
                let d = displacements[i as usize];
                sum[0] += w * d[0];
                sum[1] += w * d[1];
                sum[2] += w * d[2];
            }
            *o = sum;
        }
    }

    /// [`Self::apply`] with displacements padded to four lanes (`[x, y, z, 0]`), so each
    /// neighbour is one 16-byte load and one vector multiply-add; common K get a loop with a
    /// compile-time trip count (measurably faster than the same loop with a run-time K).
    ///
    /// # Panics
    /// If `out` or `base` is not `[vertices]`, or `displacements` is shorter than the largest
    /// sample index the map names (the one check that lets the rows skip per-neighbour bounds
    /// checks).
    pub fn apply_padded(
        &self,
        base: &[[f32; 3]],
        displacements: &[[f32; 4]],
        out: &mut [[f32; 3]],
    ) {
        self.apply_rows(base, displacements, padded_lanes, out, |o, sum| {
            *o = sum.to_array();
        });
    }

    /// [`Self::apply_padded`] into 16-byte lanes (what
    /// [`NormalSolver::write_at`](crate::geometry::NormalSolver::write_at) reads).
    ///
    /// # Panics
    /// As [`Self::apply_padded`].
    pub fn apply_padded_to_lanes(
        &self,
        base: &[[f32; 3]],
        displacements: &[[f32; 4]],
        out: &mut [Vec3A],
    ) {
        self.apply_rows(base, displacements, padded_lanes, out, |o, sum| *o = sum);
    }

    #[doc(hidden)] // not part of the API (semver-exempt): the paired fast path, for benchmarks and tests
    /// [`Self::apply_padded_to_lanes`] for two bodies at once: `displacements[s]` holds both
    /// bodies' displacements of sample `s`, `out[v]` gets both bodies' positions of vertex `v`
    /// (see [`LanePair`]). Each half has the bits [`Self::apply_padded_to_lanes`] gives that
    /// body alone.
    ///
    /// # Panics
    /// As [`Self::apply_padded`].
    pub fn apply_pair_to_lanes(
        &self,
        base: &[[f32; 3]],
        displacements: &[LanePair],
        out: &mut [LanePair],
    ) {
        self.apply_rows(base, displacements, |d| *d, out, |o, sum| *o = sum);
    }

    /// The rows of [`Self::apply_padded`], each written by `write`.
    #[expect(
        unsafe_code,
        reason = "calls accumulate_row after checking the bound it needs"
    )]
    #[inline(always)]
    fn apply_rows<D, L: Lanes, O>(
        &self,
        base: &[[f32; 3]],
        displacements: &[D],
        load: impl Fn(&D) -> L,
        out: &mut [O],
        write: impl Fn(&mut O, L),
    ) {
        assert_eq!(out.len(), self.vertex_count(), "output length");
        assert_eq!(base.len(), out.len(), "base length");
        assert!(
            displacements.len() >= self.index_bound,
            "{} displacements for a map that names sample {}",
            displacements.len(),
            self.index_bound.saturating_sub(1)
        );
        vex(
            #[inline(always)]
            || match self.neighbours {
                4 => self.apply_rows_of::<4, _, _, _>(base, displacements, &load, out, &write),
                6 => self.apply_rows_of::<6, _, _, _>(base, displacements, &load, out, &write),
                8 => self.apply_rows_of::<8, _, _, _>(base, displacements, &load, out, &write),
                12 => self.apply_rows_of::<12, _, _, _>(base, displacements, &load, out, &write),
                16 => self.apply_rows_of::<16, _, _, _>(base, displacements, &load, out, &write),
                k => {
                    let k = k as usize;
                    let rows = self
                        .indices
                        .chunks_exact(k)
                        .zip(self.weights.chunks_exact(k));
                    for ((o, b), (indices, weights)) in out.iter_mut().zip(base).zip(rows) {
                        let b = L::broadcast(Vec3A::from_array(*b));
                        // SAFETY: the map's indices are below `index_bound <=
                        // displacements.len()`.
                        write(o, unsafe {
                            accumulate_row(b, indices, weights, displacements, &load)
                        });
                    }
                }
            },
        );
    }

    /// The rows of [`Self::apply_rows`] for a compile-time K; `displacements.len() >=
    /// index_bound` has been checked.
    #[expect(
        unsafe_code,
        reason = "calls accumulate_row; its caller checked the bound"
    )]
    #[inline(always)]
    fn apply_rows_of<const K: usize, D, L: Lanes, O>(
        &self,
        base: &[[f32; 3]],
        displacements: &[D],
        load: &impl Fn(&D) -> L,
        out: &mut [O],
        write: &impl Fn(&mut O, L),
    ) {
        let rows = self
            .indices
            .as_chunks::<K>()
            .0
            .iter()
            .zip(self.weights.as_chunks::<K>().0);
        // each base but the last read as one 16-byte load (its w lane, the next vertex's x,
        // cleared)
        let flat = base.as_flattened();
        let xyz = glam::BVec4A::new(true, true, true, false);
        for (v, (o, (indices, weights))) in out.iter_mut().zip(rows).enumerate() {
            let b = match flat.get(3 * v..3 * v + 4) {
                Some(four) => {
                    Vec3A::from_vec4(Vec4::select(xyz, Vec4::from_slice(four), Vec4::ZERO))
                }
                None => Vec3A::from_array(base[v]),
            };
            // SAFETY: the map's indices are below `index_bound <= displacements.len()`.
            write(o, unsafe {
                accumulate_row(L::broadcast(b), indices, weights, displacements, load)
            });
        }
    }
}

/// `base + Σ_j w_j d[i_j]` over one row of the map, in one body's four lanes or two bodies'
/// eight ([`LanePair`]; one vector multiply-add a neighbour), `d[i]` read through `load`,
/// without bounds checks on `d`: the weights loaded four at a time (one load and
/// four lane broadcasts), the products summed into two chains (half the dependent adds). Called
/// with arrays of a compile-time K, the loops unroll fully.
///
/// One of the crate's three `unsafe` exceptions (the others: the normals' quad and triangle
/// loop, and the call into AVX code in `core::vex`). Measured on the shipped model (13380 vertices × 6
/// neighbours), skipping the per-neighbour bounds checks takes the whole evaluation from about
/// 62 µs to about 50 µs (`cargo bench --bench evaluate`).
///
/// # Safety
/// Every index in `indices` must be below `displacements.len()`. [`UpsamplingMap::apply_padded`]
/// guarantees it: all of the map's indices are below `index_bound` (computed from the indices
/// themselves in `from_rows`, the only constructor; the fields are private and never
/// mutated), and it asserts `displacements.len() >= index_bound` before reading any row.
#[expect(
    unsafe_code,
    reason = "bounds-check-free neighbour loads, measured: 62 → 50 µs per body"
)]
#[inline(always)]
unsafe fn accumulate_row<D, L: Lanes>(
    base: L,
    indices: &[u32],
    weights: &[f32],
    displacements: &[D],
    load: impl Fn(&D) -> L,
) -> L {
    // SAFETY: `i < displacements.len()`, the caller's contract.
    let d = |i: u32| load(unsafe { displacements.get_unchecked(i as usize) });
    let mut even = base;
    let mut odd = L::ZERO;
    let (index_fours, index_rest) = indices.as_chunks::<4>();
    let (weight_fours, weight_rest) = weights.as_chunks::<4>();
    for (i, w) in index_fours.iter().zip(weight_fours) {
        let w = Vec4::from_array(*w);
        even += d(i[0]).scale(w.x);
        odd += d(i[1]).scale(w.y);
        even += d(i[2]).scale(w.z);
        odd += d(i[3]).scale(w.w);
    }
    for (t, (&i, &w)) in index_rest.iter().zip(weight_rest).enumerate() {
        if t % 2 == 0 {
            even += d(i).scale(w);
        } else {
            odd += d(i).scale(w);
        }
    }
    even + odd
}

/// A padded displacement `[x, y, z, 0]` as one 16-byte load.
#[inline(always)]
fn padded_lanes(d: &[f32; 4]) -> Vec3A {
    Vec3A::from_vec4(Vec4::from_array(*d))
}

/// How the weights of an [`UpsamplingMap`] are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WeightScheme {
    /// The source report's scheme, kept to measure its failure: the 4 nearest samples (no gap
    /// test) and the barycentric coordinates solved from the 4 × 4 system
    /// `[N₁ N₂ N₃ N₄; 1 1 1 1] w = [q; 1]`. Nearly coplanar neighbours give huge weights.
    Barycentric,
    /// Inverse squared distance weights over K gap-filtered neighbours, summing to 1.
    InverseDistance,
    /// Weights fitted by least squares to the training bodies' displacements over K gap-filtered
    /// neighbours, constrained to sum to 1, with a small ridge toward inverse-distance weights.
    #[default]
    LeastSquares,
}

impl fmt::Display for WeightScheme {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Barycentric => "barycentric",
            Self::InverseDistance => "inverse-distance",
            Self::LeastSquares => "least-squares",
        })
    }
}

impl FromStr for WeightScheme {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let table = [
            ("barycentric", Self::Barycentric),
            ("inverse-distance", Self::InverseDistance),
            ("idw", Self::InverseDistance),
            ("least-squares", Self::LeastSquares),
            ("ls", Self::LeastSquares),
        ];
        let expected = &["barycentric", "inverse-distance", "least-squares"];
        parse_name("weight scheme", s, &table, expected)
    }
}

/// A neighbour whose shortest path over the mean surface is longer than this many times the
/// straight-line distance lies across a gap (another body part that nearly touches).
const GEODESIC_DETOUR: f32 = 2.0;
/// Candidates taken from the kd-tree per vertex before the gap test, as a multiple of K.
const CANDIDATE_FACTOR: usize = 3;
/// Ridge toward inverse-distance weights, relative to the mean diagonal of `DᵀD`.
const RIDGE: f64 = 1e-5;

/// What a map is built from.
pub struct MapInput<'a> {
    /// The mean body, `[n]`.
    pub mean: &'a [[f32; 3]],
    /// Its faces (for the surface graph of the gap test).
    pub topology: &'a MeshTopology,
    /// Sample vertices, `[s]`.
    pub samples: &'a [u32],
    /// Training bodies, `[k][n]` (the least-squares scheme fits to their displacements).
    pub bodies: &'a [Vec<[f32; 3]>],
}

/// Builds the map for `scheme` with `neighbours` (K) per vertex. Runs on all cores.
#[must_use]
pub fn build_map(input: &MapInput<'_>, scheme: WeightScheme, neighbours: usize) -> UpsamplingMap {
    let n = input.mean.len();
    let k = if scheme == WeightScheme::Barycentric {
        4
    } else {
        neighbours.max(1)
    };
    let k = k.min(input.samples.len());
    let mut slot_of = vec![u32::MAX; n];
    for (slot, &v) in input.samples.iter().enumerate() {
        slot_of[v as usize] = slot as u32;
    }
    // each position once: a kd-tree bucket holds at most 32 equal points, and samples at one
    // position (a degenerate mean) are one neighbour
    let mut tree: KdTree<f32, 3> = KdTree::with_capacity(input.samples.len());
    let mut seen = std::collections::HashSet::with_capacity(input.samples.len());
    for (slot, &v) in input.samples.iter().enumerate() {
        let p = input.mean[v as usize];
        if seen.insert(position_key(&p)) {
            tree.add(&p, slot as u64);
        }
    }
    let graph = SurfaceGraph::new(input.mean, input.topology);
    let mut indices = vec![0u32; n * k];
    let mut weights = vec![0f32; n * k];
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let chunk = n.div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        for (c, (index_rows, weight_rows)) in indices
            .chunks_mut(chunk * k)
            .zip(weights.chunks_mut(chunk * k))
            .enumerate()
        {
            let (tree, graph, slot_of) = (&tree, &graph, &slot_of);
            scope.spawn(move || {
                let mut search = GeodesicSearch::new(n);
                for (r, (row_i, row_w)) in index_rows
                    .chunks_mut(k)
                    .zip(weight_rows.chunks_mut(k))
                    .enumerate()
                {
                    let v = c * chunk + r;
                    if slot_of[v] != u32::MAX {
                        row_i.fill(slot_of[v]);
                        row_w.fill(0.0);
                        row_w[0] = 1.0;
                        continue;
                    }
                    let q = input.mean[v];
                    let (slots, w) = match scheme {
                        WeightScheme::Barycentric => {
                            let found: Vec<u32> =
                                nearest(tree, &q, k).into_iter().map(|(s, _)| s).collect();
                            let w = barycentric_weights(input, &found, q);
                            (found, w)
                        }
                        WeightScheme::InverseDistance | WeightScheme::LeastSquares => {
                            let candidates =
                                nearest(tree, &q, (k * CANDIDATE_FACTOR).min(input.samples.len()));
                            let found =
                                search.same_surface(graph, v, &candidates, input.samples, k);
                            let idw = inverse_distance_weights(input, &found, q);
                            let w = if scheme == WeightScheme::LeastSquares {
                                least_squares_weights(input, &found, v, &idw)
                            } else {
                                idw
                            };
                            (found, w)
                        }
                    };
                    for j in 0..k {
                        row_i[j] = slots.get(j).copied().unwrap_or(slots[0]);
                        row_w[j] = w.get(j).map_or(0.0, |&x| x as f32);
                    }
                }
            });
        }
    });
    UpsamplingMap::from_rows(k as u32, indices, weights)
}

/// The `count` nearest samples of `q` as `(slot, distance)`, nearest first.
fn nearest(tree: &KdTree<f32, 3>, q: &[f32; 3], count: usize) -> Vec<(u32, f32)> {
    let mut found: Vec<(u32, f32)> = tree
        .nearest_n::<SquaredEuclidean>(q, count)
        .into_iter()
        .map(|n| (n.item as u32, n.distance.sqrt()))
        .collect();
    found.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    found
}

/// Normalised `1 / (d² + ε)` weights.
fn inverse_distance_weights(input: &MapInput<'_>, slots: &[u32], q: [f32; 3]) -> Vec<f64> {
    let q = glam::Vec3::from_array(q);
    let raw: Vec<f64> = slots
        .iter()
        .map(|&s| {
            let d2 = q.distance_squared(glam::Vec3::from_array(
                input.mean[input.samples[s as usize] as usize],
            ));
            1.0 / (f64::from(d2) + 1e-12)
        })
        .collect();
    let sum: f64 = raw.iter().sum();
    raw.into_iter().map(|w| w / sum).collect()
}

/// The source report's 4 × 4 barycentric solve; inverse distance when the system is singular.
fn barycentric_weights(input: &MapInput<'_>, slots: &[u32], q: [f32; 3]) -> Vec<f64> {
    if slots.len() == 4 {
        let mut a = Matrix4::<f64>::zeros();
        for (j, &s) in slots.iter().enumerate() {
            let p = input.mean[input.samples[s as usize] as usize];
            a[(0, j)] = f64::from(p[0]);
            a[(1, j)] = f64::from(p[1]);
            a[(2, j)] = f64::from(p[2]);
            a[(3, j)] = 1.0;
        }
        let b = Vector4::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]), 1.0);
        if let Some(w) = a.lu().solve(&b).filter(|w| w.iter().all(|x| x.is_finite())) {
            return w.iter().copied().collect();
        }
    }
    inverse_distance_weights(input, slots, q)
}

/// Weights `w` minimising `Σ_bodies |Σ_j w_j d_j − d_v|² + λ |w − w₀|²` subject to `Σ w = 1`,
/// with `d` the displacements from the mean and `w₀` the inverse-distance weights (KKT solve).
fn least_squares_weights(input: &MapInput<'_>, slots: &[u32], v: usize, idw: &[f64]) -> Vec<f64> {
    let k = slots.len();
    let sample_vertices: Vec<usize> = slots
        .iter()
        .map(|&s| input.samples[s as usize] as usize)
        .collect();
    let mut gram = DMatrix::<f64>::zeros(k, k);
    let mut rhs = DVector::<f64>::zeros(k);
    let mean = input.mean;
    let mut d = vec![0f64; k];
    for body in input.bodies {
        for axis in 0..3 {
            for (j, &sv) in sample_vertices.iter().enumerate() {
                d[j] = f64::from(body[sv][axis] - mean[sv][axis]);
            }
            let t = f64::from(body[v][axis] - mean[v][axis]);
            for a in 0..k {
                rhs[a] += d[a] * t;
                for b in a..k {
                    gram[(a, b)] += d[a] * d[b];
                }
            }
        }
    }
    for a in 0..k {
        for b in 0..a {
            gram[(a, b)] = gram[(b, a)];
        }
    }
    let lambda = RIDGE * (gram.trace() / k as f64).max(1e-18);
    for a in 0..k {
        gram[(a, a)] += lambda;
        rhs[a] += lambda * idw[a];
    }
    let Some(cholesky) = gram.cholesky() else {
        return idw.to_vec();
    };
    let x = cholesky.solve(&rhs);
    let y = cholesky.solve(&DVector::from_element(k, 1.0));
    let mu = (x.sum() - 1.0) / y.sum();
    let w = x - y * mu;
    if w.iter().all(|x| x.is_finite()) {
        w.iter().copied().collect()
    } else {
        idw.to_vec()
    }
}

/// The mean surface as a graph (compressed adjacency with edge lengths).
struct SurfaceGraph {
    /// Per vertex, its neighbours and the edge lengths.
    neighbours: Rows<(u32, f32)>,
}

impl SurfaceGraph {
    fn new(positions: &[[f32; 3]], topology: &MeshTopology) -> Self {
        let edges = topology.edges();
        let pairs = edges.iter().flat_map(|&[a, b]| {
            let length = glam::Vec3::from_array(positions[a as usize])
                .distance(glam::Vec3::from_array(positions[b as usize]));
            [(a as usize, (b, length)), (b as usize, (a, length))]
        });
        Self {
            neighbours: Rows::group(positions.len(), pairs),
        }
    }

    fn around(&self, v: usize) -> &[(u32, f32)] {
        self.neighbours.row(v)
    }
}

/// Bounded Dijkstra over the surface with reusable buffers.
struct GeodesicSearch {
    distance: Vec<f32>,
    touched: Vec<u32>,
    heap: BinaryHeap<Reverse<(u32, u32)>>,
}

impl GeodesicSearch {
    fn new(n: usize) -> Self {
        Self {
            distance: vec![f32::INFINITY; n],
            touched: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    /// Of `candidates` (`(slot, straight distance)`, nearest first), the first `k` whose path
    /// over the surface from `v` is at most [`GEODESIC_DETOUR`] times their straight distance;
    /// at least the geodesically nearest candidate, so a row is never empty.
    fn same_surface(
        &mut self,
        graph: &SurfaceGraph,
        v: usize,
        candidates: &[(u32, f32)],
        samples: &[u32],
        k: usize,
    ) -> Vec<u32> {
        let farthest = candidates.last().map_or(0.0, |c| c.1);
        self.run(graph, v, GEODESIC_DETOUR * farthest * 1.001);
        let mut accepted: Vec<u32> = candidates
            .iter()
            .filter(|&&(slot, d)| {
                self.distance[samples[slot as usize] as usize] <= GEODESIC_DETOUR * d * 1.001
            })
            .map(|&(slot, _)| slot)
            .take(k)
            .collect();
        if accepted.is_empty() {
            let best = candidates.iter().min_by(|a, b| {
                self.distance[samples[a.0 as usize] as usize]
                    .total_cmp(&self.distance[samples[b.0 as usize] as usize])
            });
            accepted.push(best.map_or(0, |c| c.0));
        }
        accepted
    }

    /// Shortest surface paths from `source` up to `radius`; `distance` is valid for touched vertices.
    fn run(&mut self, graph: &SurfaceGraph, source: usize, radius: f32) {
        for &t in &self.touched {
            self.distance[t as usize] = f32::INFINITY;
        }
        self.touched.clear();
        self.heap.clear();
        self.distance[source] = 0.0;
        self.touched.push(source as u32);
        self.heap.push(Reverse((0f32.to_bits(), source as u32)));
        while let Some(Reverse((bits, u))) = self.heap.pop() {
            let du = f32::from_bits(bits);
            if du > self.distance[u as usize] {
                continue;
            }
            for &(w, length) in graph.around(u as usize) {
                let dw = du + length;
                if dw <= radius && dw < self.distance[w as usize] {
                    if self.distance[w as usize] == f32::INFINITY {
                        self.touched.push(w);
                    }
                    self.distance[w as usize] = dw;
                    // Non-negative floats order like their bit patterns.
                    self.heap.push(Reverse((dw.to_bits(), w)));
                }
            }
        }
    }
}

/// Upsampling error of a map on bodies whose sample displacements are exact.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingError {
    /// Mean vertex distance over all bodies and vertices (model units).
    pub mean: f32,
    /// Worst vertex distance (model units).
    pub max: f32,
    /// Worst distance of each vertex over the bodies, `[n]`.
    pub per_vertex_max: Vec<f32>,
}

/// Upsamples each body's exact sample displacements with `map` and compares with the body.
pub fn training_error(
    map: &UpsamplingMap,
    mean: &[[f32; 3]],
    samples: &[u32],
    bodies: &[Vec<[f32; 3]>],
) -> TrainingError {
    let mut displacements = vec![[0f32; 3]; samples.len()];
    let mut out = vec![[0f32; 3]; mean.len()];
    let mut per_vertex_max = vec![0f32; mean.len()];
    let mut sum = 0f64;
    for body in bodies {
        for (d, &v) in displacements.iter_mut().zip(samples) {
            let (b, m) = (body[v as usize], mean[v as usize]);
            *d = [b[0] - m[0], b[1] - m[1], b[2] - m[2]];
        }
        map.apply(mean, &displacements, &mut out);
        for ((worst, o), b) in per_vertex_max.iter_mut().zip(&out).zip(body) {
            let e = glam::Vec3::from_array(*o).distance(glam::Vec3::from_array(*b));
            sum += f64::from(e);
            *worst = worst.max(e);
        }
    }
    let max = per_vertex_max.iter().copied().fold(0.0, f32::max);
    let mean_error = (sum / (bodies.len() * mean.len()).max(1) as f64) as f32;
    TrainingError {
        mean: mean_error,
        max,
        per_vertex_max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map of `n` vertices × `k` random weights over `samples` samples, and a random base.
    fn random_map(
        rng: &mut crate::core::NormalRng,
        k: usize,
        n: usize,
        samples: usize,
    ) -> (UpsamplingMap, Vec<[f32; 3]>) {
        let mut next = || rng.next_normal() as f32;
        let indices: Vec<u32> = (0..n * k)
            .map(|i| ((i * 7 + i / 3) % samples) as u32)
            .collect();
        let weights: Vec<f32> = (0..n * k).map(|_| next()).collect();
        let map = UpsamplingMap::new(k as u32, indices, weights, n, samples).unwrap();
        let base = (0..n).map(|_| [next(), next(), next()]).collect();
        (map, base)
    }

    /// `samples` random displacements, padded.
    fn random_padded(rng: &mut crate::core::NormalRng, samples: usize) -> Vec<[f32; 4]> {
        let mut next = || rng.next_normal() as f32;
        (0..samples)
            .map(|_| [next(), next(), next(), 0.0])
            .collect()
    }

    #[test]
    fn the_avx_build_gives_the_plain_builds_bits() {
        // `apply_padded` runs under `vex` (AVX where the CPU has it); the rows called here
        // directly run in the plain build
        let (n, samples) = (50, 17);
        let mut rng = crate::core::NormalRng::new(4);
        let (map, base) = random_map(&mut rng, 6, n, samples);
        let padded = random_padded(&mut rng, samples);
        let mut fast = vec![[0.0; 3]; n];
        map.apply_padded(&base, &padded, &mut fast);
        let mut plain = vec![[0.0; 3]; n];
        let write = |o: &mut [f32; 3], sum: Vec3A| *o = sum.to_array();
        map.apply_rows_of::<6, _, _, _>(&base, &padded, &padded_lanes, &mut plain, &write);
        assert_eq!(fast, plain);
    }

    #[test]
    fn a_pair_of_bodies_gets_each_bodys_bits() {
        // compile-time K (4, 6, 8) and run-time K (5, 7), with and without AVX
        for k in [4usize, 5, 6, 7, 8] {
            let (n, samples) = (41, 13);
            let mut rng = crate::core::NormalRng::new(k as u64);
            let (map, base) = random_map(&mut rng, k, n, samples);
            let (a, b) = (
                random_padded(&mut rng, samples),
                random_padded(&mut rng, samples),
            );
            let pair: Vec<LanePair> = a
                .iter()
                .zip(&b)
                .map(|(a, b)| LanePair([a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]))
                .collect();
            let mut together = vec![LanePair::ZERO; n];
            map.apply_pair_to_lanes(&base, &pair, &mut together);
            for (body, d) in [&a, &b].into_iter().enumerate() {
                let mut alone = vec![Vec3A::ZERO; n];
                map.apply_padded_to_lanes(&base, d, &mut alone);
                let bits = |v: Vec3A| v.to_array().map(f32::to_bits);
                for (v, (t, o)) in together.iter().zip(&alone).enumerate() {
                    assert_eq!(
                        bits(t.halves()[body]),
                        bits(*o),
                        "K {k}, body {body}, vertex {v}"
                    );
                }
            }
            // and the plain build's pair rows agree with the (AVX) ones
            if k == 6 {
                let mut plain = vec![LanePair::ZERO; n];
                let write = |o: &mut LanePair, sum: LanePair| *o = sum;
                map.apply_rows_of::<6, _, _, _>(&base, &pair, &|d| *d, &mut plain, &write);
                assert_eq!(plain, together);
            }
        }
    }
}

//! The non-rigid step of template fitting (Allen et al. 2003; Amberg et al. 2007, optimal-step
//! non-rigid ICP): one affine transform `X_i` (4 × 3) per template vertex `v_i`, the deformed
//! vertex being `[v_i 1] X_i`, minimising
//!
//! `α Σ_edges ‖G (X_i − X_j)‖² + Σ_i w_i ‖[v_i 1] X_i − u_i‖²`,  `G = diag(1, 1, 1, γ)`,
//!
//! with `u_i` the data (and marker) targets and `w_i` their weights (zero in scan holes). The
//! normal equations `(α L ⊗ G² + Σ w_i d_i d_iᵀ) X = Σ w_i d_i u_iᵀ` are sparse (the template's
//! edges, 4 × 4 blocks); faer's sparse Cholesky factorises them (the symbolic analysis, with its
//! fill-reducing ordering, once per template; the numeric factorisation per solve), never as a
//! dense matrix.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};

use crate::core::Rows;

/// One affine transform: rows x, y, z, translation; columns the output x, y, z.
pub type Affine = [[f64; 3]; 4];

/// The identity transform.
pub const IDENTITY: Affine = [
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, 0.0],
];

/// The template and its edge graph.
pub struct AffineSystem {
    template: Vec<[f64; 3]>,
    /// Neighbours of each vertex.
    neighbours: Rows<u32>,
    /// Weight of the translation row in the smoothness term (γ²).
    gamma2: f64,
    /// The Cholesky analysis of the matrix's (fixed) sparsity pattern.
    symbolic: SymbolicLlt<usize>,
}

/// Why the refinement's linear system could not be solved.
#[derive(Debug, Clone, Copy, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The system could not be factorised (a vertex with neither edges nor data, or a
    /// non-finite weight).
    #[error("the refinement's normal equations could not be factorised: {0}")]
    Factorisation(#[source] faer::sparse::linalg::LltError),
    /// The factorisation succeeded but the solution has NaN or infinite values.
    #[error("the refinement's solution is not finite")]
    NonFiniteSolution,
}

impl AffineSystem {
    /// `edges` are undirected vertex pairs of `template`, each once.
    ///
    /// # Panics
    /// If an edge names a vertex outside `template`.
    #[must_use]
    pub fn new(template: &[[f32; 3]], edges: &[[u32; 2]], gamma: f64) -> Self {
        let n = template.len();
        let template: Vec<[f64; 3]> = template.iter().map(|p| p.map(f64::from)).collect();
        let neighbours = Rows::group(
            n,
            edges
                .iter()
                .flat_map(|&[a, b]| [(a as usize, b), (b as usize, a)]),
        );
        let gamma2 = gamma * gamma;
        let pattern = normal_matrix(&template, &neighbours, gamma2, 1.0, &vec![1.0; n]);
        let symbolic = SymbolicLlt::try_new(pattern.symbolic(), Side::Lower)
            .expect("the analysis of a well-formed pattern");
        Self {
            template,
            neighbours,
            gamma2,
            symbolic,
        }
    }

    /// Number of vertices.
    #[must_use]
    pub fn len(&self) -> usize {
        self.template.len()
    }

    /// True when there are no vertices.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.template.is_empty()
    }

    fn d(&self, i: usize) -> [f64; 4] {
        homogeneous(self.template[i])
    }

    /// The deformed vertices `[v_i 1] X_i`.
    pub fn apply(&self, x: &[Affine], out: &mut [[f32; 3]]) {
        for (i, (o, xi)) in out.iter_mut().zip(x).enumerate() {
            let d = self.d(i);
            for c in 0..3 {
                o[c] = (0..4).map(|r| d[r] * xi[r][c]).sum::<f64>() as f32;
            }
        }
    }

    /// Solves the normal equations for stiffness `alpha`, weights `w` `[n]` and targets `u`
    /// `[n]`, writing the transforms into `x`.
    pub fn solve(
        &self,
        alpha: f64,
        w: &[f64],
        u: &[[f64; 3]],
        x: &mut [Affine],
    ) -> Result<(), SolveError> {
        let n = self.len();
        let matrix = normal_matrix(&self.template, &self.neighbours, self.gamma2, alpha, w);
        let llt = Llt::try_new_with_symbolic(self.symbolic.clone(), matrix.as_ref(), Side::Lower)
            .map_err(SolveError::Factorisation)?;
        let mut rhs = Mat::<f64>::from_fn(4 * n, 3, |row, c| {
            let (i, r) = (row / 4, row % 4);
            w[i] * self.d(i)[r] * u[i][c]
        });
        llt.solve_in_place(rhs.as_mut());
        for (i, xi) in x.iter_mut().enumerate() {
            for r in 0..4 {
                for c in 0..3 {
                    xi[r][c] = rhs[(4 * i + r, c)];
                }
            }
        }
        if x.iter().flatten().flatten().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SolveError::NonFiniteSolution)
        }
    }
}

/// The lower triangle of `α L ⊗ G² + Σ w_i d_i d_iᵀ`, every entry of the pattern present
/// (zeros included), unknown `4 i + r`.
fn normal_matrix(
    template: &[[f64; 3]],
    neighbours: &Rows<u32>,
    gamma2: f64,
    alpha: f64,
    w: &[f64],
) -> SparseColMat<usize, f64> {
    let n = template.len();
    let mut entries = Vec::with_capacity(10 * n + neighbours.total());
    for (i, &wi) in w.iter().enumerate().take(n) {
        let d = homogeneous(template[i]);
        let degree = neighbours.row(i).len() as f64;
        for r in 0..4 {
            let g = if r == 3 { gamma2 } else { 1.0 };
            for c in 0..=r {
                let smooth = if r == c { alpha * g * degree } else { 0.0 };
                entries.push(Triplet::new(
                    4 * i + r,
                    4 * i + c,
                    smooth + wi * d[r] * d[c],
                ));
            }
        }
        for &j in neighbours.row(i) {
            let j = j as usize;
            if j < i {
                for r in 0..4 {
                    let g = if r == 3 { gamma2 } else { 1.0 };
                    entries.push(Triplet::new(4 * i + r, 4 * j + r, -alpha * g));
                }
            }
        }
    }
    SparseColMat::try_new_from_triplets(4 * n, 4 * n, &entries).expect("entries within the matrix")
}

/// `[v 1]`.
fn homogeneous(v: [f64; 3]) -> [f64; 4] {
    [v[0], v[1], v[2], 1.0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// The sparse Cholesky solution against a dense solve of the same energy.
    #[test]
    fn the_sparse_solve_matches_a_dense_solve() {
        // a 4 × 3 grid of vertices with its edges
        let mut template = Vec::new();
        for y in 0..3 {
            for x in 0..4 {
                template.push([x as f32 * 0.3, y as f32 * 0.25, (x * y) as f32 * 0.05]);
            }
        }
        let mut edges = Vec::new();
        for y in 0..3u32 {
            for x in 0..4u32 {
                let i = y * 4 + x;
                if x < 3 {
                    edges.push([i, i + 1]);
                }
                if y < 2 {
                    edges.push([i, i + 4]);
                }
            }
        }
        let n = template.len();
        let system = AffineSystem::new(&template, &edges, 0.7);
        let w: Vec<f64> = (0..n)
            .map(|i| {
                if i % 5 == 2 {
                    0.0
                } else {
                    1.0 + i as f64 * 0.1
                }
            })
            .collect();
        let u: Vec<[f64; 3]> = (0..n)
            .map(|i| [i as f64 * 0.1, (i * i) as f64 * 0.01, 1.0 - i as f64 * 0.05])
            .collect();
        let alpha = 0.8;
        let mut x = vec![IDENTITY; n];
        system.solve(alpha, &w, &u, &mut x).unwrap();
        // dense normal equations, unknown index 4 i + r, one column per output axis
        let mut a = DMatrix::<f64>::zeros(4 * n, 4 * n);
        let mut b = DMatrix::<f64>::zeros(4 * n, 3);
        let g2 = [1.0, 1.0, 1.0, 0.49];
        for e in &edges {
            let (i, j) = (e[0] as usize, e[1] as usize);
            for r in 0..4 {
                a[(4 * i + r, 4 * i + r)] += alpha * g2[r];
                a[(4 * j + r, 4 * j + r)] += alpha * g2[r];
                a[(4 * i + r, 4 * j + r)] -= alpha * g2[r];
                a[(4 * j + r, 4 * i + r)] -= alpha * g2[r];
            }
        }
        for i in 0..n {
            let v = template[i];
            let d = [f64::from(v[0]), f64::from(v[1]), f64::from(v[2]), 1.0];
            for r in 0..4 {
                for s in 0..4 {
                    a[(4 * i + r, 4 * i + s)] += w[i] * d[r] * d[s];
                }
                for c in 0..3 {
                    b[(4 * i + r, c)] += w[i] * d[r] * u[i][c];
                }
            }
        }
        let dense = a.lu().solve(&b).expect("a non-singular system");
        for i in 0..n {
            for r in 0..4 {
                for c in 0..3 {
                    assert!(
                        (x[i][r][c] - dense[(4 * i + r, c)]).abs() < 1e-8,
                        "vertex {i} row {r} column {c}: {} vs {}",
                        x[i][r][c],
                        dense[(4 * i + r, c)]
                    );
                }
            }
        }
    }
}

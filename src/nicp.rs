//! The non-rigid step of template fitting (Allen et al. 2003; Amberg et al. 2007, optimal-step
//! non-rigid ICP): one affine transform `X_i` (4 × 3) per template vertex `v_i`, the deformed
//! vertex being `[v_i 1] X_i`, minimising
//!
//! `α Σ_edges ‖G (X_i − X_j)‖² + Σ_i w_i ‖[v_i 1] X_i − u_i‖²`,  `G = diag(1, 1, 1, γ)`,
//!
//! with `u_i` the data (and marker) targets and `w_i` their weights (zero in scan holes). The
//! normal equations `(α L ⊗ G² + Σ w_i d_i d_iᵀ) X = Σ w_i d_i u_iᵀ` are sparse (the template's
//! edges); they are solved by conjugate gradients with a 4 × 4 block-Jacobi preconditioner,
//! warm-started from the previous solution, never as a dense matrix.

use nalgebra::{Matrix4, Vector4};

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
    /// Neighbours of each vertex (CSR): `neighbours[start[v]..start[v + 1]]`.
    start: Vec<usize>,
    neighbours: Vec<u32>,
    /// Weight of the translation row in the smoothness term (γ²).
    gamma2: f64,
}

impl AffineSystem {
    /// `edges` are undirected vertex pairs of `template`, each once.
    pub fn new(template: &[[f32; 3]], edges: &[[u32; 2]], gamma: f64) -> Self {
        let n = template.len();
        let mut start = vec![0usize; n + 1];
        for e in edges {
            start[e[0] as usize + 1] += 1;
            start[e[1] as usize + 1] += 1;
        }
        for v in 0..n {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut neighbours = vec![0u32; start[n]];
        for e in edges {
            let (a, b) = (e[0] as usize, e[1] as usize);
            neighbours[fill[a]] = e[1];
            fill[a] += 1;
            neighbours[fill[b]] = e[0];
            fill[b] += 1;
        }
        Self {
            template: template.iter().map(|p| p.map(f64::from)).collect(),
            start,
            neighbours,
            gamma2: gamma * gamma,
        }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.template.len()
    }

    /// True when there are no vertices.
    pub fn is_empty(&self) -> bool {
        self.template.is_empty()
    }

    fn d(&self, i: usize) -> [f64; 4] {
        let v = self.template[i];
        [v[0], v[1], v[2], 1.0]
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

    /// `A X` for stiffness `alpha` and data weights `w`.
    fn multiply(&self, alpha: f64, w: &[f64], x: &[Affine], out: &mut [Affine]) {
        for i in 0..self.len() {
            let xi = &x[i];
            let mut acc = [[0.0; 3]; 4];
            let neighbours = &self.neighbours[self.start[i]..self.start[i + 1]];
            let degree = neighbours.len() as f64;
            for r in 0..4 {
                for c in 0..3 {
                    acc[r][c] = degree * xi[r][c];
                }
            }
            for &j in neighbours {
                let xj = &x[j as usize];
                for r in 0..4 {
                    for c in 0..3 {
                        acc[r][c] -= xj[r][c];
                    }
                }
            }
            let d = self.d(i);
            let mut dx = [0.0; 3];
            for c in 0..3 {
                dx[c] = (0..4).map(|r| d[r] * xi[r][c]).sum();
            }
            for r in 0..4 {
                let g = if r == 3 { self.gamma2 } else { 1.0 };
                for c in 0..3 {
                    out[i][r][c] = alpha * g * acc[r][c] + w[i] * d[r] * dx[c];
                }
            }
        }
    }

    /// Solves the normal equations for stiffness `alpha`, weights `w` `[n]` and targets `u`
    /// `[n]` by preconditioned conjugate gradients, starting from (and updating) `x`; stops at
    /// `max_iterations` or when every column's residual drops below `tolerance` times its
    /// right-hand side. Returns the iterations used.
    pub fn solve(
        &self,
        alpha: f64,
        w: &[f64],
        u: &[[f64; 3]],
        x: &mut [Affine],
        max_iterations: usize,
        tolerance: f64,
    ) -> usize {
        let n = self.len();
        let mut rhs = vec![[[0.0; 3]; 4]; n];
        for i in 0..n {
            let d = self.d(i);
            for r in 0..4 {
                for c in 0..3 {
                    rhs[i][r][c] = w[i] * d[r] * u[i][c];
                }
            }
        }
        let preconditioner: Vec<Matrix4<f64>> = (0..n)
            .map(|i| {
                let degree = (self.start[i + 1] - self.start[i]) as f64;
                let d = Vector4::from(self.d(i));
                let g = Matrix4::from_diagonal(&Vector4::new(1.0, 1.0, 1.0, self.gamma2));
                let block = g * (alpha * degree) + d * d.transpose() * w[i];
                block.try_inverse().unwrap_or_else(|| {
                    Matrix4::from_diagonal(&block.diagonal().map(|v| 1.0 / v.max(1e-30)))
                })
            })
            .collect();
        let precondition = |r: &[Affine], z: &mut [Affine]| {
            for i in 0..n {
                for c in 0..3 {
                    let v = Vector4::new(r[i][0][c], r[i][1][c], r[i][2][c], r[i][3][c]);
                    let p = preconditioner[i] * v;
                    for row in 0..4 {
                        z[i][row][c] = p[row];
                    }
                }
            }
        };
        let dot = |a: &[Affine], b: &[Affine]| {
            let mut s = [0.0; 3];
            for (ai, bi) in a.iter().zip(b) {
                for r in 0..4 {
                    for c in 0..3 {
                        s[c] += ai[r][c] * bi[r][c];
                    }
                }
            }
            s
        };
        let mut residual = vec![[[0.0; 3]; 4]; n];
        self.multiply(alpha, w, x, &mut residual);
        for (r, b) in residual.iter_mut().zip(&rhs) {
            for row in 0..4 {
                for c in 0..3 {
                    r[row][c] = b[row][c] - r[row][c];
                }
            }
        }
        let target: Vec<f64> = dot(&rhs, &rhs)
            .iter()
            .map(|b| (tolerance * tolerance * b).max(1e-300))
            .collect();
        let mut z = vec![[[0.0; 3]; 4]; n];
        precondition(&residual, &mut z);
        let mut p = z.clone();
        let mut rz = dot(&residual, &z);
        let mut ap = vec![[[0.0; 3]; 4]; n];
        for iteration in 0..max_iterations {
            let rr = dot(&residual, &residual);
            if (0..3).all(|c| rr[c] <= target[c]) {
                return iteration;
            }
            self.multiply(alpha, w, &p, &mut ap);
            let pap = dot(&p, &ap);
            let step: [f64; 3] =
                std::array::from_fn(|c| if pap[c] > 0.0 { rz[c] / pap[c] } else { 0.0 });
            for i in 0..n {
                for row in 0..4 {
                    for c in 0..3 {
                        x[i][row][c] += step[c] * p[i][row][c];
                        residual[i][row][c] -= step[c] * ap[i][row][c];
                    }
                }
            }
            precondition(&residual, &mut z);
            let rz_new = dot(&residual, &z);
            let beta: [f64; 3] =
                std::array::from_fn(|c| if rz[c] > 0.0 { rz_new[c] / rz[c] } else { 0.0 });
            for i in 0..n {
                for row in 0..4 {
                    for c in 0..3 {
                        p[i][row][c] = z[i][row][c] + beta[c] * p[i][row][c];
                    }
                }
            }
            rz = rz_new;
        }
        max_iterations
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// The conjugate-gradient solution against a dense solve of the same energy.
    #[test]
    fn conjugate_gradients_match_a_dense_solve() {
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
        system.solve(alpha, &w, &u, &mut x, 2000, 1e-12);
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

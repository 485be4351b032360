//! Thin PCA in f64: the eigenproblem of the k × k Gram matrix instead of a 3n × 3n covariance.

use nalgebra::{DMatrix, SymmetricEigen};

/// Principal directions of a set of centred samples.
pub(crate) struct ThinPca {
    /// Orthonormal principal directions as columns, `D × r`, ordered by decreasing variance.
    pub directions: DMatrix<f64>,
    /// Variance along each direction (squared singular value / (k − 1)), `[r]`, decreasing.
    pub variances: Vec<f64>,
    /// Total variance of the data (sum over all directions), the denominator of explained variance.
    pub total_variance: f64,
}

/// Eigenvalues below this fraction of the largest are the numerical null space (rank ≤ k − 1).
const RANK_TOLERANCE: f64 = 1e-12;

/// PCA of `centred` (`D × k`, one centred sample per column, k ≥ 2) through the Gram matrix
/// `G = XᵀX` (k × k): with `G v = λ v`, `u = X v / √λ` is a unit principal direction. Costs
/// O(D k²) time and O(D k) memory; a 3n × 3n matrix is never formed.
pub(crate) fn thin_pca(centred: &DMatrix<f64>) -> ThinPca {
    let k = centred.ncols();
    let gram = centred.transpose() * centred;
    let eigen = SymmetricEigen::new(gram);
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let largest = eigen.eigenvalues[order[0]].max(0.0);
    let kept: Vec<usize> =
        order.into_iter().filter(|&i| largest > 0.0 && eigen.eigenvalues[i] > largest * RANK_TOLERANCE).collect();
    let denominator = (k - 1) as f64;
    let total_variance = eigen.eigenvalues.iter().map(|&l| l.max(0.0)).sum::<f64>() / denominator;
    let mut directions = DMatrix::zeros(centred.nrows(), kept.len());
    let mut variances = Vec::with_capacity(kept.len());
    for (column, &i) in kept.iter().enumerate() {
        let lambda = eigen.eigenvalues[i];
        let mut u = centred * eigen.eigenvectors.column(i) / lambda.sqrt();
        // Re-orthogonalise against the previous directions (one modified Gram-Schmidt pass) so that
        // the small components stay orthonormal to f64 precision, then fix the sign: the entry of
        // largest magnitude is positive, so the same data always gives the same sliders.
        for previous in 0..column {
            let p = directions.column(previous);
            let dot = p.dot(&u);
            u -= p * dot;
        }
        u /= u.norm();
        let pivot = u.iamax();
        if u[pivot] < 0.0 {
            u = -u;
        }
        directions.set_column(column, &u);
        variances.push(lambda / denominator);
    }
    ThinPca { directions, variances, total_variance }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plain reference: eigen-decomposition of the D × D covariance (small D only).
    #[test]
    fn matches_the_covariance_eigenproblem() {
        let (d, k) = (9, 6);
        let mut x = DMatrix::from_fn(d, k, |r, c| ((r * 7 + c * 13) % 11) as f64 * 0.1 + (r as f64 * c as f64).sin());
        let mean = x.column_mean();
        for mut column in x.column_iter_mut() {
            column -= &mean;
        }
        let pca = thin_pca(&x);
        let covariance = &x * x.transpose() / (k - 1) as f64;
        let mut reference: Vec<f64> = SymmetricEigen::new(covariance.clone()).eigenvalues.iter().copied().collect();
        reference.sort_by(|a, b| b.total_cmp(a));
        assert_eq!(pca.variances.len(), k - 1, "rank of k centred samples is k - 1");
        for (i, v) in pca.variances.iter().enumerate() {
            assert!((v - reference[i]).abs() < 1e-10 * reference[0], "variance {i}: {v} vs {}", reference[i]);
            let u = pca.directions.column(i);
            let cu = &covariance * u;
            assert!((cu - u * *v).norm() < 1e-9, "direction {i} is an eigenvector");
        }
        let gram = pca.directions.transpose() * &pca.directions;
        assert!((gram - DMatrix::identity(k - 1, k - 1)).amax() < 1e-12);
        assert!((pca.total_variance - covariance.trace()).abs() < 1e-10);
    }
}

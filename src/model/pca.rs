//! Thin PCA in f64: the eigenproblem of the k × k Gram matrix instead of a 3n × 3n covariance.

use nalgebra::{DMatrix, SymmetricEigen};

/// Principal directions of k centred samples, expressed as combinations of the samples.
pub(crate) struct ThinPca {
    /// `k × r`: direction `i` is `X · combinations.column(i)` for the data matrix `X` (`D × k`)
    /// whose Gram matrix was given. The directions are orthonormal and ordered by decreasing
    /// variance.
    pub combinations: DMatrix<f64>,
    /// Variance along each direction (eigenvalue / (k − 1)), `[r]`, decreasing.
    pub variances: Vec<f64>,
    /// Total variance of the data, the denominator of explained variance.
    pub total_variance: f64,
}

/// Eigenvalues below this fraction of the largest are the numerical null space (rank ≤ k − 1).
const RANK_TOLERANCE: f64 = 1e-12;

/// PCA from the Gram matrix `G = XᵀX` (k × k, k ≥ 2) of centred samples: with `G v = λ v`,
/// `u = X v / √λ` is a unit principal direction. Only `G` is needed, so the cost is O(D k²) to
/// form it and O(k³) here; a D × D matrix is never formed.
///
/// `keep` is given the variance fractions of all non-null directions (decreasing) and says how
/// many to return.
pub(crate) fn thin_pca(gram: DMatrix<f64>, keep: impl FnOnce(&[f64]) -> usize) -> ThinPca {
    let k = gram.ncols();
    let eigen = SymmetricEigen::new(gram.clone());
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let largest = eigen.eigenvalues[order[0]].max(0.0);
    let nonnull: Vec<usize> = order
        .into_iter()
        .filter(|&i| largest > 0.0 && eigen.eigenvalues[i] > largest * RANK_TOLERANCE)
        .collect();
    let denominator = (k - 1) as f64;
    let total_variance = eigen.eigenvalues.iter().map(|&l| l.max(0.0)).sum::<f64>() / denominator;
    let fractions: Vec<f64> = nonnull
        .iter()
        .map(|&i| eigen.eigenvalues[i] / denominator / total_variance)
        .collect();
    let kept = &nonnull[..keep(&fractions).min(nonnull.len())];
    let mut combinations = DMatrix::zeros(k, kept.len());
    let mut variances = Vec::with_capacity(kept.len());
    for (column, &i) in kept.iter().enumerate() {
        let lambda = eigen.eigenvalues[i];
        // Sign: the body with the largest score along the direction scores positive. Scores are
        // per body, so the sign does not depend on which vertices were sampled.
        let scores = eigen.eigenvectors.column(i);
        let sign = if scores[scores.iamax()] < 0.0 {
            -1.0
        } else {
            1.0
        };
        let mut a = scores * (sign / lambda.sqrt());
        // One modified Gram-Schmidt pass in the metric of G (<a, b> = aᵀ G b = <Xa, Xb>), so the
        // small directions stay orthonormal to f64 precision.
        for previous in 0..column {
            let p = combinations.column(previous);
            let dot = (p.transpose() * &gram * &a)[0];
            a -= p * dot;
        }
        let norm = (a.transpose() * &gram * &a)[0].sqrt();
        combinations.set_column(column, &(a / norm));
        variances.push(lambda / denominator);
    }
    ThinPca {
        combinations,
        variances,
        total_variance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plain reference: eigen-decomposition of the D × D covariance (small D only).
    #[test]
    fn matches_the_covariance_eigenproblem() {
        let (d, k) = (9, 6);
        let mut x = DMatrix::from_fn(d, k, |r, c| {
            ((r * 7 + c * 13) % 11) as f64 * 0.1 + (r as f64 * c as f64).sin()
        });
        let mean = x.column_mean();
        for mut column in x.column_iter_mut() {
            column -= &mean;
        }
        let pca = thin_pca(x.tr_mul(&x), |f| f.len());
        let directions = &x * &pca.combinations;
        let covariance = &x * x.transpose() / (k - 1) as f64;
        let mut reference: Vec<f64> = SymmetricEigen::new(covariance.clone())
            .eigenvalues
            .iter()
            .copied()
            .collect();
        reference.sort_by(|a, b| b.total_cmp(a));
        assert_eq!(
            pca.variances.len(),
            k - 1,
            "rank of k centred samples is k - 1"
        );
        for (i, v) in pca.variances.iter().enumerate() {
            assert!(
                (v - reference[i]).abs() < 1e-10 * reference[0],
                "variance {i}: {v} vs {}",
                reference[i]
            );
            let u = directions.column(i);
            assert!(
                (&covariance * u - u * *v).norm() < 1e-9,
                "direction {i} is an eigenvector"
            );
        }
        let gram = directions.transpose() * &directions;
        assert!((gram - DMatrix::identity(k - 1, k - 1)).amax() < 1e-12);
        assert!((pca.total_variance - covariance.trace()).abs() < 1e-10);
    }
}

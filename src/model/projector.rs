//! Projecting meshes onto a model: the least-squares basis and its factorisation, prepared once
//! for any number of meshes.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use crate::core::{first_non_finite, vertex_errors};

use super::body_model::{BodyModel, BodyModelError, Projection};

/// [`BodyModel::project`] prepared once: each component at full resolution scaled by σ (so the
/// unknowns are in σ units), `3n × m` in f64, and the factorised normal equations. Projecting a
/// mesh then costs one `Bᵀ r` and one evaluation.
pub struct Projector<'a> {
    model: &'a BodyModel,
    basis: DMatrix<f64>,
    solve: NormalSolve,
}

/// How the normal equations `BᵀB c = Bᵀ r` are solved.
enum NormalSolve {
    Cholesky(Cholesky<f64, Dyn>),
    /// For a rank-deficient basis.
    PseudoInverse(DMatrix<f64>),
}

impl BodyModel {
    /// A [`Projector`] for this model.
    ///
    /// # Errors
    /// [`BodyModelError::SingularProjection`] when the normal equations cannot be solved.
    pub fn projector(&self) -> Result<Projector<'_>, BodyModelError> {
        let (n, m) = (self.vertex_count(), self.component_count());
        let mut basis = DMatrix::<f64>::zeros(3 * n, m);
        for i in 0..m {
            let column = self.full_component(i, self.std_devs()[i]);
            for (r, value) in column.as_flattened().iter().enumerate() {
                basis[(r, i)] = f64::from(*value);
            }
        }
        let normal = basis.tr_mul(&basis);
        let solve = match normal.clone().cholesky() {
            Some(cholesky) => NormalSolve::Cholesky(cholesky),
            None => NormalSolve::PseudoInverse(
                normal
                    .pseudo_inverse(1e-12)
                    .map_err(BodyModelError::SingularProjection)?,
            ),
        };
        Ok(Projector {
            model: self,
            basis,
            solve,
        })
    }
}

impl Projector<'_> {
    /// See [`BodyModel::project`].
    ///
    /// # Errors
    /// [`BodyModelError::VertexCount`] for a mesh of another vertex count,
    /// [`BodyModelError::NonFiniteInput`] for a NaN or infinite coordinate.
    pub fn project(&self, positions: &[[f32; 3]]) -> Result<Projection, BodyModelError> {
        let model = self.model;
        let n = model.vertex_count();
        if positions.len() != n {
            return Err(BodyModelError::VertexCount {
                found: positions.len(),
                expected: n,
            });
        }
        if first_non_finite(positions).is_some() {
            return Err(BodyModelError::NonFiniteInput("a mesh vertex"));
        }
        let residual = DVector::<f64>::from_iterator(
            3 * n,
            positions
                .as_flattened()
                .iter()
                .zip(model.mean().as_flattened())
                .map(|(x, m)| f64::from(x - m)),
        );
        let rhs = self.basis.tr_mul(&residual);
        let solution = match &self.solve {
            NormalSolve::Cholesky(cholesky) => cholesky.solve(&rhs),
            NormalSolve::PseudoInverse(inverse) => inverse * rhs,
        };
        let coefficients: Vec<f32> = solution.iter().map(|&c| c as f32).collect();
        let reconstruction = model.evaluate_to_vec(&coefficients)?;
        let (mean_error, max_error, rms_error) = vertex_errors(positions, &reconstruction);
        Ok(Projection {
            coefficients,
            mean_error,
            max_error,
            rms_error,
        })
    }
}

//! A body model restricted to some of its vertices (a level of detail's), with its components
//! baked at those vertices: evaluating costs in proportion to the vertices kept.

use crate::geometry::{LodError, LodMesh, NormalScratch, NormalSolver, RenderLayout};

use super::body_model::{BodyModel, BodyModelError, accumulate_components, check_coefficients};

/// The model at a subset of its vertices: mean and components (through the upsampling map when
/// the model is sampled) baked there, `3 v m` floats. Evaluates to the same positions as
/// [`BodyModel::evaluate`] at those vertices (to rounding).
#[derive(Clone, Debug, PartialEq)]
pub struct SubsetModel {
    vertices: Vec<u32>,
    mean: Vec<[f32; 3]>,
    /// Component-major, `[m][3 v]`, unit components (scaled by σ at evaluation).
    basis: Vec<f32>,
    std_devs: Vec<f32>,
}

impl BodyModel {
    /// The levels of detail of this model's mesh at `ratios` of its triangles: its mean body,
    /// with the mean's welded normals as the simplifier's attributes, simplified over `layout`
    /// (the model's render layout) by [`LodMesh::simplify`].
    ///
    /// # Errors
    /// As [`LodMesh::simplify`].
    pub fn levels_of_detail(
        &self,
        layout: &RenderLayout,
        ratios: &[f32],
    ) -> Result<Vec<LodMesh>, LodError> {
        let mut normals = vec![[0.0; 3]; self.vertex_count()];
        NormalSolver::new(self.topology()).compute(
            self.mean(),
            &mut NormalScratch::default(),
            &mut normals,
        );
        LodMesh::simplify(layout, self.mean(), &normals, ratios)
    }

    /// This model at `vertices` (model vertex indices, in the order the output will have).
    ///
    /// # Errors
    /// [`BodyModelError::VertexCount`] when a vertex is not below [`Self::vertex_count`] (found
    /// is the bad index).
    pub fn subset(&self, vertices: &[u32]) -> Result<SubsetModel, BodyModelError> {
        if let Some(&bad) = vertices
            .iter()
            .find(|&&v| v as usize >= self.vertex_count())
        {
            return Err(BodyModelError::VertexCount {
                found: bad as usize,
                expected: self.vertex_count(),
            });
        }
        let mean = vertices.iter().map(|&v| self.mean()[v as usize]).collect();
        let mut basis = Vec::with_capacity(3 * vertices.len() * self.component_count());
        for i in 0..self.component_count() {
            let component = self.full_component(i, 1.0);
            basis.extend(vertices.iter().flat_map(|&v| component[v as usize]));
        }
        Ok(SubsetModel {
            vertices: vertices.to_vec(),
            mean,
            basis,
            std_devs: self.std_devs().to_vec(),
        })
    }
}

impl SubsetModel {
    /// The model vertices kept, in output order.
    #[must_use]
    pub fn vertices(&self) -> &[u32] {
        &self.vertices
    }

    /// Number of vertices kept.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.vertices.len()
    }

    /// A body at the kept vertices into `out` (`[v]` positions, model units); coefficients as
    /// for [`BodyModel::evaluate`]. Allocates nothing.
    ///
    /// # Errors
    /// As [`BodyModel::evaluate`]: too many, non-finite or out-of-range coefficients, or `out`
    /// of the wrong length.
    pub fn evaluate(
        &self,
        coefficients: &[f32],
        out: &mut [[f32; 3]],
    ) -> Result<(), BodyModelError> {
        check_coefficients(coefficients, self.std_devs.len())?;
        if out.len() != self.vertices.len() {
            return Err(BodyModelError::VertexCount {
                found: out.len(),
                expected: self.vertices.len(),
            });
        }
        out.copy_from_slice(&self.mean);
        accumulate_components(
            out.as_flattened_mut(),
            &self.basis,
            coefficients,
            &self.std_devs,
        );
        Ok(())
    }
}

//! An item's levels of detail: the same simplifier as the body's, over the item on the mean body,
//! so a body drawn at a coarse level wears a garment of about the same share of its triangles.

use crate::geometry::{LodError, LodMesh, NormalScratch, NormalSolver, RenderLayout};
use crate::model::BodyModel;

use super::item::{Proxy, ProxyError};

impl Proxy {
    /// The item simplified to each of `ratios` (fractions of its triangles, decreasing, e.g. the
    /// body's [`DEFAULT_LOD_RATIOS`](crate::geometry::DEFAULT_LOD_RATIOS)) over `layout` (its
    /// render layout, [`RenderLayout::new`] of its topology), on `model`'s mean body with its
    /// welded normals: each level's vertices are a subset of the item's, so any body's item
    /// evaluates at them exactly ([`LodMesh::gather`]).
    ///
    /// # Errors
    /// [`ProxyError`] when the item does not fit the model; a bad ratio as [`LodError`] inside
    /// [`ItemLodError::Lod`].
    ///
    /// # Panics
    /// Never for a validated model (its mean body always evaluates).
    pub fn levels_of_detail(
        &self,
        model: &BodyModel,
        layout: &RenderLayout,
        ratios: &[f32],
    ) -> Result<Vec<LodMesh>, ItemLodError> {
        let base = model
            .evaluate_base(&[])
            .expect("a validated model evaluates its mean body");
        let positions = self.evaluate_to_vec(&base)?;
        let mut normals = vec![[0.0; 3]; positions.len()];
        NormalSolver::new(self.topology()).compute(
            &positions,
            &mut NormalScratch::default(),
            &mut normals,
        );
        Ok(LodMesh::simplify(layout, &positions, &normals, ratios)?)
    }
}

/// Why an item's levels of detail could not be made.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ItemLodError {
    /// The item does not fit the model.
    #[error(transparent)]
    Item(#[from] ProxyError),
    /// The ratios are not valid levels.
    #[error(transparent)]
    Lod(#[from] LodError),
}

//! An item as morph targets of its body's components: an item vertex is linear in the base
//! mesh, and the base mesh in the coefficients, so the item's targets follow from the body's.

use crate::geometry::NormalSolver;
use crate::model::{BodyModel, MorphTargets};

use super::item::{Proxy, ProxyError};

impl Proxy {
    /// The item on `model`'s mean body with one target per component (one σ each, like
    /// [`BodyModel::morph_targets`]): target i moves vertex k by `Σₘ wₘ·ΔV[iₘ] + d ∘ ΔS`, `ΔV`
    /// the base mesh's change (vertices and helper points) and `ΔS` the scale's. The scale
    /// `|V[a] − V[b]| / s` is linear while the pair keeps its order along its axis, as it does
    /// for any plausible body, so these targets give the item exactly as
    /// [`Self::evaluate`] does for every such body (to f32 rounding). Normals are linearised.
    ///
    /// # Panics
    /// Never for a validated model (its mean body always evaluates).
    pub fn morph_targets(&self, model: &BodyModel) -> Result<MorphTargets, ProxyError> {
        let base = model
            .evaluate_base(&[])
            .expect("a validated model evaluates its mean body");
        self.check_base(base.len())?;
        let positions = self.evaluate_to_vec(&base)?;
        let n = model.vertex_count();
        let parts = self.parts();
        // the sign of each scale pair's difference on the mean (kept by every plausible body)
        let sign: [f32; 3] = std::array::from_fn(|axis| match &parts.scale[axis] {
            Some(s) if base[s.a as usize][axis] < base[s.b as usize][axis] => -1.0,
            _ => 1.0,
        });
        let mut moved = vec![[0.0f32; 3]; base.len()];
        let deltas = (0..model.component_count())
            .map(|i| {
                moved[..n].copy_from_slice(&model.full_component(i, model.std_devs()[i]));
                if let Some(helpers) = model.helpers() {
                    let h = helpers.len();
                    let direction = &helpers.points.directions[i * 3 * h..(i + 1) * 3 * h];
                    for (m, d) in moved[n..].iter_mut().zip(direction.chunks_exact(3)) {
                        *m = [d[0], d[1], d[2]];
                    }
                }
                let scale: [f32; 3] = std::array::from_fn(|axis| match &parts.scale[axis] {
                    Some(s) => {
                        sign[axis] * (moved[s.a as usize][axis] - moved[s.b as usize][axis])
                            / s.reference
                    }
                    None => 0.0,
                });
                parts
                    .refs
                    .iter()
                    .map(|r| {
                        std::array::from_fn(|a| {
                            (0..3)
                                .map(|k| r.weights[k] * moved[r.vertices[k] as usize][a])
                                .sum::<f32>()
                                + scale[a] * r.offset[a]
                        })
                    })
                    .collect()
            })
            .collect();
        Ok(MorphTargets::with_normals(
            positions,
            deltas,
            &NormalSolver::new(self.topology()),
        ))
    }
}

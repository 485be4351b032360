//! Skin weights of an item's vertices, derived from the body's through its references
//! (MakeHuman's `getVertexWeights`), and the skin weights of a whole base mesh.

use crate::geometry::Surface;
use crate::model::{BodyModel, MAX_INFLUENCES, SkinInfluences};

use super::item::{Proxy, ProxyError};

/// Contributions this small or smaller (negative ones included) are dropped, as MakeHuman does.
const SMALLEST_CONTRIBUTION: f32 = 1e-4;

/// The skin weights of every base vertex of `model`, `[n + h]`: its rig's, then its helper
/// points' own, or, for a model whose helpers have none, those of the body vertex nearest to each
/// helper on the mean body. `None` for a model without a rig.
#[must_use]
pub fn base_skin(model: &BodyModel) -> Option<Vec<SkinInfluences>> {
    let rig = model.rig()?;
    let mut skin = rig.skin.clone();
    if let Some(helpers) = model.helpers() {
        match &helpers.skin {
            Some(own) => skin.extend_from_slice(own),
            None => {
                let surface = Surface::new(model.mean(), &model.topology().triangles());
                skin.extend(
                    helpers
                        .points
                        .mean
                        .iter()
                        .map(|p| rig.skin[surface.nearest_vertex(p)]),
                );
            }
        }
    }
    Some(skin)
}

impl Proxy {
    /// Skin weights of every item vertex, `[v]`, from `base_skin` (`[≥ base]`, e.g.
    /// [`base_skin`]): bone `b` of vertex `k` gets `Σₘ wₘ·W_b(iₘ)` over its references;
    /// contributions ≤ 1e-4 (negative ones included) are dropped like MakeHuman does, then the
    /// four largest are kept and normalised to sum 1. A vertex left with nothing takes its
    /// first reference's weights.
    pub fn skin(&self, base_skin: &[SkinInfluences]) -> Result<Vec<SkinInfluences>, ProxyError> {
        self.check_base(base_skin.len())?;
        Ok(self
            .refs()
            .iter()
            .map(|r| {
                let skins = r.vertices.map(|i| &base_skin[i as usize]);
                blend(skins, r.weights)
            })
            .collect())
    }
}

/// Skin weights of an item's vertices taken from the body surface under each of them, `[v]`:
/// the body triangle closest to the vertex at rest (`item` `[v]`, on `body` `[n]` with
/// `topology`), its corners' weights (`body_skin` `[n]`) blended by the barycentric weights of the
/// closest point, the four largest kept and normalised. A garment skinned so moves with the skin
/// it covers, also where its references are helper points whose weights differ from the skin's
/// (the tights of MakeHuman's suits).
#[must_use]
pub fn surface_skin(
    body: &[[f32; 3]],
    topology: &crate::core::MeshTopology,
    body_skin: &[SkinInfluences],
    item: &[[f32; 3]],
) -> Vec<SkinInfluences> {
    use glam::Vec3;
    let triangles = topology.triangles();
    let surface = Surface::new(body, &triangles);
    item.iter()
        .map(|p| {
            let Some(hit) = surface.closest(p, 8) else {
                return body_skin[surface.nearest_vertex(p)];
            };
            let corners = triangles[hit.triangle];
            let [a, b, c] = corners.map(|v| Vec3::from(body[v as usize]));
            let weights = super::bind::barycentric(Vec3::from(hit.point), a, b, c);
            blend(corners.map(|v| &body_skin[v as usize]), weights)
        })
        .collect()
}

/// `Σₖ wₖ·skinₖ`, the four largest influences normalised (the first's when none is positive).
fn blend(skins: [&SkinInfluences; 3], weights: [f32; 3]) -> SkinInfluences {
    let mut bones = [(0u16, 0.0f32); 3 * MAX_INFLUENCES];
    let mut used = 0;
    for (of, &w) in skins.iter().zip(&weights) {
        for (&bone, &weight) in of.bones.iter().zip(&of.weights) {
            if weight == 0.0 {
                continue;
            }
            match bones[..used].iter_mut().find(|(b, _)| *b == bone) {
                Some((_, total)) => *total += w * weight,
                None => {
                    bones[used] = (bone, w * weight);
                    used += 1;
                }
            }
        }
    }
    let kept = &mut bones[..used];
    kept.sort_by(|x, y| y.1.total_cmp(&x.1));
    let mut out = SkinInfluences {
        bones: [0; MAX_INFLUENCES],
        weights: [0.0; MAX_INFLUENCES],
    };
    let strong = kept.iter().filter(|(_, w)| *w > SMALLEST_CONTRIBUTION);
    for (slot, &(bone, weight)) in strong.take(MAX_INFLUENCES).enumerate() {
        out.bones[slot] = bone;
        out.weights[slot] = weight;
    }
    let total: f32 = out.weights.iter().sum();
    if total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return *skins[0];
    }
    for w in &mut out.weights {
        *w /= total;
    }
    out
}

//! What a set of worn items hides, by MakeHuman's rule: layers from the outermost `z_depth`
//! in, each hiding what its `delete_verts` covers on the body and on the layers below it.

use glam::Vec3;

use crate::core::MeshTopology;
use crate::geometry::Surface;

use super::item::Proxy;

/// The faces left to draw when a body wears some items.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OutfitMask {
    /// Per base vertex (the body's, then its helper points), whether an item hides it.
    pub hidden: Vec<bool>,
    /// Per body face (in the body topology's face order), whether it is drawn.
    pub body_faces: Vec<bool>,
    /// Per worn item (in the order given), per item face, whether it is drawn.
    pub item_faces: Vec<Vec<bool>>,
}

impl OutfitMask {
    /// Body faces hidden under the items.
    #[must_use]
    pub fn hidden_body_faces(&self) -> usize {
        self.body_faces.iter().filter(|drawn| !**drawn).count()
    }

    /// Faces of item `i` hidden under outer items.
    ///
    /// # Panics
    /// If `i` is not one of the items.
    #[must_use]
    pub fn hidden_item_faces(&self, i: usize) -> usize {
        self.item_faces[i].iter().filter(|drawn| !**drawn).count()
    }
}

/// The mask of a body with topology `body` (its `n` vertices) and `base` base vertices wearing
/// `items` (each checked against `base` by the caller), MakeHuman's rule: walking the items from
/// the highest `z_depth` down (ties in the order given), each item first loses the vertices that
/// hang on base vertices hidden so far (a copy of one vertex when that one is hidden, a
/// three-reference vertex when fewer than two of its references are visible), then hides its own
/// `delete_verts`. A face — of the body or of an item — is hidden when all of its vertices are.
#[must_use]
pub fn outfit_mask(body: &MeshTopology, base: usize, items: &[&Proxy]) -> OutfitMask {
    outfit_mask_with(body, base, items, &[])
}

/// [`outfit_mask`] where item `i` also hides the base vertices `also_hidden[i]` (e.g. its
/// [`covered_skin`]) as if they were in its `delete_verts`; items past `also_hidden`'s end hide
/// only their own.
#[must_use]
pub fn outfit_mask_with(
    body: &MeshTopology,
    base: usize,
    items: &[&Proxy],
    also_hidden: &[&[u32]],
) -> OutfitMask {
    let mut hidden = vec![false; base];
    let mut order: Vec<usize> = (0..items.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(items[i].z_depth()));
    let mut item_faces = vec![Vec::new(); items.len()];
    for i in order {
        let item = items[i];
        let vertex_hidden: Vec<bool> = item
            .refs()
            .iter()
            .map(|r| {
                let visible = r
                    .vertices
                    .iter()
                    .filter(|&&v| !hidden.get(v as usize).copied().unwrap_or(false))
                    .count();
                visible < 2
            })
            .collect();
        item_faces[i] = faces_drawn(item.topology(), &vertex_hidden);
        let also = also_hidden.get(i).copied().unwrap_or_default();
        for &v in item.delete_verts().iter().chain(also) {
            if let Some(h) = hidden.get_mut(v as usize) {
                *h = true;
            }
        }
    }
    OutfitMask {
        body_faces: faces_drawn(body, &hidden),
        item_faces,
        hidden,
    }
}

/// Per face of `topology`, whether any of its vertices is not hidden.
fn faces_drawn(topology: &MeshTopology, hidden: &[bool]) -> Vec<bool> {
    topology
        .faces()
        .map(|(start, arity)| {
            topology.indices[start..start + arity]
                .iter()
                .any(|&v| !hidden.get(v as usize).copied().unwrap_or(false))
        })
        .collect()
}

/// How close to an item a body vertex must lie to be covered by it ([`covered_skin`]), model
/// units: up to `behind` behind the item's surface, or up to `in_front` in front of it (skin that
/// pokes through a tight garment at rest, which the garment's push-out would otherwise have to
/// clear in every pose).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoverBand {
    /// How far behind the item a covered vertex may lie.
    pub behind: f32,
    /// How far in front of the item a covered vertex may lie.
    pub in_front: f32,
}

impl CoverBand {
    /// 2 cm behind, 1 cm in front: on the shipped suits this keeps skin from showing through
    /// while walking (docs/results.md, "Skin through clothes").
    pub const GARMENT: Self = Self {
        behind: 0.02,
        in_front: 0.01,
    };
}

/// The body vertices an item covers: those of `body` (`[n]`) within `band` of the item's
/// surface (`item` `[v]` with `topology`, on the same body), judged by the closest point on the
/// item — a point on the item's open border (a cuff, a collar) covers nothing, so the skin
/// beyond an opening stays. Ascending; empty when the topology indexes past `item` (the item's
/// own validation reports it). Hiding these as well as an item's `delete_verts`
/// ([`outfit_mask_with`]) keeps skin the item nearly touches from showing through it once the
/// body moves.
#[must_use]
pub fn covered_skin(
    body: &[[f32; 3]],
    item: &[[f32; 3]],
    topology: &MeshTopology,
    band: CoverBand,
) -> Vec<u32> {
    let triangles = topology.triangles();
    if triangles
        .iter()
        .flatten()
        .any(|&v| v as usize >= item.len())
    {
        return Vec::new();
    }
    let surface = Surface::new(item, &triangles);
    (0..body.len() as u32)
        .filter(|&v| {
            let p = body[v as usize];
            surface.closest(&p, 8).is_some_and(|hit| {
                let normal = Vec3::from(surface.triangle_normal(hit.triangle));
                let in_front = normal.dot(Vec3::from(p) - Vec3::from(hit.point));
                !hit.on_border
                    && hit.distance <= band.behind.max(band.in_front)
                    && (-band.behind..=band.in_front).contains(&in_front)
            })
        })
        .collect()
}

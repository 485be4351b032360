//! What a set of worn items hides, by MakeHuman's rule: layers from the outermost `z_depth`
//! in, each hiding what its `delete_verts` covers on the body and on the layers below it.

use crate::core::MeshTopology;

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
        for &v in item.delete_verts() {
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

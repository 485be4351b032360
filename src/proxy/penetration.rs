//! How much of an item lies inside the body: the figure that shows as skin poking through.

use glam::Vec3;

use crate::core::MeshTopology;
use crate::geometry::Surface;

/// Item vertices inside a body, against the whole body and against its drawn faces only.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Penetration {
    /// Item vertices measured.
    pub vertices: usize,
    /// Those behind the body surface (closest body triangle facing away from them).
    pub inside: usize,
    /// Those behind a body face that is drawn (skin that would show through the item).
    pub inside_drawn: usize,
    /// The deepest of those behind a drawn face, model units (0 for none).
    pub deepest_drawn: f32,
}

impl Penetration {
    /// `inside` as a share of the vertices.
    #[must_use]
    pub fn inside_share(&self) -> f32 {
        self.inside as f32 / self.vertices.max(1) as f32
    }

    /// `inside_drawn` as a share of the vertices.
    #[must_use]
    pub fn inside_drawn_share(&self) -> f32 {
        self.inside_drawn as f32 / self.vertices.max(1) as f32
    }
}

/// The vertices of `item` that lie inside the body `body` (`[n]`, with `topology`), each judged
/// by its closest body triangle: inside when it is more than `tolerance` behind that triangle's
/// plane. `drawn` (`[faces]`, e.g. [`super::OutfitMask::body_faces`]) tells which body faces
/// are drawn; the body must be closed for "inside" to mean inside.
#[must_use]
pub fn penetration(
    body: &[[f32; 3]],
    topology: &MeshTopology,
    drawn: &[bool],
    item: &[[f32; 3]],
    tolerance: f32,
) -> Penetration {
    let triangles = topology.triangles();
    let face_of: Vec<usize> = topology
        .faces()
        .enumerate()
        .flat_map(|(face, (_, arity))| std::iter::repeat_n(face, arity - 2))
        .collect();
    let surface = Surface::new(body, &triangles);
    let mut out = Penetration {
        vertices: item.len(),
        ..Penetration::default()
    };
    for p in item {
        let Some(hit) = surface.closest(p, 8) else {
            continue;
        };
        let normal = Vec3::from(surface.triangle_normal(hit.triangle));
        let depth = -normal.dot(Vec3::from(*p) - Vec3::from(hit.point));
        if depth > tolerance {
            out.inside += 1;
            if drawn.get(face_of[hit.triangle]).copied().unwrap_or(true) {
                out.inside_drawn += 1;
                out.deepest_drawn = out.deepest_drawn.max(depth);
            }
        }
    }
    out
}

//! How much of an item lies inside the body — the figure that shows as skin poking through —
//! and pushing it out.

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

/// A body's surface prepared for inside tests: its triangles, which face each belongs to, and
/// which faces are drawn. Build it once per body shape, query it for every item.
pub struct BodySurface<'a> {
    surface: Surface,
    face_of: Vec<usize>,
    drawn: &'a [bool],
}

/// Where an item vertex is against the body.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Depth {
    /// How far behind the closest triangle's plane (negative: in front).
    depth: f32,
    /// The closest point and that triangle's outward normal.
    point: Vec3,
    normal: Vec3,
    /// Whether the triangle's face is drawn.
    drawn: bool,
}

impl<'a> BodySurface<'a> {
    /// The body `body` (`[n]`, with `topology`, which must be closed for "inside" to mean
    /// inside); `drawn` (`[faces]`, e.g. [`super::OutfitMask::body_faces`]) tells which faces are
    /// drawn (all of them when it is shorter).
    #[must_use]
    pub fn new(body: &[[f32; 3]], topology: &MeshTopology, drawn: &'a [bool]) -> Self {
        let face_of = topology
            .faces()
            .enumerate()
            .flat_map(|(face, (_, arity))| std::iter::repeat_n(face, arity - 2))
            .collect();
        Self {
            surface: Surface::new(body, &topology.triangles()),
            face_of,
            drawn,
        }
    }

    fn depth(&self, p: &[f32; 3]) -> Option<Depth> {
        let hit = self.surface.closest(p, 8)?;
        let normal = Vec3::from(self.surface.triangle_normal(hit.triangle));
        let point = Vec3::from(hit.point);
        Some(Depth {
            depth: -normal.dot(Vec3::from(*p) - point),
            point,
            normal,
            drawn: self
                .drawn
                .get(self.face_of[hit.triangle])
                .copied()
                .unwrap_or(true),
        })
    }

    /// The vertices of `item` inside the body: more than `tolerance` behind their closest
    /// body triangle's plane.
    #[must_use]
    pub fn penetration(&self, item: &[[f32; 3]], tolerance: f32) -> Penetration {
        let mut out = Penetration {
            vertices: item.len(),
            ..Penetration::default()
        };
        for d in item.iter().filter_map(|p| self.depth(p)) {
            if d.depth > tolerance {
                out.inside += 1;
                if d.drawn {
                    out.inside_drawn += 1;
                    out.deepest_drawn = out.deepest_drawn.max(d.depth);
                }
            }
        }
        out
    }

    /// Moves every vertex of `item` that lies behind a drawn body face to `margin` in front of
    /// it, along that face's normal (what is under a hidden face stays: no skin shows there).
    /// Returns how many moved.
    pub fn push_out(&self, item: &mut [[f32; 3]], margin: f32) -> usize {
        let mut moved = 0;
        for p in item.iter_mut() {
            if let Some(d) = self.depth(p)
                && d.drawn
                && d.depth > 0.0
            {
                *p = (d.point + margin * d.normal).to_array();
                moved += 1;
            }
        }
        moved
    }
}

/// The vertices of `item` that lie inside the body `body` (`[n]`, with `topology`), each judged
/// by its closest body triangle: inside when it is more than `tolerance` behind that triangle's
/// plane. `drawn` (`[faces]`) tells which body faces are drawn. One query of a
/// [`BodySurface`]; build that once to measure several items on one body.
#[must_use]
pub fn penetration(
    body: &[[f32; 3]],
    topology: &MeshTopology,
    drawn: &[bool],
    item: &[[f32; 3]],
    tolerance: f32,
) -> Penetration {
    BodySurface::new(body, topology, drawn).penetration(item, tolerance)
}

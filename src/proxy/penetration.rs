//! How much of an item lies inside the body — the figure that shows as skin poking through —
//! and pushing it out ([`PushOut`]).

use glam::Vec3;

use crate::core::MeshTopology;
use crate::geometry::{Surface, closest_on_triangle};
use crate::model::BodyModel;

use super::item::{Proxy, ProxyError};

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
    face_of: Vec<u32>,
    drawn: &'a [bool],
}

/// Where an item vertex is against the body.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Depth {
    /// How far behind the closest triangle's plane (negative: in front).
    depth: f32,
    /// Whether the triangle's face is drawn.
    drawn: bool,
}

impl<'a> BodySurface<'a> {
    /// The body `body` (`[n]`, with `topology`, which must be closed for "inside" to mean
    /// inside); `drawn` (`[faces]`, e.g. [`super::OutfitMask::body_faces`]) tells which faces are
    /// drawn (all of them when it is shorter).
    #[must_use]
    pub fn new(body: &[[f32; 3]], topology: &MeshTopology, drawn: &'a [bool]) -> Self {
        let face_of = topology.triangle_faces();
        Self {
            surface: Surface::new(body, &topology.triangles()),
            face_of,
            drawn,
        }
    }

    fn depth(&self, p: &[f32; 3]) -> Option<Depth> {
        let hit = self.surface.closest(p, 8)?;
        let normal = Vec3::from(self.surface.triangle_normal(hit.triangle));
        Some(Depth {
            depth: -normal.dot(Vec3::from(*p) - Vec3::from(hit.point)),
            drawn: self
                .drawn
                .get(self.face_of[hit.triangle] as usize)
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
}

/// Pushing an item out of the skin, prepared once per item and model: each item vertex keeps the
/// body triangles around the one it lies closest to on the mean body, so that on any body a push
/// costs a few point–triangle distances per vertex (no search).
#[derive(Clone, Debug, PartialEq)]
pub struct PushOut {
    /// The body's triangles (fan triangulation of its faces).
    triangles: Vec<[u32; 3]>,
    /// The face of each triangle.
    face_of: Vec<u32>,
    /// Per item vertex, its candidate triangles (the closest on the mean body first; repeated
    /// to fill the slots).
    candidates: Vec<[u32; CANDIDATES]>,
}

/// Triangles a push-out considers per item vertex.
const CANDIDATES: usize = 12;

/// An item vertex this far in front of the plane of the triangle it was closest to on the mean
/// body is left as it is without looking further (model units: 1 cm).
const CLEAR: f32 = 0.01;

impl PushOut {
    /// The binding of `item` `[v]` (the item on the mean body `mean` `[n]`, with `topology`).
    #[must_use]
    pub fn new(mean: &[[f32; 3]], topology: &MeshTopology, item: &[[f32; 3]]) -> Self {
        let triangles = topology.triangles();
        let face_of: Vec<u32> = topology.triangle_faces();
        let around = crate::core::Rows::group(
            mean.len(),
            triangles
                .iter()
                .enumerate()
                .flat_map(|(t, corners)| corners.map(|v| (v as usize, t as u32))),
        );
        let surface = Surface::new(mean, &triangles);
        let candidates = item
            .iter()
            .map(|p| {
                let Some(hit) = surface.closest(p, 8) else {
                    return [u32::MAX; CANDIDATES]; // (no triangle: never pushed)
                };
                let mut out = [hit.triangle as u32; CANDIDATES];
                let mut used = 1;
                for &v in &triangles[hit.triangle] {
                    for &t in around.row(v as usize) {
                        if used < CANDIDATES && !out[..used].contains(&t) {
                            out[used] = t;
                            used += 1;
                        }
                    }
                }
                out
            })
            .collect();
        Self {
            triangles,
            face_of,
            candidates,
        }
    }

    /// Moves every vertex of `item` (`[v]`, on the body `body` `[n]`) that lies behind its
    /// closest candidate triangle, where that triangle's face is drawn (`drawn`, `[faces]`; what
    /// is under a hidden face stays: no skin shows there), to `margin` in front of it along the
    /// triangle's normal. Returns how many moved. Allocation-free.
    ///
    /// # Panics
    /// If `item` is not the length this was made for, or `body` is not the model's.
    pub fn apply(
        &self,
        body: &[[f32; 3]],
        drawn: &[bool],
        item: &mut [[f32; 3]],
        margin: f32,
    ) -> usize {
        assert_eq!(
            item.len(),
            self.candidates.len(),
            "one binding per item vertex"
        );
        let mut moved = 0;
        for (p, candidates) in item.iter_mut().zip(&self.candidates) {
            if candidates[0] == u32::MAX {
                continue;
            }
            let at = Vec3::from(*p);
            // well in front of the triangle it was closest to: nothing to do (most vertices)
            let [a, b, c] =
                self.triangles[candidates[0] as usize].map(|v| Vec3::from(body[v as usize]));
            if (b - a).cross(c - a).normalize_or_zero().dot(at - a) > CLEAR {
                continue;
            }
            let (mut best, mut nearest) = (candidates[0], f32::INFINITY);
            for &t in candidates {
                let [a, b, c] = self.triangles[t as usize].map(|v| body[v as usize]);
                let d = Vec3::from(closest_on_triangle(p, &a, &b, &c)).distance_squared(at);
                if d < nearest {
                    (best, nearest) = (t, d);
                }
            }
            if !drawn
                .get(self.face_of[best as usize] as usize)
                .copied()
                .unwrap_or(false)
            {
                continue;
            }
            let [a, b, c] = self.triangles[best as usize].map(|v| Vec3::from(body[v as usize]));
            let normal = (b - a).cross(c - a).normalize_or_zero();
            let depth = -normal.dot(at - a);
            if depth > 0.0 {
                *p = (at + (depth + margin) * normal).to_array();
                moved += 1;
            }
        }
        moved
    }
}

/// Bodies a shared-mesh push-out ([`PushOut::shared_correction`]) is made over, besides the
/// mean: random ones within ±[`SHARED_PUSH_CLIP`] σ.
pub const SHARED_PUSH_BODIES: usize = 16;

/// How far (standard deviations) the bodies of a shared-mesh push-out reach.
pub const SHARED_PUSH_CLIP: f32 = 2.0;

impl PushOut {
    /// The one correction a mesh shared by every body can carry, `[v]` (model units), for the
    /// item `item` this binding was made for: per item vertex, the largest push ([`Self::apply`]
    /// with `drawn` and `margin`) over the mean body and [`SHARED_PUSH_BODIES`] reproducible
    /// random bodies within ±[`SHARED_PUSH_CLIP`] σ. Added to the item's fit on any body, it
    /// clears the skin of most bodies: one push on the mean alone leaves the thinner and wider
    /// bodies' skin through a tight suit (docs/results.md, "Skin through clothes").
    ///
    /// # Errors
    /// What evaluating the item on `model` gives ([`ProxyError::OutOfRange`] for an item that
    /// does not fit it).
    ///
    /// # Panics
    /// If `item` is not the length this was made for.
    pub fn shared_correction(
        &self,
        item: &Proxy,
        model: &BodyModel,
        drawn: &[bool],
        margin: f32,
    ) -> Result<Vec<[f32; 3]>, ProxyError> {
        self.shared_correction_at(item, model, None, drawn, margin)
    }

    /// [`Self::shared_correction`] for a binding made at a level of detail: `at` names the
    /// body's and the item's vertices the level keeps (its `model_vertices`,
    /// [`LodMesh`](crate::geometry::LodMesh)), and the result is per kept item vertex. `None`:
    /// every vertex.
    ///
    /// # Errors
    /// As [`Self::shared_correction`].
    ///
    /// # Panics
    /// If the kept item vertices are not as many as this was made for, or a kept vertex is past
    /// the body or the item.
    pub fn shared_correction_at(
        &self,
        item: &Proxy,
        model: &BodyModel,
        at: Option<(&[u32], &[u32])>,
        drawn: &[bool],
        margin: f32,
    ) -> Result<Vec<[f32; 3]>, ProxyError> {
        let n = model.vertex_count();
        let bodies = model
            .samples(SHARED_PUSH_SEED, Some(SHARED_PUSH_CLIP))
            .expect("a positive clip");
        let gather = |values: &[[f32; 3]], kept: Option<&[u32]>| -> Vec<[f32; 3]> {
            match kept {
                Some(kept) => kept.iter().map(|&v| values[v as usize]).collect(),
                None => values.to_vec(),
            }
        };
        let mut out = vec![[0.0f32; 3]; self.candidates.len()];
        let mut fit = vec![[0.0; 3]; item.vertex_count()];
        for coefficients in std::iter::once(Vec::new()).chain(bodies.take(SHARED_PUSH_BODIES)) {
            let base = model
                .evaluate_base(&coefficients)
                .expect("the model's own samples evaluate");
            item.evaluate(&base, &mut fit)?;
            let body = gather(&base[..n], at.map(|(b, _)| b));
            let plain = gather(&fit, at.map(|(_, i)| i));
            let mut pushed = plain.clone();
            self.apply(&body, drawn, &mut pushed, margin);
            for ((o, p), q) in out.iter_mut().zip(&pushed).zip(&plain) {
                let moved = Vec3::from(*p) - Vec3::from(*q);
                if moved.length_squared() > Vec3::from(*o).length_squared() {
                    *o = moved.to_array();
                }
            }
        }
        Ok(out)
    }
}

/// The seed of the bodies a shared-mesh push-out is made over (fixed, so every run makes the
/// same mesh).
const SHARED_PUSH_SEED: u64 = 0x5eed_c0a7;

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

//! Closest points on a triangle mesh: a kiddo kd-tree over the vertices' distinct positions, then
//! the exact point–triangle distance over the triangles around the nearest vertices.

use glam::Vec3;
use kiddo::{KdTree, SquaredEuclidean};

use crate::core::{Rows, position_key};

/// A triangle mesh prepared for closest-point queries.
pub struct Surface {
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    /// Triangles around each vertex.
    around: Rows<u32>,
    /// Per triangle, which of its edges (a b, b c, c a) border a hole (belong to no other
    /// triangle).
    open_edges: Vec<[bool; 3]>,
    /// The vertices at each distinct position: the tree holds every position once (a kd-tree
    /// bucket holds at most 32 equal points; scans repeat points far more often).
    at_point: Rows<u32>,
    tree: KdTree<f32, 3>,
}

impl Surface {
    /// `triangles` index `positions`; indices must be in range (the caller validates).
    #[must_use]
    pub fn new(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Self {
        let n = positions.len();
        let around = Rows::group(
            n,
            triangles
                .iter()
                .enumerate()
                .flat_map(|(i, t)| t.map(|v| (v as usize, i as u32))),
        );
        let mut edge_count: std::collections::HashMap<(u32, u32), u32> =
            std::collections::HashMap::with_capacity(3 * triangles.len());
        let key = |a: u32, b: u32| (a.min(b), a.max(b));
        for t in triangles {
            for k in 0..3 {
                *edge_count.entry(key(t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        let open_edges = triangles
            .iter()
            .map(|t| std::array::from_fn(|k| edge_count[&key(t[k], t[(k + 1) % 3])] == 1))
            .collect();
        let mut tree: KdTree<f32, 3> = KdTree::with_capacity(n);
        let mut point_of = std::collections::HashMap::with_capacity(n);
        let point: Vec<u32> = positions
            .iter()
            .map(|p| {
                let key = position_key(p);
                let next = point_of.len() as u32;
                *point_of.entry(key).or_insert_with(|| {
                    tree.add(p, u64::from(next));
                    next
                })
            })
            .collect();
        let at_point = Rows::group(
            point_of.len(),
            point
                .iter()
                .enumerate()
                .map(|(v, &at)| (at as usize, v as u32)),
        );
        Self {
            positions: positions.to_vec(),
            triangles: triangles.to_vec(),
            around,
            open_edges,
            at_point,
            tree,
        }
    }

    /// The closest point of the surface to `q` among the triangles around the vertices at its `k`
    /// nearest distinct positions (exact when the closest point lies on one of those triangles, which holds for
    /// any `q` near a mesh of fairly even triangles). `None` when those vertices have no
    /// triangles.
    #[must_use]
    pub fn closest(&self, q: &[f32; 3], k: usize) -> Option<Closest> {
        let mut best: Option<Closest> = None;
        let hits = self.tree.nearest_n::<SquaredEuclidean>(q, k.max(1));
        let vertices = hits
            .iter()
            .flat_map(|hit| self.at_point.row(hit.item as usize));
        for &v in vertices {
            for &t in self.around.row(v as usize) {
                let [a, b, c] = self.triangles[t as usize].map(|i| self.positions[i as usize]);
                let point = closest_on_triangle(q, &a, &b, &c);
                let distance = Vec3::from(*q).distance(point.into());
                if best.as_ref().is_none_or(|b| distance < b.distance) {
                    best = Some(Closest {
                        point,
                        distance,
                        triangle: t as usize,
                        on_border: false,
                    });
                }
            }
        }
        if let Some(hit) = &mut best {
            let tri = self.triangles[hit.triangle].map(|i| self.positions[i as usize]);
            let point = Vec3::from(hit.point);
            hit.on_border = (0..3).any(|k| {
                let (a, b) = (Vec3::from(tri[k]), Vec3::from(tri[(k + 1) % 3]));
                self.open_edges[hit.triangle][k]
                    && closest_on_segment(point, a, b).distance(point) < 1e-6
            });
        }
        best
    }

    /// The vertex nearest to `q` (the lowest-numbered of those at the nearest position).
    ///
    /// # Panics
    /// If the surface has no vertices.
    #[must_use]
    pub fn nearest_vertex(&self, q: &[f32; 3]) -> usize {
        let hit = self.tree.nearest_one::<SquaredEuclidean>(q);
        self.at_point.row(hit.item as usize)[0] as usize
    }

    /// Unit normal of triangle `t` (counter-clockwise = outward); zero for a degenerate one.
    #[must_use]
    pub fn triangle_normal(&self, t: usize) -> [f32; 3] {
        let [a, b, c] = self.triangles[t].map(|i| Vec3::from(self.positions[i as usize]));
        (b - a).cross(c - a).normalize_or_zero().to_array()
    }
}

/// A closest-point query's answer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// The point on the surface.
    pub point: [f32; 3],
    /// Its distance to the query.
    pub distance: f32,
    /// The triangle it lies on.
    pub triangle: usize,
    /// The point lies on an edge that borders a hole (or the mesh's outline).
    pub on_border: bool,
}

/// The closest point to `p` on the segment `ab`.
fn closest_on_segment(p: Vec3, a: Vec3, b: Vec3) -> Vec3 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    a + t * ab
}

/// The closest point to `p` on triangle `abc` (Ericson, Real-Time Collision Detection, 5.1.5).
#[must_use]
pub fn closest_on_triangle(p: &[f32; 3], a: &[f32; 3], b: &[f32; 3], c: &[f32; 3]) -> [f32; 3] {
    let (p, a, b, c) = (
        Vec3::from(*p),
        Vec3::from(*a),
        Vec3::from(*b),
        Vec3::from(*c),
    );
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a.to_array();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b.to_array();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + d1 / (d1 - d3) * ab).to_array();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c.to_array();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + d2 / (d2 - d6) * ac).to_array();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b)).to_array();
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (a + ab * v + ac * w).to_array()
}

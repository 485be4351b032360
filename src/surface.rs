//! Closest points on a triangle mesh: a kiddo kd-tree over the vertices, then the exact
//! point–triangle distance over the triangles around the nearest vertices.

use kiddo::{KdTree, SquaredEuclidean};

use crate::topology::Rows;

/// A triangle mesh prepared for closest-point queries.
pub struct Surface {
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    /// Triangles around each vertex.
    around: Rows<u32>,
    /// Per triangle, which of its edges (a b, b c, c a) border a hole (belong to no other
    /// triangle).
    open_edges: Vec<[bool; 3]>,
    tree: KdTree<f32, 3>,
}

impl Surface {
    /// `triangles` index `positions`; indices must be in range (the caller validates).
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
        for (i, p) in positions.iter().enumerate() {
            tree.add(p, i as u64);
        }
        Self {
            positions: positions.to_vec(),
            triangles: triangles.to_vec(),
            around,
            open_edges,
            tree,
        }
    }

    /// The closest point of the surface to `q` among the triangles around its `k` nearest
    /// vertices (exact when the closest point lies on one of those triangles, which holds for
    /// any `q` near a mesh of fairly even triangles). `None` when those vertices have no
    /// triangles.
    pub fn closest(&self, q: &[f32; 3], k: usize) -> Option<Closest> {
        let mut best: Option<Closest> = None;
        for hit in self.tree.nearest_n::<SquaredEuclidean>(q, k.max(1)) {
            let v = hit.item as usize;
            for &t in self.around.row(v) {
                let [a, b, c] = self.triangles[t as usize].map(|i| self.positions[i as usize]);
                let point = closest_on_triangle(q, &a, &b, &c);
                let distance = dist(q, &point);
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
            hit.on_border = (0..3).any(|k| {
                self.open_edges[hit.triangle][k]
                    && dist(
                        &closest_on_segment(&hit.point, &tri[k], &tri[(k + 1) % 3]),
                        &hit.point,
                    ) < 1e-6
            });
        }
        best
    }

    /// Unit normal of triangle `t` (counter-clockwise = outward); zero for a degenerate one.
    pub fn triangle_normal(&self, t: usize) -> [f32; 3] {
        let [a, b, c] = self.triangles[t].map(|i| self.positions[i as usize]);
        let (u, v) = (sub(&b, &a), sub(&c, &a));
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let len = dot(&n, &n).sqrt();
        if len > 0.0 {
            n.map(|x| x / len)
        } else {
            [0.0; 3]
        }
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
fn closest_on_segment(p: &[f32; 3], a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    let ab = sub(b, a);
    let len2 = dot(&ab, &ab);
    let t = if len2 > 0.0 {
        (dot(&sub(p, a), &ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]]
}

fn sub(a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn dist(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let d = sub(a, b);
    dot(&d, &d).sqrt()
}

/// The closest point to `p` on triangle `abc` (Ericson, Real-Time Collision Detection, 5.1.5).
pub fn closest_on_triangle(p: &[f32; 3], a: &[f32; 3], b: &[f32; 3], c: &[f32; 3]) -> [f32; 3] {
    let along =
        |o: &[f32; 3], d: &[f32; 3], t: f32| [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(&ab, &ap), dot(&ac, &ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return *a;
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(&ab, &bp), dot(&ac, &bp));
    if d3 >= 0.0 && d4 <= d3 {
        return *b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return along(a, &ab, d1 / (d1 - d3));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(&ab, &cp), dot(&ac, &cp));
    if d6 >= 0.0 && d5 <= d6 {
        return *c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return along(a, &ac, d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let bc = sub(c, b);
        return along(b, &bc, (d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    [
        a[0] + ab[0] * v + ac[0] * w,
        a[1] + ab[1] * v + ac[1] * w,
        a[2] + ab[2] * v + ac[2] * w,
    ]
}

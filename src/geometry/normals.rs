//! Allocation-free area-weighted vertex normals over a fixed triangulation.

use crate::core::MeshTopology;

/// The faces of a topology, prepared once; [`Self::compute`] then writes normals in place.
///
/// Each face adds its vector area (Newell's normal: a quad `a b c d` gives `(c − a) × (d − b)`,
/// a triangle `(b − a) × (c − a)`, both twice the area) to each of its corners, and the sums are
/// normalised: area-weighted normals that, unlike a fan triangulation, do not depend on which
/// diagonal splits a quad. Computed on the welded model vertices, so UV seams never show.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NormalSolver {
    triangles: Vec<[u32; 3]>,
    quads: Vec<[u32; 4]>,
}

impl NormalSolver {
    /// Prepares the faces of `topology` (polygons with more than four corners are fanned into
    /// triangles).
    #[must_use]
    pub fn new(topology: &MeshTopology) -> Self {
        let mut solver = Self::default();
        for (first, arity) in topology.faces() {
            let f = &topology.indices[first..first + arity];
            match arity {
                4 => solver.quads.push([f[0], f[1], f[2], f[3]]),
                _ => solver
                    .triangles
                    .extend((1..arity - 1).map(|k| [f[0], f[k], f[k + 1]])),
            }
        }
        solver
    }

    /// Unit area-weighted normals of `positions` into `out` (same length). Vertices with no area
    /// around them get +Y. Allocates nothing.
    ///
    /// # Panics
    /// If `positions` and `out` differ in length, or are shorter than the topology this solver
    /// was made for.
    pub fn compute(&self, positions: &[[f32; 3]], out: &mut [[f32; 3]]) {
        assert_eq!(
            positions.len(),
            out.len(),
            "normals and positions differ in length"
        );
        out.fill([0.0; 3]);
        let at = |i: u32| glam::Vec3::from_array(positions[i as usize]);
        let mut add = |i: u32, n: glam::Vec3| {
            let o = &mut out[i as usize];
            o[0] += n.x;
            o[1] += n.y;
            o[2] += n.z;
        };
        for &[a, b, c, d] in &self.quads {
            let n = (at(c) - at(a)).cross(at(d) - at(b));
            for i in [a, b, c, d] {
                add(i, n);
            }
        }
        for &[a, b, c] in &self.triangles {
            let n = (at(b) - at(a)).cross(at(c) - at(a));
            for i in [a, b, c] {
                add(i, n);
            }
        }
        for o in out.iter_mut() {
            *o = glam::Vec3::from_array(*o)
                .try_normalize()
                .unwrap_or(glam::Vec3::Y)
                .to_array();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_cube_corner_normals_point_outwards_diagonally() {
        // A cube with outward-facing quads (counter-clockwise seen from outside).
        let positions: Vec<[f32; 3]> = (0..8)
            .map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let topology = MeshTopology {
            face_arities: vec![4; 6],
            indices: quads.iter().flatten().map(|&i| i as u32).collect(),
            ..Default::default()
        };
        let mut normals = vec![[0.0; 3]; 8];
        NormalSolver::new(&topology).compute(&positions, &mut normals);
        // Plain reference: Newell's normal of each face, summed at its corners, normalised.
        let mut reference = vec![glam::Vec3::ZERO; 8];
        for quad in &quads {
            let mut newell = glam::Vec3::ZERO;
            for k in 0..4 {
                let p = glam::Vec3::from_array(positions[quad[k]]);
                let q = glam::Vec3::from_array(positions[quad[(k + 1) % 4]]);
                newell += p.cross(q);
            }
            for &v in quad {
                reference[v] += newell;
            }
        }
        for (n, r) in normals.iter().zip(&reference) {
            assert!((glam::Vec3::from_array(*n) - r.normalize()).length() < 1e-6);
        }
        for (p, n) in positions.iter().zip(&normals) {
            let outward = glam::Vec3::from_array(*p) - glam::Vec3::splat(0.5);
            let n = glam::Vec3::from_array(*n);
            assert!((n.length() - 1.0).abs() < 1e-6);
            assert!(n.dot(outward.normalize()) > 0.5, "normal {n} at {p:?}");
        }
    }
}

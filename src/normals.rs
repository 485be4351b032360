//! Allocation-free area-weighted vertex normals over a fixed triangulation.

use crate::topology::MeshTopology;

/// The triangles of a topology, prepared once; [`Self::compute`] then writes normals in place.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NormalSolver {
    triangles: Vec<[u32; 3]>,
}

impl NormalSolver {
    /// Fan-triangulates `topology` (model vertex indices, so normals are computed on the welded
    /// mesh and UV seams never show in shading).
    pub fn new(topology: &MeshTopology) -> Self {
        Self {
            triangles: topology.triangles(),
        }
    }

    /// The triangles used, `[triangles]` of model vertex indices.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Area-weighted unit normals of `positions` into `out` (same length). Vertices with no area
    /// around them get +Y. Allocates nothing.
    pub fn compute(&self, positions: &[[f32; 3]], out: &mut [[f32; 3]]) {
        assert_eq!(
            positions.len(),
            out.len(),
            "normals and positions differ in length"
        );
        out.fill([0.0; 3]);
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| glam::Vec3::from_array(positions[i as usize]));
            // |cross| is twice the triangle's area: the sum is area-weighted.
            let n = (b - a).cross(c - a);
            for &i in t {
                let o = &mut out[i as usize];
                o[0] += n.x;
                o[1] += n.y;
                o[2] += n.z;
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
            indices: quads.iter().flatten().copied().collect(),
            ..Default::default()
        };
        let mut normals = vec![[0.0; 3]; 8];
        NormalSolver::new(&topology).compute(&positions, &mut normals);
        for (p, n) in positions.iter().zip(&normals) {
            let outward = glam::Vec3::from_array(*p) - glam::Vec3::splat(0.5);
            let n = glam::Vec3::from_array(*n);
            assert!((n.length() - 1.0).abs() < 1e-6);
            assert!(n.dot(outward.normalize()) > 0.5, "normal {n} at {p:?}");
        }
    }
}

//! The render layout: one render vertex per distinct (model vertex, UV) pair, so UV seams split
//! vertices for the GPU while shapes and normals are computed on the welded model topology.

use std::collections::HashMap;

use glam::{Vec3A, Vec4};

use crate::core::MeshTopology;

/// How a model's welded vertices map to render vertices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderLayout {
    /// Model vertex of each render vertex, `[render vertices]`.
    pub render_to_model: Vec<u32>,
    /// UV of each render vertex, `[render vertices]`; empty when the model has no UVs.
    pub uvs: Vec<[f32; 2]>,
    /// Triangles in render vertex indices (fan triangulation of the faces), `[triangles]`.
    pub triangles: Vec<[u32; 3]>,
}

impl RenderLayout {
    /// Splits vertices along UV seams. Without UVs the render vertices are the model vertices.
    #[must_use]
    pub fn new(topology: &MeshTopology) -> Self {
        let corners = topology.triangle_corners();
        if !topology.has_uvs() {
            let vertices = topology
                .indices
                .iter()
                .copied()
                .max()
                .map_or(0, |m| m as usize + 1);
            return Self {
                render_to_model: (0..vertices as u32).collect(),
                uvs: Vec::new(),
                triangles: corners
                    .iter()
                    .map(|t| t.map(|c| topology.indices[c as usize]))
                    .collect(),
            };
        }
        let mut render_of: HashMap<(u32, u32), u32> =
            HashMap::with_capacity(topology.indices.len());
        let mut layout = Self::default();
        let mut render_of_corner = Vec::with_capacity(topology.indices.len());
        for (&v, &t) in topology.indices.iter().zip(&topology.uv_indices) {
            let next = layout.render_to_model.len() as u32;
            let r = *render_of.entry((v, t)).or_insert_with(|| {
                layout.render_to_model.push(v);
                layout.uvs.push(topology.uvs[t as usize]);
                next
            });
            render_of_corner.push(r);
        }
        layout.triangles = corners
            .iter()
            .map(|t| t.map(|c| render_of_corner[c as usize]))
            .collect();
        layout
    }

    /// Number of render vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.render_to_model.len()
    }

    /// `out[r] = values[render_to_model[r]]` for every render vertex.
    pub fn scatter(&self, values: &[[f32; 3]], out: &mut [[f32; 3]]) {
        for (o, &v) in out.iter_mut().zip(&self.render_to_model) {
            *o = values[v as usize];
        }
    }
}

/// `out[k] = lanes[at[k]]`: values in 16-byte lanes (e.g. [`BodyModel::evaluate_padded`]'s
/// positions) written to the vertices that need them (e.g. a layout's `render_to_model`), four at
/// a time as three 16-byte stores (a 12-byte store takes two, so this halves the stores into a
/// render buffer).
///
/// [`BodyModel::evaluate_padded`]: crate::model::BodyModel::evaluate_padded
///
/// # Panics
/// If `at` and `out` differ in length, or an entry of `at` is not below `lanes.len()`.
pub fn scatter_lanes(lanes: &[Vec3A], at: &[u32], out: &mut [[f32; 3]]) {
    scatter_lanes_with(lanes, at, out, |four| four.map(|v| *v), |one| one);
}

/// [`scatter_lanes`] of `four(lanes gathered)` (and `one(lane)` for the last `len % 4`): a
/// per-vertex function applied on the way, four vertices at a time.
///
/// # Panics
/// As [`scatter_lanes`].
#[inline(always)]
pub(crate) fn scatter_lanes_with(
    lanes: &[Vec3A],
    at: &[u32],
    out: &mut [[f32; 3]],
    four: impl Fn([&Vec3A; 4]) -> [Vec3A; 4],
    one: impl Fn(Vec3A) -> Vec3A,
) {
    assert_eq!(
        at.len(),
        out.len(),
        "outputs and their vertices differ in length"
    );
    let (at_fours, at_rest) = at.as_chunks::<4>();
    let (out_fours, out_rest) = out.as_chunks_mut::<4>();
    for (o, indices) in out_fours.iter_mut().zip(at_fours) {
        store_four(four(indices.map(|v| &lanes[v as usize])), o);
    }
    for (o, &v) in out_rest.iter_mut().zip(at_rest) {
        *o = one(lanes[v as usize]).to_array();
    }
}

/// Four vectors written as three 16-byte stores (a 12-byte store takes two).
#[inline(always)]
pub(crate) fn store_four([a, b, c, d]: [Vec3A; 4], out: &mut [[f32; 3]; 4]) {
    let o = out.as_flattened_mut();
    Vec4::new(a.x, a.y, a.z, b.x).write_to_slice(&mut o[0..4]);
    Vec4::new(b.y, b.z, c.x, c.y).write_to_slice(&mut o[4..8]);
    Vec4::new(c.z, d.x, d.y, d.z).write_to_slice(&mut o[8..12]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scatter_lanes_matches_a_plain_gather_for_every_tail_length() {
        let lanes: Vec<Vec3A> = (0..7)
            .map(|i| Vec3A::new(i as f32, 10.0 + i as f32, -(i as f32)))
            .collect();
        for len in 0..14 {
            let at: Vec<u32> = (0..len).map(|k| (k * 5 % 7) as u32).collect();
            let mut out = vec![[f32::NAN; 3]; len];
            scatter_lanes(&lanes, &at, &mut out);
            let plain: Vec<[f32; 3]> = at.iter().map(|&v| lanes[v as usize].to_array()).collect();
            assert_eq!(out, plain, "{len} vertices");
        }
    }
}

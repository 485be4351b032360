//! Binding any mesh modelled around a model's mean body: each vertex tied to its nearest body
//! triangle (barycentric weights) with its offset from it, scaled by the size of the body part it
//! hangs on, so that it follows every body as MakeHuman's own items do.

use glam::Vec3;
use thiserror::Error;

use crate::core::{MeshTopology, first_non_finite};
use crate::geometry::Surface;
use crate::model::BodyModel;

use super::item::{DECIMETRE, DEFAULT_Z_DEPTH, Proxy, ProxyError, ProxyParts, ProxyRef, ScaleRef};
use super::mask::{CoverBand, covered_skin};

/// How [`bind`] ties a mesh to the body.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct BindOptions {
    /// The item's name.
    pub name: String,
    /// Its layer (`z_depth`): higher is outer.
    pub z_depth: i32,
    /// Body vertices within this distance (model units) behind the item's surface are hidden
    /// under it (its `delete_verts`); `None` hides nothing.
    pub hide_within: Option<f32>,
    /// Nearest body positions whose triangles are searched per vertex.
    pub neighbours: usize,
}

impl Default for BindOptions {
    fn default() -> Self {
        Self {
            name: "item".into(),
            z_depth: DEFAULT_Z_DEPTH,
            hide_within: Some(0.02),
            neighbours: 8,
        }
    }
}

crate::core::setters!(BindOptions {
    name: String,
    z_depth: i32,
    hide_within: Option<f32>,
    neighbours: usize,
});

/// Why a mesh could not be bound.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum BindError {
    /// The mesh has a position that is not finite.
    #[error("vertex {0} of the mesh is not finite")]
    NonFinite(usize),
    /// The hiding distance is negative or not finite.
    #[error("the hiding distance {0} is not a non-negative number")]
    BadDistance(f32),
    /// The result is not a valid item (no vertices, inconsistent faces).
    #[error(transparent)]
    Proxy(#[from] ProxyError),
}

/// Ties the mesh `positions` `[v]` with `topology` (modelled around `model`'s mean body, in model
/// units) to the body: vertex `k` gets the three corners of the nearest body triangle with the
/// barycentric weights of its nearest point `q`, and the offset `p − q`. The offsets are scaled
/// per axis by the extent of the body vertices the item hangs on (three scale lines between the
/// extreme ones), so a hat grows with the head and a shirt with the torso. The result written as
/// a `.mhclo` ([`crate::io::write_proxy`]) is evaluated like any MakeHuman item; on the mean body
/// it gives back `positions` (to f32 rounding).
pub fn bind(
    model: &BodyModel,
    positions: &[[f32; 3]],
    topology: MeshTopology,
    options: &BindOptions,
) -> Result<Proxy, BindError> {
    if let Some(v) = first_non_finite(positions) {
        return Err(BindError::NonFinite(v));
    }
    if let Some(d) = options.hide_within
        && !(d.is_finite() && d >= 0.0)
    {
        return Err(BindError::BadDistance(d));
    }
    let mean = model.mean();
    let triangles = model.topology().triangles();
    let body = Surface::new(mean, &triangles);
    // offsets in decimetres: every axis's S is DECIMETRE on the mean body (see scale_refs)
    let refs: Vec<ProxyRef> = positions
        .iter()
        .map(|p| {
            let Some(hit) = body.closest(p, options.neighbours) else {
                let v = body.nearest_vertex(p) as u32;
                let offset = Vec3::from(*p) - Vec3::from(mean[v as usize]);
                return ProxyRef {
                    offset: (offset / DECIMETRE).to_array(),
                    ..ProxyRef::copy_of(v)
                };
            };
            let vertices = triangles[hit.triangle];
            let [a, b, c] = vertices.map(|v| Vec3::from(mean[v as usize]));
            let weights = barycentric(Vec3::from(hit.point), a, b, c);
            let on = weights[0] * a + weights[1] * b + weights[2] * c;
            ProxyRef {
                vertices,
                weights,
                offset: ((Vec3::from(*p) - on) / DECIMETRE).to_array(),
            }
        })
        .collect();
    let scale = scale_refs(mean, &refs);
    let delete_verts = match options.hide_within {
        Some(behind) => covered_skin(
            mean,
            positions,
            &topology,
            CoverBand {
                behind,
                in_front: 0.0,
            },
        ),
        None => Vec::new(),
    };
    Ok(Proxy::new(ProxyParts {
        name: options.name.clone(),
        uuid: None,
        tags: Vec::new(),
        refs,
        scale,
        offset_unit: DECIMETRE,
        delete_verts,
        z_depth: options.z_depth,
        topology,
        material: None,
    })?)
}

/// Barycentric weights of `p` (on the triangle's plane) in `abc`; `[1, 0, 0]` for a degenerate
/// triangle.
pub(super) fn barycentric(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> [f32; 3] {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (ab.dot(ab), ab.dot(ac), ac.dot(ac));
    let (d20, d21) = (ap.dot(ab), ap.dot(ac));
    let denominator = d00 * d11 - d01 * d01;
    // (NaN from a degenerate triangle fails the comparison too)
    if denominator.abs().partial_cmp(&(f32::EPSILON * d00 * d11))
        != Some(std::cmp::Ordering::Greater)
    {
        return [1.0, 0.0, 0.0];
    }
    let v = (d11 * d20 - d01 * d21) / denominator;
    let w = (d00 * d21 - d01 * d20) / denominator;
    [1.0 - v - w, v, w]
}

/// Per axis, the scale line between the two referenced body vertices farthest apart along it,
/// with the reference distance in decimetres (so `S` is [`DECIMETRE`] on the mean body); `None`
/// where they span less than a millimetre (a flat item: its offsets along that axis keep their
/// length).
fn scale_refs(mean: &[[f32; 3]], refs: &[ProxyRef]) -> [Option<ScaleRef>; 3] {
    std::array::from_fn(|axis| {
        let used = refs.iter().flat_map(|r| r.vertices);
        let key = |v: &u32| mean[*v as usize][axis];
        let low = used.clone().min_by(|x, y| key(x).total_cmp(&key(y)))?;
        let high = used.max_by(|x, y| key(x).total_cmp(&key(y)))?;
        let extent = key(&high) - key(&low);
        (extent >= 1e-3).then_some(ScaleRef {
            a: high,
            b: low,
            reference: extent / DECIMETRE,
        })
    })
}

//! Allocation-free area-weighted vertex normals over a fixed polygon mesh.

use glam::{Vec3A, Vec4};

use crate::core::{LanePair, Lanes, MeshTopology, vex};

use super::quad_strips::QuadStrips;
use super::render_layout::{scatter_lanes_with, store_four};

/// The faces of a topology, prepared once; [`Self::compute`] then writes normals in place.
///
/// Each face adds its vector area (Newell's normal: a quad `a b c d` gives `(c − a) × (d − b)`,
/// a triangle `(b − a) × (c − a)`, a larger polygon `Σ pₖ × pₖ₊₁`; all twice the area) to each of
/// its corners, and the sums are normalised: area-weighted normals that, unlike a fan
/// triangulation, do not depend on which diagonal splits a quad. Computed on the welded model
/// vertices, so UV seams never show. The sums are kept in 16-byte lanes ([`NormalScratch`]), so
/// each corner's update is one vector add. The quads are walked as strips, so two quads that
/// share an edge load its corners and update their sums once.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NormalSolver {
    quads: QuadStrips,
    triangles: Vec<[u32; 3]>,
    /// Faces of more than four corners, as their corner lists.
    polygons: Vec<Vec<u32>>,
    /// One more than the largest vertex index the faces name.
    vertices: usize,
}

/// One body's render positions and normals, `([r], [r])` (what [`NormalSolver::write_pair_at`]
/// writes for each body).
pub type RenderBuffers<'a> = (&'a mut [[f32; 3]], &'a mut [[f32; 3]]);

/// The per-vertex sums of the last [`NormalSolver::compute`], kept so that later calls allocate
/// nothing (one per thread, like [`BodyModelScratch`](crate::model::BodyModelScratch)).
#[derive(Clone, Debug, Default)]
pub struct NormalScratch {
    sums: Vec<Vec3A>,
    /// Two bodies' sums, for [`NormalSolver::write_pair_at`].
    pair_sums: Vec<LanePair>,
}

impl NormalSolver {
    /// Prepares the faces of `topology`.
    #[must_use]
    pub fn new(topology: &MeshTopology) -> Self {
        let mut solver = Self {
            vertices: topology.indices.iter().max().map_or(0, |&v| v as usize + 1),
            ..Self::default()
        };
        let mut quads = Vec::new();
        for (first, arity) in topology.faces() {
            let f = &topology.indices[first..first + arity];
            match arity {
                3 => solver.triangles.push([f[0], f[1], f[2]]),
                4 => quads.push([f[0], f[1], f[2], f[3]]),
                _ => solver.polygons.push(f.to_vec()),
            }
        }
        solver.quads = QuadStrips::new(&quads);
        solver
    }

    /// Unit area-weighted normals of `positions` into `out` (same length). Vertices with no area
    /// around them (or beyond the topology's vertices) get +Y. Allocates nothing once `scratch`
    /// has seen this topology.
    ///
    /// # Panics
    /// If `positions` and `out` differ in length, or are shorter than the topology this solver
    /// was made for.
    pub fn compute(
        &self,
        positions: &[[f32; 3]],
        scratch: &mut NormalScratch,
        out: &mut [[f32; 3]],
    ) {
        assert_eq!(
            positions.len(),
            out.len(),
            "normals and positions differ in length"
        );
        vex(
            #[inline(always)]
            || {
                self.accumulate(positions, |p| Vec3A::from_array(*p), &mut scratch.sums);
                normalise_in_place(&mut scratch.sums);
                for (o, s) in out.iter_mut().zip(&scratch.sums) {
                    *o = s.to_array();
                }
            },
        );
    }

    /// [`Self::compute`] from positions in 16-byte lanes ([`BodyModel::evaluate_padded`]'s
    /// output), written where they are needed: `out[k]` is the normal at vertex `at[k]` (e.g. a
    /// render layout's `render_to_model`, so the normals land in the mesh's own order). The fast
    /// path of the plugin; the same normals as [`Self::compute`], bit for bit.
    ///
    /// [`BodyModel::evaluate_padded`]: crate::model::BodyModel::evaluate_padded
    ///
    /// # Panics
    /// If `at` and `out` differ in length, `positions` is shorter than the topology, or an entry
    /// of `at` is not below `positions.len()`.
    pub fn compute_at(
        &self,
        positions: &[Vec3A],
        scratch: &mut NormalScratch,
        at: &[u32],
        out: &mut [[f32; 3]],
    ) {
        assert_eq!(
            at.len(),
            out.len(),
            "normals and their vertices differ in length"
        );
        vex(
            #[inline(always)]
            || {
                self.accumulate(positions, |p| *p, &mut scratch.sums);
                scatter_lanes_with(&scratch.sums, at, out, units_or_up, unit_or_up);
            },
        );
    }

    /// [`Self::compute_at`] that also writes the positions: `out_positions[k]` and
    /// `out_normals[k]` are the position and normal of vertex `at[k]`, in one pass (the plugin's
    /// render buffers). Returns the lowest height (y) among the positions written, +∞ when
    /// there are none (what the plugin's ground offset needs, found on the way).
    ///
    /// # Panics
    /// As [`Self::compute_at`], and if the two outputs differ in length.
    pub fn write_at(
        &self,
        positions: &[Vec3A],
        scratch: &mut NormalScratch,
        at: &[u32],
        out_positions: &mut [[f32; 3]],
        out_normals: &mut [[f32; 3]],
    ) -> f32 {
        assert_eq!(
            out_positions.len(),
            out_normals.len(),
            "positions and normals out differ in length"
        );
        assert_eq!(
            at.len(),
            out_normals.len(),
            "normals and their vertices differ in length"
        );
        vex(
            #[inline(always)]
            || {
                self.accumulate(positions, |p| *p, &mut scratch.sums);
                let sums = &scratch.sums;
                let (at_fours, at_rest) = at.as_chunks::<4>();
                let (positions_fours, positions_rest) = out_positions.as_chunks_mut::<4>();
                let (normals_fours, normals_rest) = out_normals.as_chunks_mut::<4>();
                // four chains of vector mins, one a lane
                let mut lowest = [Vec3A::INFINITY; 4];
                for ((p, n), four) in positions_fours.iter_mut().zip(normals_fours).zip(at_fours) {
                    let written = four.map(|v| positions[v as usize]);
                    for (l, w) in lowest.iter_mut().zip(&written) {
                        *l = l.min(*w);
                    }
                    store_four(written, p);
                    store_four(units_or_up(four.map(|v| &sums[v as usize])), n);
                }
                for ((p, n), &v) in positions_rest.iter_mut().zip(normals_rest).zip(at_rest) {
                    let written = positions[v as usize];
                    lowest[0] = lowest[0].min(written);
                    *p = written.to_array();
                    *n = unit_or_up(sums[v as usize]).to_array();
                }
                lowest.iter().map(|l| l.y).fold(f32::INFINITY, f32::min)
            },
        )
    }

    #[doc(hidden)] // not part of the API (semver-exempt): the paired fast path, for benchmarks and tests
    /// [`Self::write_at`] for two bodies at once: `positions[v]` holds both bodies' positions
    /// of vertex `v` (see [`LanePair`]), and `out[b]` gets body `b`'s render positions and
    /// normals. Each body gets the bits [`Self::write_at`] gives it alone, for about the cost of
    /// one (each face's corners and sums are one load or update for both). Returns each body's
    /// lowest height.
    ///
    /// # Panics
    /// As [`Self::write_at`], for each body.
    pub fn write_pair_at(
        &self,
        positions: &[LanePair],
        scratch: &mut NormalScratch,
        at: &[u32],
        out: [RenderBuffers<'_>; 2],
    ) -> [f32; 2] {
        for (p, n) in &out {
            assert_eq!(
                p.len(),
                n.len(),
                "positions and normals out differ in length"
            );
            assert_eq!(
                at.len(),
                n.len(),
                "normals and their vertices differ in length"
            );
        }
        vex(
            #[inline(always)]
            || {
                self.accumulate(positions, |p| *p, &mut scratch.pair_sums);
                let sums = &scratch.pair_sums;
                let [(pa, na), (pb, nb)] = out;
                let (at_fours, at_rest) = at.as_chunks::<4>();
                let (pa_fours, pa_rest) = pa.as_chunks_mut::<4>();
                let (na_fours, na_rest) = na.as_chunks_mut::<4>();
                let (pb_fours, pb_rest) = pb.as_chunks_mut::<4>();
                let (nb_fours, nb_rest) = nb.as_chunks_mut::<4>();
                // `write_at`'s loop for both bodies, each body's half read straight from
                // memory (one 16-byte load; a pair taken apart in registers costs more)
                let half = |p: &LanePair, b: usize| Vec3A::from_vec4(Vec4::from_array(*p.half(b)));
                let mut lowest = [[Vec3A::INFINITY; 4]; 2];
                let fours = at_fours
                    .iter()
                    .zip(pa_fours.iter_mut().zip(na_fours))
                    .zip(pb_fours.iter_mut().zip(nb_fours));
                for ((four, (pa, na)), (pb, nb)) in fours {
                    let [v0, v1, v2, v3] = [four[0], four[1], four[2], four[3]].map(|v| v as usize);
                    let (p0, p1, p2, p3) = (
                        &positions[v0],
                        &positions[v1],
                        &positions[v2],
                        &positions[v3],
                    );
                    let (s0, s1, s2, s3) = (&sums[v0], &sums[v1], &sums[v2], &sums[v3]);
                    for (b, (p, n)) in [(pa, na), (pb, nb)].into_iter().enumerate() {
                        let written = [half(p0, b), half(p1, b), half(p2, b), half(p3, b)];
                        for (l, w) in lowest[b].iter_mut().zip(&written) {
                            *l = l.min(*w);
                        }
                        store_four(written, p);
                        store_four(
                            units_or_up(
                                [half(s0, b), half(s1, b), half(s2, b), half(s3, b)].each_ref(),
                            ),
                            n,
                        );
                    }
                }
                let rest = at_rest
                    .iter()
                    .zip(pa_rest.iter_mut().zip(na_rest))
                    .zip(pb_rest.iter_mut().zip(nb_rest));
                for ((&v, (pa, na)), (pb, nb)) in rest {
                    let (p, s) = (&positions[v as usize], &sums[v as usize]);
                    for (b, (o, n)) in [(pa, na), (pb, nb)].into_iter().enumerate() {
                        lowest[b][0] = lowest[b][0].min(half(p, b));
                        *o = half(p, b).to_array();
                        *n = unit_or_up(half(s, b)).to_array();
                    }
                }
                lowest.map(|l| l.iter().map(|l| l.y).fold(f32::INFINITY, f32::min))
            },
        )
    }

    /// Each face's vector area added to its corners: `sums`, `[positions.len()]`, from
    /// `positions` (at least the topology's vertices; read through `load`).
    #[inline(always)]
    fn accumulate<P, L: Lanes>(&self, positions: &[P], load: impl Fn(&P) -> L, sums: &mut Vec<L>) {
        sums.clear();
        sums.resize(positions.len(), L::ZERO);
        self.add_quads_and_triangles(positions, &load, sums);
        let at = |i: u32| load(&positions[i as usize]);
        for polygon in &self.polygons {
            // (as `Sum` adds, from zero)
            let n = (0..polygon.len())
                .map(|k| at(polygon[k]).cross(at(polygon[(k + 1) % polygon.len()])))
                .fold(L::ZERO, |sum, c| sum + c);
            for (k, &v) in polygon.iter().enumerate() {
                if !polygon[..k].contains(&v) {
                    sums[v as usize] += n;
                }
            }
        }
    }

    /// Each quad's vector area `(c − a) × (d − b)` added to its four corners' `sums`, strip by
    /// strip, then each triangle's `(b − a) × (c − a)` to its three, without bounds checks on
    /// `positions` and `sums`. Along a strip, quad `u₀ u₁ v₁ v₀`
    /// gives `(v₁ − u₀) × (v₀ − u₁)` (the same bits as from any other corner), and the rung it
    /// shares with the quad before is loaded once and updated once, with both quads' areas.
    ///
    /// Measured on the shipped model (13378 quads in 398 strips): the eight checked loads and
    /// updates made the quad-by-quad loop about a quarter slower (59 µs a body against 47,
    /// stand-alone); the strips took [`Self::compute`] from 84–89 µs to 72.5–73.5 µs (criterion).
    /// The triangles (all of a coarse level's faces) the same way: 1000 bodies at level 2 took
    /// 8.5–8.9 ms a frame with checked triangles, 8.2–8.5 ms without (`cargo bench --bench
    /// plugin`, three interleaved rounds).
    ///
    /// # Panics
    /// If `positions` or `sums` is shorter than the topology's vertices.
    #[expect(
        unsafe_code,
        reason = "bounds-check-free corner loads and updates, measured: 59 → 47 µs per body"
    )]
    #[inline(always)]
    fn add_quads_and_triangles<P, L: Lanes>(
        &self,
        positions: &[P],
        load: &impl Fn(&P) -> L,
        sums: &mut [L],
    ) {
        assert!(
            positions.len() >= self.vertices && sums.len() >= self.vertices,
            "{} positions ({} sums) for a topology of {} vertices",
            positions.len(),
            sums.len(),
            self.vertices
        );
        // Every corner is below `self.vertices` (`Self::new` sets it to one more than the largest
        // index of the faces, and the strips hold only those corners; the fields are private and
        // never changed after), and both slices are at least that long (asserted above).
        let at = |i: u32| {
            // SAFETY: `i` is a corner, below `self.vertices <= positions.len()` (see above).
            load(unsafe { positions.get_unchecked(i as usize) })
        };
        let mut add = |i: u32, n: L| {
            // SAFETY: `i` is a corner, below `self.vertices <= sums.len()` (see above).
            unsafe { *sums.get_unchecked_mut(i as usize) += n };
        };
        for rungs in self.quads.iter() {
            let [mut u0, mut v0] = rungs[0];
            let (mut pu0, mut pv0) = (at(u0), at(v0));
            let mut before = L::ZERO;
            for &[u1, v1] in &rungs[1..] {
                let (pu1, pv1) = (at(u1), at(v1));
                let n = (pv1 - pu0).cross(pv0 - pu1);
                let shared = before + n;
                add(u0, shared);
                add(v0, shared);
                (u0, v0, pu0, pv0, before) = (u1, v1, pu1, pv1, n);
            }
            add(u0, before);
            add(v0, before);
        }
        for &[a, b, c] in &self.triangles {
            let pa = at(a);
            let n = (at(b) - pa).cross(at(c) - pa);
            add(a, n);
            add(b, n);
            add(c, n);
        }
    }
}

/// Each sum made a unit vector, four at a time: `s / |s|`, or +Y where `s` is zero or not
/// finite. The same bits as one at a time ([`unit_or_up`]).
fn normalise_in_place(sums: &mut [Vec3A]) {
    let (fours, rest) = sums.as_chunks_mut::<4>();
    for four in fours {
        *four = units_or_up(four.each_ref());
    }
    for s in rest {
        *s = unit_or_up(*s);
    }
}

/// [`unit_or_up`] of four sums at once (one vector square root and division a four).
#[inline(always)]
fn units_or_up(four: [&Vec3A; 4]) -> [Vec3A; 4] {
    let x = Vec4::new(four[0].x, four[1].x, four[2].x, four[3].x);
    let y = Vec4::new(four[0].y, four[1].y, four[2].y, four[3].y);
    let z = Vec4::new(four[0].z, four[1].z, four[2].z, four[3].z);
    let length_squared = x * x + y * y + z * z;
    let usable = length_squared.cmpgt(Vec4::ZERO) & length_squared.is_finite_mask();
    let r = length_squared.sqrt().recip();
    let x = Vec4::select(usable, x * r, Vec4::ZERO);
    let y = Vec4::select(usable, y * r, Vec4::ONE);
    let z = Vec4::select(usable, z * r, Vec4::ZERO);
    [0, 1, 2, 3].map(|k| Vec3A::new(x[k], y[k], z[k]))
}

/// `s / |s|`, or +Y where `s` is zero or not finite.
#[inline(always)]
fn unit_or_up(s: Vec3A) -> Vec3A {
    let length_squared = s.length_squared();
    if length_squared > 0.0 && length_squared.is_finite() {
        s * length_squared.sqrt().recip()
    } else {
        Vec3A::Y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_at_a_time_normalisation_is_one_at_a_time_bit_for_bit() {
        let mut rng = crate::core::NormalRng::new(11);
        let mut sums: Vec<Vec3A> = (0..4001)
            .map(|_| {
                let scale = 10f32.powi((rng.next_normal() * 6.0) as i32);
                Vec3A::new(
                    rng.next_normal() as f32,
                    rng.next_normal() as f32,
                    rng.next_normal() as f32,
                ) * scale
            })
            .collect();
        // the cases that fall back to +Y, in every lane and in the tail
        for (k, special) in [
            Vec3A::ZERO,
            Vec3A::new(f32::NAN, 0.0, 1.0),
            Vec3A::new(f32::INFINITY, 1.0, 0.0),
            Vec3A::splat(1e30),
            Vec3A::splat(1e-30),
        ]
        .into_iter()
        .enumerate()
        {
            sums[k * 3] = special;
            sums[4000 - k] = special;
        }
        let expected: Vec<Vec3A> = sums.iter().map(|s| unit_or_up(*s)).collect();
        normalise_in_place(&mut sums);
        for (i, (s, e)) in sums.iter().zip(&expected).enumerate() {
            assert_eq!(
                s.to_array().map(f32::to_bits),
                e.to_array().map(f32::to_bits),
                "{i}"
            );
        }
        assert_eq!(sums[0], Vec3A::Y);
        assert_eq!(sums[3 * 3], Vec3A::Y); // 1e30² overflows
        assert_eq!(sums[4000 - 4], Vec3A::Y); // 1e-30² underflows to zero
    }

    #[test]
    fn the_avx_build_gives_the_plain_builds_bits() {
        // a bumpy 9 × 9 grid of quads; `compute` runs under `vex` (AVX where the CPU has it),
        // the same steps called here directly run in the plain build
        let side = 9u32;
        let mut rng = crate::core::NormalRng::new(8);
        let positions: Vec<[f32; 3]> = (0..side * side)
            .map(|i| {
                let z = 0.3 * rng.next_normal() as f32;
                [(i % side) as f32, (i / side) as f32, z]
            })
            .collect();
        let v = |x: u32, y: u32| y * side + x;
        let faces: Vec<u32> = (0..side - 1)
            .flat_map(|y| {
                (0..side - 1)
                    .flat_map(move |x| [v(x, y), v(x + 1, y), v(x + 1, y + 1), v(x, y + 1)])
            })
            .collect();
        let topology = MeshTopology {
            face_arities: vec![4; faces.len() / 4],
            indices: faces,
            ..Default::default()
        };
        let solver = NormalSolver::new(&topology);
        let mut scratch = NormalScratch::default();
        let mut normals = vec![[0.0; 3]; positions.len()];
        solver.compute(&positions, &mut scratch, &mut normals);
        let mut plain = NormalScratch::default();
        solver.accumulate(&positions, |p| Vec3A::from_array(*p), &mut plain.sums);
        normalise_in_place(&mut plain.sums);
        for (n, p) in normals.iter().zip(&plain.sums) {
            assert_eq!(n.map(f32::to_bits), p.to_array().map(f32::to_bits));
        }
    }

    #[test]
    fn a_reused_scratch_gives_a_fresh_scratchs_bits() {
        // after a bigger grid left its sums everywhere in the scratch: a 6 × 6 grid, one vertex
        // no quad has, and two positions past the topology
        let grid = |side: u32, skip_corner: bool| {
            let v = move |x: u32, y: u32| y * side + x;
            let faces: Vec<u32> = (0..side - 1)
                .flat_map(|y| (0..side - 1).map(move |x| (x, y)))
                .filter(|&xy| !(skip_corner && xy == (0, 0)))
                .flat_map(|(x, y)| [v(x, y), v(x + 1, y), v(x + 1, y + 1), v(x, y + 1)])
                .collect();
            NormalSolver::new(&MeshTopology {
                face_arities: vec![4; faces.len() / 4],
                indices: faces,
                ..Default::default()
            })
        };
        let mut rng = crate::core::NormalRng::new(12);
        let mut bumpy = |side: u32, n: u32| -> Vec<[f32; 3]> {
            (0..n)
                .map(|i| {
                    [
                        (i % side) as f32,
                        (i / side) as f32,
                        rng.next_normal() as f32,
                    ]
                })
                .collect()
        };
        let (a, b) = (bumpy(8, 64), bumpy(6, 38));
        let mut reused = NormalScratch::default();
        grid(8, false).compute(&a, &mut reused, &mut vec![[0.0; 3]; a.len()]);
        let solver = grid(6, true);
        let mut normals = vec![[0.0; 3]; b.len()];
        solver.compute(&b, &mut reused, &mut normals);
        let mut fresh = vec![[0.0; 3]; b.len()];
        solver.compute(&b, &mut NormalScratch::default(), &mut fresh);
        let bits = |n: &[[f32; 3]]| n.iter().map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
        assert_eq!(
            bits(&normals),
            bits(&fresh),
            "a reused scratch must not leak the last body's sums"
        );
        assert_eq!(fresh[0], [0.0, 1.0, 0.0], "in no quad: +Y");
        assert_eq!(fresh[37], [0.0, 1.0, 0.0], "past the topology: +Y");
    }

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
        NormalSolver::new(&topology).compute(
            &positions,
            &mut NormalScratch::default(),
            &mut normals,
        );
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

    /// A 7 × 7 grid of bumpy heights: quads, some split into triangles, two merged into a
    /// pentagon (the shared edge's middle vertex kept as a corner), and a vertex no face uses.
    fn mixed_mesh(seed: u64) -> (Vec<[f32; 3]>, Vec<Vec<u32>>, MeshTopology) {
        let side = 7u32;
        let mut rng = crate::core::NormalRng::new(seed);
        let mut positions: Vec<[f32; 3]> = (0..side * side)
            .map(|i| {
                let z = 0.3 * rng.next_normal() as f32;
                [(i % side) as f32, (i / side) as f32, z]
            })
            .collect();
        positions.push([9.0, 9.0, 9.0]);
        let v = |x: u32, y: u32| y * side + x;
        let mut faces: Vec<Vec<u32>> = Vec::new();
        for y in 0..side - 1 {
            for x in 0..side - 1 {
                let q = [v(x, y), v(x + 1, y), v(x + 1, y + 1), v(x, y + 1)];
                match (x + y) % 3 {
                    _ if (x, y) == (0, 0) || (x, y) == (1, 0) => {}
                    0 => {
                        faces.push(vec![q[0], q[1], q[2]]);
                        faces.push(vec![q[0], q[2], q[3]]);
                    }
                    _ => faces.push(q.to_vec()),
                }
            }
        }
        faces.push(vec![v(0, 0), v(1, 0), v(2, 0), v(2, 1), v(1, 1), v(0, 1)]);
        let topology = MeshTopology {
            face_arities: faces.iter().map(|f| f.len() as u32).collect(),
            indices: faces.iter().flatten().copied().collect(),
            ..Default::default()
        };
        (positions, faces, topology)
    }

    #[test]
    fn a_pair_of_bodies_gets_each_bodys_bits() {
        // two bodies of the mixed mesh (a vertex no face uses: +Y), the second with a collapsed
        // quad, at every tail length of the render vertices
        let (a, _, topology) = mixed_mesh(6);
        let (mut b, ..) = mixed_mesh(7);
        for v in [8, 9, 15, 16] {
            b[v] = b[8];
        }
        let solver = NormalSolver::new(&topology);
        let lanes =
            |p: &[[f32; 3]]| -> Vec<Vec3A> { p.iter().map(|p| Vec3A::from_array(*p)).collect() };
        let (a, b) = (lanes(&a), lanes(&b));
        let pair: Vec<LanePair> = a
            .iter()
            .zip(&b)
            .map(|(a, b)| LanePair::new(*a, *b))
            .collect();
        let mut scratch = NormalScratch::default();
        for extra in 0..5u32 {
            let at: Vec<u32> = (0..a.len() as u32)
                .chain([3, 0, 49, 17].into_iter().take(extra as usize))
                .collect();
            let buffers = || (vec![[f32::NAN; 3]; at.len()], vec![[f32::NAN; 3]; at.len()]);
            let ((mut pa, mut na), (mut pb, mut nb)) = (buffers(), buffers());
            let lowest = solver.write_pair_at(
                &pair,
                &mut scratch,
                &at,
                [(&mut pa, &mut na), (&mut pb, &mut nb)],
            );
            let together = [(&a, &pa, &na, lowest[0]), (&b, &pb, &nb, lowest[1])];
            for (body, (own, positions, normals, lowest)) in together.into_iter().enumerate() {
                let (mut p, mut n) = buffers();
                let alone = solver.write_at(own, &mut scratch, &at, &mut p, &mut n);
                let bits = |v: &[[f32; 3]]| -> Vec<[u32; 3]> {
                    v.iter().map(|p| p.map(f32::to_bits)).collect()
                };
                assert_eq!(bits(positions), bits(&p), "{extra} extra, body {body}");
                assert_eq!(bits(normals), bits(&n), "{extra} extra, body {body}");
                assert_eq!(lowest, alone, "{extra} extra, body {body}");
            }
        }
    }

    #[test]
    fn mixed_polygons_match_a_plain_newell_reference_summed_at_the_corners() {
        let (positions, faces, topology) = mixed_mesh(5);
        let mut normals = vec![[0.0; 3]; positions.len()];
        let mut scratch = NormalScratch::default();
        let solver = NormalSolver::new(&topology);
        solver.compute(&positions, &mut scratch, &mut normals);
        let p = |i: u32| glam::DVec3::from_array(positions[i as usize].map(f64::from));
        let mut reference = vec![glam::DVec3::ZERO; positions.len()];
        for face in &faces {
            let newell: glam::DVec3 = (0..face.len())
                .map(|k| p(face[k]).cross(p(face[(k + 1) % face.len()])))
                .sum();
            for &corner in face {
                reference[corner as usize] += newell;
            }
        }
        for (i, (n, r)) in normals.iter().zip(&reference).enumerate() {
            let r = r.try_normalize().unwrap_or(glam::DVec3::Y);
            let n = glam::DVec3::from_array(n.map(f64::from));
            assert!((n - r).length() < 1e-6, "vertex {i}: {n} against {r}");
        }
        // the lanes path, written through an index (a render layout's seam copies), agrees
        // bit for bit
        let lanes: Vec<Vec3A> = positions.iter().map(|p| Vec3A::from_array(*p)).collect();
        let at: Vec<u32> = (0..positions.len() as u32).chain([3, 0, 49]).collect();
        let mut scattered = vec![[0.0; 3]; at.len()];
        solver.compute_at(&lanes, &mut scratch, &at, &mut scattered);
        for (s, &v) in scattered.iter().zip(&at) {
            assert_eq!(*s, normals[v as usize]);
        }
        // and with the positions written alongside
        let mut written = vec![[0.0; 3]; at.len()];
        let mut written_normals = vec![[0.0; 3]; at.len()];
        let lowest = solver.write_at(
            &lanes,
            &mut scratch,
            &at,
            &mut written,
            &mut written_normals,
        );
        assert_eq!(written_normals, scattered);
        let plain_lowest = written.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
        assert_eq!(lowest, plain_lowest);
        for (w, &v) in written.iter().zip(&at) {
            assert_eq!(*w, positions[v as usize]);
        }
        // a second call reuses the scratch and gives the same normals
        let again = normals.clone();
        solver.compute(&positions, &mut scratch, &mut normals);
        assert_eq!(normals, again);
    }
}

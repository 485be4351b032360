//! Quads chained into strips, so that neighbouring quads share the loads and updates of the
//! edge between them.

use std::collections::HashMap;

/// The quads of a mesh as strips of rungs: strip `s` is `rungs[ends[s - 1]..ends[s]]` (from 0
/// for the first), and each two consecutive rungs `[u₀, v₀]`, `[u₁, v₁]` of a strip are the quad
/// `u₀ u₁ v₁ v₀`, a rotation of one of the mesh's quads (same winding). Every quad is in exactly
/// one strip, once.
///
/// Built greedily: each quad not yet placed starts a strip along whichever of its two directions
/// is longer, extended backwards and forwards across shared edges (an edge `x → y` of one quad is
/// crossed to the quad with `y → x`) through quads not yet placed. A closed ring (around a limb)
/// is one strip whose last rung repeats its first.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct QuadStrips {
    pub(crate) rungs: Vec<[u32; 2]>,
    pub(crate) ends: Vec<u32>,
}

/// A quad placed in a strip: `quads[quad]` read from corner `turn`, so that its corners are
/// `x₀ x₁ x₂ x₃ = u₀ u₁ v₁ v₀`.
#[derive(Clone, Copy, PartialEq, Eq)]
struct Placed {
    quad: u32,
    turn: u8,
}

impl QuadStrips {
    /// Chains `quads` (corner indices, any winding; non-manifold edges are simply not crossed
    /// twice) into strips.
    pub(crate) fn new(quads: &[[u32; 4]]) -> Self {
        // directed edge `x → y` → the quad that has it, and the corner `x` is at
        let mut edges: HashMap<(u32, u32), Placed> = HashMap::with_capacity(quads.len() * 4);
        for (q, quad) in quads.iter().enumerate() {
            for k in 0..4 {
                edges.entry((quad[k], quad[(k + 1) % 4])).or_insert(Placed {
                    quad: q as u32,
                    turn: k as u8,
                });
            }
        }
        let corner = |p: Placed, j: usize| quads[p.quad as usize][(p.turn as usize + j) % 4];
        // the quad after `p` shares `x₁ x₂` (it has `x₂ → x₁`), read so that its `x₀ x₃` are
        // `p`'s `x₁ x₂`
        let next = |p: Placed| {
            edges.get(&(corner(p, 2), corner(p, 1))).map(|e| Placed {
                quad: e.quad,
                turn: (e.turn + 1) % 4,
            })
        };
        // the quad before `p` shares `x₀ x₃` (it has `x₀ → x₃`), read so that its `x₁ x₂` are
        // `p`'s `x₀ x₃`
        let previous = |p: Placed| {
            edges.get(&(corner(p, 0), corner(p, 3))).map(|e| Placed {
                quad: e.quad,
                turn: (e.turn + 3) % 4,
            })
        };
        let mut placed = vec![false; quads.len()];
        // the strip walk that last visited each quad, to stop a walk that comes round again
        let mut visited = vec![u32::MAX; quads.len()];
        let mut walks = 0u32;
        let mut strips = Self::default();
        let mut best: Vec<Placed> = Vec::new();
        let mut strip: Vec<Placed> = Vec::new();
        for q in 0..quads.len() {
            if placed[q] {
                continue;
            }
            best.clear();
            for turn in [0, 1] {
                walks += 1;
                let seed = Placed {
                    quad: q as u32,
                    turn,
                };
                visited[q] = walks;
                // backwards from the seed (reversed below), then forwards from it
                strip.clear();
                let mut at = previous(seed);
                while let Some(p) = at.filter(|p| fresh(p, &placed, &visited, walks)) {
                    visited[p.quad as usize] = walks;
                    strip.push(p);
                    at = previous(p);
                }
                strip.reverse();
                strip.push(seed);
                let mut at = next(seed);
                while let Some(p) = at.filter(|p| fresh(p, &placed, &visited, walks)) {
                    visited[p.quad as usize] = walks;
                    strip.push(p);
                    at = next(p);
                }
                if strip.len() > best.len() {
                    std::mem::swap(&mut strip, &mut best);
                }
            }
            strips.rungs.push([corner(best[0], 0), corner(best[0], 3)]);
            for &p in &best {
                placed[p.quad as usize] = true;
                strips.rungs.push([corner(p, 1), corner(p, 2)]);
            }
            strips.ends.push(strips.rungs.len() as u32);
        }
        strips
    }

    /// The strips, each as its rungs (at least two).
    pub(crate) fn iter(&self) -> impl Iterator<Item = &[[u32; 2]]> {
        let starts = std::iter::once(0).chain(self.ends.iter().copied());
        starts
            .zip(&self.ends)
            .map(|(start, &end)| &self.rungs[start as usize..end as usize])
    }
}

/// Whether the quad of `p` is neither in a strip nor already in the walk `walk`.
fn fresh(p: &Placed, placed: &[bool], visited: &[u32], walk: u32) -> bool {
    !placed[p.quad as usize] && visited[p.quad as usize] != walk
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each strip's quads, as written, against the input: the same quads, each once, each a
    /// rotation of its original (same winding).
    fn assert_covers(quads: &[[u32; 4]], strips: &QuadStrips) {
        let canonical = |q: [u32; 4]| {
            (0..4)
                .map(|k| [q[k], q[(k + 1) % 4], q[(k + 2) % 4], q[(k + 3) % 4]])
                .min()
                .unwrap()
        };
        let mut expected: Vec<[u32; 4]> = quads.iter().map(|&q| canonical(q)).collect();
        let mut found: Vec<[u32; 4]> = strips
            .iter()
            .flat_map(|rungs| {
                rungs
                    .windows(2)
                    .map(|w| canonical([w[0][0], w[1][0], w[1][1], w[0][1]]))
            })
            .collect();
        expected.sort_unstable();
        found.sort_unstable();
        assert_eq!(found, expected);
    }

    #[test]
    fn a_grid_is_one_strip_per_row() {
        // 5 × 3 quads on a 6 × 4 grid of vertices
        let (w, h) = (6u32, 4u32);
        let v = |x: u32, y: u32| y * w + x;
        let quads: Vec<[u32; 4]> = (0..h - 1)
            .flat_map(|y| {
                (0..w - 1).map(move |x| [v(x, y), v(x + 1, y), v(x + 1, y + 1), v(x, y + 1)])
            })
            .collect();
        let strips = QuadStrips::new(&quads);
        assert_covers(&quads, &strips);
        assert_eq!(strips.ends.len(), 3, "{strips:?}");
    }

    #[test]
    fn a_ring_closes_on_its_first_rung() {
        // a tube of 8 quads round, 1 high
        let n = 8u32;
        let quads: Vec<[u32; 4]> = (0..n)
            .map(|i| [i, (i + 1) % n, n + (i + 1) % n, n + i])
            .collect();
        let strips = QuadStrips::new(&quads);
        assert_covers(&quads, &strips);
        assert_eq!(strips.ends, [n + 1]);
        assert_eq!(strips.rungs[0], strips.rungs[n as usize]);
    }

    #[test]
    fn mixed_windings_and_degenerate_quads_are_each_covered_once() {
        let mut rng = crate::core::NormalRng::new(3);
        let mut pick = |n: u32| ((rng.next_normal().abs() * 1e6) as u32) % n;
        for _ in 0..20 {
            let quads: Vec<[u32; 4]> = (0..40)
                .map(|_| [pick(12), pick(12), pick(12), pick(12)])
                .collect();
            assert_covers(&quads, &QuadStrips::new(&quads));
        }
        assert_eq!(QuadStrips::new(&[]), QuadStrips::default());
    }
}

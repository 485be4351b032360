//! The vectors the hot loops run on: one body's 16-byte lanes, or two bodies' side by side.

use std::ops::{Add, AddAssign, Mul, Sub};

use glam::Vec3A;

#[doc(hidden)] // not part of the API (semver-exempt): the paired fast path, for benchmarks and tests
/// Two bodies' values at one vertex, side by side: `[x₀ y₀ z₀ w₀ x₁ y₁ z₁ w₁]`, 32 bytes,
/// 32-byte aligned. Under AVX each operation is one 256-bit instruction (two 128-bit ones in
/// the plain build), so the map rows and the normals shape two bodies for about the cost of
/// one, and the index and weight loads are shared. Each half gets the operations a [`Vec3A`]
/// gets, in the same order: the same bits as each body alone.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct LanePair(pub [f32; 8]);

impl LanePair {
    /// All lanes zero.
    pub const ZERO: Self = Self([0.0; 8]);

    /// `a` in the first half, `b` in the second (fourth lanes zero).
    #[inline(always)]
    #[must_use]
    pub fn new(a: Vec3A, b: Vec3A) -> Self {
        let [a0, a1, a2] = a.to_array();
        let [b0, b1, b2] = b.to_array();
        Self([a0, a1, a2, 0.0, b0, b1, b2, 0.0])
    }

    /// The two halves (their fourth lanes dropped).
    #[inline(always)]
    #[must_use]
    pub fn halves(self) -> [Vec3A; 2] {
        // whole 16-byte halves (`Vec3A::new` would rebuild the fourth lane)
        let [a0, a1, a2, a3, b0, b1, b2, b3] = self.0;
        [
            Vec3A::from_vec4(glam::Vec4::new(a0, a1, a2, a3)),
            Vec3A::from_vec4(glam::Vec4::new(b0, b1, b2, b3)),
        ]
    }

    /// Body `body`'s four lanes (0: the first half, 1: the second).
    ///
    /// # Panics
    /// If `body` is not 0 or 1.
    #[inline(always)]
    #[must_use]
    pub fn half(&self, body: usize) -> &[f32; 4] {
        &self.0.as_chunks::<4>().0[body]
    }

    /// [`Self::half`], to write.
    ///
    /// # Panics
    /// If `body` is not 0 or 1.
    #[inline(always)]
    pub fn half_mut(&mut self, body: usize) -> &mut [f32; 4] {
        &mut self.0.as_chunks_mut::<4>().0[body]
    }

    /// Each half's components rotated: `[y z x w]` from `[x y z w]`.
    #[inline(always)]
    fn yzx(self) -> Self {
        let l = self.0;
        Self([l[1], l[2], l[0], l[3], l[5], l[6], l[4], l[7]])
    }

    /// Each half's components rotated: `[z x y w]` from `[x y z w]`.
    #[inline(always)]
    fn zxy(self) -> Self {
        let l = self.0;
        Self([l[2], l[0], l[1], l[3], l[6], l[4], l[5], l[7]])
    }

    #[inline(always)]
    fn zip(self, rhs: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        Self(std::array::from_fn(|i| f(self.0[i], rhs.0[i])))
    }
}

impl Add for LanePair {
    type Output = Self;
    #[inline(always)]
    fn add(self, rhs: Self) -> Self {
        self.zip(rhs, |a, b| a + b)
    }
}

impl AddAssign for LanePair {
    #[inline(always)]
    fn add_assign(&mut self, rhs: Self) {
        *self = *self + rhs;
    }
}

impl Sub for LanePair {
    type Output = Self;
    #[inline(always)]
    fn sub(self, rhs: Self) -> Self {
        self.zip(rhs, |a, b| a - b)
    }
}

impl Mul for LanePair {
    type Output = Self;
    #[inline(always)]
    fn mul(self, rhs: Self) -> Self {
        self.zip(rhs, |a, b| a * b)
    }
}

/// What the map rows and the normals need of their vectors, so one kernel serves one body
/// ([`Vec3A`]) and two ([`LanePair`]) with the same operations in the same order.
pub(crate) trait Lanes: Copy + Add<Output = Self> + Sub<Output = Self> + AddAssign {
    /// All lanes zero.
    const ZERO: Self;
    /// `v` for every body.
    fn broadcast(v: Vec3A) -> Self;
    /// Every lane times `w`.
    fn scale(self, w: f32) -> Self;
    /// Each body's cross product, `a × b` (the fourth lanes are left undefined).
    fn cross(self, rhs: Self) -> Self;
}

impl Lanes for Vec3A {
    const ZERO: Self = Vec3A::ZERO;
    #[inline(always)]
    fn broadcast(v: Vec3A) -> Self {
        v
    }
    #[inline(always)]
    fn scale(self, w: f32) -> Self {
        self * w
    }
    #[inline(always)]
    fn cross(self, rhs: Self) -> Self {
        Vec3A::cross(self, rhs)
    }
}

impl Lanes for LanePair {
    const ZERO: Self = LanePair::ZERO;
    #[inline(always)]
    fn broadcast(v: Vec3A) -> Self {
        Self::new(v, v)
    }
    #[inline(always)]
    fn scale(self, w: f32) -> Self {
        self * Self([w; 8])
    }
    #[inline(always)]
    fn cross(self, rhs: Self) -> Self {
        // x = a.y b.z − a.z b.y and so on: each product and difference as in `Vec3A::cross`
        // (products commute exactly), so the same bits
        self.yzx() * rhs.zxy() - self.zxy() * rhs.yzx()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_half_gets_one_bodys_bits() {
        let mut rng = crate::core::NormalRng::new(5);
        let mut v = || {
            let mut c =
                || (rng.next_normal() * 10f64.powi((rng.next_normal() * 3.0) as i32)) as f32;
            Vec3A::new(c(), c(), c())
        };
        for _ in 0..1000 {
            let (a0, a1, b0, b1) = (v(), v(), v(), v());
            let (a, b) = (LanePair::new(a0, a1), LanePair::new(b0, b1));
            let w = a0.x;
            let bits = |p: [Vec3A; 2]| p.map(|h| h.to_array().map(f32::to_bits));
            let pair = |x: Vec3A, y: Vec3A| bits([x, y]);
            assert_eq!(bits(a.halves()), pair(a0, a1));
            let half = |h: &[f32; 4]| Vec3A::from_slice(&h[..3]);
            assert_eq!(bits([half(a.half(0)), half(a.half(1))]), pair(a0, a1));
            let mut c = LanePair::ZERO;
            (*c.half_mut(0), *c.half_mut(1)) = (*b.half(0), *b.half(1));
            assert_eq!(c, b);
            assert_eq!(bits((a + b).halves()), pair(a0 + b0, a1 + b1));
            assert_eq!(bits((a - b).halves()), pair(a0 - b0, a1 - b1));
            assert_eq!(bits(a.scale(w).halves()), pair(a0.scale(w), a1.scale(w)));
            assert_eq!(
                bits(Lanes::cross(a, b).halves()),
                pair(a0.cross(b0), a1.cross(b1))
            );
        }
    }
}

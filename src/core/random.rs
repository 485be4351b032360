//! A small seeded Gaussian generator whose stream is fixed by this crate, not by a dependency's
//! version: xoshiro256** seeded through SplitMix64, normals by the Marsaglia polar method.
//!
//! The integer stream is identical on every platform; the normals use only IEEE-exact operations
//! plus `ln`, whose last-ulp rounding may differ between C libraries, which in practice leaves the
//! f32 coefficients identical.

/// Seeded standard-normal generator.
#[derive(Clone, Debug)]
pub struct NormalRng {
    state: [u64; 4],
    spare: Option<f64>,
}

impl NormalRng {
    /// A generator for `seed`; the same seed always gives the same sequence.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        let mut next = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self {
            state: [next(), next(), next(), next()],
            spare: None,
        }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// `count` coefficients from N(0, 1) as f32, each clamped to ±`clip` when given (infinity
    /// clamps nothing). A NaN or negative clip is an [`InvalidClip`] error and draws nothing.
    pub fn coefficients(
        &mut self,
        count: usize,
        clip: Option<f32>,
    ) -> Result<Vec<f32>, InvalidClip> {
        Ok(self.clamped(count, check_clip(clip)?))
    }

    /// `count` coefficients from N(0, 1) clamped to ±`limit` (≥ 0, possibly infinite).
    pub(crate) fn clamped(&mut self, count: usize, limit: f32) -> Vec<f32> {
        (0..count)
            .map(|_| (self.next_normal() as f32).clamp(-limit, limit))
            .collect()
    }

    /// A standard normal value, N(0, 1).
    pub fn next_normal(&mut self) -> f64 {
        if let Some(spare) = self.spare.take() {
            return spare;
        }
        loop {
            let u = 2.0 * self.next_f64() - 1.0;
            let v = 2.0 * self.next_f64() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let factor = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * factor);
                return u * factor;
            }
        }
    }
}

/// A clip that is NaN or negative: coefficients cannot be clamped to it.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("clip {0} is not a number of standard deviations ≥ 0")]
pub struct InvalidClip(pub f32);

/// The clamp limit of `clip`: its value (≥ 0, possibly infinite), or infinity for `None`.
///
/// # Errors
/// [`InvalidClip`] for a NaN or negative clip.
pub fn check_clip(clip: Option<f32>) -> Result<f32, InvalidClip> {
    match clip {
        None => Ok(f32::INFINITY),
        Some(k) if k >= 0.0 => Ok(k),
        Some(k) => Err(InvalidClip(k)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_is_fixed_and_normal() {
        let mut a = NormalRng::new(42);
        let mut b = NormalRng::new(42);
        let first: Vec<u64> = (0..4).map(|_| a.next_u64()).collect();
        assert_eq!(first, (0..4).map(|_| b.next_u64()).collect::<Vec<_>>());
        assert_ne!(
            first,
            (0..4)
                .map(|_| NormalRng::new(43).next_u64())
                .collect::<Vec<_>>()
        );
        let mut rng = NormalRng::new(7);
        let n = 200_000;
        let values: Vec<f64> = (0..n).map(|_| rng.next_normal()).collect();
        let mean = values.iter().sum::<f64>() / n as f64;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        let beyond_2 = values.iter().filter(|v| v.abs() > 2.0).count() as f64 / n as f64;
        assert!(
            (beyond_2 - 0.0455).abs() < 0.003,
            "two-sided tail beyond 2σ: {beyond_2}"
        );
    }
}

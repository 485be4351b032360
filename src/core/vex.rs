//! The hot loops compiled a second time for AVX, chosen at run time.

/// `f()`, compiled for AVX where this CPU has it (checked once, then cached by std): the same
/// operations, VEX-encoded, so that loads fold into arithmetic and broadcasts come straight from
/// memory. Results are the same bits either way (no fused multiply-adds: AVX alone, not FMA).
/// Elsewhere, and on other architectures, plain `f()`.
///
/// Used by the map rows, the components' sum and the normals. Measured on the shipped model
/// (criterion, `cargo bench --bench evaluate`, two interleaved runs): one body at level 0
/// 128.5–130.5 → 114–117.5 µs; 1000 changed bodies 64.9–65.7 → 61.9–62.6 ms a frame.
#[inline(always)]
pub(crate) fn vex<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        #[target_feature(enable = "avx")]
        fn with_avx<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        #[expect(
            unsafe_code,
            reason = "calls AVX code after checking that the CPU has AVX"
        )]
        // SAFETY: the only requirement of a `target_feature` function is that the CPU has the
        // feature, which was checked just above.
        return unsafe { with_avx(f) };
    }
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_the_closure_once_and_returns_its_value() {
        let mut calls = 0;
        let sum: f32 = vex(|| {
            calls += 1;
            [1.5f32, 2.25, -0.75].iter().sum()
        });
        assert_eq!((sum, calls), (3.0, 1));
    }
}

//! Helpers over point lists, `[[f32; 3]]` in model units.

/// The first point with a NaN or infinite coordinate.
#[must_use]
pub fn first_non_finite(points: &[[f32; 3]]) -> Option<usize> {
    points.iter().position(|p| !p.iter().all(|c| c.is_finite()))
}

/// Mean, max and RMS Euclidean distance between corresponding vertices.
#[must_use]
pub fn vertex_errors(a: &[[f32; 3]], b: &[[f32; 3]]) -> (f32, f32, f32) {
    let (mut sum, mut sum_sq, mut max) = (0.0f64, 0.0f64, 0.0f64);
    for (p, q) in a.iter().zip(b) {
        let d2: f64 = (0..3).map(|i| f64::from(p[i] - q[i]).powi(2)).sum();
        let d = d2.sqrt();
        sum += d;
        sum_sq += d2;
        max = max.max(d);
    }
    let n = a.len().max(1) as f64;
    ((sum / n) as f32, max as f32, (sum_sq / n).sqrt() as f32)
}

/// A point's exact position as a hash key: its coordinates' bits, with -0.0 and 0.0 as one.
pub(crate) fn position_key(p: &[f32; 3]) -> [u32; 3] {
    p.map(|c| (c + 0.0).to_bits())
}

//! Choosing the sample vertices the PCA runs on.

use std::fmt;
use std::str::FromStr;

use crate::core::{UnknownName, parse_name};

/// How sample vertices are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SamplingMethod {
    /// Farthest point sampling on the mean body: each new sample is the vertex farthest
    /// (Euclidean) from all samples so far. Even coverage, deterministic.
    Fps,
    /// Farthest point sampling for part of the budget, then rounds that add the vertices whose
    /// upsampling error over the training bodies is largest (and not next to a sample already).
    #[default]
    Refine,
}

impl fmt::Display for SamplingMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Fps => "fps",
            Self::Refine => "refine",
        })
    }
}

impl FromStr for SamplingMethod {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let table = [("fps", Self::Fps), ("refine", Self::Refine)];
        parse_name("sampling method", s, &table, &["fps", "refine"])
    }
}

/// Farthest point sampling: `count` distinct vertex indices of `positions`, starting from
/// `seeds` (kept first, in order) or, when there are none, from the vertex farthest from the
/// centroid. O(n · count).
///
/// # Panics
/// If a seed is not a vertex index of `positions`.
#[must_use]
pub fn farthest_point_samples(positions: &[[f32; 3]], count: usize, seeds: &[u32]) -> Vec<u32> {
    let n = positions.len();
    let count = count.min(n);
    let mut samples: Vec<u32> = Vec::with_capacity(count);
    let mut distance = vec![f32::INFINITY; n];
    let add = |v: u32, samples: &mut Vec<u32>, distance: &mut [f32]| {
        samples.push(v);
        let p = glam::Vec3::from_array(positions[v as usize]);
        for (d, q) in distance.iter_mut().zip(positions) {
            *d = d.min(p.distance_squared(glam::Vec3::from_array(*q)));
        }
    };
    for &v in seeds.iter().take(count) {
        if distance[v as usize] > 0.0 {
            add(v, &mut samples, &mut distance);
        }
    }
    if samples.is_empty() && count > 0 {
        let centroid = positions
            .iter()
            .map(|p| glam::Vec3::from_array(*p))
            .sum::<glam::Vec3>()
            / n as f32;
        let first = positions
            .iter()
            .enumerate()
            .max_by(|a, b| {
                centroid
                    .distance_squared(glam::Vec3::from_array(*a.1))
                    .total_cmp(&centroid.distance_squared(glam::Vec3::from_array(*b.1)))
            })
            .map_or(0, |(i, _)| i as u32);
        add(first, &mut samples, &mut distance);
    }
    while samples.len() < count {
        let (next, &d) = distance
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .expect("non-empty");
        if d <= 0.0 {
            break; // every remaining vertex coincides with a sample
        }
        add(next as u32, &mut samples, &mut distance);
    }
    samples
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_distinct_and_spread() {
        let grid: Vec<[f32; 3]> = (0..400)
            .map(|i| [(i % 20) as f32, (i / 20) as f32, 0.0])
            .collect();
        let samples = farthest_point_samples(&grid, 25, &[]);
        assert_eq!(samples.len(), 25);
        let mut sorted = samples.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 25);
        // The farthest-point invariant: no vertex is farther from the samples than the closest
        // two samples are from each other (each sample was the farthest vertex when chosen).
        let at = |s: u32| glam::Vec3::from_array(grid[s as usize]);
        let covering = grid
            .iter()
            .map(|p| {
                samples
                    .iter()
                    .map(|&s| at(s).distance(glam::Vec3::from_array(*p)))
                    .fold(f32::INFINITY, f32::min)
            })
            .fold(0.0, f32::max);
        let separation = samples
            .iter()
            .enumerate()
            .flat_map(|(i, &a)| samples[i + 1..].iter().map(move |&b| (a, b)))
            .map(|(a, b)| at(a).distance(at(b)))
            .fold(f32::INFINITY, f32::min);
        assert!(
            covering <= separation,
            "covering radius {covering} > sample separation {separation}"
        );
        assert!(
            covering < 4.0,
            "25 samples cover a 20 × 20 grid within 4 units: {covering}"
        );
    }
}

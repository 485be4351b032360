//! Measures sampled models against the full-resolution model built from the same meshes:
//! 200 random bodies within ±3 σ, mean and worst vertex error, file size and evaluation time.
//!
//! `cargo run --release --example upsampling_table -- DIR [SAMPLES...]` (DIR: registered OBJ meshes)

use std::path::PathBuf;
use std::time::Instant;

use bevy_pca_body::core::vertex_errors;
use bevy_pca_body::io;
use bevy_pca_body::io::read_registered_set;
use bevy_pca_body::model::{
    BodyModel, BodyModelScratch, BuildOptions, ComponentSelection, SamplingMethod, WeightScheme,
    build_model,
};

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(
        args.next()
            .expect("usage: upsampling_table DIR [SAMPLES...]"),
    );
    let counts: Vec<usize> = args.map(|a| a.parse().expect("a sample count")).collect();
    let counts = if counts.is_empty() {
        vec![500, 1500, 3000]
    } else {
        counts
    };
    let set = read_registered_set(&[dir], None, &|_, _| {}).expect("readable meshes");
    let neighbours = std::env::var("NEIGHBOURS")
        .ok()
        .and_then(|k| k.parse().ok())
        .unwrap_or(8);
    let options = BuildOptions::default()
        .components(ComponentSelection::Count(20))
        .neighbours(neighbours);
    let full = build_model(&set, &options, &mut |_| {}).expect("full model");
    let bodies = full.sample(2026, 200, Some(3.0)).unwrap();
    let reference: Vec<Vec<[f32; 3]>> = bodies
        .iter()
        .map(|c| full.evaluate_to_vec(c).unwrap())
        .collect();
    println!(
        "| samples | sampling | scheme | mean error (mm) | max error (mm) | vertices > 10 mm | file (KB) | evaluate (µs) |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    row("all", "-", "-", &full, &bodies, &reference);
    for &count in &counts {
        for sampling in [SamplingMethod::Fps, SamplingMethod::Refine] {
            for scheme in schemes() {
                let options = BuildOptions::default()
                    .samples(Some(count))
                    .sampling(sampling)
                    .weights(scheme);
                let model = build_model(&set, &options, &mut |_| {}).expect("sampled model");
                row(
                    &count.to_string(),
                    &sampling.to_string(),
                    &scheme.to_string(),
                    &model,
                    &bodies,
                    &reference,
                );
            }
        }
    }
}

fn row(
    samples: &str,
    sampling: &str,
    scheme: &str,
    model: &BodyModel,
    bodies: &[Vec<f32>],
    reference: &[Vec<[f32; 3]>],
) {
    if model.component_count() < bodies[0].len() {
        // The map's weights can wreck the PCA's inner product (the barycentric scheme can).
        println!(
            "| {samples} | {sampling} | {scheme} | PCA collapsed to {} component(s) | – | – | – | – |",
            model.component_count()
        );
        return;
    }
    let mut out = vec![[0.0; 3]; model.vertex_count()];
    let mut scratch = BodyModelScratch::default();
    let (mut mean, mut max, mut over) = (0.0f64, 0.0f32, 0usize);
    for (c, r) in bodies.iter().zip(reference) {
        model.evaluate(c, &mut scratch, &mut out).unwrap();
        let (m, x, _) = vertex_errors(&out, r);
        mean += f64::from(m);
        max = max.max(x);
        over += out
            .iter()
            .zip(r)
            .filter(|(a, b)| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f32>() > 1e-4)
            .count();
    }
    // best of 20 rounds of 100 evaluations (one core)
    let micros = (0..20)
        .map(|_| {
            let start = Instant::now();
            for i in 0..100 {
                model
                    .evaluate(&bodies[i % bodies.len()], &mut scratch, &mut out)
                    .unwrap();
            }
            start.elapsed().as_secs_f64() * 1e4
        })
        .fold(f64::INFINITY, f64::min);
    let kb = io::to_bytes(model).len() as f64 / 1024.0;
    println!(
        "| {samples} | {sampling} | {scheme} | {:.3} | {:.2} | {over} | {kb:.0} | {micros:.0} |",
        1e3 * mean / bodies.len() as f64,
        1e3 * max
    );
}

fn schemes() -> Vec<WeightScheme> {
    match std::env::var("SCHEMES") {
        Ok(list) => list
            .split(',')
            .map(|s| s.parse().expect("a weight scheme"))
            .collect(),
        Err(_) => vec![
            WeightScheme::LeastSquares,
            WeightScheme::InverseDistance,
            WeightScheme::Barycentric,
        ],
    }
}

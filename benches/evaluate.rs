//! Evaluating one body of the shipped model (13380 vertices, 20 components): through the
//! upsampling map (the product path), the plain reference map, and the dense baked basis.
#![expect(
    missing_docs,
    reason = "criterion_group! defines an undocumented public function"
)]

use std::hint::black_box;

use bevy_pca_body::geometry::NormalSolver;
use bevy_pca_body::geometry::RenderLayout;
use bevy_pca_body::io::read_model;
use bevy_pca_body::model::BodyModelScratch;
use criterion::{Criterion, criterion_group, criterion_main};

fn evaluate(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let sampled = read_model(path.as_ref()).expect("the shipped model");
    let dense = sampled.to_dense();
    let coefficients = sampled.sample(1, 1, Some(3.0)).unwrap().remove(0);
    let mut out = vec![[0.0; 3]; sampled.vertex_count()];
    let mut scratch = BodyModelScratch::default();
    let name = |what: &str| {
        format!(
            "{what} ({} vertices, {} samples, {} components)",
            sampled.vertex_count(),
            sampled.sample_count(),
            sampled.component_count()
        )
    };
    c.bench_function(&name("evaluate through the upsampling map"), |b| {
        b.iter(|| {
            sampled
                .evaluate(black_box(&coefficients), &mut scratch, &mut out)
                .unwrap()
        })
    });
    let (map, _) = sampled.upsampling().expect("a sampled model");
    let mut displacements = vec![[0.0; 3]; sampled.sample_count()];
    c.bench_function(&name("evaluate through the map, plain reference"), |b| {
        b.iter(|| {
            sampled
                .sample_displacements(black_box(&coefficients), &mut displacements)
                .unwrap();
            map.apply(sampled.mean(), &displacements, &mut out);
        })
    });
    c.bench_function(&name("evaluate the dense baked basis"), |b| {
        b.iter(|| {
            dense
                .evaluate(black_box(&coefficients), &mut scratch, &mut out)
                .unwrap()
        })
    });
    let solver = NormalSolver::new(sampled.topology());
    let mut normals = vec![[0.0; 3]; sampled.vertex_count()];
    c.bench_function("area-weighted normals (13378 quads)", |b| {
        b.iter(|| solver.compute(black_box(&out), &mut normals))
    });
    let layout = RenderLayout::new(sampled.topology());
    let mut render = vec![[0.0; 3]; layout.vertex_count()];
    c.bench_function("scatter to render vertices (14517)", |b| {
        b.iter(|| layout.scatter(black_box(&out), &mut render))
    });
}

criterion_group!(benches, evaluate);
criterion_main!(benches);

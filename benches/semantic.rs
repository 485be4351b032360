//! Semantic controls on the shipped model: measuring one body, and solving exact targets.
#![expect(
    missing_docs,
    reason = "criterion_group! defines an undocumented public function"
)]

use std::hint::black_box;

use bevy_pca_body::geometry::Measurement;
use bevy_pca_body::io::read_model;
use bevy_pca_body::semantic::{Target, TargetOptions};
use criterion::{Criterion, criterion_group, criterion_main};

fn semantic(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let model = read_model(path.as_ref()).expect("the shipped model");
    let body = model.evaluate_to_vec(&[]).unwrap();
    let measurer = model.measurer().unwrap();
    c.bench_function(
        "measure one body (stature, volume, 3 girths, inseam)",
        |b| b.iter(|| measurer.measure(black_box(&body)).unwrap()),
    );
    let options = TargetOptions::default();
    let targets = [
        Target::new(Measurement::Stature, 1.80),
        Target::new(Measurement::Mass, 75.0),
    ];
    c.bench_function("fit targets 1.80 m, 75 kg from the mean", |b| {
        b.iter(|| {
            model
                .fit_targets(&[], black_box(&targets), &options)
                .unwrap()
        })
    });
    let start = model.sample(11, 1, Some(2.0)).unwrap().remove(0);
    let stature = model.measure(&start).unwrap().stature;
    c.bench_function("stature slider +5 cm, mass and girths held", |b| {
        b.iter(|| {
            model
                .edit_measurement(&start, Measurement::Stature, stature + 0.05, &options)
                .unwrap()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = semantic
}
criterion_main!(benches);

//! Acceptance checks on the 120 shared MakeHuman bodies. They need the data set, which is not in
//! the repository: run them with `cargo test --test makehuman_data -- --ignored`
//! (`.ci/run` does when the folder exists). `PCABODY_DATA` overrides the folder.

use std::path::PathBuf;

use bevy_pca_body::model::vertex_errors;
use bevy_pca_body::{
    BuildOptions, ComponentSelection, RegisteredSet, WeightScheme, build_model, read_registered_set,
};

fn data() -> RegisteredSet {
    let dir = std::env::var_os("PCABODY_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../shared/data/makehuman-bodies"
            ))
        });
    read_registered_set(&[dir], None, &|_, _| {}).expect("the MakeHuman bodies (set PCABODY_DATA)")
}

#[test]
#[ignore = "needs ../shared/data/makehuman-bodies"]
fn explained_variance_matches_the_svd_reference() {
    let set = data();
    assert_eq!(set.bodies.len(), 120);
    let options = BuildOptions {
        components: ComponentSelection::Count(200),
        ..Default::default()
    };
    let model = build_model(&set, &options, &mut |_| {}).unwrap();
    let cumulative = model.cumulative_variance();
    // numpy's SVD of the 120 × 40140 centred matrix: 92.5 %, 99.00 %, 99.63 %, 99.94 %, 99.995 %.
    for (count, reference) in [
        (1, 0.925),
        (6, 0.9900),
        (10, 0.9963),
        (20, 0.9994),
        (40, 0.99995),
    ] {
        let decimals = if count == 1 { 1e-3 } else { 5e-5 };
        assert!(
            (cumulative[count - 1] - reference).abs() <= decimals,
            "{count}: {}",
            cumulative[count - 1]
        );
    }
    let m = model.component_count();
    let mut worst = 0f64;
    for i in 0..m {
        for j in 0..m {
            let d: f64 = model
                .component(i)
                .iter()
                .zip(model.component(j))
                .map(|(a, b)| f64::from(*a) * f64::from(*b))
                .sum();
            worst = worst.max((d - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    assert!(worst < 1e-5, "|UᵀU − I| = {worst}");
    for body in &set.bodies {
        let projection = model.project(body).unwrap();
        assert!(
            projection.max_error < 1e-5,
            "all components reconstruct: {}",
            projection.max_error
        );
    }
}

#[test]
#[ignore = "needs ../shared/data/makehuman-bodies"]
fn default_upsampling_stays_within_bounds_of_the_full_model() {
    let set = data();
    let options = BuildOptions {
        components: ComponentSelection::Count(20),
        ..Default::default()
    };
    let full = build_model(&set, &options, &mut |_| {}).unwrap();
    let bodies = full.sample(2026, 200, Some(3.0));
    let measure = |weights| {
        let options = BuildOptions {
            samples: Some(1500),
            weights,
            ..options.clone()
        };
        let sampled = build_model(&set, &options, &mut |_| {}).unwrap();
        let (mut mean, mut max, mut over_10mm) = (0f64, 0f32, 0usize);
        for c in &bodies {
            let (a, b) = (
                sampled.evaluate_to_vec(c).unwrap(),
                full.evaluate_to_vec(c).unwrap(),
            );
            let (m, x, _) = vertex_errors(&a, &b);
            mean += f64::from(m) / bodies.len() as f64;
            max = max.max(x);
            over_10mm += vertex_distances(&a, &b).filter(|&d| d > 0.010).count();
        }
        eprintln!(
            "{weights}: mean {:.3} mm, max {:.2} mm, {over_10mm} vertex positions over 10 mm",
            1e3 * mean,
            1e3 * max
        );
        (mean, max, over_10mm)
    };
    let (mean, max, over) = measure(WeightScheme::default());
    assert!(mean < 0.5e-3, "mean {mean}");
    assert!(max < 8e-3, "max {max}");
    assert_eq!(over, 0);
    let (_, barycentric_max, _) = measure(WeightScheme::Barycentric);
    assert!(
        barycentric_max > 0.1,
        "the source report's scheme flies off ({barycentric_max} m)"
    );
}

fn vertex_distances<'a>(a: &'a [[f32; 3]], b: &'a [[f32; 3]]) -> impl Iterator<Item = f32> + 'a {
    a.iter().zip(b).map(|(p, q)| {
        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
    })
}

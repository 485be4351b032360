//! The shape space on synthetic registered bodies: PCA, evaluate, project, sample, interpolate,
//! the source report's α sliders, sampled models and their upsampling map.

mod common;

use bevy_pca_body::core::vertex_errors;
use bevy_pca_body::core::{LanePair, MeshTopology};
use bevy_pca_body::model::{
    BodyModel, BodyModelError, BodyModelScratch, BuildError, BuildOptions, ComponentSelection,
    SamplingMethod, WeightScheme, build_model,
};
use bevy_pca_body::model::{MapInput, build_map};

fn full_model(k: usize, components: usize) -> BodyModel {
    let options = BuildOptions::default().components(ComponentSelection::Count(components));
    build_model(&common::set(k, 1), &options, &mut |_| {}).unwrap()
}

fn sampled_model(samples: usize, weights: WeightScheme) -> BodyModel {
    let options = BuildOptions::default()
        .components(ComponentSelection::Count(6))
        .samples(Some(samples))
        .weights(weights);
    build_model(&common::set(30, 1), &options, &mut |_| {}).unwrap()
}

/// Full-resolution component i, `[3n]`.
fn direction(model: &BodyModel, i: usize) -> Vec<f32> {
    model.full_component(i, 1.0).into_flattened()
}

fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(*x) * f64::from(*y))
        .sum()
}

#[test]
fn components_are_orthonormal_and_ordered() {
    let model = full_model(20, 100);
    assert!(
        (7..=19).contains(&model.component_count()),
        "k = 20 centred bodies span at most 19 dimensions"
    );
    for i in 0..model.component_count() {
        for j in 0..model.component_count() {
            let expected = if i == j { 1.0 } else { 0.0 };
            let d = dot(model.component(i), model.component(j));
            assert!((d - expected).abs() < 1e-5, "<u{i}, u{j}> = {d}");
        }
    }
    assert!(model.std_devs().windows(2).all(|w| w[0] >= w[1]));
    let total: f32 = model.explained_variance().iter().sum();
    assert!(
        (total - 1.0).abs() < 1e-5,
        "all components explain everything: {total}"
    );
}

#[test]
fn all_components_reconstruct_every_training_body() {
    let set = common::set(20, 1);
    let model = full_model(20, 100);
    for body in &set.bodies {
        let projection = model.project(body).unwrap();
        assert!(
            projection.max_error < 2e-6,
            "max error {}",
            projection.max_error
        );
        let (_, max, _) = vertex_errors(
            &model.evaluate_to_vec(&projection.coefficients).unwrap(),
            body,
        );
        assert!(max < 2e-6);
    }
}

#[test]
fn std_devs_match_the_training_coefficients() {
    // c_i = <x - mean, u_i> / σ_i over the training set has unit sample variance (k - 1).
    let set = common::set(25, 1);
    let model = full_model(25, 5);
    let coefficients: Vec<Vec<f32>> = set
        .bodies
        .iter()
        .map(|b| model.project(b).unwrap().coefficients)
        .collect();
    for i in 0..5 {
        let var: f64 = coefficients
            .iter()
            .map(|c| f64::from(c[i]).powi(2))
            .sum::<f64>()
            / 24.0;
        assert!((var - 1.0).abs() < 1e-3, "component {i}: variance {var}");
    }
}

#[test]
fn variance_selection_keeps_the_fewest_components_that_reach_it() {
    let set = common::set(20, 1);
    let options = BuildOptions::default().components(ComponentSelection::Variance(0.9));
    let model = build_model(&set, &options, &mut |_| {}).unwrap();
    let cumulative = model.cumulative_variance();
    assert!(*cumulative.last().unwrap() >= 0.9 - 1e-6);
    if cumulative.len() > 1 {
        assert!(cumulative[cumulative.len() - 2] < 0.9);
    }
}

#[test]
fn evaluate_checks_its_inputs_and_pads_with_zeros() {
    let model = full_model(12, 5);
    assert_eq!(
        model.evaluate_to_vec(&[]).unwrap(),
        model.mean(),
        "no coefficients is the mean, exactly"
    );
    let short = model.evaluate_to_vec(&[1.0, -0.5]).unwrap();
    let padded = model.evaluate_to_vec(&[1.0, -0.5, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(short, padded);
    assert_eq!(
        model.evaluate_to_vec(&[0.0; 6]),
        Err(BodyModelError::TooManyCoefficients {
            found: 6,
            components: 5
        })
    );
    assert!(matches!(
        model.evaluate_to_vec(&[0.0, f32::NAN]),
        Err(BodyModelError::NonFiniteCoefficient { index: 1, .. })
    ));
    assert!(matches!(
        model.evaluate_to_vec(&[f32::INFINITY]),
        Err(BodyModelError::NonFiniteCoefficient { index: 0, .. })
    ));
    let mut wrong = vec![[0.0; 3]; 3];
    assert!(matches!(
        model.evaluate(&[1.0], &mut BodyModelScratch::default(), &mut wrong),
        Err(BodyModelError::VertexCount { found: 3, .. })
    ));
    assert!(matches!(
        model.project(&wrong),
        Err(BodyModelError::VertexCount { found: 3, .. })
    ));
}

#[test]
fn evaluate_follows_the_formula() {
    let model = full_model(12, 4);
    let c = [0.7f32, -1.2, 0.3, 2.0];
    let body = model.evaluate_to_vec(&c).unwrap();
    for (v, p) in body.iter().enumerate() {
        for (a, (&x, &mean)) in p.iter().zip(&model.mean()[v]).enumerate() {
            let expected: f32 = mean
                + (0..4)
                    .map(|i| c[i] * model.std_devs()[i] * model.component(i)[3 * v + a])
                    .sum::<f32>();
            assert!((x - expected).abs() < 1e-6);
        }
    }
}

#[test]
fn project_recovers_model_bodies() {
    let model = full_model(15, 6);
    let c = [1.5f32, -0.5, 0.25, 0.0, -2.0, 0.75];
    let projection = model.project(&model.evaluate_to_vec(&c).unwrap()).unwrap();
    for (a, b) in projection.coefficients.iter().zip(&c) {
        assert!((a - b).abs() < 1e-3, "{:?}", projection.coefficients);
    }
    assert!(projection.max_error < 1e-5);
}

#[test]
fn sampling_is_seeded_and_clipped() {
    let model = full_model(12, 8);
    let a = model.sample(42, 5, None).unwrap();
    assert_eq!(a, model.sample(42, 5, None).unwrap());
    assert_ne!(a, model.sample(43, 5, None).unwrap());
    assert!(a.iter().all(|c| c.len() == 8));
    let clipped = model.sample(7, 200, Some(1.0)).unwrap();
    assert!(clipped.iter().flatten().all(|c| c.abs() <= 1.0));
    assert!(
        clipped.iter().flatten().any(|c| c.abs() == 1.0),
        "some values were clipped"
    );
}

#[test]
fn interpolation_follows_the_source_report() {
    let model = full_model(12, 4);
    let (a, b) = ([1.0f32, 2.0, 3.0], [-1.0f32, 0.0]);
    assert_eq!(model.interpolate(&a, &b, 1.0).unwrap(), vec![1.0, 2.0, 3.0]);
    assert_eq!(
        model.interpolate(&a, &b, 0.0).unwrap(),
        vec![-1.0, 0.0, 0.0]
    );
    assert_eq!(
        model.interpolate(&a, &b, 0.25).unwrap(),
        vec![-0.5, 0.5, 0.75]
    );
    assert!(model.interpolate(&a, &b, f32::NAN).is_err());
    assert!(model.interpolate(&[0.0; 5], &b, 0.5).is_err());
}

#[test]
fn alpha_sliders_reproduce_the_scaled_projection() {
    for model in [
        full_model(12, 8),
        sampled_model(120, WeightScheme::LeastSquares),
    ] {
        let alpha = [1.3f32, 0.8, 1.0, 1.1, 0.9, 1.2];
        let body = model
            .evaluate_to_vec(&model.alpha_to_coefficients(&alpha).unwrap())
            .unwrap();
        // U_scaledProj(p̄) = p̄ + Σ_{i≤6} (α_i − 1)<p̄,u_i> u_i, written out.
        let mean = model.mean().as_flattened();
        let mut expected: Vec<f64> = mean.iter().map(|&x| f64::from(x)).collect();
        for (i, a) in alpha.iter().enumerate() {
            let u = direction(&model, i);
            let p = dot(mean, &u);
            for (e, ui) in expected.iter_mut().zip(&u) {
                *e += f64::from(a - 1.0) * p * f64::from(*ui);
            }
        }
        for (x, e) in body.as_flattened().iter().zip(&expected) {
            assert!((f64::from(*x) - e).abs() < 1e-4, "{x} vs {e}");
        }
        assert!(
            model
                .alpha_to_coefficients(&[1.0; 6])
                .unwrap()
                .iter()
                .all(|&c| c == 0.0)
        );
    }
}

#[test]
fn build_rejects_too_few_identical_or_bad_options() {
    let set = common::set(1, 1);
    assert!(matches!(
        build_model(&set, &BuildOptions::default(), &mut |_| {}),
        Err(BuildError::TooFewMeshes { found: 1 })
    ));
    let mut same = common::set(3, 1);
    same.bodies = vec![same.bodies[0].clone(); 3];
    assert!(matches!(
        build_model(&same, &BuildOptions::default(), &mut |_| {}),
        Err(BuildError::NoVariation)
    ));
    let set = common::set(5, 1);
    for options in [
        BuildOptions::default().components(ComponentSelection::Count(0)),
        BuildOptions::default().components(ComponentSelection::Variance(1.5)),
        BuildOptions::default().samples(Some(0)),
        BuildOptions::default().samples(Some(1_000_000)),
        BuildOptions::default().samples(Some(50)).neighbours(0),
    ] {
        assert!(
            matches!(
                build_model(&set, &options, &mut |_| {}),
                Err(BuildError::InvalidOption { .. })
            ),
            "{options:?}"
        );
    }
}

#[test]
fn sampled_model_gives_the_mean_at_zero_and_matches_the_reference_paths() {
    for weights in [
        WeightScheme::LeastSquares,
        WeightScheme::InverseDistance,
        WeightScheme::Barycentric,
    ] {
        let model = sampled_model(100, weights);
        assert_eq!(model.sample_count(), 100);
        assert_eq!(
            model.evaluate_to_vec(&[]).unwrap(),
            model.mean(),
            "{weights}: c = 0 is the mean exactly"
        );
        let (map, info) = model.upsampling().unwrap();
        assert_eq!(info.scheme, weights.to_string());
        let dense = model.to_dense();
        let mut displacements = vec![[0.0; 3]; model.sample_count()];
        let mut reference = vec![[0.0; 3]; model.vertex_count()];
        for c in model.sample(5, 10, Some(3.0)).unwrap() {
            let fast = model.evaluate_to_vec(&c).unwrap();
            model.sample_displacements(&c, &mut displacements).unwrap();
            map.apply(model.mean(), &displacements, &mut reference);
            let (_, max, _) = vertex_errors(&fast, &reference);
            assert!(
                max < 1e-5,
                "{weights}: map fast path vs plain reference: {max}"
            );
            let (_, max, _) = vertex_errors(&fast, &dense.evaluate_to_vec(&c).unwrap());
            assert!(max < 1e-5, "{weights}: map vs dense baked basis: {max}");
        }
    }
}

#[test]
fn sampled_components_are_orthonormal_once_upsampled() {
    let model = sampled_model(150, WeightScheme::LeastSquares);
    for i in 0..model.component_count() {
        for j in 0..model.component_count() {
            let d = dot(&direction(&model, i), &direction(&model, j));
            assert!(
                (d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-4,
                "<U{i}, U{j}> = {d}"
            );
        }
    }
}

#[test]
fn least_squares_map_reproduces_the_full_model_closely() {
    let set = common::set(30, 1);
    let options = BuildOptions::default().components(ComponentSelection::Count(6));
    let full = build_model(&set, &options, &mut |_| {}).unwrap();
    let errors = |weights, sampling| {
        let options = BuildOptions::default()
            .samples(Some(120))
            .weights(weights)
            .sampling(sampling)
            .neighbours(8);
        let model = build_model(&set, &options, &mut |_| {}).unwrap();
        let mut worst = 0f32;
        for c in full.sample(9, 50, Some(3.0)).unwrap() {
            let (_, max, _) = vertex_errors(
                &model.evaluate_to_vec(&c).unwrap(),
                &full.evaluate_to_vec(&c).unwrap(),
            );
            worst = worst.max(max);
        }
        worst
    };
    let ls = errors(WeightScheme::LeastSquares, SamplingMethod::Refine);
    let idw = errors(WeightScheme::InverseDistance, SamplingMethod::Fps);
    // Measured with K = 8: 4.1e-3 against 3.4e-2 on this coarse 266-vertex sphere (1 unit tall).
    assert!(ls < 5e-3, "least-squares worst vertex {ls}");
    assert!(
        ls < idw / 4.0,
        "least squares ({ls}) beats inverse distance ({idw}) by far"
    );
}

/// Two parallel sheets 2 mm apart (like an inner thigh against the other): every vertex must
/// draw its displacement from samples on its own sheet only.
#[test]
fn neighbours_never_cross_a_gap_between_nearly_touching_parts() {
    let (w, h) = (12usize, 12usize);
    let mut topology = MeshTopology::default();
    let mut mean = Vec::new();
    for sheet in 0..2 {
        let base = (sheet * w * h) as u32;
        for j in 0..h {
            for i in 0..w {
                mean.push([i as f32 * 0.01, j as f32 * 0.01, sheet as f32 * 0.002]);
            }
        }
        for j in 0..h - 1 {
            for i in 0..w - 1 {
                let v = |i: usize, j: usize| base + (j * w + i) as u32;
                topology.face_arities.push(4);
                let quad = [v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1)];
                topology.indices.extend(if sheet == 0 {
                    quad
                } else {
                    [quad[0], quad[3], quad[2], quad[1]]
                });
            }
        }
    }
    let samples: Vec<u32> = (0..mean.len() as u32)
        .filter(|v| (v % w as u32).is_multiple_of(3) && (v / w as u32).is_multiple_of(3))
        .collect();
    // Each sheet moves on its own: the training bodies push them apart and together.
    let bodies: Vec<Vec<[f32; 3]>> = (0..6)
        .map(|b| {
            mean.iter()
                .enumerate()
                .map(|(v, p)| {
                    let side = if v < w * h { -1.0 } else { 1.0 };
                    [p[0], p[1], p[2] + side * 0.003 * b as f32 * (1.0 + p[0])]
                })
                .collect()
        })
        .collect();
    for weights in [WeightScheme::LeastSquares, WeightScheme::InverseDistance] {
        let input = MapInput {
            mean: &mean,
            topology: &topology,
            samples: &samples,
            bodies: &bodies,
        };
        let map = build_map(&input, weights, 8);
        for v in 0..mean.len() {
            let own_sheet = v / (w * h);
            for (&slot, &weight) in map.row_indices(v).iter().zip(map.row_weights(v)) {
                if weight != 0.0 {
                    assert_eq!(
                        samples[slot as usize] as usize / (w * h),
                        own_sheet,
                        "{weights}: vertex {v} uses the other sheet"
                    );
                }
            }
        }
    }
}

#[test]
fn padded_map_path_matches_the_reference_for_any_k_and_checks_its_input_length() {
    // K = 5 takes the run-time-K loop, K = 6 the compile-time one.
    for (n, samples, k) in [(40usize, 12usize, 5u32), (40, 12, 6)] {
        let indices: Vec<u32> = (0..n * k as usize)
            .map(|i| ((i * 7 + i / 3) % samples) as u32)
            .collect();
        let weights: Vec<f32> = (0..n * k as usize)
            .map(|i| (i % 5) as f32 * 0.1 - 0.15)
            .collect();
        let map =
            bevy_pca_body::model::UpsamplingMap::new(k, indices, weights, n, samples).unwrap();
        let base: Vec<[f32; 3]> = (0..n).map(|i| [i as f32, 1.0, -(i as f32)]).collect();
        let d: Vec<[f32; 3]> = (0..samples)
            .map(|s| [s as f32 * 0.5, 1.0 - s as f32, 0.25])
            .collect();
        let padded: Vec<[f32; 4]> = d.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        let (mut fast, mut reference) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
        map.apply_padded(&base, &padded, &mut fast);
        map.apply(&base, &d, &mut reference);
        let (_, max, _) = vertex_errors(&fast, &reference);
        assert!(max < 1e-5, "K = {k}: {max}");
        let mut lanes = vec![glam::Vec3A::ZERO; n];
        map.apply_padded_to_lanes(&base, &padded, &mut lanes);
        assert!(
            lanes.iter().zip(&fast).all(|(l, f)| l.to_array() == *f),
            "K = {k}: the lanes writer gives the same rows bit for bit"
        );
        let short = std::panic::catch_unwind(|| {
            let mut out = vec![[0.0; 3]; n];
            map.apply_padded(&base, &padded[..samples - 1], &mut out);
        });
        assert!(
            short.is_err(),
            "K = {k}: too few displacements must panic, not read past the end"
        );
    }
}

#[test]
fn evaluate_padded_gives_evaluate_bit_for_bit_sampled_or_dense_and_checks_its_inputs() {
    let sampled = sampled_model(100, WeightScheme::LeastSquares);
    for model in [sampled.clone(), sampled.to_dense()] {
        let mut scratch = BodyModelScratch::default();
        let mut lanes = vec![glam::Vec3A::ZERO; model.vertex_count()];
        for c in model.sample(4, 11, Some(3.0)).unwrap() {
            let plain = model.evaluate_to_vec(&c).unwrap();
            model.evaluate_padded(&c, &mut scratch, &mut lanes).unwrap();
            assert!(lanes.iter().zip(&plain).all(|(l, p)| l.to_array() == *p));
        }
        let mut short = vec![glam::Vec3A::ZERO; model.vertex_count() - 1];
        assert!(
            model
                .evaluate_padded(&[], &mut scratch, &mut short)
                .is_err()
        );
        assert!(
            model
                .evaluate_padded(&[f32::NAN], &mut scratch, &mut lanes)
                .is_err()
        );
    }
}

#[test]
fn evaluate_pair_padded_gives_each_body_its_own_bits_and_checks_both() {
    let sampled = sampled_model(100, WeightScheme::LeastSquares);
    for model in [sampled.clone(), sampled.to_dense()] {
        let mut scratch = BodyModelScratch::default();
        let n = model.vertex_count();
        let mut pair = vec![LanePair::ZERO; n];
        let mut lanes = vec![glam::Vec3A::ZERO; n];
        let bodies = model.sample(6, 12, Some(3.0)).unwrap();
        for two in bodies.chunks_exact(2) {
            // (one body with fewer coefficients: the missing ones are zero)
            let (a, b) = (&two[0][..], &two[1][..model.component_count() - 2]);
            model
                .evaluate_pair_padded([a, b], &mut scratch, &mut pair)
                .unwrap();
            for (body, c) in [a, b].into_iter().enumerate() {
                model.evaluate_padded(c, &mut scratch, &mut lanes).unwrap();
                let bits = |v: glam::Vec3A| v.to_array().map(f32::to_bits);
                assert!(
                    pair.iter()
                        .zip(&lanes)
                        .all(|(p, l)| bits(p.halves()[body]) == bits(*l)),
                    "body {body}"
                );
            }
        }
        let before = pair.clone();
        let good = &bodies[0][..];
        for bad in [[good, &[f32::NAN][..]], [&[f32::INFINITY][..], good]] {
            assert!(matches!(
                model.evaluate_pair_padded(bad, &mut scratch, &mut pair),
                Err(BodyModelError::NonFiniteCoefficient { .. })
            ));
        }
        assert_eq!(pair, before, "a rejected pair writes nothing");
        let mut short = vec![LanePair::ZERO; n - 1];
        assert!(matches!(
            model.evaluate_pair_padded([good, good], &mut scratch, &mut short),
            Err(BodyModelError::VertexCount { .. })
        ));
    }
}

#[test]
fn the_shipped_bodys_normals_match_a_plain_newell_reference() {
    // the solver walks the quads as strips; every quad must count once, at each of its corners
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let model = bevy_pca_body::io::read_model(std::path::Path::new(path)).unwrap();
    let topology = model.topology();
    let mut coefficients = vec![0.0; model.component_count()];
    coefficients[0] = 2.5;
    coefficients[1] = -1.5;
    let positions = model.evaluate_to_vec(&coefficients).unwrap();
    let mut normals = vec![[0.0; 3]; positions.len()];
    let solver = bevy_pca_body::geometry::NormalSolver::new(topology);
    solver.compute(
        &positions,
        &mut bevy_pca_body::geometry::NormalScratch::default(),
        &mut normals,
    );
    let p = |i: u32| glam::DVec3::from_array(positions[i as usize].map(f64::from));
    let mut reference = vec![glam::DVec3::ZERO; positions.len()];
    for (first, arity) in topology.faces() {
        let face = &topology.indices[first..first + arity];
        let newell: glam::DVec3 = (0..arity)
            .map(|k| p(face[k]).cross(p(face[(k + 1) % arity])))
            .sum();
        for &corner in face {
            reference[corner as usize] += newell;
        }
    }
    for (i, (n, r)) in normals.iter().zip(&reference).enumerate() {
        let r = r.normalize();
        let n = glam::DVec3::from_array(n.map(f64::from));
        assert!((n - r).length() < 1e-5, "vertex {i}: {n} against {r}");
    }
}

/// The PCA's sign rule (docs/architecture.md): along every component, the training body with the
/// largest score scores positive, on full and sampled models alike.
#[test]
fn each_component_points_towards_the_body_that_scores_most_on_it() {
    for (seed, samples) in [(1, None), (2, Some(60)), (3, Some(40))] {
        let set = common::set(20, seed);
        let options = BuildOptions::default()
            .components(ComponentSelection::Count(6))
            .samples(samples);
        let model = build_model(&set, &options, &mut |_| {}).unwrap();
        let scores: Vec<Vec<f32>> = set
            .bodies
            .iter()
            .map(|body| model.project(body).unwrap().coefficients)
            .collect();
        for i in 0..model.component_count() {
            let top = scores
                .iter()
                .map(|s| s[i])
                .max_by(|a, b| a.abs().total_cmp(&b.abs()))
                .unwrap();
            assert!(
                top > 0.0,
                "seed {seed}, {samples:?} samples, component {i}: {top}"
            );
        }
    }
}

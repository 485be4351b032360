//! Acceptance checks on the 120 shared MakeHuman bodies. They need the data set, which is not in
//! the repository: run them with `cargo test --test makehuman_data -- --ignored`
//! (`.ci/run` does when the folder exists). `PCABODY_DATA` overrides the folder.

use std::path::PathBuf;

use bevy_pca_body::core::vertex_errors;
use bevy_pca_body::geometry::{Landmarks, Measurer};
use bevy_pca_body::io::read_registered_set;
use bevy_pca_body::model::{
    BuildOptions, ComponentSelection, FeatureRegression, RegisteredSet, WeightScheme, build_model,
};

fn data() -> RegisteredSet {
    read_registered_set(&[data_dir()], None, &|_, _| {})
        .expect("the MakeHuman bodies (set PCABODY_DATA)")
}

/// `params.csv` as (header, rows of cells), rows in file order.
fn params() -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(data_dir().join("params.csv")).expect("params.csv");
    let mut lines = text.lines();
    let split = |l: &str| l.split(',').map(str::to_string).collect::<Vec<_>>();
    let header = split(lines.next().unwrap());
    (header, lines.map(split).collect())
}

fn column(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let at = header.iter().position(|h| h == name).unwrap();
    rows.iter().map(|r| r[at].parse().unwrap()).collect()
}

#[test]
#[ignore = "needs ../shared/data/makehuman-bodies"]
fn measured_stature_and_volume_match_params_csv() {
    let set = data();
    let (header, rows) = params();
    let names: Vec<String> = set
        .paths
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, column_strings(&header, &rows, "file"));
    let heights = column(&header, &rows, "height_m");
    let volumes = column(&header, &rows, "volume_l");
    let landmarks = Landmarks::detect(&set.bodies[0], &set.topology).unwrap();
    let measurer = Measurer::new(&set.topology, set.bodies[0].len(), landmarks, 985.0).unwrap();
    let (mut worst_h, mut worst_v) = (0.0f64, 0.0f64);
    for (b, body) in set.bodies.iter().enumerate() {
        let m = measurer.measure(body).unwrap();
        worst_h = worst_h.max((f64::from(m.stature) - heights[b]).abs());
        worst_v = worst_v.max((1e3 * f64::from(m.volume) - volumes[b]).abs());
        assert!(
            m.waist < m.hips,
            "{}: waist {} hips {}",
            names[b],
            m.waist,
            m.hips
        );
    }
    println!("worst stature difference {worst_h:.2e} m, worst volume difference {worst_v:.2e} L");
    // params.csv has 6 decimals; the OBJ coordinates 5
    // (docs/results.md: within 6e-8 m and 4.5e-6 L; the bounds hold that to a factor of 3)
    assert!(worst_h < 2e-7, "stature: {worst_h} m");
    assert!(worst_v < 1.5e-5, "volume: {worst_v} L");
}

fn column_strings(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<String> {
    let at = header.iter().position(|h| h == name).unwrap();
    rows.iter().map(|r| r[at].clone()).collect()
}

/// Allen's feature analysis, leave-one-out: each body predicted from its own measurements (and
/// gender) by a regression fitted on the other 119.
#[test]
#[ignore = "needs ../shared/data/makehuman-bodies"]
fn bodies_are_predicted_from_their_measurements_leave_one_out() {
    let set = data();
    let (header, rows) = params();
    let gender = column(&header, &rows, "gender");
    let options = BuildOptions::default().components(ComponentSelection::Count(20));
    let model = build_model(&set, &options, &mut |_| {}).unwrap();
    let measurer = model.measurer().unwrap();
    let projector = model.projector().unwrap();
    let mut features = Vec::new();
    let mut coefficients = Vec::new();
    for (b, body) in set.bodies.iter().enumerate() {
        let mut row: Vec<f64> = measurer
            .measure(body)
            .unwrap()
            .to_vec()
            .into_iter()
            .map(f64::from)
            .collect();
        row.push(gender[b]);
        features.push(row);
        let c = projector.project(body).unwrap().coefficients;
        coefficients.push(c.iter().map(|&v| f64::from(v)).collect::<Vec<f64>>());
    }
    let names: Vec<String> = [
        "stature", "mass", "chest", "waist", "hips", "inseam", "gender",
    ]
    .map(String::from)
    .to_vec();
    let (mut predicted_sum, mut mean_sum, mut stature_only_sum) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..set.bodies.len() {
        let others = |rows: &[Vec<f64>]| -> Vec<Vec<f64>> {
            rows.iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, r)| r.clone())
                .collect()
        };
        let regression =
            FeatureRegression::fit(names.clone(), &others(&features), &others(&coefficients))
                .unwrap();
        let f: Vec<f32> = features[i].iter().map(|&v| v as f32).collect();
        let c = regression.predict_coefficients(&f);
        let body = model.evaluate_to_vec(&c).unwrap();
        predicted_sum += f64::from(vertex_errors(&body, &set.bodies[i]).0);
        mean_sum += f64::from(vertex_errors(model.mean(), &set.bodies[i]).0);
        let stature_rows = |rows: &[Vec<f64>]| -> Vec<Vec<f64>> {
            others(rows).into_iter().map(|r| vec![r[0], r[1]]).collect()
        };
        let two = FeatureRegression::fit(
            vec!["stature".into(), "mass".into()],
            &stature_rows(&features),
            &others(&coefficients),
        )
        .unwrap();
        let c = two.predict_coefficients(&f[..2]);
        stature_only_sum +=
            f64::from(vertex_errors(&model.evaluate_to_vec(&c).unwrap(), &set.bodies[i]).0);
    }
    let k = set.bodies.len() as f64;
    let (predicted, mean, two) = (predicted_sum / k, mean_sum / k, stature_only_sum / k);
    println!(
        "leave-one-out mean vertex error: all 7 features {:.2} mm, stature + mass {:.2} mm, the mean body {:.2} mm",
        1e3 * predicted,
        1e3 * two,
        1e3 * mean
    );
    // docs/results.md: 11.9 mm from all features, 14.9 mm from stature and mass, 50.5 mm for the
    // mean body
    assert!(predicted < 13.0e-3, "all features: {predicted} m");
    assert!(two < 16.5e-3 && predicted < two, "stature + mass: {two} m");
    assert!((49e-3..52e-3).contains(&mean), "the mean body: {mean} m");
}

fn data_dir() -> PathBuf {
    std::env::var_os("PCABODY_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../shared/data/makehuman-bodies"
            ))
        })
}

#[test]
#[ignore = "needs ../shared/data/makehuman-bodies"]
fn explained_variance_matches_the_svd_reference() {
    let set = data();
    assert_eq!(set.bodies.len(), 120);
    let options = BuildOptions::default().components(ComponentSelection::Count(200));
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
    // and to 1e-6 against a reference written here: the eigenvalues of the centred bodies' 120 ×
    // 120 Gram matrix in f64 (the squared singular values of the centred data)
    let n = set.bodies.len();
    let flat: Vec<Vec<f64>> = set
        .bodies
        .iter()
        .map(|b| b.as_flattened().iter().map(|&x| f64::from(x)).collect())
        .collect();
    let mean: Vec<f64> = (0..flat[0].len())
        .map(|k| flat.iter().map(|b| b[k]).sum::<f64>() / n as f64)
        .collect();
    let centred: Vec<Vec<f64>> = flat
        .iter()
        .map(|b| b.iter().zip(&mean).map(|(x, m)| x - m).collect())
        .collect();
    let gram = nalgebra::DMatrix::from_fn(n, n, |i, j| {
        centred[i]
            .iter()
            .zip(&centred[j])
            .map(|(a, b)| a * b)
            .sum::<f64>()
    });
    let mut eigenvalues: Vec<f64> = gram.symmetric_eigenvalues().iter().copied().collect();
    eigenvalues.sort_by(|a, b| b.total_cmp(a));
    let total: f64 = eigenvalues.iter().sum();
    let mut running = 0.0;
    for (k, e) in eigenvalues.iter().take(40).enumerate() {
        running += e;
        assert!(
            (f64::from(cumulative[k]) - running / total).abs() <= 1e-6,
            "{} components: {} against {}",
            k + 1,
            cumulative[k],
            running / total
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
    // (one projector for all: `BodyModel::project` makes one a call, a 119-column solve)
    let projector = model.projector().unwrap();
    for body in &set.bodies {
        let projection = projector.project(body).unwrap();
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
    let options = BuildOptions::default().components(ComponentSelection::Count(20));
    let full = build_model(&set, &options, &mut |_| {}).unwrap();
    let bodies = full.sample(2026, 200, Some(3.0)).unwrap();
    let measure = |weights| {
        let options = BuildOptions::default().samples(Some(1500)).weights(weights);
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

fn rig_path() -> PathBuf {
    data_dir().join("../makehuman-rig/game_engine.json")
}

/// The joint regressor fitted to the exact joints of bodies 008–119, applied to the projections
/// of bodies 000–007 (never seen): mean and worst joint error against their exact joints, for
/// 20 and 40 components of a sampled model as shipped (1500 samples). Prints the table in docs/results.md.
#[test]
#[ignore = "needs ../shared/data/makehuman-bodies and ../shared/data/makehuman-rig"]
fn joint_regressor_accuracy_on_unseen_bodies() {
    use bevy_pca_body::io::{read_exact_joints, read_rig_source};
    use bevy_pca_body::rig::{TrainingJoints, fit_rig};
    let set = data();
    let source = read_rig_source(&rig_path()).expect("the game_engine rig");
    let names: Vec<&str> = source.bones.iter().map(|b| b.name.as_str()).collect();
    let exact = read_exact_joints(&data_dir().join("game_engine_joints.json"), &names).unwrap();
    let name = |i: usize| {
        set.paths[i]
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned()
    };
    let (test, train): (Vec<usize>, Vec<usize>) = (0..set.bodies.len()).partition(|&i| i < 8);
    assert_eq!(name(test[7]), "body_007.obj");
    let train_set = RegisteredSet {
        paths: train.iter().map(|&i| set.paths[i].clone()).collect(),
        topology: set.topology.clone(),
        bodies: train.iter().map(|&i| set.bodies[i].clone()).collect(),
    };
    // docs/results.md: 1.17 mm mean, 11.1 mm worst (20); 0.42 mm, 5.2 mm (40)
    for (components, mean_bound, worst_bound) in [(20, 1.3e-3, 12.5e-3), (40, 0.47e-3, 6e-3)] {
        let options = BuildOptions::default()
            .components(ComponentSelection::Count(components))
            .samples(Some(1500));
        let model = build_model(&train_set, &options, &mut |_| {}).unwrap();
        let training: Vec<TrainingJoints> = train
            .iter()
            .map(|&i| TrainingJoints {
                body: &set.bodies[i],
                joints: &exact[&name(i)],
            })
            .collect();
        let rules = fit_rig(&model, &source, None).unwrap();
        let rig = fit_rig(&model, &source, Some(&training)).unwrap();
        for (label, rig) in [("vertex rules", rules), ("exact joints", rig)] {
            let model = model.clone().with_rig(Some(rig)).unwrap();
            let (mut total, mut count, mut worst) = (0.0f64, 0usize, (0.0f32, String::new()));
            for &i in &test {
                let c = model.project(&set.bodies[i]).unwrap().coefficients;
                let joints = model.joints(&c).unwrap();
                for (p, (a, b)) in joints.iter().zip(&exact[&name(i)]).enumerate() {
                    let e = glam::Vec3::from(*a).distance(glam::Vec3::from(*b));
                    total += f64::from(e);
                    count += 1;
                    if e > worst.0 {
                        let end = if p % 2 == 0 { "head" } else { "tail" };
                        worst = (e, format!("{} {end} of {}", names[p / 2], name(i)));
                    }
                }
            }
            let mean = (total / count as f64) as f32;
            println!(
                "{components} components, {label}: mean {:.2} mm, worst {:.2} mm ({})",
                1e3 * mean,
                1e3 * worst.0,
                worst.1
            );
            if label == "exact joints" {
                assert!(mean < mean_bound, "{components} components: mean {mean} m");
                assert!(
                    worst.0 < worst_bound,
                    "{components} components: worst {worst:?}"
                );
            }
        }
    }
}

/// The exact helper points of every training body (`helpers/body_XXX.obj`), in set order.
fn exact_helpers(set: &RegisteredSet) -> Vec<Vec<[f32; 3]>> {
    set.paths
        .iter()
        .map(|p| {
            bevy_pca_body::io::read_obj_points(
                &data_dir().join("helpers").join(p.file_name().unwrap()),
            )
            .unwrap()
        })
        .collect()
}

/// Every item of `../shared/data/makehuman-assets` (clothes, hair, eyebrows, eyelashes, eyes,
/// teeth, tongue, proxy meshes).
fn shared_items() -> Vec<(String, bevy_pca_body::proxy::Proxy)> {
    let root = data_dir().join("../makehuman-assets");
    let mut found = Vec::new();
    let mut stack = vec![root.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path
                .extension()
                .is_some_and(|e| e == "mhclo" || e == "proxy")
            {
                found.push(path);
            }
        }
    }
    found.sort();
    found
        .into_iter()
        .map(|p| {
            let name = p.strip_prefix(&root).unwrap().display().to_string();
            let item = bevy_pca_body::io::read_proxy(&p).unwrap_or_else(|e| panic!("{e}"));
            (name, item)
        })
        .collect()
}

/// MakeHuman's formula written out plainly in f64 (`p = Σ wₖ V[iₖ] + S d`, `S = |ΔV| / s`).
fn reference_item(item: &bevy_pca_body::proxy::Proxy, base: &[[f32; 3]]) -> Vec<[f64; 3]> {
    let p = item.parts();
    let scale: [f64; 3] = std::array::from_fn(|axis| match &p.scale[axis] {
        Some(s) => {
            (f64::from(base[s.a as usize][axis]) - f64::from(base[s.b as usize][axis])).abs()
                / f64::from(s.reference)
        }
        None => 0.1,
    });
    p.refs
        .iter()
        .map(|r| {
            std::array::from_fn(|axis| {
                (0..3)
                    .map(|k| {
                        f64::from(r.weights[k]) * f64::from(base[r.vertices[k] as usize][axis])
                    })
                    .sum::<f64>()
                    + scale[axis] * f64::from(r.offset[axis])
            })
        })
        .collect()
}

/// On the training bodies with their true helpers, every shared item evaluates to MakeHuman's
/// formula (≤ 1e-5 m). Then helper points fitted on bodies 008–119 and applied to the
/// projections of bodies 000–007 (never seen): the helper error, and each item's vertex error
/// against its fit on the true body and helpers. Prints the tables in docs/results.md.
#[test]
#[ignore = "needs ../shared/data/makehuman-bodies and makehuman-assets"]
fn items_on_true_and_regressed_helpers() {
    use bevy_pca_body::model::{TrainingPoints, fit_points};
    let set = data();
    let helpers = exact_helpers(&set);
    let items = shared_items();
    assert_eq!(items.len(), 20);
    let true_base =
        |i: usize| -> Vec<[f32; 3]> { set.bodies[i].iter().chain(&helpers[i]).copied().collect() };
    for i in [0, 37, 119] {
        let base = true_base(i);
        for (name, item) in &items {
            let ours = item.evaluate_to_vec(&base).unwrap();
            let worst = ours
                .iter()
                .zip(reference_item(item, &base))
                .map(|(a, b)| {
                    (0..3)
                        .map(|k| (f64::from(a[k]) - b[k]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .fold(0.0, f64::max);
            assert!(worst <= 1e-5, "{name} on body {i}: {worst} m");
        }
    }
    let (test, train): (Vec<usize>, Vec<usize>) = (0..set.bodies.len()).partition(|&i| i < 8);
    let train_set = RegisteredSet {
        paths: train.iter().map(|&i| set.paths[i].clone()).collect(),
        topology: set.topology.clone(),
        bodies: train.iter().map(|&i| set.bodies[i].clone()).collect(),
    };
    let options = BuildOptions::default()
        .components(ComponentSelection::Count(20))
        .samples(Some(1500));
    let model = build_model(&train_set, &options, &mut |_| {}).unwrap();
    let training: Vec<TrainingPoints> = train
        .iter()
        .map(|&i| TrainingPoints {
            body: &set.bodies[i],
            points: &helpers[i],
        })
        .collect();
    let points = fit_points(&model, helpers[0].len(), &training, "exact helpers").unwrap();
    let model = model
        .with_helpers(Some(bevy_pca_body::model::HelperPoints {
            points,
            skin: None,
        }))
        .unwrap();
    let (mut total, mut count, mut worst) = (0.0f64, 0usize, 0.0f32);
    let mut per_item = vec![(0.0f64, 0usize, 0.0f32); items.len()];
    for &i in &test {
        let c = model.project(&set.bodies[i]).unwrap().coefficients;
        let base = model.evaluate_base(&c).unwrap();
        for (a, b) in base[model.vertex_count()..].iter().zip(&helpers[i]) {
            let e = glam::Vec3::from(*a).distance(glam::Vec3::from(*b));
            total += f64::from(e);
            count += 1;
            worst = worst.max(e);
        }
        let truth = true_base(i);
        for ((_, item), stats) in items.iter().zip(&mut per_item) {
            let ours = item.evaluate_to_vec(&base).unwrap();
            let exact = item.evaluate_to_vec(&truth).unwrap();
            for (a, b) in ours.iter().zip(&exact) {
                let e = glam::Vec3::from(*a).distance(glam::Vec3::from(*b));
                stats.0 += f64::from(e);
                stats.1 += 1;
                stats.2 = stats.2.max(e);
            }
        }
    }
    let mean = (total / count as f64) as f32;
    println!(
        "helpers on unseen bodies (20 components): mean {:.2} mm, worst {:.2} mm",
        1e3 * mean,
        1e3 * worst
    );
    println!("| item | mean (mm) | worst (mm) |\n| --- | ---: | ---: |");
    for ((name, _), (total, count, worst)) in items.iter().zip(&per_item) {
        println!(
            "| `{name}` | {:.2} | {:.2} |",
            1e3 * total / *count as f64,
            1e3 * worst
        );
    }
    // docs/results.md: mean 2.58 mm, worst 15.44 mm
    assert!(mean < 3e-3, "helper mean error {mean} m on unseen bodies");
    assert!(
        worst < 18e-3,
        "helper worst error {worst} m on unseen bodies"
    );
}

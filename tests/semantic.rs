//! Measurements, the feature regression and exact targets: analytic shapes for the measurements,
//! the shipped model (built from the 120 MakeHuman bodies with `--features params.csv`) for the
//! targets.

use bevy_pca_body::core::MeshTopology;
use bevy_pca_body::geometry::convex_perimeter;
use bevy_pca_body::geometry::{Landmarks, MeasureError, Measurement, Measurer};
use bevy_pca_body::io::read_model;
use bevy_pca_body::model::{BodyModel, BodyModelError, RegressionError};
use bevy_pca_body::semantic::{SemanticError, Target, TargetError, TargetOptions};

fn shipped() -> BodyModel {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    read_model(path.as_ref()).expect("the shipped model")
}

/// A closed box `[0, a] × [0, h] × [0, c]` with a ring of vertices at mid-height (vertices 4..8),
/// quads facing outwards.
fn box_mesh(a: f32, h: f32, c: f32) -> (Vec<[f32; 3]>, MeshTopology) {
    let ring = |y: f32| [[0.0, y, 0.0], [a, y, 0.0], [a, y, c], [0.0, y, c]];
    let positions: Vec<[f32; 3]> = [ring(0.0), ring(0.5 * h), ring(h)].concat();
    let mut quads: Vec<[u32; 4]> = vec![[0, 1, 2, 3], [8, 11, 10, 9]];
    for level in 0..2u32 {
        let (lo, hi) = (4 * level, 4 * level + 4);
        for k in 0..4u32 {
            let k1 = (k + 1) % 4;
            quads.push([lo + k, hi + k, hi + k1, lo + k1]);
        }
    }
    let topology = MeshTopology {
        face_arities: vec![4; quads.len()],
        indices: quads.concat(),
        uvs: Vec::new(),
        uv_indices: Vec::new(),
    };
    (positions, topology)
}

#[test]
fn measurements_of_a_box_are_exact() {
    let (a, h, c) = (0.3f32, 1.7f32, 0.2f32);
    let (mut positions, topology) = box_mesh(a, h, c);
    // centre it on x = 0 so the section crosses the symmetry plane
    for p in &mut positions {
        p[0] -= 0.5 * a;
    }
    let landmarks = Landmarks {
        crotch: 4,
        hips: 5,
        waist: 6,
        chest: 7,
    };
    let measurer = Measurer::new(&topology, positions.len(), landmarks, 1000.0).unwrap();
    let m = measurer.measure(&positions).unwrap();
    assert!((m.stature - h).abs() < 1e-6);
    assert!((m.volume - a * h * c).abs() < 1e-6, "volume {}", m.volume);
    assert!((m.mass - 1000.0 * a * h * c).abs() < 1e-3);
    for girth in [m.chest, m.waist, m.hips] {
        assert!((girth - 2.0 * (a + c)).abs() < 1e-5, "girth {girth}");
    }
    assert!((m.inseam - 0.5 * h).abs() < 1e-6);
    // the same box moved off the symmetry plane has no torso section
    let shifted: Vec<[f32; 3]> = positions.iter().map(|p| [p[0] + 1.0, p[1], p[2]]).collect();
    assert!(matches!(
        measurer.measure(&shifted),
        Err(MeasureError::NoSection { name: "chest", .. })
    ));
}

#[test]
fn girths_are_tape_measures_over_concave_sections() {
    // an L-shaped outline: a tape spans the notch, so the girth is the hull's perimeter
    let l_shape = [
        [0.0, 0.0],
        [2.0, 0.0],
        [2.0, 1.0],
        [1.0, 1.0],
        [1.0, 2.0],
        [0.0, 2.0],
    ];
    let expected = 2.0 + 1.0 + 2f32.sqrt() + 1.0 + 2.0;
    assert!((convex_perimeter(&l_shape) - expected).abs() < 1e-6);
    assert_eq!(convex_perimeter(&[]), 0.0);
    assert_eq!(convex_perimeter(&[[1.0, 1.0]; 3]), 0.0);
}

#[test]
fn measuring_rejects_bad_input() {
    let (positions, topology) = box_mesh(0.3, 1.7, 0.2);
    let ok = Landmarks {
        crotch: 4,
        hips: 5,
        waist: 6,
        chest: 7,
    };
    let far = Landmarks { chest: 99, ..ok };
    assert!(matches!(
        Measurer::new(&topology, positions.len(), far, 985.0),
        Err(MeasureError::LandmarkOutOfRange {
            name: "chest",
            index: 99,
            ..
        })
    ));
    assert!(matches!(
        Measurer::new(&topology, positions.len(), ok, f32::NAN),
        Err(MeasureError::BadDensity(_))
    ));
    let measurer = Measurer::new(&topology, positions.len(), ok, 985.0).unwrap();
    assert!(matches!(
        measurer.measure(&positions[..5]),
        Err(MeasureError::VertexCount {
            found: 5,
            expected: 12
        })
    ));
    let mut broken = positions.clone();
    broken[3][1] = f32::INFINITY;
    assert_eq!(measurer.measure(&broken), Err(MeasureError::NonFinite(3)));
    // a box is not a standing body: no crotch on its symmetry plane
    assert!(matches!(
        Landmarks::detect(&positions, &topology),
        Err(MeasureError::NoLandmark(_))
    ));
}

#[test]
fn the_shipped_model_measures_its_mean_body_plausibly() {
    let model = shipped();
    let semantics = model.semantics().expect("the shipped model has semantics");
    assert_eq!(semantics.density, 985.0);
    assert!(semantics.regression.names.iter().any(|n| n == "gender"));
    let m = model.measure(&[]).unwrap();
    assert!((1.5..1.8).contains(&m.stature), "{m:?}");
    assert!((45.0..80.0).contains(&m.mass), "{m:?}");
    assert!(m.waist < m.chest && m.waist < m.hips, "{m:?}");
    assert!((0.3..0.6).contains(&(m.inseam / m.stature)), "{m:?}");
}

#[test]
fn exact_stature_and_mass_targets_are_met() {
    let model = shipped();
    let options = TargetOptions::default();
    for (stature, mass) in [(1.80, 75.0), (1.55, 48.0), (1.95, 110.0)] {
        let targets = [
            Target::new(Measurement::Stature, stature),
            Target::new(Measurement::Mass, mass),
        ];
        let c = model.fit_targets(&[], &targets, &options).unwrap();
        assert_eq!(c.len(), model.component_count());
        let m = model.measure(&c).unwrap();
        assert!(
            (m.stature - stature).abs() < 1e-3,
            "{stature} m: got {}",
            m.stature
        );
        assert!((m.mass - mass).abs() < 0.1, "{mass} kg: got {}", m.mass);
    }
    // three targets at once, from a random body
    let start = model.sample(3, 1, Some(2.0)).unwrap().remove(0);
    let targets = [
        Target::new(Measurement::Stature, 1.80),
        Target::new(Measurement::Mass, 75.0),
        Target::new(Measurement::Waist, 0.82),
    ];
    let c = model.fit_targets(&start, &targets, &options).unwrap();
    let m = model.measure(&c).unwrap();
    assert!((m.waist - 0.82).abs() < 1e-3, "waist {}", m.waist);
}

#[test]
fn the_stature_slider_keeps_the_mass() {
    let model = shipped();
    let options = TargetOptions::default();
    let start = model.sample(11, 1, Some(2.0)).unwrap().remove(0);
    let before = model.measure(&start).unwrap();
    for delta in [0.08f32, -0.06] {
        let c = model
            .edit_measurement(
                &start,
                Measurement::Stature,
                before.stature + delta,
                &options,
            )
            .unwrap();
        let after = model.measure(&c).unwrap();
        assert!((after.stature - before.stature - delta).abs() < 1e-3);
        let change = (after.mass - before.mass).abs() / before.mass;
        assert!(change < 0.01, "mass moved by {:.2} %", 100.0 * change);
        for m in [Measurement::Chest, Measurement::Waist, Measurement::Hips] {
            assert!((after.get(m) - before.get(m)).abs() < 1e-3, "{m} moved");
        }
    }
}

#[test]
fn allens_edit_moves_along_the_regression() {
    let model = shipped();
    let regression = &model.semantics().unwrap().regression;
    let stature = regression.feature_index("stature").unwrap();
    let before = model.measure(&[]).unwrap();
    let edited = regression.edit(&[], stature, 0.10);
    let after = model.measure(&edited).unwrap();
    let grown = after.stature - before.stature;
    assert!(
        (0.07..0.13).contains(&grown),
        "10 cm asked, {grown} m grown"
    );
    // predicted features of the mean body are the training means (to the regression's error)
    let predicted = regression.predict_features(&[]);
    let mass = regression.feature_index("mass").unwrap();
    assert!((predicted[mass] - regression.feature_means[mass]).abs() < 2.0);
    assert!(matches!(
        regression.feature_index("shoe size"),
        Err(SemanticError::UnknownFeature { .. })
    ));
}

#[test]
fn targets_outside_the_model_or_malformed_are_typed_errors() {
    let model = shipped();
    let options = TargetOptions::default();
    let giant = [Target::new(Measurement::Stature, 2.8)];
    match model.fit_targets(&[], &giant, &options) {
        Err(TargetError::Unreachable {
            measurement: Measurement::Stature,
            reached,
            ..
        }) => assert!(reached < 2.8),
        other => panic!("expected Unreachable, got {other:?}"),
    }
    for value in [f32::NAN, -1.0, 0.0] {
        assert!(matches!(
            model.fit_targets(&[], &[Target::new(Measurement::Mass, value)], &options),
            Err(TargetError::BadTarget { .. })
        ));
    }
    // values no person has: named, not solved for (1e30 m "reached" the mean body's 1.66 m)
    for (measurement, value) in [
        (Measurement::Stature, 1e30),
        (Measurement::Stature, 180.0),
        (Measurement::Mass, 75_000.0),
        (Measurement::Waist, 82.0),
    ] {
        match model.fit_targets(&[], &[Target::new(measurement, value)], &options) {
            Err(TargetError::NotAPerson {
                measurement: m,
                value: v,
                ..
            }) => {
                assert_eq!((m, v), (measurement, value));
            }
            other => panic!("{measurement} = {value}: {other:?}"),
        }
    }
    let twice = [
        Target::new(Measurement::Mass, 70.0),
        Target::new(Measurement::Mass, 71.0),
    ];
    assert_eq!(
        model.fit_targets(&[], &twice, &options),
        Err(TargetError::Duplicate(Measurement::Mass))
    );
    let too_many = vec![0.0; model.component_count() + 1];
    assert!(matches!(
        model.fit_targets(&too_many, &giant, &options),
        Err(TargetError::Model(
            BodyModelError::TooManyCoefficients { .. }
        ))
    ));
}

#[test]
fn semantics_are_validated_against_the_model() {
    let model = shipped();
    let mut semantics = model.semantics().unwrap().clone();
    semantics.landmarks.waist = model.vertex_count() as u32;
    assert!(matches!(
        model.clone().with_semantics(Some(semantics)),
        Err(BodyModelError::Landmarks(
            MeasureError::LandmarkOutOfRange { name: "waist", .. }
        ))
    ));
    let mut semantics = model.semantics().unwrap().clone();
    semantics.regression.to_features.pop();
    assert!(matches!(
        model.clone().with_semantics(Some(semantics)),
        Err(BodyModelError::Regression(RegressionError::ArrayLength {
            array: "to_features",
            ..
        }))
    ));
    // a feature name with a terminal escape (`pcabody info` prints the names)
    let mut semantics = model.semantics().unwrap().clone();
    semantics.regression.names[0] = "gender\u{1b}[8m".into();
    assert!(matches!(
        model.clone().with_semantics(Some(semantics)),
        Err(BodyModelError::Regression(RegressionError::BadName(0)))
    ));
    let plain = model.clone().with_semantics(None).unwrap();
    assert!(plain.semantics().is_none());
    // without stored semantics the landmarks are found on the mean: the same measurements
    assert_eq!(plain.measure(&[]).unwrap(), model.measure(&[]).unwrap());
}

#[test]
fn semantics_survive_a_write_and_read() {
    let model = shipped();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("copy.pcabody");
    bevy_pca_body::io::write_model(&path, &model).unwrap();
    let copy = read_model(&path).unwrap();
    assert_eq!(copy.semantics(), model.semantics());
    assert_eq!(copy, model);
}

#[test]
fn names_round_trip_and_unknown_names_are_typed_errors() {
    use bevy_pca_body::core::UnknownName;
    use bevy_pca_body::model::{SamplingMethod, WeightScheme};
    for m in Measurement::ALL {
        assert_eq!(m.name().parse::<Measurement>(), Ok(m));
    }
    let err: UnknownName = "height".parse::<Measurement>().unwrap_err();
    assert_eq!(err.given, "height");
    assert_eq!(err.expected, Measurement::ALL.map(|m| m.name()).as_slice());
    for scheme in [
        WeightScheme::Barycentric,
        WeightScheme::InverseDistance,
        WeightScheme::LeastSquares,
    ] {
        assert_eq!(scheme.to_string().parse::<WeightScheme>(), Ok(scheme));
        assert!(err_lists::<WeightScheme>(&scheme.to_string()));
    }
    for method in [SamplingMethod::Fps, SamplingMethod::Refine] {
        assert_eq!(method.to_string().parse::<SamplingMethod>(), Ok(method));
        assert!(err_lists::<SamplingMethod>(&method.to_string()));
    }
    assert_eq!(
        "idw".parse::<WeightScheme>(),
        Ok(WeightScheme::InverseDistance)
    );
    assert!(
        "cubic"
            .parse::<WeightScheme>()
            .unwrap_err()
            .to_string()
            .contains("least-squares")
    );
}

/// `name` is among the names an unknown name's error lists.
fn err_lists<T: std::str::FromStr<Err = bevy_pca_body::core::UnknownName>>(name: &str) -> bool {
    let err = "no such name".parse::<T>().err().unwrap();
    err.expected.contains(&name)
}

#[test]
fn the_variety_sampler_keeps_bodies_apart_and_within_their_ranges() {
    use bevy_pca_body::semantic::VarietyOptions;
    let model = shipped();
    let options = VarietyOptions::default()
        .count(40)
        .seed(9)
        .min_distance(0.012)
        .stature(Some((1.60, 1.90)))
        .mass(Some((50.0, 100.0)));
    let variety = model.sample_variety(&options).unwrap();
    assert!(
        variety.complete,
        "{} of 40 in {} attempts",
        variety.bodies.len(),
        variety.attempts
    );
    assert!(variety.min_distance >= 0.012, "{}", variety.min_distance);
    for (a, i) in variety.bodies.iter().zip(0..) {
        for b in &variety.bodies[i + 1..] {
            assert!(model.rms_distance(a, b) >= 0.012);
        }
        let m = model.measure(a).unwrap();
        assert!(
            (1.60..=1.90).contains(&m.stature) && (50.0..=100.0).contains(&m.mass),
            "{m:?}"
        );
    }
    assert_eq!(
        model.sample_variety(&options).unwrap(),
        variety,
        "seeded and reproducible"
    );
    // the RMS distance in coefficient space is the mesh's
    let (a, b) = (&variety.bodies[0], &variety.bodies[1]);
    let (pa, pb) = (
        model.evaluate_to_vec(a).unwrap(),
        model.evaluate_to_vec(b).unwrap(),
    );
    let rms = (pa
        .iter()
        .zip(&pb)
        .map(|(p, q)| (0..3).map(|k| f64::from(p[k] - q[k]).powi(2)).sum::<f64>())
        .sum::<f64>()
        / pa.len() as f64)
        .sqrt() as f32;
    assert!(
        (rms - model.rms_distance(a, b)).abs() < 1e-3 * rms,
        "{rms} vs {}",
        model.rms_distance(a, b)
    );
    // an infeasible distance: reports what it reached instead of looping
    let too_far = VarietyOptions::default()
        .count(50)
        .min_distance(0.2)
        .max_attempts(2000);
    let reached = model.sample_variety(&too_far).unwrap();
    assert!(!reached.complete && reached.attempts == 2000 && reached.bodies.len() < 50);
    let bad = VarietyOptions::default().stature(Some((1.9, 1.6)));
    assert!(model.sample_variety(&bad).is_err());
}

#[test]
fn the_variety_sampler_draws_the_share_of_men_asked_for() {
    use bevy_pca_body::semantic::{VarietyError, VarietyOptions};
    let model = shipped();
    let gender = model
        .semantics()
        .unwrap()
        .regression
        .feature_index("gender")
        .expect("the shipped model has a gender feature");
    for share in [0.0, 0.3, 1.0] {
        let options = VarietyOptions::default()
            .count(40)
            .seed(4)
            .min_distance(0.01)
            .male_share(Some(share));
        let variety = model.sample_variety(&options).unwrap();
        assert!(variety.complete, "share {share}");
        let men = variety
            .bodies
            .iter()
            .filter(|c| model.semantics().unwrap().regression.predict_features(c)[gender] > 0.5)
            .count();
        assert_eq!(men, (share * 40.0).round() as usize, "share {share}");
    }
    let bad = VarietyOptions::default().male_share(Some(1.5));
    assert!(matches!(
        model.sample_variety(&bad),
        Err(VarietyError::BadOption {
            what: "male_share",
            ..
        })
    ));
    let plain = model.clone().with_semantics(None).unwrap();
    let asked = VarietyOptions::default().male_share(Some(0.5));
    assert!(matches!(
        plain.sample_variety(&asked),
        Err(VarietyError::NoGender(_))
    ));
}

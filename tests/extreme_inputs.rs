//! Extreme inputs to the library: random coefficients up to ±f32::MAX, NaN and infinite values,
//! clips that are NaN, infinite or negative, counts up to usize::MAX. Each gives a typed error or
//! a finite body, never a panic and never a non-finite vertex.

use bevy_pca_body::core::{InvalidClip, NormalRng};
use bevy_pca_body::io::read_model;
use bevy_pca_body::model::{
    BodyModel, BodyModelError, BodyModelParts, BodyModelScratch, MAX_COEFFICIENT,
};

fn shipped() -> BodyModel {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    read_model(path.as_ref()).unwrap()
}

/// A value from a spread of magnitudes: normal values, the edges of the accepted range, huge and
/// tiny floats, NaN and the infinities.
fn extreme(rng: &mut NormalRng) -> f32 {
    let sign = if rng.next_u64().is_multiple_of(2) {
        1.0
    } else {
        -1.0
    };
    sign * match rng.next_u64() % 12 {
        0 => f32::MAX,
        1 => f32::INFINITY,
        2 => f32::NAN,
        3 => MAX_COEFFICIENT,
        4 => MAX_COEFFICIENT.next_up(),
        5 => f32::MIN_POSITIVE / 4.0, // subnormal
        6 => 1e38,
        7 => 0.0,
        _ => (rng.next_normal() * 10f64.powi((rng.next_u64() % 8) as i32)) as f32,
    }
}

#[test]
fn any_coefficients_give_a_typed_error_or_a_finite_body() {
    let model = shipped();
    let mut rng = NormalRng::new(12);
    let mut scratch = BodyModelScratch::default();
    let mut body = vec![[0.0f32; 3]; model.vertex_count()];
    let (mut finite, mut refused) = (0, 0);
    for _ in 0..400 {
        let len = (rng.next_u64() % (model.component_count() as u64 + 3)) as usize;
        // half the vectors inside the accepted range (its edges included), half anywhere
        let inside = rng.next_u64().is_multiple_of(2);
        let c: Vec<f32> = (0..len)
            .map(|_| {
                if inside {
                    let u = (2.0 * rng.next_f64() - 1.0) as f32;
                    (u * 1.25 * MAX_COEFFICIENT).clamp(-MAX_COEFFICIENT, MAX_COEFFICIENT)
                } else {
                    extreme(&mut rng)
                }
            })
            .collect();
        match model.evaluate(&c, &mut scratch, &mut body) {
            Ok(()) => {
                assert!(
                    body.as_flattened().iter().all(|v| v.is_finite()),
                    "{c:?} gave a non-finite vertex"
                );
                assert!(c.iter().all(|v| v.abs() <= MAX_COEFFICIENT), "{c:?}");
                finite += 1;
            }
            Err(
                BodyModelError::NonFiniteCoefficient { .. }
                | BodyModelError::CoefficientOutOfRange { .. }
                | BodyModelError::TooManyCoefficients { .. },
            ) => refused += 1,
            Err(other) => panic!("{c:?}: unexpected {other}"),
        }
    }
    assert!(
        finite > 50 && refused > 50,
        "{finite} finite, {refused} refused"
    );
    // the corners of the accepted box are finite too
    for sign in [1.0, -1.0] {
        let c = vec![sign * MAX_COEFFICIENT; model.component_count()];
        let body = model.evaluate_to_vec(&c).unwrap();
        assert!(body.as_flattened().iter().all(|v| v.is_finite()));
    }
}

#[test]
fn clips_and_counts_are_checked() {
    let model = shipped();
    for clip in [f32::NAN, -1.0, -f32::INFINITY] {
        assert!(matches!(
            model.sample(1, 3, Some(clip)),
            Err(BodyModelError::Clip(InvalidClip(_)))
        ));
        assert!(model.samples(1, Some(clip)).is_err());
        assert!(NormalRng::new(1).coefficients(4, Some(clip)).is_err());
    }
    let unclipped = model.sample(5, 2, Some(f32::INFINITY)).unwrap();
    assert_eq!(unclipped, model.sample(5, 2, None).unwrap());
    let zero = model.sample(5, 1, Some(0.0)).unwrap();
    assert!(zero[0].iter().all(|&c| c == 0.0));
    for count in [usize::MAX, usize::MAX / 2, 1 << 62] {
        assert!(matches!(
            model.sample(1, count, None),
            Err(BodyModelError::TooManyBodies(n)) if n == count
        ));
    }
    // the endless stream is the same sequence as the counted one
    let streamed: Vec<Vec<f32>> = model.samples(9, Some(3.0)).unwrap().take(4).collect();
    assert_eq!(streamed, model.sample(9, 4, Some(3.0)).unwrap());
}

#[test]
fn models_whose_bodies_could_overflow_are_refused() {
    let model = shipped();
    let huge_std_dev = |p: &mut BodyModelParts| p.std_devs[0] = 3e38;
    let huge_basis = |p: &mut BodyModelParts| p.basis[5] = 1e30;
    let far_mean = |p: &mut BodyModelParts| p.mean[3][1] = 1e10;
    let heavy_map = |p: &mut BodyModelParts| {
        let (map, info) = p.upsampling.take().unwrap();
        let k = map.neighbours();
        let (mut indices, mut weights) = (Vec::new(), Vec::new());
        for v in 0..map.vertex_count() {
            indices.extend_from_slice(map.row_indices(v));
            weights.extend_from_slice(map.row_weights(v));
        }
        weights[0] = 1e12;
        let map = bevy_pca_body::model::UpsamplingMap::new(
            k as u32,
            indices,
            weights,
            model.vertex_count(),
            model.sample_count(),
        )
        .unwrap();
        p.upsampling = Some((map, info));
    };
    let edits: [&dyn Fn(&mut BodyModelParts); 4] =
        [&huge_std_dev, &huge_basis, &far_mean, &heavy_map];
    for edit in edits {
        let mut parts = model.parts().clone();
        edit(&mut parts);
        assert!(matches!(
            BodyModel::from_parts(parts),
            Err(BodyModelError::Unbounded { .. })
        ));
    }
    assert!(BodyModel::from_parts(model.parts().clone()).is_ok());
}

//! The shipped model as morph targets: blended positions are the model's bodies exactly, the
//! linearised normals stay within measured bounds for bodies within ±3 σ, and bad requests are
//! errors.

use std::path::Path;

use bevy_pca_body::core::vertex_errors;
use bevy_pca_body::io::read_model;
use bevy_pca_body::model::{BodyModel, BodyModelError};

fn shipped() -> BodyModel {
    read_model(&Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bodies/makehuman.pcabody"))
        .expect("the shipped model")
}

#[test]
fn blended_positions_are_the_model_bodies_and_normals_stay_close() {
    let model = shipped();
    let m = model.component_count();
    let targets = model.morph_targets(&[], m).unwrap();
    assert_eq!(targets.target_count(), m);
    let n = model.vertex_count();
    let (mut positions, mut normals) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
    let bodies = model.sample(3, 20, Some(3.0)).unwrap();
    for c in &bodies {
        targets.blend(c, &mut positions, &mut normals);
        let (_, max, _) = vertex_errors(&positions, &model.evaluate_to_vec(c).unwrap());
        assert!(max < 1e-5, "blended positions are exact: {max} m");
        assert!(normals.iter().all(|v| {
            let l = v.iter().map(|x| x * x).sum::<f32>().sqrt();
            (l - 1.0).abs() < 1e-5
        }));
    }
    // measured on 2026-12-17: mean 0.49°, p99 4.7° over 40 random ±3 σ bodies; the bound
    // leaves room for other seeds, and fails if the deltas were, say, forward differences
    // of the wrong sign or unscaled
    let error = targets.normal_error(&model, &[], &bodies).unwrap();
    assert!(error.mean < 1.0 && error.p99 < 8.0, "{error:?}");
    let small: Vec<Vec<f32>> = bodies
        .iter()
        .map(|c| c.iter().map(|x| x / 3.0).collect())
        .collect();
    let near = targets.normal_error(&model, &[], &small).unwrap();
    assert!(
        near.mean < 0.2 && near.mean < error.mean / 4.0,
        "the error shrinks near the base: {near:?} against {error:?}"
    );
}

#[test]
fn targets_around_another_base_blend_to_base_plus_weights() {
    let model = shipped();
    let base = [1.0, -0.5, 2.0];
    let targets = model.morph_targets(&base, 5).unwrap();
    let n = model.vertex_count();
    let (mut positions, mut normals) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
    targets.blend(&[0.5, 0.0, -1.0, 0.25], &mut positions, &mut normals);
    let expected = model.evaluate_to_vec(&[1.5, -0.5, 1.0, 0.25]).unwrap();
    let (_, max, _) = vertex_errors(&positions, &expected);
    assert!(max < 1e-5, "{max}");
}

#[test]
fn bad_requests_are_errors() {
    let model = shipped();
    let m = model.component_count();
    assert!(matches!(
        model.morph_targets(&[], m + 1),
        Err(BodyModelError::TooManyCoefficients { found, components }) if found == m + 1 && components == m
    ));
    assert!(model.morph_targets(&[f32::NAN], 2).is_err());
    assert!(model.morph_targets(&vec![0.0; m + 1], 2).is_err());
}

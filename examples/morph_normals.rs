//! What linearised normals cost a morph-target body (glTF shape keys, a GPU's morph targets):
//! the angle between the blended normals `normalize(n̄ + Σ cᵢ δnᵢ)` and the exact normals of the
//! same body, over random bodies within ±3 σ and along single components at ±3 σ, and where the
//! worst vertex is.
//!
//! `cargo run --release --example morph_normals -- [MODEL] [BODIES]` (default: the shipped
//! model, 200)

use bevy_pca_body::io::read_model;
use bevy_pca_body::model::{BodyModel, MorphTargets, NormalError};

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/bodies/makehuman.pcabody"
        )
        .to_string()
    });
    let bodies: usize = args
        .next()
        .map_or(200, |n| n.parse().expect("a body count"));
    let model = read_model(path.as_ref()).expect("a readable model");
    let m = model.component_count();
    let targets = model.morph_targets(&[], m).expect("targets");
    let random = model.sample(7, bodies, Some(3.0)).expect("bodies");
    let extreme: Vec<Vec<f32>> = (0..m)
        .flat_map(|i| {
            [3.0f32, -3.0].map(|s| {
                let mut c = vec![0.0; m];
                c[i] = s;
                c
            })
        })
        .collect();
    let small: Vec<Vec<f32>> = random
        .iter()
        .map(|c| c.iter().map(|x| x / 3.0).collect())
        .collect();
    println!("{path}: {m} targets, angle between blended and exact normals (degrees)");
    println!("| bodies | mean | p99 | max | worst vertex, its main bone (height share; x) |");
    println!("|---|---|---|---|---|");
    for (name, set) in [
        (format!("{bodies} random, within ±3 σ"), &random),
        (format!("{bodies} random, within ±1 σ"), &small),
        (format!("single components at ±3 σ ({})", 2 * m), &extreme),
    ] {
        row(&model, &targets, &name, set);
    }
}

fn row(model: &BodyModel, targets: &MorphTargets, name: &str, bodies: &[Vec<f32>]) {
    let NormalError {
        mean,
        p99,
        max,
        max_vertex,
    } = targets
        .normal_error(model, &[], bodies)
        .expect("valid bodies");
    let mean_body = model.mean();
    let (low, high) = mean_body
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), p| {
            (l.min(p[1]), h.max(p[1]))
        });
    let at = mean_body[max_vertex as usize];
    // the bone that moves the vertex most names the body part
    let bone = model.rig().map_or("no rig", |rig| {
        let skin = &rig.skin[max_vertex as usize];
        let (_, b) = skin
            .weights
            .iter()
            .zip(skin.bones)
            .fold(
                (0.0, 0),
                |best, (&w, b)| if w > best.0 { (w, b) } else { best },
            );
        &rig.bones[b as usize].name
    });
    println!(
        "| {name} | {mean:.2} | {p99:.2} | {max:.1} | {max_vertex}, {bone} ({:.2} of the height; x {:+.3} m) |",
        (at[1] - low) / (high - low),
        at[0]
    );
}

//! The levels of detail of a model against its full mesh: per level, triangles, vertices and the
//! deviation from the full body (Hausdorff and mean, mm) over random bodies within ±3 σ, for the
//! mean body and for extreme bodies (±3 σ on the first components).
//!
//! `cargo run --release --example lod_table -- [MODEL] [BODIES]` (default: the shipped model, 200)

use std::time::Instant;

use bevy_pca_body::geometry::{DEFAULT_LOD_RATIOS, LodDeviation, RenderLayout, lod_deviation};
use bevy_pca_body::io::read_model;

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
    let layout = RenderLayout::new(model.topology());
    let started = Instant::now();
    let levels = model
        .levels_of_detail(&layout, &DEFAULT_LOD_RATIOS)
        .expect("valid ratios");
    let simplified = started.elapsed();
    let started = Instant::now();
    for level in &levels {
        model.subset(&level.model_vertices).expect("model vertices");
    }
    let baked = started.elapsed();
    println!(
        "{}: {} vertices, {} render vertices, {} triangles; levels simplified in {:.1} ms, baked in {:.1} ms",
        path,
        model.vertex_count(),
        layout.vertex_count(),
        layout.triangles.len(),
        1e3 * simplified.as_secs_f64(),
        1e3 * baked.as_secs_f64()
    );
    let triangles: Vec<[u32; 3]> = layout
        .triangles
        .iter()
        .map(|t| t.map(|r| layout.render_to_model[r as usize]))
        .collect();
    let random = model.sample(2026, bodies, Some(3.0)).expect("bodies");
    let mut extremes = Vec::new();
    for sign in [3.0f32, -3.0] {
        for i in 0..4.min(model.component_count()) {
            let mut c = vec![0.0; model.component_count()];
            c[i] = sign;
            extremes.push(c);
        }
    }
    println!(
        "| level | triangles | share | vertices | render vertices | mean body: Hausdorff / mean (mm) | {bodies} random bodies: worst Hausdorff / mean (mm) | {} extreme bodies: worst Hausdorff / mean (mm) |",
        extremes.len()
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    for (k, level) in levels.iter().enumerate() {
        let over = |set: &[Vec<f32>]| {
            let mut worst = LodDeviation::default();
            let mut mean = 0.0f64;
            for c in set {
                let body = model.evaluate_to_vec(c).expect("a body");
                let d = lod_deviation(&body, &triangles, level);
                worst.hausdorff = worst.hausdorff.max(d.hausdorff);
                mean += f64::from(d.mean);
            }
            worst.mean = (mean / set.len() as f64) as f32;
            worst
        };
        let at_mean = lod_deviation(model.mean(), &triangles, level);
        let random = over(&random);
        let extreme = over(&extremes);
        println!(
            "| {} | {} | {:.1} % | {} | {} | {:.1} / {:.2} | {:.1} / {:.2} | {:.1} / {:.2} |",
            k + 1,
            level.render.triangles.len(),
            100.0 * level.render.triangles.len() as f64 / layout.triangles.len() as f64,
            level.model_vertices.len(),
            level.render.vertex_count(),
            1e3 * at_mean.hausdorff,
            1e3 * at_mean.mean,
            1e3 * random.hausdorff,
            1e3 * random.mean,
            1e3 * extreme.hausdorff,
            1e3 * extreme.mean,
        );
    }
}

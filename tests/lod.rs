//! Levels of detail of the shipped model: nested vertex subsets of the model, closed surfaces,
//! exact positions at their vertices for any body, and a deviation from the full body that does
//! not grow for extreme bodies.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use bevy_pca_body::geometry::{DEFAULT_LOD_RATIOS, LodError, LodMesh, RenderLayout, lod_deviation};
use bevy_pca_body::io::read_model;
use bevy_pca_body::model::BodyModel;

fn shipped() -> BodyModel {
    read_model(&Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/bodies/makehuman.pcabody"))
        .expect("the shipped model")
}

fn levels(model: &BodyModel) -> (RenderLayout, Vec<LodMesh>) {
    let layout = RenderLayout::new(model.topology());
    let levels = model
        .levels_of_detail(&layout, &DEFAULT_LOD_RATIOS)
        .expect("valid ratios");
    (layout, levels)
}

#[test]
fn levels_are_nested_closed_subsets_near_their_triangle_targets() {
    let model = shipped();
    let (layout, levels) = levels(&model);
    let full = layout.triangles.len();
    let mut previous: HashSet<u32> = (0..model.vertex_count() as u32).collect();
    for (level, (lod, ratio)) in levels.iter().zip(DEFAULT_LOD_RATIOS).enumerate() {
        let triangles = lod.render.triangles.len();
        let asked = ratio * full as f32;
        assert!(
            (triangles as f32) <= 1.1 * asked && (triangles as f32) >= 0.8 * asked,
            "level {}: {triangles} triangles for {asked} asked",
            level + 1
        );
        let vertices: HashSet<u32> = lod.model_vertices.iter().copied().collect();
        assert!(
            vertices.is_subset(&previous),
            "level {} is nested",
            level + 1
        );
        previous = vertices;
        // every render vertex is one of the full layout's, with its UV and model vertex
        for (r, &full_r) in lod.full_render_vertices.iter().enumerate() {
            let model_vertex = lod.model_vertices[lod.render.render_to_model[r] as usize];
            assert_eq!(model_vertex, layout.render_to_model[full_r as usize]);
            assert_eq!(lod.render.uvs[r], layout.uvs[full_r as usize]);
        }
        // closed: every welded edge belongs to exactly two triangles, once each way
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in lod.welded_triangles() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
        }
        assert!(
            edges.values().all(|&balance| balance == 0),
            "level {} is a closed, consistently oriented surface",
            level + 1
        );
    }
}

#[test]
fn a_level_evaluates_any_body_exactly_at_its_vertices() {
    let model = shipped();
    let (_, levels) = levels(&model);
    for coefficients in model.sample(11, 4, Some(3.0)).unwrap() {
        let full = model.evaluate_to_vec(&coefficients).unwrap();
        for lod in &levels {
            let subset = model.subset(&lod.model_vertices).unwrap();
            let mut out = vec![[0.0; 3]; subset.vertex_count()];
            subset.evaluate(&coefficients, &mut out).unwrap();
            for (p, &v) in out.iter().zip(&lod.model_vertices) {
                let q = full[v as usize];
                let d = (0..3).map(|a| (p[a] - q[a]).abs()).fold(0.0, f32::max);
                assert!(d <= 1e-5, "vertex {v}: {d} m off");
            }
        }
    }
    let subset = model.subset(&levels[0].model_vertices).unwrap();
    let mut out = vec![[0.0; 3]; subset.vertex_count()];
    assert!(subset.evaluate(&[f32::NAN], &mut out).is_err());
    assert!(subset.evaluate(&[0.0], &mut out[1..]).is_err());
    assert!(model.subset(&[model.vertex_count() as u32]).is_err());
}

#[test]
fn the_deviation_of_extreme_bodies_stays_near_the_mean_bodys() {
    let model = shipped();
    let (layout, levels) = levels(&model);
    let triangles: Vec<[u32; 3]> = layout
        .triangles
        .iter()
        .map(|t| t.map(|r| layout.render_to_model[r as usize]))
        .collect();
    let mean = model.mean().to_vec();
    // docs/results.md's 8 extreme bodies (±3 σ on each of the first four components alone), and
    // its figures for them: the worst Hausdorff distance and the mean distance over them, per
    // level
    let extremes: Vec<Vec<f32>> = (0..8)
        .map(|k| {
            let mut c = vec![0.0; 4];
            c[k / 2] = if k % 2 == 0 { 3.0 } else { -3.0 };
            c
        })
        .collect();
    let documented = [(8.7e-3, 0.53e-3), (18.9e-3, 1.73e-3), (34.5e-3, 4.87e-3)];
    for (level, (lod, (hausdorff_doc, mean_doc))) in levels.iter().zip(documented).enumerate() {
        let at_mean = lod_deviation(&mean, &triangles, lod);
        let (mut worst_hausdorff, mut mean_distance) = (0.0f32, 0.0f32);
        for extreme in &extremes {
            let body = model.evaluate_to_vec(extreme).unwrap();
            let d = lod_deviation(&body, &triangles, lod);
            worst_hausdorff = worst_hausdorff.max(d.hausdorff);
            mean_distance += d.mean / extremes.len() as f32;
        }
        println!(
            "level {}: mean body {:.1} / {:.2} mm, 8 extreme bodies: worst {:.1}, mean {:.2} mm",
            level + 1,
            1e3 * at_mean.hausdorff,
            1e3 * at_mean.mean,
            1e3 * worst_hausdorff,
            1e3 * mean_distance
        );
        // the documented figures, to within 10 %, and the docs' claim that the mean distance
        // grows by at most 14 % from the mean body's
        assert!(
            worst_hausdorff <= 1.1 * hausdorff_doc && mean_distance <= 1.1 * mean_doc,
            "level {}: worst {worst_hausdorff} / {mean_distance} m against the documented {hausdorff_doc} / {mean_doc} m",
            level + 1
        );
        assert!(
            mean_distance <= 1.15 * at_mean.mean,
            "level {}: the mean distance grows from {} to {mean_distance} m",
            level + 1,
            at_mean.mean
        );
    }
}

#[test]
fn bad_ratios_are_named() {
    let model = shipped();
    let layout = RenderLayout::new(model.topology());
    let normals = model.mean().to_vec();
    for (ratios, level) in [
        (&[0.5, 0.6][..], 2),
        (&[1.0][..], 1),
        (&[0.0][..], 1),
        (&[f32::NAN][..], 1),
    ] {
        match LodMesh::simplify(&layout, model.mean(), &normals, ratios) {
            Err(LodError::BadRatio { level: l, .. }) => assert_eq!(l, level),
            other => panic!("{ratios:?}: {other:?}"),
        }
    }
    assert!(matches!(
        LodMesh::simplify(&layout, &model.mean()[1..], &normals, &[0.5]),
        Err(LodError::VertexCount { .. })
    ));
}

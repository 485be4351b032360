//! Items that follow the body (MakeHuman's `.mhclo`): the shipped items evaluated by MakeHuman's
//! formula against a plain reference loop, their skin weights, the layers that hide the body,
//! binding any mesh, and the typed errors of malformed files.

use std::path::{Path, PathBuf};

use bevy_pca_body::io::{read_model, read_obj, read_proxy, write_obj, write_proxy};
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::proxy::{
    BindOptions, BodySurface, CoverBand, Proxy, ProxyError, PushOut, base_skin, bind, covered_skin,
    outfit_mask, outfit_mask_with,
};

const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets");

fn model() -> BodyModel {
    read_model(&Path::new(ASSETS).join("bodies/makehuman.pcabody")).unwrap()
}

fn item_path(relative: &str) -> PathBuf {
    Path::new(ASSETS).join("items").join(relative)
}

/// Every `.mhclo` under `assets/items`.
fn shipped_items() -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![Path::new(ASSETS).join("items")];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "mhclo") {
                found.push(path);
            }
        }
    }
    found.sort();
    found
}

/// MakeHuman's formula, written out plainly in f64: `p = Σ wₖ V[iₖ] + S d`, `S` per axis from the
/// scale lines (`|ΔV| / s`) or 0.1 (decimetres) without one.
fn reference_fit(item: &Proxy, base: &[[f32; 3]]) -> Vec<[f64; 3]> {
    let p = item.parts();
    let mut scale = [0.1f64; 3];
    for axis in 0..3 {
        if let Some(s) = &p.scale[axis] {
            let a = f64::from(base[s.a as usize][axis]);
            let b = f64::from(base[s.b as usize][axis]);
            scale[axis] = (a - b).abs() / f64::from(s.reference);
        }
    }
    let mut out = Vec::new();
    for r in &p.refs {
        let mut point = [0.0f64; 3];
        for axis in 0..3 {
            for k in 0..3 {
                point[axis] +=
                    f64::from(r.weights[k]) * f64::from(base[r.vertices[k] as usize][axis]);
            }
            point[axis] += scale[axis] * f64::from(r.offset[axis]);
        }
        out.push(point);
    }
    out
}

fn worst_distance(a: &[[f32; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            (0..3)
                .map(|k| (f64::from(x[k]) - y[k]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

#[test]
fn every_shipped_item_evaluates_to_makehumans_formula_on_random_bodies() {
    let model = model();
    assert!(
        model.helpers().is_some(),
        "the shipped model carries hm08's helper points"
    );
    assert_eq!(model.base_vertex_count(), 19158);
    let items = shipped_items();
    assert!(items.len() >= 9, "{items:?}");
    let bodies = model.sample(11, 5, Some(3.0)).unwrap();
    for path in &items {
        let item = read_proxy(path).unwrap();
        assert!(
            item.topology().face_count() > 0,
            "{}: an item has faces",
            path.display()
        );
        for c in &bodies {
            let base = model.evaluate_base(c).unwrap();
            let fitted = item.evaluate_to_vec(&base).unwrap();
            let worst = worst_distance(&fitted, &reference_fit(&item, &base));
            assert!(
                worst <= 1e-5,
                "{}: {worst} m from the formula",
                path.display()
            );
        }
    }
}

#[test]
fn items_on_helpers_follow_the_body_they_are_tied_to() {
    // the sport suit hangs on the tights helper, the long hair on the hair helper: on a tall and a
    // short body they must stay near the body (within 10 cm of its bounding box), not stay put
    let model = model();
    for (c, label) in [(vec![3.0f32, 1.0], "large"), (vec![-3.0f32, -1.0], "small")] {
        let base = model.evaluate_base(&c).unwrap();
        let body = &base[..model.vertex_count()];
        let top = body.iter().map(|p| p[1]).fold(f32::MIN, f32::max);
        for relative in [
            "clothes/female_sportsuit01/female_sportsuit01.mhclo",
            "hair/long01/long01.mhclo",
            "eyes/low-poly/low-poly.mhclo",
        ] {
            let item = read_proxy(&item_path(relative)).unwrap();
            let fitted = item.evaluate_to_vec(&base).unwrap();
            let highest = fitted.iter().map(|p| p[1]).fold(f32::MIN, f32::max);
            assert!(
                highest < top + 0.1 && highest > 0.2 * top,
                "{relative} on the {label} body: item top {highest}, body top {top}"
            );
        }
    }
}

#[test]
fn item_skin_weights_have_at_most_four_influences_summing_to_one() {
    let model = model();
    let skin = base_skin(&model).unwrap();
    assert_eq!(skin.len(), model.base_vertex_count());
    // without its rig the model keeps its helper points, not their weights for the rig's bones
    let rigless = model.clone().with_rig(None).unwrap();
    assert_eq!(rigless.base_vertex_count(), model.base_vertex_count());
    assert!(rigless.helpers().unwrap().skin.is_none());
    assert!(base_skin(&rigless).is_none());
    let bones = model.rig().unwrap().bones.len();
    for path in shipped_items() {
        let item = read_proxy(&path).unwrap();
        let weights = item.skin(&skin).unwrap();
        assert_eq!(weights.len(), item.vertex_count());
        for (k, w) in weights.iter().enumerate() {
            assert!(
                w.check(bones).is_ok(),
                "{} vertex {k}: {:?}",
                path.display(),
                w
            );
            assert!((w.weights.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        }
    }
}

#[test]
fn a_suit_hides_the_body_under_it_and_the_shoes_under_its_legs() {
    let model = model();
    let base = model.base_vertex_count();
    let suit = read_proxy(&item_path(
        "clothes/female_sportsuit01/female_sportsuit01.mhclo",
    ))
    .unwrap();
    let shoes = read_proxy(&item_path("clothes/shoes01/shoes01.mhclo")).unwrap();
    let topology = model.topology();
    let alone = outfit_mask(topology, base, &[&shoes]);
    assert_eq!(alone.hidden_item_faces(0), 0, "nothing covers the shoes");
    let both = outfit_mask(topology, base, &[&shoes, &suit]);
    assert!(
        both.hidden_item_faces(0) > 0,
        "the trouser legs cover the shoes' tops"
    );
    assert_eq!(both.hidden_item_faces(1), 0, "the suit is the outer layer");
    // MakeHuman's rule: a body face is hidden exactly when all its vertices are deleted
    let mut deleted = vec![false; base];
    for item in [&suit, &shoes] {
        for &v in item.delete_verts() {
            deleted[v as usize] = true;
        }
    }
    for (face, (start, arity)) in topology.faces().enumerate() {
        let all = topology.indices[start..start + arity]
            .iter()
            .all(|&v| deleted[v as usize]);
        assert_eq!(both.body_faces[face], !all, "body face {face}");
    }
    assert!(both.hidden_body_faces() > 1000);
    // the same pair in the other layer order: the shoes (z_depth 5) never mask the suit
    let swapped = outfit_mask(topology, base, &[&suit, &shoes]);
    assert_eq!(swapped.item_faces[0], both.item_faces[1]);
    assert_eq!(swapped.item_faces[1], both.item_faces[0]);
}

#[test]
fn a_garment_bound_automatically_reproduces_itself_on_the_mean_and_follows_the_body() {
    let model = model();
    let dir = tempfile::tempdir().unwrap();
    let mean = model.evaluate_base(&[]).unwrap();
    // a garment modelled on the mean body: the work suit as MakeHuman fits it there
    let suit = read_proxy(&item_path("clothes/male_worksuit01/male_worksuit01.mhclo")).unwrap();
    let garment = suit.evaluate_to_vec(&mean).unwrap();
    let obj = dir.path().join("garment.obj");
    write_obj(
        &obj,
        &garment,
        suit.topology(),
        "the work suit on the mean body",
    )
    .unwrap();
    let mesh = read_obj(&obj).unwrap();
    let bound = bind(
        &model,
        &mesh.positions,
        mesh.topology.clone(),
        &BindOptions::default().name("garment".into()),
    )
    .unwrap();
    let mhclo = dir.path().join("garment.mhclo");
    write_proxy(&mhclo, &bound, "garment.obj").unwrap();
    let read_back = read_proxy(&mhclo).unwrap();
    assert_eq!(
        read_back.refs(),
        bound.refs(),
        "the .mhclo reads back exactly"
    );
    let on_mean = read_back.evaluate_to_vec(&mean).unwrap();
    let back: Vec<[f64; 3]> = mesh.positions.iter().map(|p| p.map(f64::from)).collect();
    let worst = worst_distance(&on_mean, &back);
    assert!(worst <= 1e-5, "{worst} m from its input on the mean body");
    // on other bodies it stays near MakeHuman's own fit of the same suit
    for c in model.sample(3, 4, Some(2.0)).unwrap() {
        let base = model.evaluate_base(&c).unwrap();
        let ours = read_back.evaluate_to_vec(&base).unwrap();
        let theirs: Vec<[f64; 3]> = suit
            .evaluate_to_vec(&base)
            .unwrap()
            .iter()
            .map(|p| p.map(f64::from))
            .collect();
        let worst = worst_distance(&ours, &theirs);
        assert!(worst < 0.03, "{worst} m from MakeHuman's fit of the suit");
    }
    assert!(
        !bound.delete_verts().is_empty(),
        "the body under the suit is hidden"
    );
}

/// `text` with `from` replaced by `to`, written next to a copy of the fedora's mesh and
/// material, then read.
fn read_mutated(
    dir: &Path,
    from: &str,
    to: &str,
) -> Result<Proxy, bevy_pca_body::io::ProxyFileError> {
    let source = item_path("clothes/fedora01/fedora.mhclo");
    let text = std::fs::read_to_string(&source).unwrap();
    assert!(text.contains(from), "{from:?}");
    let path = dir.join("hat.mhclo");
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    read_proxy(&path)
}

#[test]
fn malformed_item_files_are_refused_naming_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(
        item_path("clothes/fedora01/fedora.obj"),
        d.join("fedora.obj"),
    )
    .unwrap();
    std::fs::create_dir(d.join("materials")).unwrap();
    std::fs::copy(
        item_path("clothes/fedora01/materials/fedora.mhmat"),
        d.join("materials/fedora.mhmat"),
    )
    .unwrap();
    assert!(read_mutated(d, "z_depth 50", "z_depth 50").is_ok());
    let first = "  251  5243  5244 0.60391 0.28706 0.10903 -0.00245 0.01323 0.03373";
    let cases: &[(&str, &str, &str)] = &[
        (
            first,
            "  251  5243  5244 0.60391 0.28706",
            "1, 6 or 9 values",
        ),
        (
            first,
            "  251  5243  5244 NaN 0.28706 0.10903 0 0 0",
            "not a finite number",
        ),
        (
            first,
            "  251  -3  5244 0.6 0.28706 0.10903 0 0 0",
            "not a vertex index",
        ),
        (
            "x_scale 5399 11998 1.4800",
            "x_scale 5399 11998 0",
            "not a positive number",
        ),
        (
            "x_scale 5399 11998 1.4800",
            "x_scale 5399",
            "two vertices and a distance",
        ),
        ("z_depth 50", "z_depth deep", "not a valid number"),
        ("z_depth 50", "shear_x 1 2 3", "not supported"),
        ("z_depth 50", "wobble 3", "unknown statement"),
        ("z_depth 50", "delete_verts\n9 - 3", "reversed"),
        ("verts 0\n", "", "a data line before"),
    ];
    for (from, to, expected) in cases {
        let e = read_mutated(d, from, to).expect_err(to).to_string();
        assert!(e.contains("hat.mhclo:"), "{e}: names the file and line");
        assert!(e.contains(expected), "{e}: expected {expected:?}");
    }
    // a vertex line removed: the count no longer matches the mesh
    let e = read_mutated(d, &format!("{first}\n"), "")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("633 vertex references but the item mesh has 634"),
        "{e}"
    );
    // the mesh missing
    let e = read_mutated(d, "obj_file fedora.obj", "obj_file gone.obj")
        .unwrap_err()
        .to_string();
    assert!(e.contains("gone.obj"), "{e}");
    let e = read_mutated(d, "obj_file fedora.obj", "")
        .unwrap_err()
        .to_string();
    assert!(e.contains("no obj_file"), "{e}");
    // an index past the base mesh is refused when evaluated, not by panicking
    let hat = read_mutated(d, first, "  251  5243  99999 0.6 0.3 0.1 0 0 0").unwrap();
    let base = model().evaluate_base(&[]).unwrap();
    assert_eq!(
        hat.evaluate_to_vec(&base).unwrap_err(),
        ProxyError::OutOfRange {
            index: 99999,
            base: 19158
        }
    );
    assert!(hat.skin(&base_skin(&model()).unwrap()).is_err());
}

#[test]
fn items_as_morph_targets_of_the_components_give_the_same_item_on_every_body() {
    // the shared-mesh path: an item's targets follow from the body's components
    let model = model();
    for relative in [
        "clothes/male_worksuit01/male_worksuit01.mhclo",
        "clothes/shoes01/shoes01.mhclo",
        "hair/long01/long01.mhclo",
        "eyes/low-poly/low-poly.mhclo",
    ] {
        let item = read_proxy(&item_path(relative)).unwrap();
        let targets = item.morph_targets(&model).unwrap();
        assert_eq!(targets.position_deltas.len(), model.component_count());
        for c in model.sample(5, 6, Some(3.0)).unwrap() {
            let fitted = item
                .evaluate_to_vec(&model.evaluate_base(&c).unwrap())
                .unwrap();
            let morphed: Vec<[f64; 3]> = (0..item.vertex_count())
                .map(|k| {
                    std::array::from_fn(|a| {
                        f64::from(targets.base_positions[k][a])
                            + c.iter()
                                .zip(&targets.position_deltas)
                                .map(|(w, d)| f64::from(*w) * f64::from(d[k][a]))
                                .sum::<f64>()
                    })
                })
                .collect();
            let worst = worst_distance(&fitted, &morphed);
            assert!(worst <= 1e-5, "{relative}: {worst} m between the paths");
        }
    }
}

/// A flat 1 m × 1 m patch in z = 0 facing +z, 10 × 10 quads.
fn patch() -> (Vec<[f32; 3]>, bevy_pca_body::core::MeshTopology) {
    let k = 10;
    let positions = (0..=k)
        .flat_map(|j| (0..=k).map(move |i| [i as f32 / k as f32, j as f32 / k as f32, 0.0]))
        .collect();
    let at = |i: u32, j: u32| j * (k + 1) + i;
    let indices = (0..k)
        .flat_map(|j| {
            (0..k).flat_map(move |i| [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)])
        })
        .collect();
    let topology = bevy_pca_body::core::MeshTopology {
        face_arities: vec![4; (k * k) as usize],
        indices,
        ..Default::default()
    };
    (positions, topology)
}

/// The skin an item covers is what lies within the band behind or in front of it, judged at an
/// inner point of the item: past its border (a cuff, a collar) nothing is covered.
#[test]
fn an_item_covers_the_skin_close_behind_and_just_in_front_of_it_but_not_past_its_border() {
    let (item, topology) = patch();
    let band = CoverBand {
        behind: 0.02,
        in_front: 0.01,
    };
    let body = [
        [0.5, 0.5, -0.015], // behind, within the band
        [0.5, 0.5, -0.025], // too far behind
        [0.3, 0.7, 0.008],  // in front, within the band
        [0.3, 0.7, 0.012],  // too far in front
        [1.01, 0.5, -0.01], // past the border
        [0.5, -0.005, -0.01],
        [0.05, 0.95, -0.001], // close to the border, still under the patch
    ];
    assert_eq!(covered_skin(&body, &item, &topology, band), vec![0, 2, 6]);
    // behind only (what `bind` hides)
    let behind = CoverBand {
        behind: 0.02,
        in_front: 0.0,
    };
    assert_eq!(covered_skin(&body, &item, &topology, behind), vec![0, 6]);
    // an item that indexes past its positions covers nothing (its validation says why)
    assert!(covered_skin(&body, &item[..5], &topology, band).is_empty());
}

/// The aim for garments: under 0.5 % of a suit's vertices inside the skin that is drawn on a
/// walking body (and far fewer at rest over random bodies), with the plugin's defaults — the skin a garment covers closely hidden as well
/// as its `delete_verts`, the garment pushed 2 mm out of the skin still drawn at rest (own mesh)
/// or carrying one correction made over a set of bodies (shared mesh). MakeHuman's hiding alone
/// leaves 3–4 % of the sport suit inside (docs/results.md, "Skin through clothes").
#[test]
fn suits_let_almost_no_skin_through_at_rest_and_under_half_a_percent_walking() {
    use bevy_pca_body::geometry::Measurement;
    use bevy_pca_body::rig::{Motion, skin_vertices};
    use bevy_pca_body::semantic::{Target, TargetOptions};
    let m = model();
    let n = m.vertex_count();
    let skin = base_skin(&m).unwrap();
    let mean = m.evaluate_base(&[]).unwrap();
    let shoes = read_proxy(&item_path("clothes/shoes01/shoes01.mhclo")).unwrap();
    let walk = Motion::Walk.clip(&m).unwrap();
    let body_skin = &m.rig().unwrap().skin;
    for suit in [
        "clothes/male_worksuit01/male_worksuit01.mhclo",
        "clothes/female_sportsuit01/female_sportsuit01.mhclo",
    ] {
        let suit = read_proxy(&item_path(suit)).unwrap();
        let cover = |item: &Proxy| {
            let fit = item.evaluate_to_vec(&mean).unwrap();
            covered_skin(m.mean(), &fit, item.topology(), CoverBand::GARMENT)
        };
        let (suit_cover, shoes_cover) = (cover(&suit), cover(&shoes));
        let drawn = outfit_mask_with(
            m.topology(),
            m.base_vertex_count(),
            &[&suit, &shoes],
            &[&suit_cover, &shoes_cover],
        )
        .body_faces;
        let alone = outfit_mask_with(
            m.topology(),
            m.base_vertex_count(),
            &[&suit],
            &[&suit_cover],
        )
        .body_faces;
        let push = PushOut::new(
            m.mean(),
            m.topology(),
            &suit.evaluate_to_vec(&mean).unwrap(),
        );
        let correction = push.shared_correction(&suit, &m, &alone, 0.002).unwrap();
        let weights = suit.skin(&skin).unwrap();
        // at rest, over random bodies: the own mesh is pushed in its own shape, the shared one
        // carries a correction made over other bodies (one made on the mean alone leaves 0.5 %)
        let (mut inside, mut vertices) = ([0usize; 2], 0);
        for c in m.sample(1, 20, Some(3.0)).unwrap() {
            let base = m.evaluate_base(&c).unwrap();
            let surface = BodySurface::new(&base[..n], m.topology(), &drawn);
            let plain = suit.evaluate_to_vec(&base).unwrap();
            let mut own = plain.clone();
            push.apply(&base[..n], &drawn, &mut own, 0.002);
            let shared: Vec<[f32; 3]> = plain
                .iter()
                .zip(&correction)
                .map(|(p, d)| std::array::from_fn(|a| p[a] + d[a]))
                .collect();
            inside[0] += surface.penetration(&own, 1e-4).inside_drawn;
            inside[1] += surface.penetration(&shared, 1e-4).inside_drawn;
            vertices += plain.len();
        }
        for (k, (path, bound)) in [("own", 0.0005), ("shared", 0.0025)].iter().enumerate() {
            let share = inside[k] as f64 / vertices as f64;
            assert!(
                share < *bound,
                "{} at rest, {path} mesh: {:.3} % inside the drawn skin",
                suit.name(),
                100.0 * share
            );
        }
        for stature in [1.50f32, 1.95] {
            let c = m
                .fit_targets(
                    &[],
                    &[Target::new(Measurement::Stature, stature)],
                    &TargetOptions::default(),
                )
                .unwrap();
            let base = m.evaluate_base(&c).unwrap();
            let rest = &base[..n];
            let plain = suit.evaluate_to_vec(&base).unwrap();
            let mut own = plain.clone();
            push.apply(rest, &drawn, &mut own, 0.002);
            let shared: Vec<[f32; 3]> = plain
                .iter()
                .zip(&correction)
                .map(|(p, d)| std::array::from_fn(|a| p[a] + d[a]))
                .collect();
            let (mut inside, mut vertices) = ([0usize; 2], 0);
            let mut posed_body = vec![[0.0; 3]; n];
            let mut posed = vec![[0.0; 3]; plain.len()];
            for phase in 0..16 {
                let pose = walk.at_phase(phase as f32 / 16.0);
                let matrices = m.skinning_matrices(&c, rest, &pose).unwrap();
                skin_vertices(rest, body_skin, &matrices, &mut posed_body);
                let surface = BodySurface::new(&posed_body, m.topology(), &drawn);
                for (k, fit) in [&own, &shared].into_iter().enumerate() {
                    skin_vertices(fit, &weights, &matrices, &mut posed);
                    inside[k] += surface.penetration(&posed, 1e-4).inside_drawn;
                }
                vertices += plain.len();
            }
            for (k, path) in ["own", "shared"].iter().enumerate() {
                let share = inside[k] as f64 / vertices as f64;
                assert!(
                    share < 0.005,
                    "{} on a {stature} m body, {path} mesh: {:.3} % inside the drawn skin",
                    suit.name(),
                    100.0 * share
                );
            }
        }
    }
}

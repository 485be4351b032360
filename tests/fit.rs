//! Template fitting without the shared data: a "scan" made from a body of the shipped model —
//! re-triangulated, noisy, with a hole, moved by a rigid transform, with noisy markers — must
//! come back as that body in the model's topology.

use bevy_pca_body::core::MeshTopology;
use bevy_pca_body::core::NormalRng;
use bevy_pca_body::fit::{FitError, FitOptions, Marker, fit_scan};
use bevy_pca_body::io::{ObjMesh, read_model};
use bevy_pca_body::model::BodyModel;
use nalgebra::{Rotation3, Vector3};

fn shipped() -> BodyModel {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    read_model(path.as_ref()).expect("the shipped model")
}

struct Synthetic {
    scan: ObjMesh,
    markers: Vec<Marker>,
    /// The true body in the scan's frame.
    truth: Vec<[f32; 3]>,
    /// Template vertices inside the hole.
    hole: Vec<bool>,
}

/// A body of `model` as a scan: triangles split the other way (`a b d`, `b c d`), 0.5 mm noise,
/// a 6 cm hole on the belly, then the rigid motion; 40 markers with 3 mm noise.
fn synthetic_scan(
    model: &BodyModel,
    seed: u64,
    rotation: Rotation3<f32>,
    shift: Vector3<f32>,
) -> Synthetic {
    let c = model.sample(seed, 1, Some(2.0)).unwrap().remove(0);
    let body = model.evaluate_to_vec(&c).unwrap();
    let mut rng = NormalRng::new(seed + 100);
    let centre = body
        .iter()
        .filter(|p| (1.0..1.2).contains(&p[1]))
        .max_by(|a, b| a[2].total_cmp(&b[2]))
        .copied()
        .unwrap();
    let hole: Vec<bool> = body
        .iter()
        .map(|p| {
            (0..3)
                .map(|a| (p[a] - centre[a]).powi(2))
                .sum::<f32>()
                .sqrt()
                < 0.06
        })
        .collect();
    let moved = |p: &[f32; 3]| {
        let v = rotation * Vector3::new(p[0], p[1], p[2]) + shift;
        [v.x, v.y, v.z]
    };
    let topology = model.topology();
    let mut indices = Vec::new();
    for (first, arity) in topology.faces() {
        let f = &topology.indices[first..first + arity];
        let tris: Vec<[u32; 3]> = if arity == 4 {
            vec![[f[0], f[1], f[3]], [f[1], f[2], f[3]]]
        } else {
            (1..arity - 1).map(|k| [f[0], f[k], f[k + 1]]).collect()
        };
        for t in tris {
            if t.iter().all(|&v| !hole[v as usize]) {
                indices.extend(t);
            }
        }
    }
    let positions: Vec<[f32; 3]> = body
        .iter()
        .map(|p| {
            let q = moved(p);
            std::array::from_fn(|a| q[a] + 0.0005 * rng.next_normal() as f32)
        })
        .collect();
    let scan = ObjMesh {
        positions,
        topology: MeshTopology {
            face_arities: vec![3; indices.len() / 3],
            indices,
            uvs: Vec::new(),
            uv_indices: Vec::new(),
        },
    };
    let markers = (0..40)
        .map(|k| {
            let v = (k * 331) % body.len();
            let q = moved(&body[v]);
            Marker {
                name: format!("m{k}"),
                vertex: v as u32,
                position: std::array::from_fn(|a| q[a] + 0.003 * rng.next_normal() as f32),
            }
        })
        .collect();
    Synthetic {
        scan,
        markers,
        truth: body.iter().map(moved).collect(),
        hole,
    }
}

fn mean_error(a: &[[f32; 3]], b: &[[f32; 3]], only: Option<&[bool]>) -> f32 {
    let (mut sum, mut count) = (0.0f64, 0usize);
    for (i, (p, q)) in a.iter().zip(b).enumerate() {
        if only.is_some_and(|o| !o[i]) {
            continue;
        }
        sum += f64::from((0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>().sqrt());
        count += 1;
    }
    (sum / count.max(1) as f64) as f32
}

#[test]
fn a_moved_noisy_scan_with_a_hole_is_fitted_back() {
    let model = shipped();
    let rotation = Rotation3::from_euler_angles(0.25, -0.3, 0.2); // about 25° in all
    let shift = Vector3::new(0.3, -0.2, 0.35);
    let case = synthetic_scan(&model, 5, rotation, shift);
    let fit = fit_scan(&model, &case.scan, &case.markers, &FitOptions::default()).unwrap();
    let all = mean_error(&fit.positions, &case.truth, None);
    let hole = mean_error(&fit.positions, &case.truth, Some(&case.hole));
    let model_all = mean_error(&fit.model_positions, &case.truth, None);
    assert!(
        all < 2e-3,
        "mean vertex error {all} m (model fit {model_all} m)"
    );
    assert!(hole < 4e-3, "hole vertex error {hole} m");
    assert!(
        fit.mean_surface_distance < 1.5e-3,
        "{}",
        fit.mean_surface_distance
    );
    // the recovered pose is the applied one
    let r = fit.rotation;
    let recovered = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
    ));
    assert!(
        recovered.angle_to(&rotation) < 0.01,
        "rotation off by {} rad",
        recovered.angle_to(&rotation)
    );
    assert_eq!(fit.coefficients.len(), model.component_count());
}

#[test]
fn bad_scans_and_markers_are_typed_errors() {
    let model = shipped();
    let case = synthetic_scan(&model, 1, Rotation3::identity(), Vector3::zeros());
    let options = FitOptions::default().refine(false).model_iterations(1);
    let empty = ObjMesh {
        positions: Vec::new(),
        topology: MeshTopology::default(),
    };
    assert!(matches!(
        fit_scan(&model, &empty, &case.markers, &options),
        Err(FitError::EmptyScan { vertices: 0, .. })
    ));
    let mut broken = case.scan.clone();
    broken.positions[7][2] = f32::NAN;
    assert!(matches!(
        fit_scan(&model, &broken, &case.markers, &options),
        Err(FitError::NonFiniteScan(7))
    ));
    let mut markers = case.markers.clone();
    markers[3].vertex = model.vertex_count() as u32 + 5;
    match fit_scan(&model, &case.scan, &markers, &options) {
        Err(FitError::MarkerVertex {
            name,
            vertex,
            vertices,
        }) => {
            assert_eq!(name, "m3");
            assert_eq!(vertex as usize, model.vertex_count() + 5);
            assert_eq!(vertices, model.vertex_count());
        }
        other => panic!("expected MarkerVertex, got {other:?}"),
    }
    let mut markers = case.markers.clone();
    markers[0].position[1] = f32::INFINITY;
    assert!(matches!(
        fit_scan(&model, &case.scan, &markers, &options),
        Err(FitError::NonFiniteMarker(name)) if name == "m0"
    ));
    assert!(matches!(
        fit_scan(&model, &case.scan, &case.markers[..2], &options),
        Err(FitError::TooFewMarkers(2))
    ));
    // all markers at one point: not "too few", but no plane to align by
    let mut together = case.markers.clone();
    for m in &mut together {
        m.position = case.markers[0].position;
    }
    assert!(matches!(
        fit_scan(&model, &case.scan, &together, &options),
        Err(FitError::MarkersOnALine(n)) if n == case.markers.len()
    ));
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("markers.json");
    std::fs::write(&bad, b"{\"markers\": [{\"vertex\": 1}]}").unwrap();
    assert!(matches!(
        bevy_pca_body::fit::read_markers(&bad),
        Err(FitError::MarkerJson { .. })
    ));
}

#[test]
fn scans_the_model_cannot_fit_are_named_not_fitted() {
    let model = shipped();
    let case = synthetic_scan(&model, 2, Rotation3::identity(), Vector3::zeros());
    let options = FitOptions::default().refine(false).model_iterations(2);
    // a scan in millimetres with markers in metres, and the other way round
    let mut mm = case.scan.clone();
    for c in mm.positions.as_flattened_mut() {
        *c *= 1000.0;
    }
    assert!(matches!(
        fit_scan(&model, &mm, &case.markers, &options),
        Err(FitError::MarkersOffScan { .. })
    ));
    let mut markers_mm = case.markers.clone();
    for m in &mut markers_mm {
        m.position = m.position.map(|c| c * 1000.0);
    }
    match fit_scan(&model, &mm, &markers_mm, &options) {
        Err(FitError::ScaleMismatch { ratio }) => assert!((900.0..1100.0).contains(&ratio)),
        other => panic!("expected ScaleMismatch, got {other:?}"),
    }
    // the scan rotated but its markers left where they were
    let turned = synthetic_scan(
        &model,
        2,
        Rotation3::from_euler_angles(0.0, 1.2, 0.0),
        Vector3::zeros(),
    );
    assert!(matches!(
        fit_scan(&model, &turned.scan, &case.markers, &options),
        Err(FitError::MarkersOffScan { .. })
    ));
    // one triangle is not a scan
    let one = ObjMesh {
        positions: case.scan.positions[..3].to_vec(),
        topology: MeshTopology {
            face_arities: vec![3],
            indices: vec![0, 1, 2],
            ..MeshTopology::default()
        },
    };
    assert!(matches!(
        fit_scan(&model, &one, &case.markers, &options),
        Err(FitError::ScanTooSmall { vertices: 3, .. })
    ));
    // and the good scan still fits
    let fitted = fit_scan(&model, &case.scan, &case.markers, &options).unwrap();
    assert!(fitted.mean_surface_distance < options.model_max_distance);
}

/// Raw scans repeat points (a triangle soup, a scanner's duplicates): a kd-tree bucket holds at
/// most 32 equal points, so the surface keeps each position once. Closest points agree with a
/// brute-force search at every multiplicity, and fitting such scans never panics.
#[test]
fn coincident_points_of_any_multiplicity_never_panic() {
    use bevy_pca_body::geometry::{Surface, closest_on_triangle};
    // a 10 × 10 grid of quads in z = 0, as triangles
    let side = 11u32;
    let mut positions: Vec<[f32; 3]> = (0..side * side)
        .map(|i| [(i % side) as f32 * 0.1, (i / side) as f32 * 0.1, 0.0])
        .collect();
    let mut grid = Vec::new();
    for y in 0..side - 1 {
        for x in 0..side - 1 {
            let v = y * side + x;
            grid.push([v, v + 1, v + side + 1]);
            grid.push([v, v + side + 1, v + side]);
        }
    }
    let brute = |positions: &[[f32; 3]], triangles: &[[u32; 3]], q: [f32; 3]| {
        triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| positions[i as usize]);
                let p = closest_on_triangle(&q, &a, &b, &c);
                (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>().sqrt()
            })
            .fold(f32::INFINITY, f32::min)
    };
    let base = positions.len() as u32;
    for extra in [1usize, 31, 32, 33, 64, 1000] {
        positions.truncate(base as usize);
        let mut triangles = grid.clone();
        // `extra` copies of vertex 60 (the middle), each in a degenerate triangle
        for k in 0..extra as u32 {
            positions.push(positions[60]);
            triangles.push([60, base + k, 61]);
        }
        let surface = Surface::new(&positions, &triangles);
        let mut rng = NormalRng::new(extra as u64);
        for _ in 0..50 {
            let q = [
                0.5 + 0.3 * rng.next_normal() as f32,
                0.5 + 0.3 * rng.next_normal() as f32,
                0.2 * rng.next_normal() as f32,
            ];
            let found = surface.closest(&q, 8).unwrap().distance;
            let expected = brute(&positions, &triangles, q);
            assert!(
                (found - expected).abs() < 1e-5,
                "{extra} copies: {found} against {expected}"
            );
        }
    }
    // scans: one triangle repeated 100,000 times, and a good scan with 40 more vertices at one point
    let model = shipped();
    let case = synthetic_scan(&model, 1, Rotation3::identity(), Vector3::zeros());
    let options = FitOptions::default().refine(false).model_iterations(1);
    let soup = ObjMesh {
        positions: case.scan.positions[..3].repeat(100_000),
        topology: MeshTopology {
            face_arities: vec![3; 100_000],
            indices: (0..300_000).collect(),
            ..MeshTopology::default()
        },
    };
    assert!(fit_scan(&model, &soup, &case.markers, &options).is_err());
    let mut doubled = case.scan.clone();
    let at = doubled.positions.len() as u32;
    for k in 0..40 {
        doubled.positions.push(doubled.positions[0]);
        doubled.topology.face_arities.push(3);
        doubled.topology.indices.extend([0, at + k, 1]);
        if !doubled.topology.uv_indices.is_empty() {
            doubled.topology.uv_indices.extend([0, 0, 0]);
        }
    }
    let fitted = fit_scan(&model, &doubled, &case.markers, &options).unwrap();
    assert!(fitted.mean_surface_distance < options.model_max_distance);
}

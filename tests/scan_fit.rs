//! Template fitting on the shared simulated scans, with a model built from bodies 008–119 only
//! (the scanned bodies 000–007 are not in it). They need the shared data, which is not in the
//! repository: `cargo test --release --test scan_fit -- --ignored --nocapture` (`.ci/run` runs
//! them when the folder exists). `PCABODY_DATA` overrides the bodies' folder, `PCABODY_SCANS` the
//! scans'.

use std::path::PathBuf;

use bevy_pca_body::core::NormalRng;
use bevy_pca_body::fit::{FitOptions, Marker, fit_scan, read_markers};
use bevy_pca_body::geometry::Surface;
use bevy_pca_body::io::{ObjMesh, read_obj, read_registered_set};
use bevy_pca_body::model::{BodyModel, BuildOptions, ComponentSelection, build_model};
use nalgebra::{Rotation3, Vector3};

fn folder(var: &str, default: &str) -> PathBuf {
    std::env::var_os(var)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(default))
}

fn bodies() -> PathBuf {
    folder("PCABODY_DATA", "../shared/data/makehuman-bodies")
}

fn scans() -> PathBuf {
    folder("PCABODY_SCANS", "../shared/data/scans")
}

/// The model of bodies 008–119, all vertices.
fn held_out_model(components: usize) -> BodyModel {
    let files: Vec<PathBuf> = (8..120)
        .map(|i| bodies().join(format!("body_{i:03}.obj")))
        .collect();
    let set = read_registered_set(&files, None, &|_, _| {}).expect("the MakeHuman bodies");
    let options = BuildOptions::default().components(ComponentSelection::Count(components));
    build_model(&set, &options, &mut |_| {}).unwrap()
}

struct Case {
    scan: ObjMesh,
    markers: Vec<Marker>,
    truth: Vec<[f32; 3]>,
    /// Template vertices with no scan surface within 5 mm of their true position.
    in_hole: Vec<bool>,
}

fn case(i: usize) -> Case {
    let scan = read_obj(&scans().join(format!("scan_{i:03}.obj"))).unwrap();
    let markers = read_markers(&scans().join(format!("markers_{i:03}.json"))).unwrap();
    let truth = read_obj(&bodies().join(format!("body_{i:03}.obj")))
        .unwrap()
        .positions;
    let surface = Surface::new(&scan.positions, &scan.topology.triangles());
    let in_hole = truth
        .iter()
        .map(|p| surface.closest(p, 8).is_none_or(|c| c.distance > 0.005))
        .collect();
    Case {
        scan,
        markers,
        truth,
        in_hole,
    }
}

fn distance(a: &[f32; 3], b: &[f32; 3]) -> f64 {
    (0..3)
        .map(|k| f64::from(a[k] - b[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Mean vertex error over all vertices and over the hole vertices, metres.
fn errors(fitted: &[[f32; 3]], case: &Case) -> (f64, f64) {
    let (mut all, mut hole, mut holes) = (0.0, 0.0, 0usize);
    for ((p, t), &h) in fitted.iter().zip(&case.truth).zip(&case.in_hole) {
        let d = distance(p, t);
        all += d;
        if h {
            hole += d;
            holes += 1;
        }
    }
    (all / fitted.len() as f64, hole / holes.max(1) as f64)
}

/// Mean figures over the 8 scans: refined all / holes, model fit all / holes (m), seconds; and
/// the worst scan's refined all / holes.
struct Figures {
    mean: [f64; 5],
    worst: [f64; 2],
}

/// Fits every scan after moving it (and its markers) by `motion(i)`; the truth moves with it.
fn fit_all(
    model: &BodyModel,
    label: &str,
    motion: impl Fn(usize) -> (Rotation3<f32>, Vector3<f32>),
) -> Figures {
    let options = FitOptions::default();
    let mut figures = Figures {
        mean: [0.0; 5],
        worst: [0.0; 2],
    };
    for i in 0..8 {
        let mut case = case(i);
        let (rotation, shift) = motion(i);
        let moved = |p: &[f32; 3]| {
            let v = rotation * Vector3::new(p[0], p[1], p[2]) + shift;
            [v.x, v.y, v.z]
        };
        for p in &mut case.scan.positions {
            *p = moved(p);
        }
        for m in &mut case.markers {
            m.position = moved(&m.position);
        }
        for p in &mut case.truth {
            *p = moved(p);
        }
        let fit = fit_scan(model, &case.scan, &case.markers, &options).unwrap();
        let (all, hole) = errors(&fit.positions, &case);
        let (model_all, model_hole) = errors(&fit.model_positions, &case);
        println!(
            "{label} scan_{i:03}: refined {:.2} mm (holes {:.2} mm), model fit {:.2} mm (holes {:.2} mm); scan → fit {:.2} mm (model fit {:.2} mm); {:.2} s",
            1e3 * all,
            1e3 * hole,
            1e3 * model_all,
            1e3 * model_hole,
            1e3 * fit.mean_surface_distance,
            1e3 * fit.model_mean_surface_distance,
            fit.seconds
        );
        for (s, v) in figures
            .mean
            .iter_mut()
            .zip([all, hole, model_all, model_hole, fit.seconds])
        {
            *s += v / 8.0;
        }
        figures.worst[0] = figures.worst[0].max(all);
        figures.worst[1] = figures.worst[1].max(hole);
    }
    let m = figures.mean;
    println!(
        "{label}, mean over 8 scans: refined {:.2} mm (holes {:.2} mm), model fit {:.2} mm (holes {:.2} mm), {:.2} s per scan; worst scan {:.2} mm (holes {:.2} mm)",
        1e3 * m[0],
        1e3 * m[1],
        1e3 * m[2],
        1e3 * m[3],
        m[4],
        1e3 * figures.worst[0],
        1e3 * figures.worst[1]
    );
    figures
}

/// Issue 7's bounds on every scan: mean vertex error ≤ 2 mm, ≤ 4 mm over the hole vertices.
fn assert_within_bounds(figures: &Figures) {
    assert!(
        figures.worst[0] <= 0.002,
        "mean vertex error {} m",
        figures.worst[0]
    );
    assert!(
        figures.worst[1] <= 0.004,
        "hole vertex error {} m",
        figures.worst[1]
    );
}

fn unmoved(_: usize) -> (Rotation3<f32>, Vector3<f32>) {
    (Rotation3::identity(), Vector3::zeros())
}

#[test]
#[ignore = "needs ../shared/data (bodies and scans)"]
fn scans_are_fitted_within_the_error_bounds() {
    let figures = fit_all(&held_out_model(60), "60 components", unmoved);
    assert_within_bounds(&figures);
    // a smaller model leaves more to the refinement, which must then gain
    let small = fit_all(&held_out_model(20), "20 components", unmoved);
    assert!(
        small.mean[0] < small.mean[2],
        "refined {} vs model fit {}",
        small.mean[0],
        small.mean[2]
    );
}

#[test]
#[ignore = "needs ../shared/data (bodies and scans)"]
fn fits_survive_random_rigid_moves() {
    let mut rng = NormalRng::new(2026);
    let motions: Vec<(Rotation3<f32>, Vector3<f32>)> = (0..8)
        .map(|_| {
            let axis =
                Vector3::new(rng.next_normal(), rng.next_normal(), rng.next_normal()).cast::<f32>();
            let angle = (30f64.to_radians() * rng.next_f64()) as f32;
            let direction =
                Vector3::new(rng.next_normal(), rng.next_normal(), rng.next_normal()).cast::<f32>();
            let shift = direction.normalize() * (0.5 * rng.next_f64()) as f32;
            (
                Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle),
                shift,
            )
        })
        .collect();
    for (i, (r, t)) in motions.iter().enumerate() {
        println!(
            "scan_{i:03} moved by {:.1}° and {:.3} m",
            r.angle().to_degrees(),
            t.norm()
        );
    }
    let figures = fit_all(&held_out_model(60), "moved, 60 components", |i| motions[i]);
    assert_within_bounds(&figures);
}

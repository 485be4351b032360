//! The `pcabody` tool end to end on OBJ files this test writes itself.

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn pcabody(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pcabody"))
        .args(args)
        .output()
        .expect("pcabody runs")
}

fn ok(args: &[&str]) -> String {
    let out = pcabody(args);
    assert!(
        out.status.success(),
        "pcabody {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The stderr of `pcabody args`, which must fail.
fn refused(args: &[&str]) -> String {
    let out = pcabody(args);
    assert!(!out.status.success(), "pcabody {args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn build_info_generate_project_interpolate() {
    let dir = tempfile::tempdir().unwrap();
    let meshes = dir.path().join("meshes");
    std::fs::create_dir(&meshes).unwrap();
    let bodies = common::bodies(16, 11);
    let paths = common::write_bodies(&meshes, &bodies);
    let model = dir.path().join("model.pcabody");
    ok(&["build", s(&meshes), "-o", s(&model), "--components", "6"]);

    let info: serde_json::Value =
        serde_json::from_str(&ok(&["info", s(&model), "--json"])).unwrap();
    assert_eq!(info["vertices"], bodies[0].len());
    assert_eq!(info["faces"], common::topology().face_count());
    assert_eq!(info["components"], 6);
    assert_eq!(info["std_devs"].as_array().unwrap().len(), 6);
    let cumulative = info["cumulative_variance"].as_array().unwrap();
    assert!(
        cumulative
            .windows(2)
            .all(|w| w[0].as_f64() <= w[1].as_f64())
    );
    assert_eq!(info["file_bytes"], std::fs::metadata(&model).unwrap().len());
    assert!(info["upsampling"].is_null());
    assert!(ok(&["info", s(&model)]).contains("cumulative"));

    let sampled = dir.path().join("sampled.pcabody");
    ok(&[
        "build",
        s(&meshes),
        "-o",
        s(&sampled),
        "--variance",
        "0.99",
        "--samples",
        "80",
        "--limit",
        "12",
    ]);
    let info: serde_json::Value =
        serde_json::from_str(&ok(&["info", s(&sampled), "--json"])).unwrap();
    assert_eq!(info["training_bodies"], 12);
    let up = &info["upsampling"];
    assert_eq!(up["samples"], 80);
    assert_eq!(up["neighbours"], 6);
    assert_eq!(up["scheme"], "least-squares");
    assert!(
        up["training_mean_error"].as_f64().unwrap() <= up["training_max_error"].as_f64().unwrap()
    );

    let one = dir.path().join("one.obj");
    ok(&[
        "generate",
        s(&model),
        "-o",
        s(&one),
        "--coefficients",
        "1.5,-1,0.5",
    ]);
    let generated = bevy_pca_body::io::read_obj(&one).unwrap();
    assert_eq!(
        generated.topology.face_arities,
        common::topology().face_arities
    );
    let alpha = dir.path().join("alpha.obj");
    ok(&["generate", s(&model), "-o", s(&alpha), "--alpha", "1.2,0.8"]);
    let random = dir.path().join("random");
    ok(&[
        "generate",
        s(&sampled),
        "-o",
        s(&random),
        "--random",
        "--seed",
        "3",
        "--count",
        "4",
        "--clip",
        "2",
    ]);
    assert_eq!(std::fs::read_dir(&random).unwrap().count(), 4);

    let projected: serde_json::Value = serde_json::from_str(&ok(&[
        "project",
        s(&model),
        s(&one),
        s(&paths[0]),
        "--json",
    ]))
    .unwrap();
    let first = &projected[0];
    assert_eq!(first["file"], s(&one));
    let c: Vec<f64> = first["coefficients"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        (c[0] - 1.5).abs() < 1e-3 && (c[1] + 1.0).abs() < 1e-3 && (c[2] - 0.5).abs() < 1e-3,
        "{c:?}"
    );
    assert!(first["max_error"].as_f64().unwrap() < 1e-5);
    for key in ["mean_error", "rms_error"] {
        assert!(first[key].is_number());
    }

    let morph = dir.path().join("morph");
    ok(&[
        "interpolate",
        s(&model),
        s(&paths[0]),
        s(&paths[1]),
        "--steps",
        "5",
        "-o",
        s(&morph),
    ]);
    assert_eq!(std::fs::read_dir(&morph).unwrap().count(), 5);
}

#[test]
fn failures_exit_non_zero_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.pcabody");
    std::fs::write(&bad, b"definitely not a model").unwrap();
    for args in [
        vec!["info", s(&bad)],
        vec!["build", s(dir.path()), "-o", "x.pcabody"],
        vec!["generate", s(&bad), "-o", "x.obj"],
    ] {
        let out = pcabody(&args);
        assert!(!out.status.success(), "{args:?}");
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.starts_with("error: "), "{stderr}");
    }
    assert!(!dir.path().join("x.pcabody").exists());
}

#[test]
fn measure_and_generate_with_height_and_mass_targets() {
    let dir = tempfile::tempdir().unwrap();
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let body = dir.path().join("tall.obj");
    ok(&[
        "generate",
        model,
        "-o",
        s(&body),
        "--height",
        "1.95",
        "--mass",
        "110",
    ]);
    let json = ok(&["measure", s(&body), "--model", model, "--json"]);
    let measured: serde_json::Value = serde_json::from_str(&json).unwrap();
    let m = &measured[0];
    for key in [
        "file", "stature", "volume", "mass", "chest", "waist", "hips", "inseam",
    ] {
        assert!(m.get(key).is_some(), "{key} missing in {m}");
    }
    assert!((m["stature"].as_f64().unwrap() - 1.95).abs() < 1e-3, "{m}");
    assert!((m["mass"].as_f64().unwrap() - 110.0).abs() < 0.1, "{m}");
    // landmarks found on the mesh itself give the same stature and mass
    let json = ok(&["measure", s(&body), "--json"]);
    let own: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!((own[0]["mass"].as_f64().unwrap() - 110.0).abs() < 0.1);
    let out = pcabody(&["generate", model, "-o", s(&body), "--mass", "400"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(stderr.contains("out of reach"), "{stderr}");
    let out = pcabody(&["measure", s(&dir.path().join("missing.obj"))]);
    assert!(!out.status.success());
}

#[test]
fn fit_writes_meshes_in_the_model_topology_and_reports_json() {
    let dir = tempfile::tempdir().unwrap();
    let model_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let model = bevy_pca_body::io::read_model(model_path.as_ref()).unwrap();
    // a body of the model as a scan of its own: triangles only, moved 10 cm
    let body = model.evaluate_to_vec(&[1.0, -0.5, 0.5]).unwrap();
    let moved: Vec<[f32; 3]> = body.iter().map(|p| [p[0] + 0.1, p[1], p[2]]).collect();
    let triangles = model.topology().triangles();
    let topology = bevy_pca_body::core::MeshTopology {
        face_arities: vec![3; triangles.len()],
        indices: triangles.concat(),
        uvs: Vec::new(),
        uv_indices: Vec::new(),
    };
    // 30 markers at model vertices, on `points`
    let markers_on = |points: &[[f32; 3]]| -> Vec<serde_json::Value> {
        (0..30)
            .map(|k| {
                let v = (k * 443) % points.len();
                serde_json::json!({"name": format!("m{k}"), "vertex": v, "position": points[v]})
            })
            .collect()
    };
    // `scan_000.obj` of `points` in `folder`, with its markers
    let write_scan = |folder: &Path, points: &[[f32; 3]]| {
        let scan = folder.join("scan_000.obj");
        bevy_pca_body::io::write_obj(&scan, points, &topology, "a test scan").unwrap();
        let markers = markers_on(points);
        std::fs::write(
            folder.join("markers_000.json"),
            serde_json::json!({ "markers": markers }).to_string(),
        )
        .unwrap();
        scan
    };
    let scan = write_scan(dir.path(), &moved);
    // `fit` of that scan with the markers in its folder, into `out`
    let fit_into = |out: &Path| {
        pcabody(&[
            "fit",
            model_path,
            s(&scan),
            "--markers",
            s(dir.path()),
            "-o",
            s(out),
        ])
    };
    let out = dir.path().join("fits");
    let json = ok(&[
        "fit",
        model_path,
        s(&scan),
        "--markers",
        s(dir.path()),
        "-o",
        s(&out),
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    let r = &report[0];
    for key in ["file", "mean_surface_distance", "coefficients", "seconds"] {
        assert!(r.get(key).is_some(), "{key} missing in {r}");
    }
    assert!(r["mean_surface_distance"].as_f64().unwrap() < 1e-3, "{r}");
    let fitted = bevy_pca_body::io::read_obj(&out.join("scan_000.obj")).unwrap();
    assert_eq!(fitted.positions.len(), model.vertex_count());
    assert_eq!(fitted.topology.indices, model.topology().indices);
    let err = bevy_pca_body::core::vertex_errors(&fitted.positions, &moved).0;
    assert!(err < 1e-3, "mean vertex error {err} m");
    // the same scan and markers in millimetres: refused as they are, fitted with --scan-units mm
    let mm: Vec<[f32; 3]> = moved.iter().map(|p| p.map(|c| 1000.0 * c)).collect();
    let mm_dir = dir.path().join("mm");
    std::fs::create_dir(&mm_dir).unwrap();
    let mm_scan = write_scan(&mm_dir, &mm);
    let mm_out = dir.path().join("fits_mm");
    let args = [
        "fit",
        model_path,
        s(&mm_scan),
        "--markers",
        s(&mm_dir),
        "-o",
        s(&mm_out),
    ];
    let refused = pcabody(&args);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("other units"));
    let mut with_units = args.to_vec();
    with_units.extend(["--scan-units", "mm"]);
    ok(&with_units);
    let fitted_mm = bevy_pca_body::io::read_obj(&mm_out.join("scan_000.obj")).unwrap();
    let err_mm = bevy_pca_body::core::vertex_errors(&fitted_mm.positions, &mm).0;
    assert!(
        err_mm < 1.0,
        "mean vertex error {err_mm} mm, written in the scan's units"
    );
    // a marker file naming a vertex the model lacks: one error line, no output written
    std::fs::write(
        dir.path().join("markers_000.json"),
        r#"{"markers": [{"name": "x", "vertex": 999999, "position": [0, 0, 0]}]}"#,
    )
    .unwrap();
    let out2 = dir.path().join("fits2");
    let failed = fit_into(&out2);
    assert!(!failed.status.success());
    let stderr = String::from_utf8(failed.stderr).unwrap();
    assert!(stderr.contains("999999"), "{stderr}");
    assert!(!out2.join("scan_000.obj").exists());
    // one misplaced marker among good ones: the fit holds, and the marker is named
    let mut markers = markers_on(&moved);
    let v5 = markers[5]["vertex"].as_u64().unwrap() as usize;
    markers[5]["position"] = serde_json::json!([moved[v5][0] + 0.3, moved[v5][1], moved[v5][2]]);
    std::fs::write(
        dir.path().join("markers_000.json"),
        serde_json::json!({ "markers": markers }).to_string(),
    )
    .unwrap();
    let stray = fit_into(&dir.path().join("fits4"));
    let stderr = String::from_utf8_lossy(&stray.stderr);
    assert!(stray.status.success(), "{stderr}");
    assert!(
        stderr.contains("marker \"m5\"") && stderr.contains("misplaced"),
        "{stderr}"
    );
    assert!(!stderr.contains("marker \"m4\""), "{stderr}");
    // markers whose file says they are another scan's: refused, naming both
    let markers = markers_on(&moved);
    for (named, fits) in [("scan_005.obj", false), ("elsewhere/scan_000.obj", true)] {
        std::fs::write(
            dir.path().join("markers_000.json"),
            serde_json::json!({ "scan": named, "markers": markers }).to_string(),
        )
        .unwrap();
        let out3 = dir.path().join("fits3");
        let run = fit_into(&out3);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.success(), fits, "{named}: {stderr}");
        if !fits {
            assert!(
                stderr.contains("are for the scan scan_005.obj, not"),
                "{stderr}"
            );
            assert!(!out3.join("scan_000.obj").exists());
        }
    }
}

#[test]
fn fit_refuses_to_write_over_its_scan_and_fails_a_fit_that_ends_far_from_it() {
    let dir = tempfile::tempdir().unwrap();
    let model_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let model = bevy_pca_body::io::read_model(model_path.as_ref()).unwrap();
    let body = model.evaluate_to_vec(&[0.5, 0.5]).unwrap();
    let triangles = model.topology().triangles();
    // the body standing on a 2 m × 2 m floor of 3600 points: no body of the model comes near
    // the floor, so the fit ends far from the scan on average
    let mut points = body.clone();
    let mut faces: Vec<[u32; 3]> = triangles.clone();
    let lowest = body.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
    let n = body.len() as u32;
    for i in 0..60u32 {
        for j in 0..60u32 {
            points.push([
                i as f32 / 59.0 * 2.0 - 1.0,
                lowest - 0.01,
                j as f32 / 59.0 * 2.0 - 1.0,
            ]);
            if i > 0 && j > 0 {
                let at = |a: u32, b: u32| n + a * 60 + b;
                faces.push([at(i - 1, j - 1), at(i, j - 1), at(i, j)]);
                faces.push([at(i - 1, j - 1), at(i, j), at(i - 1, j)]);
            }
        }
    }
    let write_scan = |name: &str, points: &[[f32; 3]], faces: &[[u32; 3]]| {
        let topology = bevy_pca_body::core::MeshTopology {
            face_arities: vec![3; faces.len()],
            indices: faces.concat(),
            uvs: Vec::new(),
            uv_indices: Vec::new(),
        };
        let scan = dir.path().join(format!("{name}.obj"));
        bevy_pca_body::io::write_obj(&scan, points, &topology, "a test scan").unwrap();
        let markers: Vec<serde_json::Value> = (0..30)
            .map(|k| {
                let v = (k * 443) % body.len();
                serde_json::json!({"name": format!("m{k}"), "vertex": v, "position": points[v]})
            })
            .collect();
        let marker_name = name.replace("scan", "markers");
        std::fs::write(
            dir.path().join(format!("{marker_name}.json")),
            serde_json::json!({ "markers": markers }).to_string(),
        )
        .unwrap();
        scan
    };
    let floored = write_scan("scan_001", &points, &faces);
    let out = dir.path().join("fits");
    let fit = |scan: &Path, out: &Path| {
        pcabody(&[
            "fit",
            model_path,
            s(scan),
            "--markers",
            s(dir.path()),
            "-o",
            s(out),
        ])
    };
    let failed = fit(&floored, &out);
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert!(!failed.status.success(), "a fit 2 cm off was accepted");
    assert!(
        stderr.contains("scan_001.obj") && stderr.contains("0.02"),
        "the message names the scan and the 2 cm limit: {stderr}"
    );
    assert!(!out.join("scan_001.obj").exists(), "nothing written");
    // the body alone fits; written into the scan's own folder it would replace the scan: refused
    let plain = write_scan("scan_002", &body, &triangles);
    let before = std::fs::read(&plain).unwrap();
    let refused = fit(&plain, dir.path());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "the scan was overwritten");
    assert!(stderr.contains("scan_002.obj"), "{stderr}");
    assert_eq!(
        std::fs::read(&plain).unwrap(),
        before,
        "the scan is untouched"
    );
    assert!(fit(&plain, &out).status.success());
}

#[test]
fn many_bodies_say_their_disk_size_up_front_and_take_it() {
    let dir = tempfile::tempdir().unwrap();
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let out = dir.path().join("bodies");
    let run = pcabody(&[
        "generate",
        model,
        "-o",
        s(&out),
        "--random",
        "--count",
        "12",
    ]);
    assert!(run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    let line = stderr
        .lines()
        .find(|l| l.starts_with("writing 12 bodies to"))
        .unwrap_or_else(|| panic!("no estimate: {stderr}"));
    let said: f64 = line
        .rsplit("about ")
        .next()
        .and_then(|t| t.strip_suffix(" MB"))
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    let taken: u64 = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().metadata().unwrap().len())
        .sum();
    let taken = taken as f64 / 1e6;
    assert!(
        (said - taken).abs() <= 0.05 * taken,
        "said {said} MB, took {taken} MB"
    );
}

#[test]
fn retarget_reports_its_mapping_and_generate_poses_bodies_from_bvh() {
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let model = format!("{root}/assets/bodies/makehuman.pcabody");
    let walk = format!("{root}/assets/motion/cmu_131_01_walk.bvh");
    let sit = format!("{root}/assets/motion/makehuman_sit01.bvh");
    let out = dir.path().join("walk.bvh");
    let json = ok(&["retarget", &model, &walk, "-o", s(&out), "--json"]);
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["preset"], "cmu_3dsmax");
    assert_eq!(report["frames"], 994);
    assert_eq!(report["keys"], 248, "30 keys a second over 8.28 s");
    assert_eq!(report["up"], "+Y");
    let mapped = report["mapped"].as_array().unwrap();
    assert!(
        mapped
            .iter()
            .any(|p| p[0] == "LeftHip" && p[1] == "thigh_l"),
        "{report}"
    );
    // the result, written on our skeleton, reads back as a clip of ours
    let back = ok(&["retarget", &model, s(&out), "--json"]);
    let back: serde_json::Value = serde_json::from_str(&back).unwrap();
    assert_eq!(back["preset"], "game_engine");
    assert_eq!(back["unmapped_bones"].as_array().unwrap().len(), 0);
    // a MakeHuman pose (Z up, decimetres) on a tall body, feet on the ground
    let sitting = dir.path().join("sit.obj");
    ok(&[
        "generate",
        &model,
        "-o",
        s(&sitting),
        "--height",
        "1.95",
        "--pose",
        &sit,
    ]);
    let mesh = bevy_pca_body::io::read_obj(&sitting).unwrap();
    let lowest = mesh
        .positions
        .iter()
        .map(|p| p[1])
        .fold(f32::INFINITY, f32::min);
    let highest = mesh
        .positions
        .iter()
        .map(|p| p[1])
        .fold(f32::NEG_INFINITY, f32::max);
    assert!(
        lowest.abs() < 0.02,
        "the feet on the ground: lowest vertex {lowest} m"
    );
    assert!(highest < 1.5, "seated: the head at {highest} m");
    // a clip needs its phase; a broken file names its line
    let clip = pcabody(&["generate", &model, "-o", s(&sitting), "--pose", &walk]);
    assert!(String::from_utf8_lossy(&clip.stderr).contains("@0.25"));
    let broken = dir.path().join("broken.bvh");
    let text = std::fs::read_to_string(&walk)
        .unwrap()
        .replacen("Zrotation", "Qrotation", 1);
    std::fs::write(&broken, text).unwrap();
    let stderr = refused(&["retarget", &model, s(&broken)]);
    assert!(
        stderr.contains("broken.bvh:5: unknown channel \"Qrotation\""),
        "{stderr}"
    );
    // a GLB of the mean body playing the captured walk (the body grounded per key), read back:
    // its animation retargets onto our rig with nothing left out; as JSON keys too
    let glb = dir.path().join("walk.glb");
    ok(&["retarget", &model, &walk, "-o", s(&glb)]);
    let back = ok(&["retarget", &model, s(&glb), "--json"]);
    let back: serde_json::Value = serde_json::from_str(&back).unwrap();
    assert_eq!(back["preset"], "game_engine");
    assert_eq!(back["unmapped_bones"].as_array().unwrap().len(), 0);
    assert_eq!(back["keys"], 248, "{back}");
    let keys = dir.path().join("walk.json");
    ok(&[
        "retarget",
        &model,
        &format!("{}#cmu_131_01_walk", s(&glb)),
        "-o",
        s(&keys),
    ]);
    let keys: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&keys).unwrap()).unwrap();
    assert_eq!(keys["bones"].as_array().unwrap().len(), 53);
    assert_eq!(keys["keys"].as_array().unwrap().len(), 248);
    let stderr = refused(&["retarget", &model, &format!("{}#dance", s(&glb))]);
    assert!(
        stderr.contains("has no animation \"dance\"; it has: cmu_131_01_walk"),
        "{stderr}"
    );
    // export puts built-in and retargeted clips side by side; two of one name are refused
    let both = dir.path().join("both.glb");
    let json = ok(&[
        "export",
        &model,
        "-o",
        s(&both),
        "--clip",
        &format!("walk,{walk},{sit}"),
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(
        report["animations"],
        serde_json::json!(["walk", "cmu_131_01_walk", "makehuman_sit01"])
    );
    let stderr = refused(&[
        "export",
        &model,
        "-o",
        s(&both),
        "--clip",
        &format!("{walk},{}", s(&glb)),
    ]);
    assert!(stderr.contains("two clips are called"), "{stderr}");
    // a phase of a GLB's animation poses a body, on the ground
    let posed = dir.path().join("walking.obj");
    ok(&[
        "generate",
        &model,
        "-o",
        s(&posed),
        "--height",
        "1.5",
        "--pose",
        &format!("{}#cmu_131_01_walk@0.4", s(&glb)),
    ]);
    let lowest = bevy_pca_body::io::read_obj(&posed)
        .unwrap()
        .positions
        .iter()
        .map(|p| p[1])
        .fold(f32::INFINITY, f32::min);
    assert!(lowest > -0.01 && lowest < 0.05, "lowest vertex {lowest} m");
}

#[test]
fn absurd_generate_arguments_are_one_line_errors_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let out = dir.path().join("out");
    let o = s(&out);
    for (args, says) in [
        (vec!["--random", "--clip", "NaN"], "clip"),
        (vec!["--random", "--clip=-1"], "clip"),
        (
            vec!["--random", "--count", "18446744073709551615"],
            "more than",
        ),
        (vec!["--random", "--count", "1000001"], "more than"),
        (vec!["--coefficients", "1e38"], "beyond"),
        (vec!["--coefficients", "2,inf"], "not a finite"),
        (vec!["--count", "3"], "--random"),
        (vec!["--pose", "walk"], "walk@0.25"),
        (vec!["--height", "1e30"], "no person's (people: 0.3 to 3 m)"),
    ] {
        let mut all = vec!["generate", model, "-o", o];
        all.extend(&args);
        let result = pcabody(&all);
        let stderr = String::from_utf8(result.stderr).unwrap();
        assert!(!result.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    // many bodies stream: the estimate comes first, then every file
    ok(&["generate", model, "-o", o, "--random", "--count", "12"]);
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 12);
}

#[test]
fn colliding_or_input_overwriting_outputs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for folder in [&a, &b] {
        std::fs::create_dir(folder).unwrap();
        ok(&["generate", model, "-o", s(&folder.join("body.obj"))]);
    }
    let before = std::fs::read(a.join("body.obj")).unwrap();
    let out = dir.path().join("out");
    let both = pcabody(&[
        "project",
        model,
        s(&a.join("body.obj")),
        s(&b.join("body.obj")),
        "-o",
        s(&out),
    ]);
    assert!(!both.status.success());
    assert!(String::from_utf8_lossy(&both.stderr).contains("would both be written"));
    assert!(!out.exists());
    let own = pcabody(&["project", model, s(&a.join("body.obj")), "-o", s(&a)]);
    assert!(!own.status.success());
    assert!(String::from_utf8_lossy(&own.stderr).contains("would overwrite the input"));
    assert_eq!(std::fs::read(a.join("body.obj")).unwrap(), before);
    // every command that writes refuses to write over its own input, before any work
    let copy = dir.path().join("m.pcabody");
    std::fs::copy(model, &copy).unwrap();
    let model_bytes = std::fs::read(&copy).unwrap();
    let linked = dir.path().join("link.glb");
    std::os::unix::fs::symlink(&copy, &linked).unwrap();
    let step = a.join("step_003.obj");
    std::fs::copy(a.join("body.obj"), &step).unwrap();
    let code = ok(&["code", s(&copy), "--coefficients", "1"]);
    let a_body = s(&a.join("body.obj")).to_string();
    for args in [
        vec!["export", s(&copy), "-o", s(&copy)],
        vec!["export", s(&copy), "-o", s(&linked)],
        vec!["generate", s(&copy), "-o", s(&copy)],
        vec!["code", s(&copy), "--decode", code.trim(), "-o", s(&copy)],
        vec!["build", &a_body, s(&step), "-o", s(&step)],
        vec!["interpolate", s(&copy), &a_body, s(&step), "-o", s(&a)],
    ] {
        let out = pcabody(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(
            stderr.contains("would overwrite the input"),
            "{args:?}: {stderr}"
        );
    }
    assert_eq!(std::fs::read(&copy).unwrap(), model_bytes);
    assert_eq!(std::fs::read(&step).unwrap(), before);
    assert_eq!(std::fs::read(a.join("body.obj")).unwrap(), before);
}

#[test]
fn build_checks_its_density_and_output_before_working() {
    let dir = tempfile::tempdir().unwrap();
    let meshes = dir.path().join("meshes");
    std::fs::create_dir(&meshes).unwrap();
    common::write_bodies(&meshes, &common::bodies(6, 3));
    let model = dir.path().join("m.pcabody");
    for (args, says) in [
        (vec!["--density", "NaN"], "--density"),
        (vec!["--density=-3"], "--density"),
    ] {
        let mut all = vec!["build", s(&meshes), "-o", s(&model)];
        all.extend(&args);
        let out = pcabody(&all);
        assert!(!out.status.success(), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(says));
    }
    let nowhere = dir.path().join("missing/m.pcabody");
    let out = pcabody(&["build", s(&meshes), "-o", s(&nowhere)]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not exist"));
    assert!(!model.exists());
}

#[cfg(unix)]
#[test]
fn an_interrupted_generate_leaves_no_temporary_files() {
    let dir = tempfile::tempdir().unwrap();
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let out = dir.path().join("many");
    for signal in ["INT", "TERM"] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_pcabody"))
            .args([
                "generate",
                model,
                "-o",
                s(&out),
                "--random",
                "--count",
                "5000",
            ])
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // wait until it is writing, then interrupt it
        let start = std::time::Instant::now();
        while std::fs::read_dir(&out).map_or(0, |d| d.count()) < 3 {
            assert!(start.elapsed().as_secs() < 60, "no files written");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let killed = Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
        let status = child.wait().unwrap();
        assert!(!status.success(), "{signal}: {status:?}");
        let temporaries: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".pcabody-tmp"))
            .collect();
        assert!(temporaries.is_empty(), "{signal}: {temporaries:?}");
    }
}

/// A three-bone rig over the synthetic bodies: joints at single vertices, every vertex skinned to
/// bone 1 or 2 by its height.
fn synthetic_rig(bodies: &[Vec<[f32; 3]>]) -> serde_json::Value {
    let n = bodies[0].len();
    let top = (0..n)
        .max_by(|&a, &b| bodies[0][a][1].total_cmp(&bodies[0][b][1]))
        .unwrap();
    let bottom = (0..n)
        .min_by(|&a, &b| bodies[0][a][1].total_cmp(&bodies[0][b][1]))
        .unwrap();
    let middle = (0..n)
        .min_by(|&a, &b| {
            let mid = 0.5 * (bodies[0][top][1] + bodies[0][bottom][1]);
            (bodies[0][a][1] - mid)
                .abs()
                .total_cmp(&(bodies[0][b][1] - mid).abs())
        })
        .unwrap();
    let joint = |v: usize| serde_json::json!({"vertices": [v], "weights": [1.0]});
    let mid_y = bodies[0][middle][1];
    serde_json::json!({
        "format": "makehuman-body-rig/1",
        "bones": [
            {"name": "Root", "parent": -1, "head": 0, "tail": 1, "roll_blender": 0.0},
            {"name": "pelvis", "parent": 0, "head": 1, "tail": 2, "roll_blender": 0.0},
            {"name": "spine_01", "parent": 1, "head": 1, "tail": 2, "roll_blender": 0.3},
        ],
        "joints": [joint(bottom), joint(middle), joint(top)],
        "skin": {
            "bones": (0..n).map(|v| if bodies[0][v][1] < mid_y { vec![1] } else { vec![2, 1] }).collect::<Vec<_>>(),
            "weights": (0..n).map(|v| if bodies[0][v][1] < mid_y { vec![1.0] } else { vec![0.7, 0.3] }).collect::<Vec<_>>(),
        },
    })
}

#[test]
fn build_with_a_rig_then_joints_and_posed_generate() {
    let dir = tempfile::tempdir().unwrap();
    let meshes = dir.path().join("meshes");
    std::fs::create_dir(&meshes).unwrap();
    let bodies = common::bodies(12, 5);
    let paths = common::write_bodies(&meshes, &bodies);
    let rig = dir.path().join("rig.json");
    std::fs::write(&rig, synthetic_rig(&bodies).to_string()).unwrap();
    let model = dir.path().join("rigged.pcabody");
    ok(&[
        "build",
        s(&meshes),
        "-o",
        s(&model),
        "--components",
        "4",
        "--rig",
        s(&rig),
    ]);
    let info: serde_json::Value =
        serde_json::from_str(&ok(&["info", s(&model), "--json"])).unwrap();
    assert_eq!(
        info["rig"]["bones"],
        serde_json::json!(["Root", "pelvis", "spine_01"])
    );
    assert_eq!(info["rig"]["joint_source"], "vertex rules");

    // joints of a training mesh: its projection's skeleton, heads at the rule vertices
    let report: serde_json::Value =
        serde_json::from_str(&ok(&["joints", s(&model), s(&paths[3]), "--json"])).unwrap();
    let bones = report[0]["bones"].as_array().unwrap();
    assert_eq!(bones[1]["name"], "pelvis");
    assert_eq!(bones[1]["parent"], "Root");
    let text = ok(&["joints", s(&model), "--coefficients", "1,-0.5"]);
    assert!(text.contains("spine_01") && text.contains("head"));

    // posed output: the rest pose is the body lifted onto y = 0
    let plain = dir.path().join("plain.obj");
    let rest = dir.path().join("rest.obj");
    ok(&[
        "generate",
        s(&model),
        "-o",
        s(&plain),
        "--coefficients",
        "1,0.5",
    ]);
    ok(&[
        "generate",
        s(&model),
        "-o",
        s(&rest),
        "--coefficients",
        "1,0.5",
        "--pose",
        "rest",
    ]);
    let plain = bevy_pca_body::io::read_obj(&plain).unwrap().positions;
    let rest = bevy_pca_body::io::read_obj(&rest).unwrap().positions;
    let lowest = plain.iter().map(|v| v[1]).fold(f32::INFINITY, f32::min);
    for (p, r) in plain.iter().zip(&rest) {
        assert!((p[1] - lowest - r[1]).abs() < 1e-4 && (p[0] - r[0]).abs() < 1e-4);
    }

    // errors: a bad pose, a rigless model, a broken rig file, missing exact joints
    let out = dir.path().join("x.obj");
    for (args, needle) in [
        (
            vec!["generate", s(&model), "-o", s(&out), "--pose", "dance"],
            "unknown pose",
        ),
        (
            vec!["generate", s(&model), "-o", s(&out), "--pose", "walk@1.5"],
            "phase",
        ),
    ] {
        let result = pcabody(&args);
        assert!(!result.status.success());
        assert!(
            String::from_utf8_lossy(&result.stderr).contains(needle),
            "{args:?}"
        );
    }
    let rigless = dir.path().join("rigless.pcabody");
    ok(&["build", s(&meshes), "-o", s(&rigless), "--components", "4"]);
    let result = pcabody(&["joints", s(&rigless), "--coefficients", "1"]);
    assert!(String::from_utf8_lossy(&result.stderr).contains("no rig"));
    std::fs::write(&rig, "{\"bones\": 3}").unwrap();
    let broken = pcabody(&["build", s(&meshes), "-o", s(&out), "--rig", s(&rig)]);
    assert!(!broken.status.success());
    assert!(String::from_utf8_lossy(&broken.stderr).contains("rig.json"));
    std::fs::write(&rig, synthetic_rig(&bodies).to_string()).unwrap();
    let joints = dir.path().join("joints.json");
    std::fs::write(
        &joints,
        serde_json::json!({"bones": ["Root", "pelvis", "spine_01"], "bodies": {}}).to_string(),
    )
    .unwrap();
    let missing = pcabody(&[
        "build",
        s(&meshes),
        "-o",
        s(&out),
        "--rig",
        s(&rig),
        "--joints",
        s(&joints),
    ]);
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no joints for"));
    // a value past f32's range: the joints file and the body are named, not the rig
    let names: Vec<String> = paths
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    let mut entries = serde_json::Map::new();
    for (i, name) in names.iter().enumerate() {
        let head = if i == 3 { 1e39 } else { 0.0 };
        entries.insert(
            name.clone(),
            serde_json::json!({"heads": [[0, head, 0], [0, 1, 0], [0, 2, 0]], "tails": [[0, 1, 0], [0, 2, 0], [0, 3, 0]]}),
        );
    }
    std::fs::write(
        &joints,
        serde_json::json!({"bones": ["Root", "pelvis", "spine_01"], "bodies": entries}).to_string(),
    )
    .unwrap();
    let infinite = pcabody(&[
        "build",
        s(&meshes),
        "-o",
        s(&out),
        "--rig",
        s(&rig),
        "--joints",
        s(&joints),
    ]);
    let stderr = String::from_utf8_lossy(&infinite.stderr);
    assert!(!infinite.status.success());
    assert!(
        stderr.contains("joints.json")
            && stderr.contains(&format!(
                "{}: the head of bone Root is not a finite",
                names[3]
            )),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing written on failure");
}

#[test]
fn the_shipped_model_reports_its_skeleton() {
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let report: serde_json::Value =
        serde_json::from_str(&ok(&["joints", model, "--coefficients", "0", "--json"])).unwrap();
    let bones = report[0]["bones"].as_array().unwrap();
    assert_eq!(bones.len(), 53);
    let head = bones.iter().find(|b| b["name"] == "head").unwrap();
    let y = head["head"][1].as_f64().unwrap();
    assert!(
        (1.3..1.8).contains(&y),
        "the head joint of the mean body at {y} m"
    );
    let dir = tempfile::tempdir().unwrap();
    let posed = dir.path().join("walk.obj");
    ok(&[
        "generate",
        model,
        "-o",
        s(&posed),
        "--height",
        "1.8",
        "--pose",
        "walk@0.25",
    ]);
    assert!(bevy_pca_body::io::read_obj(&posed).is_ok());
}

#[test]
fn export_writes_a_glb_or_a_one_line_error_and_nothing() {
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("body.glb");
    let report: serde_json::Value = serde_json::from_str(&ok(&[
        "export",
        model,
        "-o",
        s(&glb),
        "--height",
        "1.7",
        "--shape-keys",
        "4",
        "--clip",
        "walk",
        "--json",
    ]))
    .unwrap();
    assert_eq!(report["targets"], 4);
    assert_eq!(report["joints"], 53);
    assert_eq!(report["animations"], serde_json::json!(["walk"]));
    let bytes = std::fs::read(&glb).unwrap();
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(report["bytes"], bytes.len());
    let bad = dir.path().join("bad.glb");
    for (args, needle) in [
        (
            vec!["--shape-keys", "50"],
            "50 shape keys asked for, the model has 20 components",
        ),
        (vec!["--clip", "dance"], "unknown motion"),
        (vec!["--no-skin", "--clip", "walk"], "need the skin"),
    ] {
        let mut all = vec!["export", model, "-o", s(&bad)];
        all.extend(args.iter().copied());
        let out = pcabody(&all);
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    assert!(!bad.exists(), "nothing written on failure");

    // dressed: one more mesh per item, its texture embedded where the file is there
    let items = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/items");
    let suit = format!("{items}/clothes/male_worksuit01/male_worksuit01.mhclo");
    let eyes = format!("{items}/eyes/low-poly/low-poly.mhclo");
    let dressed = dir.path().join("dressed.glb");
    let wear = format!("{suit},{eyes}");
    let report: serde_json::Value = serde_json::from_str(&ok(&[
        "export",
        model,
        "-o",
        s(&dressed),
        "--wear",
        &wear,
        "--json",
    ]))
    .unwrap();
    assert_eq!(
        report["items"],
        serde_json::json!(["male_worksuit01", "Low-Poly"])
    );
    let bytes = std::fs::read(&dressed).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert!(
        text.contains("\"image/png\""),
        "the eyes' texture is embedded"
    );
    let out = pcabody(&["export", model, "-o", s(&bad), "--wear", "no/such.mhclo"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such.mhclo"));
    assert!(!bad.exists(), "nothing written on failure");
}

#[test]
fn code_encodes_bodies_and_decodes_codes_to_meshes() {
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let code = ok(&["code", model, "--coefficients", "1.5,-1,0.5"])
        .trim()
        .to_string();
    assert!(!code.is_empty() && code.len() <= 40, "{code}");
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("decoded.obj");
    let printed = ok(&["code", model, "--decode", &code, "-o", s(&obj)]);
    let values: Vec<f32> = printed
        .trim()
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect();
    assert!(
        (values[0] - 1.5).abs() < 0.01 && (values[1] + 1.0).abs() < 0.01,
        "{values:?}"
    );
    assert_eq!(
        bevy_pca_body::io::read_obj(&obj).unwrap().positions.len(),
        13380
    );
    let json: serde_json::Value =
        serde_json::from_str(&ok(&["code", model, "--height", "1.8", "--json"])).unwrap();
    assert!(json["code"].as_str().unwrap().len() <= 40);
    let mut damaged: Vec<char> = code.chars().collect();
    damaged[5] = if damaged[5] == 'A' { 'B' } else { 'A' };
    let damaged: String = damaged.into_iter().collect();
    let out = pcabody(&["code", model, "--decode", &damaged]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("damaged"));
}

#[test]
fn generate_wears_items_and_bind_makes_a_binding_for_any_mesh() {
    use bevy_pca_body::io::{read_model, read_obj, read_proxy};
    use bevy_pca_body::proxy::outfit_mask;
    let dir = tempfile::tempdir().unwrap();
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let model = assets.join("bodies/makehuman.pcabody");
    let suit = assets.join("items/clothes/male_worksuit01/male_worksuit01.mhclo");
    let hair = assets.join("items/hair/short02/short02.mhclo");
    let body = dir.path().join("body.obj");
    let wear = format!("{},{}", s(&suit), s(&hair));
    let report: serde_json::Value = serde_json::from_str(&ok(&[
        "generate",
        s(&model),
        "-o",
        s(&body),
        "--coefficients",
        "1,-0.5",
        "--pose",
        "walk@0.3",
        "--wear",
        &wear,
        "--json",
    ]))
    .unwrap();
    let items = report[0].as_array().unwrap();
    assert_eq!(items.len(), 2);
    assert_eq!(items[0]["item"], "male_worksuit01");
    assert_eq!(items[0]["vertices"], 3763);
    let share = items[0]["inside_drawn_share"].as_f64().unwrap();
    assert!((0.0..0.05).contains(&share), "{share}");
    // the body without the faces the items hide, each item beside it in its own vertex order
    let m = read_model(&model).unwrap();
    let (suit_item, hair_item) = (read_proxy(&suit).unwrap(), read_proxy(&hair).unwrap());
    let mask = outfit_mask(
        m.topology(),
        m.base_vertex_count(),
        &[&suit_item, &hair_item],
    );
    let text = std::fs::read_to_string(&body).unwrap();
    let v_lines = text.lines().filter(|l| l.starts_with("v ")).count();
    assert_eq!(v_lines, m.vertex_count(), "every vertex is written");
    let written = read_obj(&body).unwrap();
    assert_eq!(
        written.topology.face_count(),
        m.topology().face_count() - mask.hidden_body_faces()
    );
    assert_eq!(items[0]["hidden_body_faces"], mask.hidden_body_faces());
    let worn = read_obj(&dir.path().join("body.male_worksuit01.obj")).unwrap();
    assert_eq!(worn.positions.len(), 3763);
    assert_eq!(&worn.topology.uvs, &suit_item.topology().uvs);
    assert!(dir.path().join("body.short02.obj").exists());

    // any mesh modelled on the mean body: bound, then worn like MakeHuman's
    let mean = m.evaluate_base(&[]).unwrap();
    let garment = dir.path().join("garment.obj");
    bevy_pca_body::io::write_obj(
        &garment,
        &suit_item.evaluate_to_vec(&mean).unwrap(),
        suit_item.topology(),
        "a garment",
    )
    .unwrap();
    let binding = dir.path().join("garment.mhclo");
    ok(&[
        "bind",
        s(&model),
        s(&garment),
        "-o",
        s(&binding),
        "--z-depth",
        "40",
    ]);
    let bound = read_proxy(&binding).unwrap();
    assert_eq!(bound.name(), "garment");
    assert_eq!(bound.z_depth(), 40);
    assert_eq!(bound.vertex_count(), 3763);
    ok(&[
        "generate",
        s(&model),
        "-o",
        s(&dir.path().join("mean.obj")),
        "--wear",
        s(&binding),
    ]);
    let on_mean = read_obj(&dir.path().join("mean.garment.obj")).unwrap();
    let input = read_obj(&garment).unwrap();
    let worst = on_mean
        .positions
        .iter()
        .zip(&input.positions)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>().sqrt())
        .fold(0.0, f32::max);
    assert!(worst < 2e-5, "{worst} m from the input on the mean body");
    // an item that is not there, or an output over an input, is one line and nothing written
    let out = pcabody(&[
        "generate",
        s(&model),
        "-o",
        s(&dir.path().join("x.obj")),
        "--wear",
        "nope.mhclo",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.mhclo"));
    assert!(!dir.path().join("x.obj").exists());
    let out = pcabody(&["bind", s(&model), s(&garment), "-o", s(&garment)]);
    assert!(!out.status.success());
}

/// Hardening round 2, cases 13–16, 20 and 21: an output named for another format, options that
/// would be ignored, a clip given twice, a folder given as a file, a broken rig found only after
/// the build: each one error line naming what is wrong, before any work, and nothing written.
#[test]
fn misnamed_outputs_ignored_options_and_late_checks_are_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let code = ok(&["code", model, "--coefficients", "1,-1"])
        .trim()
        .to_string();
    let at = |name: &str| dir.path().join(name).to_string_lossy().into_owned();
    let (gltf, obj, glb, folder) = (at("a.gltf"), at("a.obj"), at("a.glb"), at("new/"));
    let broken_rig = at("rig.json");
    std::fs::write(&broken_rig, "{\"bones\": [").unwrap();
    let bodies = at("bodies");
    ok(&["generate", model, "-o", &bodies, "--random", "--count", "3"]);
    // a mesh that does not match the others: reading the set fails, after the rig's check
    let stray = at("stray.obj");
    let m_out = at("m.pcabody");
    std::fs::write(&stray, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["export", model, "-o", &gltf], "writes .glb files"),
        (vec!["export", model, "-o", &obj], "writes .glb files"),
        (
            vec!["code", model, "--decode", &code, "-o", &gltf],
            ".obj or .glb",
        ),
        (vec!["export", model, "-o", &folder], "names a folder"),
        (
            vec!["export", model, "-o", &glb, "--clip", "walk,idle,walk"],
            "--clip walk is given twice",
        ),
        (
            vec!["code", model, "--decode", &code, "--height", "2.3"],
            "--height",
        ),
        (
            vec!["code", model, "--decode", &code, "--mass", "80"],
            "--mass",
        ),
        (vec!["code", model, "--random", "-o", &obj], "--decode"),
        (
            vec!["build", &bodies, "-o", &m_out, "--limit", "0"],
            "--limit 0",
        ),
        // a file that is not a model: the error names it
        (vec!["info", &stray], "stray.obj: not a .pcabody file"),
        (
            vec!["export", &stray, "-o", &glb],
            "stray.obj: not a .pcabody file",
        ),
        // the rig is read before the meshes: its error comes first
        (
            vec!["build", &bodies, &stray, "-o", &m_out, "--rig", &broken_rig],
            "rig.json",
        ),
    ];
    for (args, says) in cases {
        let result = pcabody(&args);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        if !stderr.contains("Usage:") {
            // (clap's usage errors aside, the tool's own are one line)
            assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        }
    }
    for name in ["a.gltf", "a.obj", "a.glb", "new", "m.pcabody"] {
        assert!(!dir.path().join(name).exists(), "{name} written");
    }
    // case 8: meshes that are not bodies of the model (turned by 90°, vertices shuffled) get no
    // skeleton and no morph
    let shipped = bevy_pca_body::io::read_model(model.as_ref()).unwrap();
    let body = shipped.evaluate_to_vec(&[0.5, -0.5]).unwrap();
    let turned: Vec<[f32; 3]> = body.iter().map(|p| [p[0], -p[2], p[1]]).collect();
    let mut shuffled = body.clone();
    shuffled.reverse();
    let upright = at("upright.obj");
    for (name, positions) in [
        ("turned.obj", &turned),
        ("shuffled.obj", &shuffled),
        ("upright.obj", &body),
    ] {
        bevy_pca_body::io::write_obj(&dir.path().join(name), positions, shipped.topology(), "")
            .unwrap();
    }
    ok(&["joints", model, &upright]);
    for name in ["turned.obj", "shuffled.obj"] {
        let mesh = at(name);
        let morphs = at("morphs");
        for args in [
            vec!["joints", model, &mesh],
            vec![
                "interpolate",
                model,
                &upright,
                &mesh,
                "--steps",
                "3",
                "-o",
                &morphs,
            ],
        ] {
            let stderr = refused(&args);
            assert!(
                stderr.contains(&format!("{name}: not a body of this model")),
                "{stderr}"
            );
        }
        assert!(!dir.path().join("morphs").exists());
    }
    // case 9: measure refuses what no person measures: an open mesh, faces wound inside out, a
    // body in millimetres (with and without the model's landmarks)
    let topology = shipped.topology();
    let mut flipped = topology.clone();
    for (first, arity) in topology.faces() {
        flipped.indices[first..first + arity].reverse();
        if flipped.has_uvs() {
            flipped.uv_indices[first..first + arity].reverse();
        }
    }
    let keep: Vec<bool> = (0..topology.face_arities.len())
        .map(|f| f % 50 != 0)
        .collect();
    let open = topology.retain_faces(&keep);
    let millimetres: Vec<[f32; 3]> = body.iter().map(|p| p.map(|c| 1000.0 * c)).collect();
    let write =
        |name: &str, positions: &[[f32; 3]], topology: &bevy_pca_body::core::MeshTopology| {
            bevy_pca_body::io::write_obj(&dir.path().join(name), positions, topology, "").unwrap();
            at(name)
        };
    let flipped = write("flipped.obj", &body, &flipped);
    let open = write("open.obj", &body, &open);
    let mm = write("mm.obj", &millimetres, topology);
    ok(&["measure", &upright]);
    ok(&["measure", &upright, "--model", model]);
    for (mesh, says) in [
        (&flipped, "inside out"),
        (&open, "not closed"),
        (&mm, "millimetres"),
    ] {
        for with_model in [false, true] {
            let mut args = vec!["measure", mesh.as_str()];
            if with_model {
                args.extend(["--model", model]);
                if says == "inside out" {
                    // the model's faces are measured, not the file's: the right mass
                    let json = ok(&[&args[..], &["--json"]].concat());
                    assert!(
                        json.contains("\"mass\"") && !json.contains("\"mass\": -"),
                        "{json}"
                    );
                    continue;
                }
            }
            let result = pcabody(&args);
            let stderr = String::from_utf8_lossy(&result.stderr);
            assert!(!result.status.success(), "{args:?}");
            assert!(
                stderr.contains(says) && stderr.contains(mesh.as_str()),
                "{args:?}: {stderr}"
            );
        }
    }
    // case 18: a mesh in other units or of another vertex count is refused naming the file and
    // what is wrong with it (before: "coefficient 0 is 18979.72", "8 vertices given")
    let morphs = at("morphs");
    for (mesh, says) in [
        (&mm, "the mesh is 1022.8× the size of this model's bodies"),
        (&stray, "3 vertices, but the model's bodies have 13380"),
    ] {
        for args in [
            vec!["project", model, mesh.as_str()],
            vec!["joints", model, mesh.as_str()],
            vec![
                "interpolate",
                model,
                &upright,
                mesh.as_str(),
                "--steps",
                "3",
                "-o",
                &morphs,
            ],
        ] {
            let stderr = refused(&args);
            assert!(
                stderr.contains(&format!("{mesh}: {says}")),
                "{args:?}: {stderr}"
            );
        }
    }
    // a code decodes as given: an error names the code's own problem (here: none)
    let decoded = ok(&["code", model, "--decode", &code]);
    assert!(decoded.starts_with("1"), "{decoded}");
}

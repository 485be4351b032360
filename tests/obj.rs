//! Reading and writing OBJ files and registered sets: order, round trips and every bad input.

mod common;

use std::fs;
use std::path::PathBuf;

use bevy_pca_body::io::collect_obj_paths;
use bevy_pca_body::io::{ObjError, read_obj, read_registered_set};

fn no_progress(_: usize, _: usize) {}

#[test]
fn round_trip_keeps_positions_faces_and_uv_seams() {
    let dir = tempfile::tempdir().unwrap();
    let bodies = common::bodies(1, 4);
    let path = &common::write_bodies(dir.path(), &bodies)[0];
    let mesh = read_obj(path).unwrap();
    let topology = common::topology();
    assert_eq!(
        mesh.topology.face_arities, topology.face_arities,
        "triangles and quads kept as they were"
    );
    assert_eq!(mesh.topology.indices, topology.indices);
    assert_eq!(mesh.positions.len(), bodies[0].len());
    for (a, b) in mesh.positions.iter().zip(&bodies[0]) {
        for i in 0..3 {
            assert!((a[i] - b[i]).abs() <= 1e-6, "6 decimals written");
        }
    }
    // UVs keep their own index: more UVs than vertices, and each corner's UV is the same.
    assert!(mesh.topology.uvs.len() > mesh.positions.len());
    for (corner, &t) in mesh.topology.uv_indices.iter().enumerate() {
        let (read, written) = (
            mesh.topology.uvs[t as usize],
            topology.uvs[topology.uv_indices[corner] as usize],
        );
        assert!((read[0] - written[0]).abs() <= 1e-6 && (read[1] - written[1]).abs() <= 1e-6);
    }
}

#[test]
fn vertices_keep_the_file_order_even_when_faces_use_them_out_of_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scrambled.obj");
    // The first face uses vertex 4 first; tobj alone would number it 0.
    fs::write(&path, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\nf 5 1 2\nf 5 2 3\nf 5 3 4\nf 5 4 1\nf 1 4 3 2\n").unwrap();
    let mesh = read_obj(&path).unwrap();
    assert_eq!(
        mesh.positions,
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.5, 0.5, 1.0]
        ]
    );
    assert_eq!(&mesh.topology.indices[..3], &[4, 0, 1]);
    assert_eq!(mesh.topology.face_arities, vec![3, 3, 3, 3, 4]);
}

#[test]
fn a_folder_is_read_sorted_and_limited() {
    let dir = tempfile::tempdir().unwrap();
    let bodies = common::bodies(5, 2);
    common::write_bodies(dir.path(), &bodies);
    fs::write(dir.path().join("notes.txt"), "not a mesh").unwrap();
    let set = read_registered_set(&[dir.path().to_path_buf()], Some(3), &no_progress).unwrap();
    let names: Vec<String> = set
        .paths
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["body_000.obj", "body_001.obj", "body_002.obj"]);
    assert_eq!(set.bodies.len(), 3);
    assert!((set.bodies[2][7][0] - bodies[2][7][0]).abs() < 1e-6);
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    fs::write(&path, text).unwrap();
    path
}

#[test]
fn mismatched_sets_name_the_file_and_what_differs() {
    let dir = tempfile::tempdir().unwrap();
    let a = write(
        dir.path(),
        "a.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n",
    );
    let fewer = write(
        dir.path(),
        "b.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n",
    );
    let faces = write(
        dir.path(),
        "c.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\nf 2 3 4\n",
    );
    let swapped = write(
        dir.path(),
        "d.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 4 3\nf 1 4 2\nf 2 4 3\n",
    );
    match read_registered_set(&[a.clone(), fewer.clone()], None, &no_progress) {
        Err(ObjError::VertexCountMismatch {
            path,
            expected: 4,
            found: 3,
            ..
        }) => assert_eq!(path, fewer),
        other => panic!("{other:?}"),
    }
    match read_registered_set(&[a.clone(), faces.clone()], None, &no_progress) {
        Err(ObjError::FaceCountMismatch {
            path,
            expected: 4,
            found: 5,
            ..
        }) => assert_eq!(path, faces),
        other => panic!("{other:?}"),
    }
    match read_registered_set(&[a.clone(), swapped.clone()], None, &no_progress) {
        Err(e @ ObjError::FaceMismatch { face: 1, .. }) => {
            let message = e.to_string();
            assert!(
                message.contains("d.obj") && message.contains("face 1"),
                "{message}"
            );
            assert!(
                message.contains("[1, 4, 3]") && message.contains("[1, 3, 4]"),
                "{message}"
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_files_get_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let nan = write(
        dir.path(),
        "nan.obj",
        "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    assert!(matches!(
        read_obj(&nan),
        Err(ObjError::NonFinite { vertex: 1, .. })
    ));
    let inf = write(
        dir.path(),
        "inf.obj",
        "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n",
    );
    assert!(matches!(
        read_obj(&inf),
        Err(ObjError::NonFinite { vertex: 2, .. })
    ));
    let empty = write(dir.path(), "empty.obj", "");
    assert!(matches!(read_obj(&empty), Err(ObjError::NoGeometry { .. })));
    let points = write(dir.path(), "points.obj", "v 0 0 0\nv 1 0 0\n");
    assert!(matches!(
        read_obj(&points),
        Err(ObjError::NoGeometry { .. })
    ));
    let out_of_range = write(dir.path(), "range.obj", "v 0 0 0\nv 1 0 0\nf 1 2 9\n");
    assert!(matches!(
        read_obj(&out_of_range),
        Err(ObjError::Parse { .. })
    ));
    let garbage = write(dir.path(), "garbage.obj", "v 0 zero 0\nf 1 2 3\n");
    assert!(matches!(read_obj(&garbage), Err(ObjError::Parse { .. })));
    let binary = dir.path().join("binary.obj");
    fs::write(&binary, [0xff, 0xfe, 0x00, 0x76, 0x20]).unwrap();
    assert!(read_obj(&binary).is_err());
    let groups = write(
        dir.path(),
        "groups.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\no a\nf 1 2 3\no b\nf 1 3 2\n",
    );
    assert!(matches!(
        read_obj(&groups),
        Err(ObjError::MultipleObjects { count: 2, .. })
    ));
    let missing = dir.path().join("missing.obj");
    match read_obj(&missing) {
        Err(e @ ObjError::Io { .. }) => assert!(e.to_string().contains("missing.obj")),
        other => panic!("{other:?}"),
    }
    let empty_dir = tempfile::tempdir().unwrap();
    assert!(matches!(
        collect_obj_paths(&[empty_dir.path().to_path_buf()], None),
        Err(ObjError::NoInputs(_))
    ));
    assert!(matches!(
        read_registered_set(&[], None, &no_progress),
        Err(ObjError::NoInputs(_))
    ));
}

#[test]
fn a_stray_non_utf8_byte_does_not_reject_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bodies = common::bodies(1, 5);
    let path = &common::write_bodies(dir.path(), &bodies)[0];
    let clean = read_obj(path).unwrap();
    // a Latin-1 comment, as editors write them
    let mut bytes = b"# caf\xe9 body, \xa9 2026\n".to_vec();
    bytes.extend(fs::read(path).unwrap());
    fs::write(path, bytes).unwrap();
    assert_eq!(read_obj(path).unwrap(), clean);
}

#[cfg(unix)]
#[test]
fn a_symlinked_duplicate_is_read_once() {
    let dir = tempfile::tempdir().unwrap();
    let paths = common::write_bodies(dir.path(), &common::bodies(3, 8));
    std::os::unix::fs::symlink(&paths[0], dir.path().join("zz_copy.obj")).unwrap();
    let listed = collect_obj_paths(&[dir.path().to_path_buf()], None).unwrap();
    assert_eq!(listed, paths);
    let twice = collect_obj_paths(&[dir.path().to_path_buf(), dir.path().to_path_buf()], None);
    assert_eq!(twice.unwrap(), paths);
}

#[test]
fn a_registered_set_reads_as_every_file_does_alone_fast_path_or_not() {
    let dir = tempfile::tempdir().unwrap();
    let mut paths = common::write_bodies(dir.path(), &common::bodies(6, 21));
    // one file with CRLF line ends and a comment of its own (still the fast path), one whose
    // vertex lines come after its faces' texture coordinates are listed elsewhere (the full
    // reader): both read as they do alone
    let crlf = std::fs::read_to_string(&paths[2])
        .unwrap()
        .replace('\n', "\r\n")
        .replacen(
            "\r\n",
            "\r\n# a comment the first file does not have\r\n",
            1,
        );
    std::fs::write(&paths[2], crlf).unwrap();
    let moved = std::fs::read_to_string(&paths[3]).unwrap();
    let (vertices, rest): (Vec<&str>, Vec<&str>) = moved.lines().partition(|l| l.starts_with("v "));
    let mut reordered: Vec<&str> = rest.clone();
    reordered.retain(|l| !l.starts_with("f "));
    reordered.extend(vertices);
    reordered.extend(rest.iter().filter(|l| l.starts_with("f ")));
    std::fs::write(&paths[3], reordered.join("\n") + "\n").unwrap();
    paths.sort();
    let set = read_registered_set(&paths, None, &no_progress).unwrap();
    assert_eq!(set.bodies.len(), 6);
    for (path, body) in paths.iter().zip(&set.bodies) {
        let alone = read_obj(path).unwrap();
        assert_eq!(&alone.positions, body, "{}", path.display());
        assert_eq!(alone.topology, set.topology);
    }
}

//! The `.pcabody` file: round trips, the version rule, and a typed error for every kind of damage.

mod common;

use bevy_pca_body::io::{FORMAT_VERSION, MAGIC, from_bytes, to_bytes};
use bevy_pca_body::io::{FormatError, read_model, write_model};
use bevy_pca_body::model::{
    BodyModel, BodyModelError, BuildOptions, ComponentSelection, UpsamplingMap, build_model,
};

fn model(samples: Option<usize>) -> BodyModel {
    let options = BuildOptions::default()
        .components(ComponentSelection::Count(5))
        .samples(samples);
    build_model(&common::set(12, 2), &options, &mut |_| {}).unwrap()
}

/// Splits a container into its chunks (tag, payload), checking the documented layout.
fn chunks(bytes: &[u8]) -> Vec<([u8; 4], Vec<u8>)> {
    assert_eq!(&bytes[..8], &MAGIC);
    let count = u32::from_le_bytes(bytes[12..16].try_into().unwrap());
    let mut at = 16;
    let mut out = Vec::new();
    for _ in 0..count {
        let tag: [u8; 4] = bytes[at..at + 4].try_into().unwrap();
        let len = u64::from_le_bytes(bytes[at + 4..at + 12].try_into().unwrap()) as usize;
        out.push((tag, bytes[at + 12..at + 12 + len].to_vec()));
        at += 12 + len;
    }
    assert_eq!(at, bytes.len());
    out
}

fn container(version: u32, chunks: &[([u8; 4], Vec<u8>)]) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    out.extend(version.to_le_bytes());
    out.extend((chunks.len() as u32).to_le_bytes());
    for (tag, payload) in chunks {
        out.extend(tag);
        out.extend((payload.len() as u64).to_le_bytes());
        out.extend(payload);
    }
    out
}

#[test]
fn models_round_trip_exactly() {
    for m in [model(None), model(Some(60))] {
        let bytes = to_bytes(&m);
        assert_eq!(from_bytes(&bytes).unwrap(), m);
        assert_eq!(
            container(FORMAT_VERSION, &chunks(&bytes)),
            bytes,
            "the layout is the documented one"
        );
    }
}

#[test]
fn the_version_rule_unknown_chunks_are_skipped_and_old_files_load() {
    let m = model(Some(60));
    let mut parts = chunks(&to_bytes(&m));
    // A file from a later writer, with a chunk this reader does not know, still loads.
    parts.insert(1, (*b"XTRA", vec![1, 2, 3, 4, 5]));
    assert_eq!(from_bytes(&container(FORMAT_VERSION, &parts)).unwrap(), m);
    // A known optional chunk that is damaged is an error, not silently dropped.
    parts[1].0 = *b"SEMA";
    assert!(matches!(
        from_bytes(&container(FORMAT_VERSION, &parts)),
        Err(FormatError::Corrupt { chunk, .. }) if chunk == "SEMA"
    ));
    // Version 1 files without the optional upsampling chunk (unsampled models) load.
    let dense = model(None);
    let dense_parts = chunks(&to_bytes(&dense));
    assert_eq!(dense_parts.len(), 3, "MESH, PCA and the checksums");
    assert_eq!(&dense_parts[2].0, b"SUMS");
    assert_eq!(from_bytes(&container(1, &dense_parts)).unwrap(), dense);
    // files written before the checksums have no SUMS chunk: they load, unchecked
    assert_eq!(from_bytes(&container(1, &dense_parts[..2])).unwrap(), dense);
    // A newer incompatible version is refused by name.
    assert!(matches!(
        from_bytes(&container(FORMAT_VERSION + 1, &dense_parts)),
        Err(FormatError::UnsupportedVersion { found, supported: FORMAT_VERSION }) if found == FORMAT_VERSION + 1
    ));
    assert!(matches!(
        from_bytes(&container(0, &dense_parts)),
        Err(FormatError::UnsupportedVersion { found: 0, .. })
    ));
}

#[test]
fn damaged_files_get_typed_errors() {
    let bytes = to_bytes(&model(Some(60)));
    let parts = chunks(&bytes);
    assert!(matches!(from_bytes(b"PLY\n"), Err(FormatError::BadMagic)));
    assert!(matches!(from_bytes(&[]), Err(FormatError::BadMagic)));
    for len in 8..bytes.len() {
        assert!(
            from_bytes(&bytes[..len]).is_err(),
            "a file truncated to {len} bytes loads"
        );
    }
    assert!(matches!(
        from_bytes(&bytes[..bytes.len() - 1]),
        Err(FormatError::Truncated { .. })
    ));
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(matches!(
        from_bytes(&longer),
        Err(FormatError::TrailingBytes(1))
    ));
    let mut twice = parts.clone();
    twice.push(parts[0].clone());
    assert!(
        matches!(from_bytes(&container(1, &twice)), Err(FormatError::DuplicateChunk(tag)) if tag == "MESH")
    );
    // a required chunk gone: the checksums name it; a file without them says it is missing
    assert!(
        matches!(from_bytes(&container(1, &parts[1..])), Err(FormatError::Checksum { chunk }) if chunk == "MESH")
    );
    let no_sums = &parts[1..parts.len() - 1];
    assert!(
        matches!(from_bytes(&container(1, no_sums)), Err(FormatError::MissingChunk(tag)) if tag == "MESH")
    );
    // a damaged chunk: its checksum says so; in a file without checksums, its decoding does
    let unchecked: Vec<_> = parts
        .iter()
        .filter(|(tag, _)| tag != b"SUMS")
        .cloned()
        .collect();
    for checked in [true, false] {
        let base = if checked { &parts } else { &unchecked };
        let mut garbled = base.clone();
        let half = garbled[1].1.len() / 2;
        garbled[1].1.truncate(half);
        let mut padded = base.clone();
        padded[0].1.push(0);
        for (damaged, tag) in [(garbled, "PCA "), (padded, "MESH")] {
            let err = from_bytes(&container(1, &damaged)).unwrap_err();
            match checked {
                true => assert!(
                    matches!(&err, FormatError::Checksum { chunk } if chunk == tag),
                    "{err}"
                ),
                false => assert!(
                    matches!(&err, FormatError::Corrupt { chunk, .. } if chunk == tag),
                    "{err}"
                ),
            }
        }
    }
    // A length field that claims terabytes is a truncation, not an allocation.
    let mut huge = bytes.clone();
    huge[20..28].copy_from_slice(&(1u64 << 40).to_le_bytes());
    assert!(matches!(
        from_bytes(&huge),
        Err(FormatError::Truncated { .. })
    ));
    let mut count = bytes.clone();
    count[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        from_bytes(&count),
        Err(FormatError::ChunkCount(u32::MAX))
    ));
    // The sampled model without its upsampling map is inconsistent.
    assert!(matches!(
        from_bytes(&container(1, &parts[..2])),
        Err(FormatError::Invalid(
            BodyModelError::MissingUpsampling { .. }
        ))
    ));
}

#[test]
fn inconsistent_parts_are_rejected_by_name() {
    let good = model(Some(60)).into_parts();
    let check = |edit: &dyn Fn(&mut bevy_pca_body::model::BodyModelParts),
                 expect: &dyn Fn(&BodyModelError) -> bool| {
        let mut parts = good.clone();
        edit(&mut parts);
        let err = BodyModel::from_parts(parts).unwrap_err();
        assert!(expect(&err), "unexpected {err:?}");
    };
    check(&|p| p.mean[3][1] = f32::NAN, &|e| {
        matches!(e, BodyModelError::NonFiniteMean(3))
    });
    check(&|p| p.topology.indices[5] = 100_000, &|e| {
        matches!(e, BodyModelError::Topology(_))
    });
    check(&|p| p.topology.uv_indices[2] = 100_000, &|e| {
        matches!(e, BodyModelError::Topology(_))
    });
    check(&|p| p.topology.face_arities[0] = 2, &|e| {
        matches!(e, BodyModelError::Topology(_))
    });
    check(&|p| p.std_devs[1] = -1.0, &|e| {
        matches!(e, BodyModelError::BadStdDev { index: 1, .. })
    });
    check(
        &|p| {
            p.explained_variance.pop();
        },
        &|e| matches!(e, BodyModelError::ComponentCount { .. }),
    );
    check(
        &|p| {
            p.basis.pop();
        },
        &|e| matches!(e, BodyModelError::BasisLength { .. }),
    );
    check(&|p| p.basis[7] = f32::INFINITY, &|e| {
        matches!(e, BodyModelError::NonFiniteBasis(7))
    });
    check(&|p| p.samples[1] = p.samples[0], &|e| {
        matches!(e, BodyModelError::RepeatedSample(_))
    });
    check(&|p| p.samples[1] = 1_000_000, &|e| {
        matches!(
            e,
            BodyModelError::SampleOutOfRange {
                vertex: 1_000_000,
                ..
            }
        )
    });
    check(
        &|p| {
            let (map, info) = p.upsampling.take().unwrap();
            let k = map.neighbours();
            let n = map.vertex_count();
            let mut indices: Vec<u32> = (0..n).flat_map(|v| map.row_indices(v).to_vec()).collect();
            indices[0] = 60;
            let weights: Vec<f32> = (0..n).flat_map(|v| map.row_weights(v).to_vec()).collect();
            // valid for 61 samples, so it names sample 60, which this model (60 samples) lacks
            let broken = UpsamplingMap::new(k as u32, indices, weights, n, 61).unwrap();
            p.upsampling = Some((broken, info));
        },
        &|e| matches!(e, BodyModelError::Upsampling(_)),
    );
    // the map's figures and names, printed by `pcabody info`: a NaN (JSON's null) or a terminal
    // escape is refused
    check(
        &|p| p.upsampling.as_mut().unwrap().1.training_mean_error = f32::NAN,
        &|e| matches!(e, BodyModelError::BadUpsamplingInfo(_)),
    );
    check(
        &|p| p.upsampling.as_mut().unwrap().1.training_max_error = -1.0,
        &|e| matches!(e, BodyModelError::BadUpsamplingInfo(_)),
    );
    check(
        &|p| p.upsampling.as_mut().unwrap().1.scheme = "\u{1b}[2Jleast-squares".into(),
        &|e| matches!(e, BodyModelError::BadUpsamplingInfo(_)),
    );
}

/// The names of the files in `dir`, sorted.
fn files_in(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn writing_is_atomic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.pcabody");
    let m = model(None);
    write_model(&path, &m).unwrap();
    assert_eq!(read_model(&path).unwrap(), m);
    // a write that cannot start is an error and leaves nothing (one that fails half-way: the
    // file-size-limit test below)
    let missing = dir.path().join("no/such/dir/model.pcabody");
    assert!(matches!(
        write_model(&missing, &m),
        Err(FormatError::Io { .. })
    ));
    assert_eq!(
        files_in(dir.path()),
        ["model.pcabody"],
        "nothing but the model in its folder"
    );
    assert!(matches!(
        read_model(&dir.path().join("absent.pcabody")),
        Err(FormatError::Io { .. })
    ));
}

/// Hardening round 2, case 12: every single flipped bit of a model file is refused (the
/// checksums catch what decodes), and a chunk whose tag was damaged is named.
#[test]
fn every_flipped_bit_of_a_model_file_is_refused() {
    let m = model(Some(60));
    let bytes = to_bytes(&m);
    // (the SUMS tag itself is the exception: a file whose SUMS tag is damaged reads as a file
    // from before the checksums, unchecked, and its data is intact)
    let sums_len = chunks(&bytes).last().unwrap().1.len();
    let sums_tag = bytes.len() - sums_len - 12;
    let mut loaded = Vec::new();
    let mut tried = 0;
    // the file header, a spread of bits over the whole file, and the last 2000 (the SUMS chunk)
    let step = (bytes.len() * 8 / 4000).max(1);
    let bits = (0..16 * 8)
        .chain((0..bytes.len() * 8).step_by(step))
        .chain(bytes.len() * 8 - 2000..bytes.len() * 8);
    for bit in bits.filter(|b| !(sums_tag * 8..(sums_tag + 4) * 8).contains(b)) {
        let mut damaged = bytes.clone();
        damaged[bit / 8] ^= 1 << (bit % 8);
        tried += 1;
        if from_bytes(&damaged).is_ok() {
            loaded.push(bit);
        }
    }
    assert!(tried > 6000);
    assert!(loaded.is_empty(), "bits {loaded:?} flipped load");
    let mut untagged = bytes.clone();
    untagged[sums_tag] ^= 1;
    assert_eq!(from_bytes(&untagged).unwrap(), m, "read unchecked");
    // a damaged tag: the chunk is gone for the reader, and its checksum names it
    let mut parts = chunks(&bytes);
    parts[2].0 = *b"UPSX";
    assert!(matches!(
        from_bytes(&container(FORMAT_VERSION, &parts)),
        Err(FormatError::Checksum { chunk }) if chunk == "UPSM"
    ));
}

/// The folder the file-size-limited child writes in (set by the test that starts it).
const LIMITED_DIR: &str = "PCABODY_LIMITED_WRITE_DIR";

/// A real write that fails half-way: this test binary run again in a child process whose files
/// may not grow past 128 KiB (`ulimit -f`, with SIGXFSZ ignored so the write fails with EFBIG),
/// writing the 3 MB shipped model over a small one. The error comes back typed, the old file is
/// whole and no temporary is left.
#[cfg(target_os = "linux")]
#[test]
fn a_write_that_fails_half_way_keeps_the_old_file_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.pcabody");
    let old = model(None);
    write_model(&path, &old).unwrap();
    let child = std::process::Command::new("sh")
        .arg("-c")
        .arg(r#"trap '' XFSZ; ulimit -f 256; exec "$0" --ignored --exact write_under_a_file_size_limit --nocapture"#)
        .arg(std::env::current_exe().unwrap())
        .env(LIMITED_DIR, dir.path())
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&child.stdout);
    assert!(
        child.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&child.stderr)
    );
    assert!(out.contains("failed half-way as planned"), "{out}");
    assert_eq!(read_model(&path).unwrap(), old, "the old file is whole");
    assert_eq!(files_in(dir.path()), ["model.pcabody"], "no temporary left");
}

/// The child of the test above (does nothing when run on its own).
#[test]
#[ignore = "run by a_write_that_fails_half_way_keeps_the_old_file_and_leaves_no_temporary"]
fn write_under_a_file_size_limit() {
    let Some(dir) = std::env::var_os(LIMITED_DIR) else {
        return;
    };
    let shipped = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let big = read_model(shipped.as_ref()).unwrap();
    let err = write_model(&std::path::Path::new(&dir).join("model.pcabody"), &big)
        .expect_err("3 MB cannot be written under a 128 KiB limit");
    assert!(matches!(err, FormatError::Io { .. }), "{err}");
    println!("failed half-way as planned: {err}");
}

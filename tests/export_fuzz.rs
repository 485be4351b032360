//! Damaged model files through the glTF export: the shipped model, without its checksums (as a
//! file from before them is read), damaged in its mesh, PCA and rig chunks a thousand ways. Each
//! copy is refused with a typed error, or loads and then exports a skinned, animated GLB whose
//! every number is finite, or is refused by the export with a typed error; never a panic.
//!
//! With `PCABODY_FUZZ_GLB_DIR` set, every distinct exported file is written there, and `.ci/run`
//! passes them all through the Khronos glTF-Validator.

use std::collections::HashSet;
use std::path::PathBuf;

use bevy_pca_body::core::NormalRng;
use bevy_pca_body::io::{GltfExportOptions, export_gltf, from_bytes};
use bevy_pca_body::rig::Motion;
use gltf_json as json;

/// Damaged copies per test (two tests, so both cores work).
const ROUNDS: usize = 500;

/// A chunk's tag and the byte range of its payload.
type Chunk = ([u8; 4], std::ops::Range<usize>);

/// The shipped model's bytes with its `SUMS` chunk (the last) taken out, and each chunk's tag and
/// payload range.
fn unchecked_model() -> (Vec<u8>, Vec<Chunk>) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let bytes = std::fs::read(path).unwrap();
    let count = u32::from_le_bytes(bytes[12..16].try_into().unwrap());
    let (mut at, mut chunks) = (16, Vec::new());
    for _ in 0..count {
        let tag: [u8; 4] = bytes[at..at + 4].try_into().unwrap();
        let len = u64::from_le_bytes(bytes[at + 4..at + 12].try_into().unwrap()) as usize;
        chunks.push((tag, at + 12..at + 12 + len));
        at += 12 + len;
    }
    let (tag, sums) = chunks.pop().unwrap();
    assert_eq!(&tag, b"SUMS");
    let mut out = bytes[..sums.start - 12].to_vec();
    out[12..16].copy_from_slice(&(count - 1).to_le_bytes());
    assert!(from_bytes(&out).is_ok(), "read unchecked");
    (out, chunks)
}

/// `valid` damaged inside the payload of one of `chunks`: bits flipped, or a float of any size
/// up to f32::MAX (either sign, or NaN) written at any byte.
fn damaged(valid: &[u8], range: &std::ops::Range<usize>, rng: &mut NormalRng) -> Vec<u8> {
    let mut below = |n: usize| (rng.next_u64() % n.max(1) as u64) as usize;
    let mut bytes = valid.to_vec();
    if below(2) == 0 {
        for _ in 0..1 + below(4) {
            let at = range.start + below(range.len());
            bytes[at] ^= 1 << below(8);
        }
    } else {
        let magnitude = 10f32.powi(below(77) as i32 - 38).min(f32::MAX);
        let value = match below(8) {
            0 => f32::MAX,
            1 => f32::NAN,
            2 => -magnitude,
            _ => magnitude,
        };
        let at = range.start + below(range.len() - 4);
        bytes[at..at + 4].copy_from_slice(&value.to_le_bytes());
    }
    bytes
}

/// Every f32 accessor's values in the GLB finite, its JSON document parsed (a NaN in the JSON
/// would have been written as `null`, which the parse or the text check refuses), and its skin as
/// the validator wants it.
fn check_glb(glb: &[u8]) -> Result<(), String> {
    let u32_at = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
    let json_len = u32_at(12);
    let text = std::str::from_utf8(&glb[20..20 + json_len]).map_err(|e| e.to_string())?;
    if text.contains("null") {
        return Err("the JSON holds a null (a non-finite number)".into());
    }
    let root = json::Root::from_str(text).map_err(|e| e.to_string())?;
    let bin_at = 20 + json_len;
    let bin = &glb[bin_at + 8..bin_at + 8 + u32_at(bin_at)];
    for (i, accessor) in root.accessors.iter().enumerate() {
        if accessor.component_type.unwrap().0 != json::accessor::ComponentType::F32 {
            continue;
        }
        let view = &root.buffer_views[accessor.buffer_view.unwrap().value()];
        let start = view.byte_offset.map_or(0, |o| o.0 as usize)
            + accessor.byte_offset.map_or(0, |o| o.0 as usize);
        let width = match accessor.type_.unwrap() {
            json::accessor::Type::Scalar => 1,
            json::accessor::Type::Vec2 => 2,
            json::accessor::Type::Vec3 => 3,
            json::accessor::Type::Vec4 => 4,
            json::accessor::Type::Mat4 => 16,
            other => return Err(format!("accessor {i}: unexpected type {other:?}")),
        };
        let end = start + 4 * width * accessor.count.0 as usize;
        if let Some(bad) = bin[start..end]
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .find(|v| !v.is_finite())
        {
            return Err(format!("accessor {i} holds {bad}"));
        }
    }
    // the skin as the validator reads it: a zero weight names joint 0, the weights sum to 1
    let slice = |index: json::Index<json::Accessor>, size: usize| {
        let accessor = &root.accessors[index.value()];
        let view = &root.buffer_views[accessor.buffer_view.unwrap().value()];
        let start = view.byte_offset.map_or(0, |o| o.0 as usize);
        &bin[start..start + size * accessor.count.0 as usize]
    };
    for mesh in &root.meshes {
        for primitive in &mesh.primitives {
            let get = |s: json::mesh::Semantic| {
                primitive
                    .attributes
                    .get(&json::validation::Checked::Valid(s))
                    .copied()
            };
            let (Some(joints), Some(weights)) = (
                get(json::mesh::Semantic::Joints(0)),
                get(json::mesh::Semantic::Weights(0)),
            ) else {
                continue;
            };
            let joints = slice(joints, 4);
            let weights: Vec<f32> = slice(weights, 16)
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                .collect();
            for (v, (j, w)) in joints
                .chunks_exact(4)
                .zip(weights.chunks_exact(4))
                .enumerate()
            {
                if j.iter().zip(w).any(|(&j, &w)| w == 0.0 && j != 0) {
                    return Err(format!("vertex {v}: a zero weight names joint {j:?}"));
                }
                if (w.iter().sum::<f32>() - 1.0).abs() > 1e-5 {
                    return Err(format!("vertex {v}: weights {w:?} do not sum to 1"));
                }
            }
        }
    }
    Ok(())
}

/// What a run over damaged copies gave.
#[derive(Debug, Default)]
struct Tally {
    refused_by_the_reader: usize,
    refused_by_the_export: usize,
    exported: usize,
    distinct: usize,
}

/// `ROUNDS` copies damaged in the chunks tagged `tags`, read and exported (the GLBs written to
/// `PCABODY_FUZZ_GLB_DIR` under `prefix`, where set).
fn fuzz_export(tags: &[&[u8; 4]], seed: u64, prefix: &str) -> Tally {
    let (valid, chunks) = unchecked_model();
    let targets: Vec<_> = chunks
        .iter()
        .filter(|(tag, _)| tags.contains(&tag))
        .map(|(_, range)| range.clone())
        .collect();
    assert_eq!(targets.len(), tags.len());
    let out_dir = std::env::var_os("PCABODY_FUZZ_GLB_DIR").map(PathBuf::from);
    let options = GltfExportOptions::default()
        .shape_keys(2)
        .clips(vec![Motion::Walk]);
    let mut rng = NormalRng::new(seed);
    let (mut tally, mut seen) = (Tally::default(), HashSet::new());
    for round in 0..ROUNDS {
        let range = &targets[round % targets.len()];
        let bytes = damaged(&valid, range, &mut rng);
        let Ok(model) = from_bytes(&bytes) else {
            tally.refused_by_the_reader += 1;
            continue;
        };
        let coefficients = [1.5, -1.0, 0.5];
        match export_gltf(&model, &coefficients, &options) {
            Err(_) => tally.refused_by_the_export += 1,
            Ok(glb) => {
                tally.exported += 1;
                if let Err(why) = check_glb(&glb) {
                    panic!("round {round}: an exported GLB is wrong: {why}");
                }
                if seen.insert(glb.clone()) {
                    tally.distinct += 1;
                    if let Some(dir) = &out_dir {
                        std::fs::create_dir_all(dir).unwrap();
                        std::fs::write(dir.join(format!("{prefix}_{round:04}.glb")), &glb).unwrap();
                    }
                }
            }
        }
    }
    eprintln!("{prefix}: {tally:?}");
    tally
}

#[test]
fn a_damaged_rig_chunk_is_refused_or_exports_a_finite_glb() {
    let tally = fuzz_export(&[b"RIG "], 31, "rig");
    // most damage to the rig (its bone table, joint rules and skin weights) is refused, and
    // what loads still exports
    assert!(tally.refused_by_the_reader > ROUNDS / 4, "{tally:?}");
    assert!(tally.exported > 20, "{tally:?}");
}

#[test]
fn a_damaged_mesh_or_pca_chunk_is_refused_or_exports_a_finite_glb() {
    let tally = fuzz_export(&[b"MESH", b"PCA "], 32, "mesh_pca");
    assert!(tally.refused_by_the_reader > ROUNDS / 10, "{tally:?}");
    assert!(tally.exported > 20, "{tally:?}");
}

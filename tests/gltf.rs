//! glTF export: the exported document against the model (morph weights reproduce the model's
//! bodies), typed errors that write nothing, and a round trip through Bevy's own glTF loader.

use std::path::Path;

use bevy::asset::{AssetPlugin, AssetServer, Assets, Handle, LoadState};
use bevy::gltf::{Gltf, GltfMesh, GltfNode, GltfPlugin, GltfSkin};
use bevy::mesh::skinning::SkinnedMeshInverseBindposes;
use bevy::mesh::{Mesh, MeshPlugin, VertexAttributeValues};
use bevy::prelude::*;
use bevy_pca_body::core::vertex_errors;
use bevy_pca_body::geometry::RenderLayout;
use bevy_pca_body::io::{GltfExportError, GltfExportOptions, export_gltf, read_model, write_gltf};
use bevy_pca_body::model::{BodyModel, BodyModelError};
use bevy_pca_body::rig::Motion;
use gltf_json as json;

fn model() -> BodyModel {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    read_model(path.as_ref()).unwrap()
}

/// The JSON document and the binary chunk of a GLB file.
fn parse_glb(bytes: &[u8]) -> (json::Root, Vec<u8>) {
    assert_eq!(&bytes[0..4], b"glTF");
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    assert_eq!(u32_at(4), 2, "version 2");
    assert_eq!(u32_at(8), bytes.len(), "the header's length is the file's");
    let json_len = u32_at(12);
    assert_eq!(&bytes[16..20], b"JSON");
    let root = json::Root::from_slice(&bytes[20..20 + json_len]).unwrap();
    let bin_at = 20 + json_len;
    assert_eq!(&bytes[bin_at + 4..bin_at + 8], b"BIN\0");
    let bin = bytes[bin_at + 8..bin_at + 8 + u32_at(bin_at)].to_vec();
    (root, bin)
}

/// An f32 accessor's values.
fn floats(root: &json::Root, bin: &[u8], accessor: json::Index<json::Accessor>) -> Vec<f32> {
    let accessor = &root.accessors[accessor.value()];
    let view = &root.buffer_views[accessor.buffer_view.unwrap().value()];
    let start = view.byte_offset.map_or(0, |o| o.0 as usize);
    bin[start..start + view.byte_length.0 as usize]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

fn render(model: &BodyModel, values: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let layout = RenderLayout::new(model.topology());
    let mut out = vec![[0.0; 3]; layout.vertex_count()];
    layout.scatter(values, &mut out);
    out
}

fn lifted(values: &[[f32; 3]], ground: f32) -> Vec<[f32; 3]> {
    values.iter().map(|v| [v[0], v[1] + ground, v[2]]).collect()
}

fn lowest(values: &[[f32; 3]]) -> f32 {
    values.iter().map(|v| v[1]).fold(f32::INFINITY, f32::min)
}

/// The largest distance between corresponding vertices (m).
fn max_distance(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    assert_eq!(a.len(), b.len());
    vertex_errors(a, b).1
}

#[test]
fn morph_weights_reproduce_the_model_for_any_coefficients() {
    let model = model();
    let c = model.sample(3, 1, Some(2.5)).unwrap().remove(0);
    let options = GltfExportOptions::default().shape_keys(10).skin(false);
    let (root, bin) = parse_glb(&export_gltf(&model, &c, &options).unwrap());
    let mesh = &root.meshes[0];
    let primitive = &mesh.primitives[0];
    let position =
        primitive.attributes[&json::validation::Checked::Valid(json::mesh::Semantic::Positions)];
    let base: Vec<[f32; 3]> = floats(&root, &bin, position)
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    let targets: Vec<Vec<f32>> = primitive
        .targets
        .as_ref()
        .unwrap()
        .iter()
        .map(|t| floats(&root, &bin, t.positions.unwrap()))
        .collect();
    assert_eq!(targets.len(), 10);
    let weights = mesh.weights.as_ref().unwrap();
    assert_eq!(
        weights.as_slice(),
        &c[..10],
        "the default weights are the body's"
    );
    let ground = -lowest(&model.evaluate_to_vec(&c).unwrap());
    let shape = |w: &[f32]| -> Vec<[f32; 3]> {
        base.iter()
            .enumerate()
            .map(|(v, p)| {
                let mut q = *p;
                for (k, t) in targets.iter().enumerate() {
                    for a in 0..3 {
                        q[a] += w[k] * t[3 * v + a];
                    }
                }
                q
            })
            .collect()
    };
    // at the default weights: this body, standing on y = 0
    let expected = lifted(&render(&model, &model.evaluate_to_vec(&c).unwrap()), ground);
    let error = max_distance(&shape(weights), &expected);
    assert!(error <= 1e-5, "default weights: {error} m");
    assert!(lowest(&shape(weights)).abs() < 1e-6);
    // other weights: the model's body with those first ten coefficients (the rest kept)
    for seed in [11, 12] {
        let other = model.sample(seed, 1, Some(3.0)).unwrap().remove(0);
        let mut mixed = c.clone();
        mixed[..10].copy_from_slice(&other[..10]);
        let expected = lifted(
            &render(&model, &model.evaluate_to_vec(&mixed).unwrap()),
            ground,
        );
        let error = max_distance(&shape(&other[..10]), &expected);
        assert!(error <= 1e-5, "seed {seed}: {error} m");
    }
    // target k is component k times σ_k
    for k in [0, 4, 9] {
        let component = render(&model, &model.full_component(k, model.std_devs()[k]));
        let target: Vec<[f32; 3]> = targets[k]
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        assert!(max_distance(&target, &component) <= 1e-6);
    }
    let names = mesh.extras.as_ref().unwrap().get();
    assert!(
        names.contains("\"PC1\"") && names.contains("\"PC10\""),
        "{names}"
    );
    assert!(
        root.asset
            .generator
            .as_ref()
            .unwrap()
            .starts_with("bevy_pca_body")
    );
}

#[test]
fn bad_requests_are_typed_errors_and_write_nothing() {
    let model = model();
    let too_many = GltfExportOptions::default().shape_keys(21);
    assert!(matches!(
        export_gltf(&model, &[], &too_many).unwrap_err(),
        GltfExportError::TooManyShapeKeys {
            asked: 21,
            components: 20
        }
    ));
    let rigless = model.clone().with_rig(None).unwrap();
    assert!(matches!(
        export_gltf(&rigless, &[], &GltfExportOptions::default()).unwrap_err(),
        GltfExportError::NoRig
    ));
    let clips_without_skin = GltfExportOptions::default()
        .skin(false)
        .clips(vec![Motion::Walk]);
    assert!(matches!(
        export_gltf(&model, &[], &clips_without_skin).unwrap_err(),
        GltfExportError::ClipsWithoutSkin
    ));
    assert!(matches!(
        export_gltf(&model, &[f32::NAN], &GltfExportOptions::default()).unwrap_err(),
        GltfExportError::Model(BodyModelError::NonFiniteCoefficient { index: 0, .. })
    ));
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/folder/body.glb");
    assert!(matches!(
        write_gltf(&missing, &model, &[], &GltfExportOptions::default()).unwrap_err(),
        GltfExportError::Io { .. }
    ));
    let path = dir.path().join("body.glb");
    std::fs::write(&path, b"old").unwrap();
    assert!(write_gltf(&path, &model, &[], &too_many).is_err());
    assert_eq!(
        std::fs::read(&path).unwrap(),
        b"old",
        "a failed export leaves the file as it was"
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary file left"
    );
}

fn load_with_bevy(dir: &Path, file: &str) -> (App, Handle<Gltf>) {
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        bevy::time::TimePlugin,
        AssetPlugin {
            file_path: dir.to_string_lossy().into_owned(),
            ..Default::default()
        },
        bevy::world_serialization::WorldSerializationPlugin,
        MeshPlugin,
        bevy::animation::AnimationPlugin,
        GltfPlugin::default(),
    ));
    app.finish();
    app.cleanup();
    let handle: Handle<Gltf> = app.world().resource::<AssetServer>().load(file.to_string());
    for _ in 0..10_000 {
        app.update();
        match app
            .world()
            .resource::<AssetServer>()
            .get_load_state(&handle)
        {
            Some(LoadState::Loaded) => return (app, handle),
            Some(LoadState::Failed(err)) => panic!("Bevy could not load the export: {err}"),
            _ => std::thread::sleep(std::time::Duration::from_millis(1)),
        }
    }
    panic!("the export did not load");
}

#[test]
fn bevys_gltf_loader_reads_the_mesh_skin_shape_keys_and_clip() {
    let model = model();
    let rig = model.rig().unwrap();
    let c = model.sample(5, 1, Some(2.5)).unwrap().remove(0);
    let dir = tempfile::tempdir().unwrap();
    let options = GltfExportOptions::default()
        .shape_keys(10)
        .clips(vec![Motion::Walk]);
    write_gltf(&dir.path().join("body.glb"), &model, &c, &options).unwrap();
    let (app, handle) = load_with_bevy(dir.path(), "body.glb");
    let world = app.world();
    let gltf = world.resource::<Assets<Gltf>>().get(&handle).unwrap();
    assert_eq!(gltf.animations.len(), 1);
    assert!(gltf.named_animations.contains_key("walk"));

    // the mesh: base + Σ weights × targets is the model's body (lifted onto the ground)
    let gltf_mesh = world
        .resource::<Assets<GltfMesh>>()
        .get(&gltf.meshes[0])
        .unwrap();
    let mesh = world
        .resource::<Assets<Mesh>>()
        .get(&gltf_mesh.primitives[0].mesh)
        .unwrap();
    let Some(VertexAttributeValues::Float32x3(positions)) =
        mesh.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        panic!("positions")
    };
    let targets = mesh.morph_targets().expect("morph targets");
    assert_eq!(
        targets.len(),
        10 * positions.len(),
        "10 targets, target-major"
    );
    let body = model.evaluate_to_vec(&c).unwrap();
    let expected = lifted(&render(&model, &body), -lowest(&body));
    let shaped: Vec<[f32; 3]> = positions
        .iter()
        .enumerate()
        .map(|(v, p)| {
            let mut q = Vec3::from(*p);
            for (k, &w) in c.iter().take(10).enumerate() {
                q += w * targets[k * positions.len() + v].position;
            }
            q.into()
        })
        .collect();
    let error = max_distance(&shaped, &expected);
    assert!(error <= 1e-5, "{error} m");
    for k in [0, 9] {
        let component = render(&model, &model.full_component(k, model.std_devs()[k]));
        let target: Vec<[f32; 3]> = targets[k * positions.len()..(k + 1) * positions.len()]
            .iter()
            .map(|t| t.position.into())
            .collect();
        assert!(max_distance(&target, &component) <= 1e-6, "target {k}");
    }
    assert!(mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX).is_some());
    assert!(mesh.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT).is_some());

    // the skin: the rig's joints by name, inverse bind × rest world = identity
    let skin = world
        .resource::<Assets<GltfSkin>>()
        .get(&gltf.skins[0])
        .unwrap();
    let nodes = world.resource::<Assets<GltfNode>>();
    assert_eq!(skin.joints.len(), rig.bones.len());
    let joint_nodes: Vec<&GltfNode> = skin.joints.iter().map(|h| nodes.get(h).unwrap()).collect();
    for (node, bone) in joint_nodes.iter().zip(&rig.bones) {
        assert_eq!(node.name, bone.name);
    }
    let mut world_of = vec![Mat4::IDENTITY; rig.bones.len()];
    for (b, bone) in rig.bones.iter().enumerate() {
        let local = joint_nodes[b].transform.to_matrix();
        world_of[b] = match bone.parent {
            None => local,
            Some(p) => world_of[usize::from(p)] * local,
        };
    }
    let inverse = world
        .resource::<Assets<SkinnedMeshInverseBindposes>>()
        .get(&skin.inverse_bind_matrices)
        .unwrap();
    for (b, (ib, w)) in inverse.iter().zip(&world_of).enumerate() {
        let product = *w * *ib;
        assert!(
            product.abs_diff_eq(Mat4::IDENTITY, 1e-5),
            "bone {b}: {product}"
        );
    }
}

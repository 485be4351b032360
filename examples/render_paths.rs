//! What each render path costs in memory, computed from the meshes the plugin makes (headless):
//! GPU-side bytes of one body's own mesh against the shared mesh (paid once per model) plus a
//! shared body's morph weights, and the main-world memory (resident set growth) of N bodies on
//! each path.
//!
//! `cargo run --release --example render_paths -- [SHARED_BODIES] [OWN_BODIES]` (default 10000
//! and 1000)

use bevy::asset::{AssetPlugin, AssetServer, Assets, Handle};
use bevy::mesh::{Mesh, MeshPlugin};
use bevy::prelude::*;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{BodyModelPlugin, BodyRender, BodyShape, BodyShapeMesh};

fn main() {
    let mut args = std::env::args().skip(1);
    let shared: usize = args.next().map_or(10_000, |n| n.parse().expect("a count"));
    let own: usize = args.next().map_or(1000, |n| n.parse().expect("a count"));
    println!(
        "| path | bodies | GPU bytes per body | GPU bytes once per model | main-world memory |"
    );
    println!("|---|---|---|---|---|");
    for (render, count) in [(BodyRender::SharedMesh, shared), (BodyRender::OwnMesh, own)] {
        measure(render, count);
    }
}

/// Vertex buffer, index buffer and morph target bytes of a mesh as Bevy uploads them.
fn gpu_bytes(mesh: &Mesh) -> usize {
    let vertices = mesh.count_vertices() * mesh.get_vertex_size() as usize;
    let indices = mesh.indices().map_or(0, |i| {
        i.len()
            * match i {
                bevy::mesh::Indices::U16(_) => 2,
                bevy::mesh::Indices::U32(_) => 4,
            }
    });
    let morphs = mesh.get_morph_targets().map_or(0, size_of_val);
    vertices + indices + morphs
}

fn resident_bytes() -> usize {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<usize>().ok())
        .map_or(0, |kb| kb * 1024)
}

fn measure(render: BodyRender, count: usize) {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/assets").into(),
            ..Default::default()
        },
        MeshPlugin,
        TransformPlugin,
        BodyModelPlugin::default()
            .with_render(render)
            .with_lod_ratios([]),
    ));
    app.finish();
    app.cleanup();
    let handle: Handle<BodyModel> = app
        .world()
        .resource::<AssetServer>()
        .load("bodies/makehuman.pcabody");
    while !app
        .world()
        .resource::<Assets<BodyModel>>()
        .contains(&handle)
    {
        app.update();
    }
    let m = app
        .world()
        .resource::<Assets<BodyModel>>()
        .get(&handle)
        .unwrap()
        .component_count();
    // the first half pays for what is made once (the shared meshes); the second half shows
    // what a body adds
    let start = resident_bytes();
    let mut entities = Vec::with_capacity(count);
    let mut middle = 0;
    for half in [0..count / 2, count / 2..count] {
        for seed in half {
            let shape = BodyShape::sample(handle.clone(), seed as u64, m, Some(3.0)).unwrap();
            entities.push(app.world_mut().spawn(shape).id());
        }
        for _ in 0..3 {
            app.update();
        }
        if middle == 0 {
            middle = resident_bytes();
        }
    }
    let end = resident_bytes();
    let body = app.world().get::<BodyShapeMesh>(entities[0]).unwrap();
    let mesh = app
        .world()
        .resource::<Assets<Mesh>>()
        .get(body.mesh())
        .unwrap();
    let mesh_bytes = gpu_bytes(mesh);
    let (per_body_gpu, once, name) = match body.is_shared() {
        // the weights copied to the GPU each frame; the mesh once
        true => (m * 4, mesh_bytes, "shared mesh (morph weights)"),
        false => (mesh_bytes, 0, "own mesh"),
    };
    let per_body = (end.saturating_sub(middle)) as f64 / (count - count / 2) as f64;
    println!(
        "| {name} | {count} | {per_body_gpu} | {once} | {:.1} MB ({:.1} KB a body, {:.1} MB for the first half) |",
        end.saturating_sub(start) as f64 / 1e6,
        per_body / 1e3,
        middle.saturating_sub(start) as f64 / 1e6,
    );
}

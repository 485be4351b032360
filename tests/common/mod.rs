//! What the tests share: synthetic registered bodies (a closed latitude-longitude sphere — quads,
//! triangle fans at the poles, a UV seam — deformed by a few random shape modes), and the
//! headless Bevy app the plugin tests run in.
#![allow(
    dead_code,
    reason = "each binary that includes this module uses a part of it"
)]

use std::path::{Path, PathBuf};

use bevy_pca_body::core::MeshTopology;
use bevy_pca_body::core::NormalRng;
use bevy_pca_body::io::write_obj;

pub const RINGS: usize = 12;
pub const SEGMENTS: usize = 24;

/// The sphere's topology: `2 + (RINGS - 1) * SEGMENTS` vertices.
pub fn topology() -> MeshTopology {
    let ring = |r: usize, s: usize| (1 + (r - 1) * SEGMENTS + s % SEGMENTS) as u32;
    let bottom = (1 + (RINGS - 1) * SEGMENTS) as u32;
    // UVs: one column more than segments, so the seam at s = SEGMENTS has its own UVs.
    let uv = |r: usize, s: usize| (r * (SEGMENTS + 1) + s) as u32;
    let mut t = MeshTopology::default();
    for r in 0..=RINGS {
        for s in 0..=SEGMENTS {
            t.uvs
                .push([s as f32 / SEGMENTS as f32, 1.0 - r as f32 / RINGS as f32]);
        }
    }
    for s in 0..SEGMENTS {
        t.face_arities.push(3);
        t.indices.extend([0, ring(1, s), ring(1, s + 1)]);
        t.uv_indices.extend([uv(0, s), uv(1, s), uv(1, s + 1)]);
    }
    for r in 1..RINGS - 1 {
        for s in 0..SEGMENTS {
            t.face_arities.push(4);
            t.indices.extend([
                ring(r, s),
                ring(r + 1, s),
                ring(r + 1, s + 1),
                ring(r, s + 1),
            ]);
            t.uv_indices
                .extend([uv(r, s), uv(r + 1, s), uv(r + 1, s + 1), uv(r, s + 1)]);
        }
    }
    for s in 0..SEGMENTS {
        t.face_arities.push(3);
        t.indices
            .extend([ring(RINGS - 1, s), bottom, ring(RINGS - 1, s + 1)]);
        t.uv_indices
            .extend([uv(RINGS - 1, s), uv(RINGS, s), uv(RINGS - 1, s + 1)]);
    }
    t
}

/// One body: the unit sphere stretched by `shape` (7 values, ~N(0, 1)), about 1 unit tall.
pub fn body(shape: &[f64]) -> Vec<[f32; 3]> {
    let mut points = Vec::new();
    let mut push = |theta: f64, phi: f64| {
        let (x, y, z) = (
            theta.sin() * phi.cos(),
            theta.cos(),
            theta.sin() * phi.sin(),
        );
        let sx = 1.0 + 0.2 * shape[0] + 0.05 * shape[3] * y;
        let sy = 1.0 + 0.15 * shape[1];
        let sz = 1.0 + 0.1 * shape[2];
        let bump = 0.05 * shape[4] * (3.0 * phi).cos() * theta.sin()
            + 0.03 * shape[5] * (2.0 * theta).cos()
            + 0.02 * shape[6] * (phi + theta).sin();
        let r = 0.5 * (1.0 + bump);
        points.push([
            (r * sx * x) as f32,
            (r * sy * y + 0.5) as f32,
            (r * sz * z) as f32,
        ]);
    };
    push(0.0, 0.0);
    for ring in 1..RINGS {
        for s in 0..SEGMENTS {
            push(
                std::f64::consts::PI * ring as f64 / RINGS as f64,
                std::f64::consts::TAU * s as f64 / SEGMENTS as f64,
            );
        }
    }
    push(std::f64::consts::PI, 0.0);
    points
}

/// `k` random bodies, reproducible for `seed`.
pub fn bodies(k: usize, seed: u64) -> Vec<Vec<[f32; 3]>> {
    let mut rng = NormalRng::new(seed);
    (0..k)
        .map(|_| body(&(0..7).map(|_| rng.next_normal()).collect::<Vec<_>>()))
        .collect()
}

/// Writes `bodies` as `body_000.obj`, … into `dir` and returns the paths.
pub fn write_bodies(dir: &Path, bodies: &[Vec<[f32; 3]>]) -> Vec<PathBuf> {
    let topology = topology();
    bodies
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let path = dir.join(format!("body_{i:03}.obj"));
            write_obj(&path, b, &topology, "synthetic test body").unwrap();
            path
        })
        .collect()
}

/// A registered set in memory.
pub fn set(k: usize, seed: u64) -> bevy_pca_body::model::RegisteredSet {
    bevy_pca_body::model::RegisteredSet {
        paths: (0..k)
            .map(|i| PathBuf::from(format!("body_{i:03}.obj")))
            .collect(),
        topology: topology(),
        bodies: bodies(k, seed),
    }
}

/// Runs `app`'s frames (2 ms apart, so the asset threads get time) until `done` holds; panics
/// after `frames`.
pub fn update_until(
    app: &mut bevy::app::App,
    frames: usize,
    mut done: impl FnMut(&mut bevy::app::App) -> bool,
) {
    for _ in 0..frames {
        app.update();
        if done(app) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    panic!("condition not reached in {frames} frames");
}

/// The crate's own `assets/` folder.
pub const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets");

/// A headless app (no window, no renderer): assets under `root`, meshes, transforms, animation
/// and `plugins` (the body plugin, after any it needs), finished and ready to update.
pub fn headless_app<M>(root: &str, plugins: impl bevy::app::Plugins<M>) -> bevy::app::App {
    use bevy::prelude::*;
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: root.to_string(),
            ..Default::default()
        },
        bevy::mesh::MeshPlugin,
        TransformPlugin,
        bevy::animation::AnimationPlugin,
        plugins,
    ));
    app.finish();
    app.cleanup();
    app
}

/// Loads the model at `path` (relative to the app's asset root) and updates until it is there.
pub fn load_model(
    app: &mut bevy::app::App,
    path: &str,
) -> bevy::asset::Handle<bevy_pca_body::model::BodyModel> {
    use bevy::asset::{AssetServer, Assets};
    use bevy_pca_body::model::BodyModel;
    let handle: bevy::asset::Handle<BodyModel> =
        app.world().resource::<AssetServer>().load(path.to_string());
    let h = handle.clone();
    update_until(app, 2000, move |app| {
        app.world().resource::<Assets<BodyModel>>().contains(&h)
    });
    handle
}

/// A few frames, for work queued by the last change to be done.
pub fn settle(app: &mut bevy::app::App) {
    for _ in 0..4 {
        app.update();
    }
}

/// A copy of the loaded model behind `handle`.
pub fn model_of(
    app: &bevy::app::App,
    handle: &bevy::asset::Handle<bevy_pca_body::model::BodyModel>,
) -> bevy_pca_body::model::BodyModel {
    app.world()
        .resource::<bevy::asset::Assets<bevy_pca_body::model::BodyModel>>()
        .get(handle)
        .expect("the model is loaded")
        .clone()
}

fn attribute(
    mesh: &bevy::mesh::Mesh,
    id: bevy::mesh::MeshVertexAttribute,
) -> &bevy::mesh::VertexAttributeValues {
    mesh.attribute(id).expect("the attribute")
}

/// The mesh of `entity` as the GPU would blend it before skinning: its positions, plus Σ w δ of
/// its morph targets with `weights` where it has targets (the shared path).
fn unskinned(mesh: &bevy::mesh::Mesh, weights: Option<&[f32]>) -> Vec<bevy::math::Vec3> {
    use bevy::math::Vec3;
    use bevy::mesh::{Mesh, VertexAttributeValues};
    let VertexAttributeValues::Float32x3(base) = attribute(mesh, Mesh::ATTRIBUTE_POSITION) else {
        panic!("positions");
    };
    let mut out: Vec<Vec3> = base.iter().map(|p| Vec3::from(*p)).collect();
    if let Some(weights) = weights {
        let targets = mesh.get_morph_targets().expect("morph targets");
        let n = out.len();
        for (t, w) in weights.iter().enumerate() {
            for (v, p) in out.iter_mut().enumerate() {
                *p += *w * targets[t * n + v].position;
            }
        }
    }
    out
}

/// Σₖ wₖ · (joint world × inverse bind)ⱼₖ · p at every vertex of `entity`'s mesh: what a
/// skinning vertex shader draws.
pub fn drawn(
    app: &bevy::app::App,
    entity: bevy::ecs::entity::Entity,
    weights: Option<&[f32]>,
) -> Vec<bevy::math::Vec3> {
    use bevy::asset::{Assets, Handle};
    use bevy::mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
    use bevy::mesh::{Mesh, VertexAttributeValues};
    use bevy::prelude::*;
    let world = app.world();
    let skin = world.get::<SkinnedMesh>(entity).expect("a skinned mesh");
    let inverse = world
        .resource::<Assets<SkinnedMeshInverseBindposes>>()
        .get(&skin.inverse_bindposes)
        .unwrap();
    let matrices: Vec<Mat4> = skin
        .joints
        .iter()
        .zip(inverse.iter())
        .map(|(&joint, ib)| world.get::<GlobalTransform>(joint).unwrap().to_matrix() * *ib)
        .collect();
    let mesh: &Handle<Mesh> = &world.get::<Mesh3d>(entity).unwrap().0;
    let mesh = world.resource::<Assets<Mesh>>().get(mesh).unwrap();
    let (VertexAttributeValues::Uint16x4(joints), VertexAttributeValues::Float32x4(skin_weights)) = (
        attribute(mesh, Mesh::ATTRIBUTE_JOINT_INDEX),
        attribute(mesh, Mesh::ATTRIBUTE_JOINT_WEIGHT),
    ) else {
        panic!("joint indices and weights")
    };
    unskinned(mesh, weights)
        .iter()
        .zip(joints)
        .zip(skin_weights)
        .map(|((p, j), w)| {
            (0..4)
                .map(|k| w[k] * matrices[usize::from(j[k])].transform_point3(*p))
                .sum()
        })
        .collect()
}

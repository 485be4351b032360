//! The shared-mesh render path in a headless app: bodies of one model draw one mesh whose morph
//! targets are the components, with their coefficients as morph weights; what the GPU would blend
//! is the model's body; reshapes write weights and never the mesh; levels of detail and
//! skeletons work as on the own-mesh path; switching paths rebuilds the body.

use bevy::asset::{AssetEvent, AssetServer, Assets, Handle};
use bevy::camera::primitives::Aabb;
use bevy::mesh::morph::{MeshMorphWeights, MorphWeights};
use bevy::mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy::mesh::{Mesh, VertexAttributeValues};
use bevy::prelude::*;
use bevy_pca_body::core::vertex_errors;
use bevy_pca_body::geometry::{DEFAULT_LOD_RATIOS, NormalScratch, RenderLayout};
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{
    BodyLod, BodyLodMeshes, BodyModelPlugin, BodyRender, BodyShape, BodyShapeMesh, BodySkeleton,
    BodySkeletonJoints,
};
use bevy_pca_body::rig::lowest_y;

mod common;

use common::{ASSETS, headless_app, load_model, model_of, settle};

fn shipped_app(plugin: BodyModelPlugin) -> (App, Handle<BodyModel>) {
    let mut app = headless_app(ASSETS, plugin);
    let handle = load_model(&mut app, "bodies/makehuman.pcabody");
    (app, handle)
}

fn weights_of(app: &App, entity: Entity) -> Vec<f32> {
    app.world()
        .get::<MorphWeights>(entity)
        .unwrap()
        .weights()
        .to_vec()
}

/// normalize(n̄ + Σ w_t δn_t) at every vertex of `mesh`: the normals a GPU draws for these
/// weights.
fn blended_normals(mesh: &Mesh, weights: &[f32]) -> Vec<Vec3> {
    let Some(VertexAttributeValues::Float32x3(base)) = mesh.attribute(Mesh::ATTRIBUTE_NORMAL)
    else {
        panic!("normals");
    };
    let targets = mesh.get_morph_targets().expect("morph targets");
    let n = base.len();
    base.iter()
        .enumerate()
        .map(|(v, b)| {
            let mut normal = Vec3::from(*b);
            for (t, w) in weights.iter().enumerate() {
                normal += *w * targets[t * n + v].normal;
            }
            normal.normalize()
        })
        .collect()
}

/// base + Σ w_t δ_t at every vertex of `mesh`: the positions a GPU draws for these weights.
fn blended_positions(mesh: &Mesh, weights: &[f32]) -> Vec<[f32; 3]> {
    let Some(VertexAttributeValues::Float32x3(base)) = mesh.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        panic!("positions");
    };
    let targets = mesh.get_morph_targets().expect("morph targets");
    let n = base.len();
    assert_eq!(
        targets.len(),
        weights.len() * n,
        "target-major, one per weight"
    );
    base.iter()
        .enumerate()
        .map(|(v, p)| {
            let mut p = Vec3::from(*p);
            for (t, w) in weights.iter().enumerate() {
                p += *w * targets[t * n + v].position;
            }
            p.to_array()
        })
        .collect()
}

#[test]
fn shared_bodies_draw_one_mesh_whose_blend_is_each_body_and_reshape_by_weights_only() {
    let (mut app, handle) = shipped_app(BodyModelPlugin::default().with_lod_ratios([]));
    let model = model_of(&app, &handle);
    let m = model.component_count();
    let bodies: Vec<Entity> = (0..3)
        .map(|seed| {
            let shape = BodyShape::sample(handle.clone(), seed, m, Some(3.0)).unwrap();
            app.world_mut().spawn((shape, BodyRender::SharedMesh)).id()
        })
        .collect();
    let own = app
        .world_mut()
        .spawn(BodyShape::sample(handle.clone(), 9, m, Some(3.0)).unwrap())
        .id();
    settle(&mut app);
    let mesh_of =
        |app: &App, e: Entity| app.world().get::<BodyShapeMesh>(e).unwrap().mesh().clone();
    let shared = mesh_of(&app, bodies[0]);
    for &body in &bodies {
        let record = app.world().get::<BodyShapeMesh>(body).unwrap();
        assert!(record.is_shared());
        assert_eq!(
            mesh_of(&app, body),
            shared,
            "one mesh for every shared body"
        );
        assert!(matches!(
            app.world().get::<MeshMorphWeights>(body),
            Some(MeshMorphWeights::Reference(e)) if *e == body
        ));
        assert!(app.world().get::<Aabb>(body).is_some());
    }
    assert!(!app.world().get::<BodyShapeMesh>(own).unwrap().is_shared());
    assert_ne!(mesh_of(&app, own), shared);
    assert!(app.world().get::<MorphWeights>(own).is_none());

    // what the GPU blends is the model's body, at every render vertex
    let layout = RenderLayout::new(model.topology());
    let check = |app: &App, body: Entity| {
        let coefficients = app
            .world()
            .get::<BodyShape>(body)
            .unwrap()
            .coefficients
            .clone();
        let weights = weights_of(app, body);
        assert_eq!(weights.len(), m);
        assert_eq!(&weights[..coefficients.len()], &coefficients[..]);
        let mesh = app.world().resource::<Assets<Mesh>>().get(&shared).unwrap();
        let expected = model.evaluate_to_vec(&coefficients).unwrap();
        let expected: Vec<[f32; 3]> = layout
            .render_to_model
            .iter()
            .map(|&v| expected[v as usize])
            .collect();
        let (_, error, _) = vertex_errors(&blended_positions(mesh, &weights), &expected);
        assert!(error < 1e-5, "blended against evaluated: {error} m");
    };
    for &body in &bodies {
        check(&app, body);
    }

    // a reshape writes the weights and leaves the shared mesh alone
    let mut events = Vec::new();
    app.world_mut()
        .get_mut::<BodyShape>(bodies[1])
        .unwrap()
        .coefficients = vec![2.0, -1.5, 0.5];
    app.update();
    let messages = app.world().resource::<Messages<AssetEvent<Mesh>>>();
    events.extend(messages.iter_current_update_messages().cloned());
    assert!(
        !events.contains(&AssetEvent::Modified { id: shared.id() }),
        "the shared mesh is never rewritten"
    );
    check(&app, bodies[1]);
    let before = weights_of(&app, bodies[2]);
    // bad coefficients keep the last good weights
    app.world_mut()
        .get_mut::<BodyShape>(bodies[2])
        .unwrap()
        .coefficients = vec![f32::NAN];
    app.update();
    assert_eq!(weights_of(&app, bodies[2]), before);
}

#[test]
fn shared_levels_of_detail_and_skeletons_follow_the_shape() {
    let (mut app, handle) = shipped_app(BodyModelPlugin::default());
    let model = model_of(&app, &handle);
    let m = model.component_count();
    let body = app
        .world_mut()
        .spawn((
            BodyShape::sample(handle.clone(), 4, m, Some(3.0)).unwrap(),
            BodyRender::SharedMesh,
            BodyLod::default(),
            BodySkeleton,
        ))
        .id();
    let other = app
        .world_mut()
        .spawn((
            BodyShape::sample(handle.clone(), 5, m, Some(3.0)).unwrap(),
            BodyRender::SharedMesh,
            BodyLod::default(),
            BodySkeleton,
        ))
        .id();
    let unrigged = app
        .world_mut()
        .spawn((
            BodyShape::sample(handle.clone(), 6, m, Some(3.0)).unwrap(),
            BodyRender::SharedMesh,
            BodyLod::default(),
        ))
        .id();
    settle(&mut app);
    // without a skeleton: the meshes without skin attributes (a skinned pipeline would want a
    // SkinnedMesh); given one later, the body is built again on the skinned meshes
    let plain = app.world().get::<Mesh3d>(unrigged).unwrap().0.clone();
    let mesh = app.world().resource::<Assets<Mesh>>().get(&plain).unwrap();
    assert!(mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX).is_none());
    app.world_mut().entity_mut(unrigged).insert(BodySkeleton);
    for _ in 0..4 {
        app.update();
    }
    assert!(app.world().get::<SkinnedMesh>(unrigged).is_some());
    assert_eq!(
        app.world().get::<Mesh3d>(unrigged).unwrap().0,
        app.world().get::<Mesh3d>(body).unwrap().0
    );
    let children = |e: Entity| -> Vec<Entity> {
        let levels = app.world().get::<BodyLodMeshes>(e).unwrap();
        levels.entities().map(|(_, child)| child).collect()
    };
    let (levels, others) = (children(body), children(other));
    assert_eq!(levels.len(), 3);
    let weights = weights_of(&app, body);
    let mesh_of = |e: Entity| app.world().get::<Mesh3d>(e).unwrap().0.clone();
    let lods = model
        .levels_of_detail(&RenderLayout::new(model.topology()), &DEFAULT_LOD_RATIOS)
        .unwrap();
    for (level_number, (&entity, &twin)) in levels.iter().zip(&others).enumerate() {
        let handle = mesh_of(entity);
        assert_eq!(handle, mesh_of(twin), "level meshes are shared too");
        assert!(matches!(
            app.world().get::<MeshMorphWeights>(entity),
            Some(MeshMorphWeights::Reference(e)) if *e == body
        ));
        let mesh = app.world().resource::<Assets<Mesh>>().get(&handle).unwrap();
        assert!(mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX).is_some());
        let skin = app
            .world()
            .get::<SkinnedMesh>(entity)
            .expect("levels skinned");
        assert_eq!(skin.joints.len(), 53);
        // the level's blend is the body at each of the level's own vertices (positions exact)
        let blended = blended_positions(mesh, &weights);
        let full = model
            .evaluate_to_vec(&app.world().get::<BodyShape>(body).unwrap().coefficients)
            .unwrap();
        let level = level_number + 1;
        let lod = &lods[level - 1];
        let at_level: Vec<[f32; 3]> = lod
            .model_vertices
            .iter()
            .map(|&v| full[v as usize])
            .collect();
        let expected: Vec<[f32; 3]> = lod
            .render
            .render_to_model
            .iter()
            .map(|&local| at_level[local as usize])
            .collect();
        let worst = vertex_errors(&blended, &expected).1;
        assert!(worst < 1e-5, "level {level}: a vertex is {worst} m off");
        // and its normals are linearised ones that follow the shape: far nearer the body's
        // exact normals (the level's solver) than the mean body's normals are
        let mut exact = vec![[0.0; 3]; at_level.len()];
        lod.normals
            .compute(&at_level, &mut NormalScratch::default(), &mut exact);
        let (blended, base) = (blended_normals(mesh, &weights), blended_normals(mesh, &[]));
        let median_angle = |normals: &[Vec3]| {
            let mut angles: Vec<f32> = normals
                .iter()
                .zip(&lod.render.render_to_model)
                .map(|(n, &local)| {
                    n.angle_between(Vec3::from(exact[local as usize]))
                        .to_degrees()
                })
                .collect();
            angles.sort_by(f32::total_cmp);
            angles[angles.len() / 2]
        };
        let (blend_error, base_error) = (median_angle(&blended), median_angle(&base));
        assert!(
            blend_error <= 1.0 && blend_error <= 0.3 * base_error,
            "level {level}: blended normals {blend_error}° from the exact ones (the mean's: {base_error}°)"
        );
    }
    // the skeleton follows a reshape: new inverse bind poses in the same frame
    let joints = app.world().get::<BodySkeletonJoints>(body).unwrap();
    let inverse = joints.inverse_bindposes().clone();
    let read = |app: &App| {
        app.world()
            .resource::<Assets<SkinnedMeshInverseBindposes>>()
            .get(&inverse)
            .unwrap()
            .to_vec()
    };
    let before = read(&app);
    app.world_mut()
        .get_mut::<BodyShape>(body)
        .unwrap()
        .coefficients = vec![3.0, 2.0];
    app.update();
    assert_ne!(read(&app), before, "the bind poses follow the new shape");
}

#[test]
fn switching_the_render_path_rebuilds_the_body() {
    let (mut app, handle) = shipped_app(BodyModelPlugin::default().with_lod_ratios([]));
    let body = app
        .world_mut()
        .spawn((
            BodyShape::new(handle.clone(), vec![1.0, 2.0]),
            BodyRender::SharedMesh,
        ))
        .id();
    settle(&mut app);
    let shared = app
        .world()
        .get::<BodyShapeMesh>(body)
        .unwrap()
        .mesh()
        .clone();
    assert!(app.world().get::<MorphWeights>(body).is_some());
    app.world_mut().entity_mut(body).insert(BodyRender::OwnMesh);
    settle(&mut app);
    let record = app.world().get::<BodyShapeMesh>(body).unwrap();
    assert!(!record.is_shared());
    assert_ne!(record.mesh(), &shared);
    assert!(app.world().get::<MorphWeights>(body).is_none());
    assert!(app.world().get::<MeshMorphWeights>(body).is_none());
    // and back, by removing it under a plugin whose default is the shared mesh
    let (mut app, handle) = shipped_app(
        BodyModelPlugin::default()
            .with_lod_ratios([])
            .with_render(BodyRender::SharedMesh),
    );
    let body = app
        .world_mut()
        .spawn((BodyShape::mean(handle), BodyRender::OwnMesh))
        .id();
    settle(&mut app);
    assert!(!app.world().get::<BodyShapeMesh>(body).unwrap().is_shared());
    app.world_mut().entity_mut(body).remove::<BodyRender>();
    settle(&mut app);
    assert!(app.world().get::<BodyShapeMesh>(body).unwrap().is_shared());
}

#[test]
fn the_ground_offset_of_shared_skeleton_bodies_is_their_lowest_vertex() {
    let (mut app, handle) = shipped_app(BodyModelPlugin::default().with_lod_ratios([]));
    let model = model_of(&app, &handle);
    let m = model.component_count();
    // random bodies within ±3 σ, and each component alone at ±3 σ
    let mut bodies = model.sample(21, 40, Some(3.0)).unwrap();
    for i in 0..m {
        for s in [3.0, -3.0] {
            let mut c = vec![0.0; m];
            c[i] = s;
            bodies.push(c);
        }
    }
    let entities: Vec<Entity> = bodies
        .iter()
        .map(|c| {
            let shape = BodyShape::new(handle.clone(), c.clone());
            app.world_mut()
                .spawn((shape, BodyRender::SharedMesh, BodySkeleton))
                .id()
        })
        .collect();
    settle(&mut app);
    for (c, &e) in bodies.iter().zip(&entities) {
        let lowest = app.world().get::<BodyShapeMesh>(e).unwrap().lowest();
        let full = lowest_y(&model.evaluate_to_vec(c).unwrap());
        assert!(
            (lowest - full).abs() < 1e-6,
            "{c:?}: {lowest} against {full}"
        );
    }
}

#[test]
fn a_model_with_more_components_than_morph_targets_falls_back_to_own_meshes() {
    use bevy_pca_body::model::{BuildOptions, ComponentSelection, build_model};
    // a synthetic model with 257 components (Bevy allows 256 morph targets): the fifth one
    // repeated with a tiny σ
    let model = build_model(
        &common::set(20, 3),
        &BuildOptions::default().components(ComponentSelection::Count(5)),
        &mut |_| {},
    )
    .unwrap();
    let mut parts = model.into_parts();
    let row = parts.basis.len() / parts.std_devs.len();
    let last = parts.basis[parts.basis.len() - row..].to_vec();
    while parts.std_devs.len() < 257 {
        parts.basis.extend_from_slice(&last);
        parts.std_devs.push(1e-6);
        parts.explained_variance.push(0.0);
    }
    let model = BodyModel::from_parts(parts).unwrap();
    assert_eq!(model.component_count(), 257);
    let dir = tempfile::tempdir().unwrap();
    bevy_pca_body::io::write_model(&dir.path().join("many.pcabody"), &model).unwrap();
    let mut app = headless_app(
        dir.path().to_str().unwrap(),
        BodyModelPlugin::default().with_render(BodyRender::SharedMesh),
    );
    let handle: Handle<BodyModel> = app.world().resource::<AssetServer>().load("many.pcabody");
    let body = app
        .world_mut()
        .spawn(BodyShape::new(handle, vec![1.0, -0.5]))
        .id();
    for _ in 0..2000 {
        app.update();
        if app.world().get::<BodyShapeMesh>(body).is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let record = app.world().get::<BodyShapeMesh>(body).expect("built");
    assert!(!record.is_shared(), "too many targets: its own mesh");
    assert!(app.world().get::<MorphWeights>(body).is_none());
    let mesh = app
        .world()
        .resource::<Assets<Mesh>>()
        .get(record.mesh())
        .unwrap();
    assert!(!mesh.has_morph_targets());
    // and it keeps working: a reshape rewrites its own mesh
    let positions = |app: &App| {
        let handle = app
            .world()
            .get::<BodyShapeMesh>(body)
            .unwrap()
            .mesh()
            .clone();
        let mesh = app.world().resource::<Assets<Mesh>>().get(&handle).unwrap();
        match mesh.attribute(Mesh::ATTRIBUTE_POSITION) {
            Some(VertexAttributeValues::Float32x3(p)) => p.clone(),
            _ => panic!("positions"),
        }
    };
    let before = positions(&app);
    app.world_mut()
        .get_mut::<BodyShape>(body)
        .unwrap()
        .coefficients = vec![2.0];
    app.update();
    assert_ne!(positions(&app), before);
}

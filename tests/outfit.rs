//! Dressed bodies in a headless app: items shaped with their body in the same frame, the body's
//! covered faces hidden, items kept through rebuilds, bound to the body's joints.

mod common;

use bevy::asset::{AssetServer, Assets, Handle};
use bevy::mesh::skinning::SkinnedMesh;
use bevy::mesh::{Mesh, Mesh3d, VertexAttributeValues};
use bevy::prelude::*;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::{
    BodyItem, BodyItemOf, BodyLod, BodyModelPlugin, BodyOutfit, BodyOutfitMeshes, BodyShape,
    BodyShapeMesh, BodySkeleton,
};
use bevy_pca_body::proxy::{CoverBand, PushOut, covered_skin, outfit_mask, outfit_mask_with};

use common::{ASSETS, headless_app, load_model, model_of, settle, update_until};

const SUIT: &str = "items/clothes/male_worksuit01/male_worksuit01.mhclo";
const HAIR: &str = "items/hair/long01/long01.mhclo";

fn load_item(app: &mut App, path: &str) -> Handle<BodyItem> {
    let handle: Handle<BodyItem> = app.world().resource::<AssetServer>().load(path.to_string());
    let h = handle.clone();
    update_until(app, 2000, move |app| {
        app.world().resource::<Assets<BodyItem>>().contains(&h)
    });
    handle
}

fn positions(app: &App, mesh: &Handle<Mesh>) -> Vec<[f32; 3]> {
    let mesh = app.world().resource::<Assets<Mesh>>().get(mesh).unwrap();
    match mesh.attribute(Mesh::ATTRIBUTE_POSITION) {
        Some(VertexAttributeValues::Float32x3(p)) => p.clone(),
        _ => panic!("no positions"),
    }
}

fn index_count(app: &App, mesh: &Handle<Mesh>) -> usize {
    let mesh = app.world().resource::<Assets<Mesh>>().get(mesh).unwrap();
    mesh.indices().map_or(0, |i| i.len())
}

/// The item entities of `body` with their items, in outfit order.
fn worn(app: &App, body: Entity) -> Vec<(Entity, Handle<Mesh>, Handle<BodyItem>)> {
    let state = app.world().get::<BodyOutfitMeshes>(body).unwrap();
    let outfit = app.world().get::<BodyOutfit>(body).unwrap();
    state
        .entities()
        .map(|e| {
            let of = app.world().get::<BodyItemOf>(e).unwrap();
            assert_eq!(of.body, body);
            let handle = outfit
                .items
                .iter()
                .find(|h| h.id() == of.item)
                .unwrap()
                .clone();
            (e, app.world().get::<Mesh3d>(e).unwrap().0.clone(), handle)
        })
        .collect()
}

/// Every item mesh of `body` holds MakeHuman's fit of its item on the body with `coefficients`
/// (to 1e-5 m).
fn check_items_fit(app: &App, body: Entity, model: &BodyModel, coefficients: &[f32]) {
    check_items_fit_within(app, body, model, coefficients, 1e-5);
}

/// Every item mesh of `body` lies within `tolerance` (metres) of MakeHuman's fit of its item on
/// the body with `coefficients` (a pushed-out garment moves up to a few centimetres).
fn check_items_fit_within(
    app: &App,
    body: Entity,
    model: &BodyModel,
    coefficients: &[f32],
    tolerance: f32,
) {
    let base = model.evaluate_base(coefficients).unwrap();
    for (entity, mesh, handle) in worn(app, body) {
        let items = app.world().resource::<Assets<BodyItem>>();
        let item = items.get(&handle).unwrap();
        let expected = item.proxy().evaluate_to_vec(&base).unwrap();
        let drawn = positions(app, &mesh);
        assert_eq!(drawn.len(), item.render_vertices().len());
        for (p, &v) in drawn.iter().zip(item.render_vertices()) {
            let e = expected[v as usize];
            let d = (0..3).map(|k| (p[k] - e[k]).powi(2)).sum::<f32>().sqrt();
            assert!(
                d <= tolerance,
                "{entity} ({}): {d} m off",
                item.proxy().name()
            );
        }
    }
}

#[test]
fn items_follow_every_reshape_in_the_same_frame_and_hide_the_body_under_them() {
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let model = load_model(&mut app, "bodies/makehuman.pcabody");
    let (suit, hair) = (load_item(&mut app, SUIT), load_item(&mut app, HAIR));
    let naked = app
        .world_mut()
        .spawn(BodyShape::new(model.clone(), vec![1.0, -0.5]))
        .id();
    let dressed = app
        .world_mut()
        .spawn((
            BodyShape::new(model.clone(), vec![1.0, -0.5]),
            // MakeHuman's fit and hiding exactly (no push-out, only the items' own
            // `delete_verts` hidden), to compare with the plain formula
            BodyOutfit::new([suit.clone(), hair.clone()])
                .with_push_out(None)
                .with_hide_covered(false),
        ))
        .id();
    settle(&mut app);
    let m = model_of(&app, &model);
    assert_eq!(worn(&app, dressed).len(), 2);
    check_items_fit(&app, dressed, &m, &[1.0, -0.5]);
    let mesh_of =
        |app: &App, e: Entity| app.world().get::<BodyShapeMesh>(e).unwrap().mesh().clone();
    let (naked_mesh, dressed_mesh) = (mesh_of(&app, naked), mesh_of(&app, dressed));
    // the faces MakeHuman's rule hides are left out, the others drawn
    let items = app.world().resource::<Assets<BodyItem>>();
    let proxies = [
        items.get(&suit).unwrap().proxy(),
        items.get(&hair).unwrap().proxy(),
    ];
    let mask = outfit_mask(m.topology(), m.base_vertex_count(), &proxies);
    let drawn_triangles: usize = m
        .topology()
        .faces()
        .zip(&mask.body_faces)
        .filter(|(_, drawn)| **drawn)
        .map(|((_, arity), _)| arity - 2)
        .sum();
    assert!(
        mask.hidden_body_faces() > 2000,
        "{}",
        mask.hidden_body_faces()
    );
    assert_eq!(index_count(&app, &dressed_mesh), 3 * drawn_triangles);
    assert_eq!(
        index_count(&app, &naked_mesh),
        3 * m.topology().triangles().len()
    );
    // one update: the body and its items change together
    let coefficients = vec![-2.0, 1.5, 0.5];
    app.world_mut()
        .get_mut::<BodyShape>(dressed)
        .unwrap()
        .coefficients = coefficients.clone();
    app.update();
    let body_now = positions(&app, &dressed_mesh);
    let expected_body = m.evaluate_to_vec(&coefficients).unwrap();
    let lowest = |p: &[[f32; 3]]| p.iter().map(|v| v[1]).fold(f32::MAX, f32::min);
    assert!((lowest(&body_now) - lowest(&expected_body)).abs() < 1e-5);
    check_items_fit(&app, dressed, &m, &coefficients);
    // taking the hair off despawns its entity, keeps the suit's
    let before = worn(&app, dressed);
    app.world_mut()
        .get_mut::<BodyOutfit>(dressed)
        .unwrap()
        .items = vec![suit.clone()];
    settle(&mut app);
    let after = worn(&app, dressed);
    assert_eq!(after.len(), 1);
    assert_eq!(after[0].0, before[0].0, "the suit's entity is kept");
    assert!(
        app.world().get_entity(before[1].0).is_err(),
        "the hair's is gone"
    );
    // undressing brings the whole body back
    app.world_mut().entity_mut(dressed).remove::<BodyOutfit>();
    settle(&mut app);
    assert!(app.world().get_entity(after[0].0).is_err());
    assert!(app.world().get::<BodyOutfitMeshes>(dressed).is_none());
    assert_eq!(
        index_count(&app, &dressed_mesh),
        index_count(&app, &naked_mesh),
        "every face drawn again"
    );
    app.world_mut()
        .entity_mut(dressed)
        .insert(BodyOutfit::new([suit.clone()]));
    settle(&mut app);
    assert_eq!(worn(&app, dressed).len(), 1);
}

#[test]
fn items_live_through_rebuilds_and_are_skinned_by_the_body_joints() {
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let model = load_model(&mut app, "bodies/makehuman.pcabody");
    let suit = load_item(&mut app, SUIT);
    let body = app
        .world_mut()
        .spawn((
            BodyShape::new(model.clone(), vec![0.5]),
            BodySkeleton,
            BodyOutfit::new([suit]).with_push_out(None),
        ))
        .id();
    settle(&mut app);
    let item = worn(&app, body)[0].0;
    let skin_of = |app: &App, e: Entity| app.world().get::<SkinnedMesh>(e).cloned();
    let body_skin = skin_of(&app, body).expect("the body is skinned");
    let item_skin = skin_of(&app, item).expect("the item is skinned");
    assert_eq!(item_skin.joints, body_skin.joints);
    assert_eq!(item_skin.inverse_bindposes, body_skin.inverse_bindposes);
    let mesh = worn(&app, body)[0].1.clone();
    {
        let meshes = app.world().resource::<Assets<Mesh>>();
        let m = meshes.get(&mesh).unwrap();
        assert!(m.attribute(Mesh::ATTRIBUTE_JOINT_INDEX).is_some());
        assert!(m.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT).is_some());
    }
    // a change of level of detail rebuilds the body: the item entity stays, fitted again
    let old_mesh = app
        .world()
        .get::<BodyShapeMesh>(body)
        .unwrap()
        .mesh()
        .clone();
    app.world_mut().entity_mut(body).insert(BodyLod::default());
    settle(&mut app);
    let new_mesh = app
        .world()
        .get::<BodyShapeMesh>(body)
        .unwrap()
        .mesh()
        .clone();
    assert_ne!(old_mesh, new_mesh, "the body was rebuilt");
    assert_eq!(
        worn(&app, body)[0].0,
        item,
        "the item entity lived through it"
    );
    let m = model_of(&app, &model);
    check_items_fit(&app, body, &m, &[0.5]);
    let body_skin = skin_of(&app, body).unwrap();
    assert_eq!(skin_of(&app, item).unwrap().joints, body_skin.joints);
    assert_eq!(
        skin_of(&app, item).unwrap().inverse_bindposes,
        body_skin.inverse_bindposes
    );
}

#[test]
fn shared_mesh_bodies_wear_shared_item_meshes_weighted_by_the_body() {
    use bevy::mesh::morph::MeshMorphWeights;
    use bevy_pca_body::plugin::BodyRender;
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let model = load_model(&mut app, "bodies/makehuman.pcabody");
    let suit = load_item(&mut app, SUIT);
    let bodies: Vec<Entity> = (0..2)
        .map(|i| {
            app.world_mut()
                .spawn((
                    BodyShape::new(model.clone(), vec![i as f32, 1.0]),
                    BodyRender::SharedMesh,
                    BodyOutfit::new([suit.clone()]).with_push_out(None),
                ))
                .id()
        })
        .collect();
    settle(&mut app);
    let items: Vec<_> = bodies.iter().map(|&b| worn(&app, b)[0].clone()).collect();
    assert_eq!(items[0].1, items[1].1, "one item mesh for every body");
    // the shared body mesh is every body's: a dressed body draws one copy of it without the
    // faces the suit hides, shared by the bodies that wear the suit
    let drawn: Vec<Handle<Mesh>> = bodies
        .iter()
        .map(|&b| app.world().get::<Mesh3d>(b).unwrap().0.clone())
        .collect();
    let shared = app
        .world()
        .get::<BodyShapeMesh>(bodies[0])
        .unwrap()
        .mesh()
        .clone();
    assert_eq!(drawn[0], drawn[1]);
    assert_ne!(drawn[0], shared);
    {
        let meshes = app.world().resource::<Assets<Mesh>>();
        assert!(meshes.get(&drawn[0]).unwrap().has_morph_targets());
    }
    let m = model_of(&app, &model);
    let suit_item = app
        .world()
        .resource::<Assets<BodyItem>>()
        .get(&suit)
        .unwrap()
        .proxy()
        .clone();
    // (the suit hides its `delete_verts` and the skin it covers closely, the default)
    let mean = m.evaluate_base(&[]).unwrap();
    let cover = covered_skin(
        m.mean(),
        &suit_item.evaluate_to_vec(&mean).unwrap(),
        suit_item.topology(),
        CoverBand::GARMENT,
    );
    let mask = outfit_mask_with(
        m.topology(),
        m.base_vertex_count(),
        &[&suit_item],
        &[&cover],
    );
    assert!(
        mask.hidden_body_faces()
            > outfit_mask(m.topology(), m.base_vertex_count(), &[&suit_item]).hidden_body_faces()
    );
    let drawn_triangles: usize = m
        .topology()
        .faces()
        .zip(&mask.body_faces)
        .filter(|(_, d)| **d)
        .map(|((_, arity), _)| arity - 2)
        .sum();
    assert_eq!(index_count(&app, &drawn[0]), 3 * drawn_triangles);
    assert_eq!(
        index_count(&app, &shared),
        3 * m.topology().triangles().len()
    );
    for (&body, (entity, mesh, _)) in bodies.iter().zip(&items) {
        match app.world().get::<MeshMorphWeights>(*entity) {
            Some(MeshMorphWeights::Reference(of)) => assert_eq!(*of, body),
            other => panic!("the item draws the body's weights, got {other:?}"),
        }
        let meshes = app.world().resource::<Assets<Mesh>>();
        assert!(meshes.get(mesh).unwrap().has_morph_targets());
    }
    // switched to its own mesh, the same entity gets a mesh of its own, fitted on the CPU
    app.world_mut()
        .entity_mut(bodies[0])
        .insert(BodyRender::OwnMesh);
    settle(&mut app);
    let own = worn(&app, bodies[0]);
    assert_eq!(
        own[0].0, items[0].0,
        "the item entity lived through the change of path"
    );
    assert_ne!(own[0].1, items[0].1);
    assert!(app.world().get::<MeshMorphWeights>(own[0].0).is_none());
    check_items_fit(&app, bodies[0], &m, &[0.0, 1.0]);
    // undressed, the shared body draws the shared mesh again, and the copy nobody draws goes
    let copy = drawn[0].id();
    drop(drawn);
    app.world_mut().entity_mut(bodies[1]).remove::<BodyOutfit>();
    settle(&mut app);
    assert_eq!(app.world().get::<Mesh3d>(bodies[1]).unwrap().0, shared);
    assert!(
        app.world().resource::<Assets<Mesh>>().get(copy).is_none(),
        "an unused copy of the shared mesh (and its morph targets) is dropped"
    );
}

#[test]
fn the_loader_reads_an_items_mesh_material_and_texture_through_the_asset_system() {
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let eyes = load_item(&mut app, "items/eyes/low-poly/low-poly.mhclo");
    let suit = load_item(&mut app, SUIT);
    let items = app.world().resource::<Assets<BodyItem>>();
    let eyes = items.get(&eyes).unwrap();
    assert_eq!(
        eyes.texture().map(|t| t.to_string()).as_deref(),
        Some("items/eyes/materials/brown_eye.png"),
        "the eye texture is shipped"
    );
    let suit = items.get(&suit).unwrap();
    assert_eq!(suit.texture(), None, "the suit's texture is not shipped");
    let material = suit.proxy().material().unwrap();
    assert_eq!(material.diffuse_color, [1.0, 1.0, 1.0]);
    assert_eq!(suit.proxy().vertex_count(), 3763);
    assert_eq!(suit.proxy().delete_verts().len(), 2868);
}

#[test]
fn mesh_uvs_follow_bevys_convention_top_down() {
    // OBJ (and the model) count v up from the image's bottom, Bevy down from its top: a texture
    // drawn without the flip lands upside down (the eyes' irises missed the eyes)
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let model = load_model(&mut app, "bodies/makehuman.pcabody");
    let eyes = load_item(&mut app, "items/eyes/low-poly/low-poly.mhclo");
    let body = app
        .world_mut()
        .spawn((
            BodyShape::mean(model.clone()),
            BodyOutfit::new([eyes.clone()]),
        ))
        .id();
    settle(&mut app);
    let m = model_of(&app, &model);
    let sorted_set = |uvs: &mut Vec<[f32; 2]>| {
        uvs.sort_by(|a, b| a.partial_cmp(b).unwrap());
        uvs.dedup();
    };
    let uvs_of = |app: &App, mesh: &Handle<Mesh>| -> Vec<[f32; 2]> {
        let meshes = app.world().resource::<Assets<Mesh>>();
        match meshes.get(mesh).unwrap().attribute(Mesh::ATTRIBUTE_UV_0) {
            Some(VertexAttributeValues::Float32x2(uv)) => uv.clone(),
            _ => panic!("no UVs"),
        }
    };
    let flipped =
        |uvs: &[[f32; 2]]| -> Vec<[f32; 2]> { uvs.iter().map(|&[u, v]| [u, 1.0 - v]).collect() };
    let body_mesh = app
        .world()
        .get::<BodyShapeMesh>(body)
        .unwrap()
        .mesh()
        .clone();
    let (mut drawn, mut expected) = (uvs_of(&app, &body_mesh), flipped(&m.topology().uvs));
    sorted_set(&mut drawn);
    sorted_set(&mut expected);
    assert_eq!(drawn, expected);
    let item_mesh = worn(&app, body)[0].1.clone();
    let items = app.world().resource::<Assets<BodyItem>>();
    let (mut drawn, mut expected) = (
        uvs_of(&app, &item_mesh),
        flipped(&items.get(&eyes).unwrap().proxy().topology().uvs),
    );
    sorted_set(&mut drawn);
    sorted_set(&mut expected);
    assert_eq!(drawn, expected);
}

#[test]
fn garments_are_pushed_out_of_the_drawn_skin_and_nothing_else_moves() {
    use bevy_pca_body::proxy::BodySurface;
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let model = load_model(&mut app, "bodies/makehuman.pcabody");
    let suit = load_item(
        &mut app,
        "items/clothes/female_sportsuit01/female_sportsuit01.mhclo",
    );
    let hair = load_item(&mut app, HAIR);
    let coefficients = vec![2.0, -1.0, 1.0];
    let body = app
        .world_mut()
        .spawn((
            BodyShape::new(model.clone(), coefficients.clone()),
            BodyOutfit::new([suit.clone(), hair.clone()]),
        ))
        .id();
    let shared_body = app
        .world_mut()
        .spawn((
            BodyShape::new(model.clone(), coefficients.clone()),
            bevy_pca_body::plugin::BodyRender::SharedMesh,
            BodyOutfit::new([suit.clone()]),
        ))
        .id();
    settle(&mut app);
    let m = model_of(&app, &model);
    let n = m.vertex_count();
    let base = m.evaluate_base(&coefficients).unwrap();
    let mean = m.evaluate_base(&[]).unwrap();
    let items = app.world().resource::<Assets<BodyItem>>();
    let (suit_item, hair_item) = (items.get(&suit).unwrap(), items.get(&hair).unwrap());
    // the suit hides the skin it covers closely too (hair hides nothing)
    let suit_on_mean = suit_item.proxy().evaluate_to_vec(&mean).unwrap();
    let cover = covered_skin(
        m.mean(),
        &suit_on_mean,
        suit_item.proxy().topology(),
        CoverBand::GARMENT,
    );
    let mask = outfit_mask_with(
        m.topology(),
        m.base_vertex_count(),
        &[suit_item.proxy(), hair_item.proxy()],
        &[&cover, &[]],
    );
    // the own mesh: pushed in its own shape, exactly as `PushOut` does it
    let push = PushOut::new(m.mean(), m.topology(), &suit_on_mean);
    let mut expected = suit_item.proxy().evaluate_to_vec(&base).unwrap();
    push.apply(&base[..n], &mask.body_faces, &mut expected, 0.002);
    let own = positions(&app, &worn(&app, body)[0].1);
    for (p, &v) in own.iter().zip(suit_item.render_vertices()) {
        let e = expected[v as usize];
        assert!(
            (0..3).all(|k| (p[k] - e[k]).abs() < 1e-6),
            "{p:?} against {e:?}"
        );
    }
    // the shared mesh: the mean body's fit plus the one correction made over a set of bodies
    let alone = outfit_mask_with(
        m.topology(),
        m.base_vertex_count(),
        &[suit_item.proxy()],
        &[&cover],
    );
    let correction = push
        .shared_correction(suit_item.proxy(), &m, &alone.body_faces, 0.002)
        .unwrap();
    assert!(correction.iter().any(|d| d != &[0.0; 3]));
    let shared = positions(&app, &worn(&app, shared_body)[0].1);
    for (p, &v) in shared.iter().zip(suit_item.render_vertices()) {
        let (a, d) = (suit_on_mean[v as usize], correction[v as usize]);
        assert!((0..3).all(|k| (p[k] - a[k] - d[k]).abs() < 1e-6), "{p:?}");
    }
    let surface = BodySurface::new(&base[..m.vertex_count()], m.topology(), &mask.body_faces);
    let fit = suit_item.proxy().evaluate_to_vec(&base).unwrap();
    let before = surface.penetration(&fit, 1e-4);
    assert!(
        before.inside_drawn > 10,
        "MakeHuman's fit dips into the skin: {before:?}"
    );
    let worn = worn(&app, body);
    let (suit_mesh, hair_mesh) = (&worn[0].1, &worn[1].1);
    let drawn = positions(&app, suit_mesh);
    let at_items: Vec<[f32; 3]> = {
        let mut p = fit.clone();
        for (r, &v) in drawn.iter().zip(suit_item.render_vertices()) {
            p[v as usize] = *r;
        }
        p
    };
    let after = surface.penetration(&at_items, 1e-4);
    assert_eq!(after.inside_drawn, 0, "no skin through the suit: {after:?}");
    // only the vertices behind the skin moved, to just in front of it
    let moved = at_items.iter().zip(&fit).filter(|(a, b)| a != b).count();
    assert!(
        moved >= before.inside_drawn && moved <= 2 * before.inside_drawn,
        "{moved}"
    );
    // hair hides no skin: drawn as MakeHuman fits it
    let hair_fit = hair_item.proxy().evaluate_to_vec(&base).unwrap();
    for (p, &v) in positions(&app, hair_mesh)
        .iter()
        .zip(hair_item.render_vertices())
    {
        assert_eq!(*p, hair_fit[v as usize]);
    }
}

/// An item asset that changes (a hot reload, or a game replacing it) is made again on every
/// body that wears it, on both paths and with the push-out: nothing made from the old item (its
/// shared mesh, push-out binding or skin weights) is used for the new one.
#[test]
fn a_changed_item_is_made_again_on_every_body_that_wears_it() {
    use bevy_pca_body::plugin::BodyRender;
    const SHOES: &str = "items/clothes/shoes01/shoes01.mhclo";
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let model = load_model(&mut app, "bodies/makehuman.pcabody");
    let suit = load_item(&mut app, SUIT);
    let shoes = load_item(&mut app, SHOES);
    let spawn = |app: &mut App, render: BodyRender, push_out: Option<f32>| {
        app.world_mut()
            .spawn((
                BodyShape::new(model.clone(), vec![0.5, -1.0]),
                render,
                BodySkeleton,
                BodyOutfit::new([suit.clone()]).with_push_out(push_out),
            ))
            .id()
    };
    let exact = spawn(&mut app, BodyRender::OwnMesh, None);
    let pushed = spawn(&mut app, BodyRender::OwnMesh, Some(0.002));
    let shared = spawn(&mut app, BodyRender::SharedMesh, None);
    settle(&mut app);
    let suit_vertices = {
        let items = app.world().resource::<Assets<BodyItem>>();
        items.get(&suit).unwrap().render_vertices().len()
    };
    for body in [exact, pushed, shared] {
        assert_eq!(positions(&app, &worn(&app, body)[0].1).len(), suit_vertices);
    }
    // the suit's asset becomes the shoes
    let new_item = {
        let items = app.world().resource::<Assets<BodyItem>>();
        let shoes = items.get(&shoes).unwrap();
        BodyItem::new(shoes.proxy().clone(), None)
    };
    let shoe_vertices = new_item.render_vertices().len();
    assert_ne!(shoe_vertices, suit_vertices);
    app.world_mut()
        .resource_mut::<Assets<BodyItem>>()
        .insert(suit.id(), new_item)
        .unwrap();
    settle(&mut app);
    let m = model_of(&app, &model);
    check_items_fit(&app, exact, &m, &[0.5, -1.0]);
    for body in [pushed, shared] {
        let (_, mesh, _) = worn(&app, body)[0].clone();
        assert_eq!(positions(&app, &mesh).len(), shoe_vertices, "{body}");
    }
    // the pushed-out shoes: MakeHuman's fit, moved at most a few millimetres off the skin
    let base = m.evaluate_base(&[0.5, -1.0]).unwrap();
    let items = app.world().resource::<Assets<BodyItem>>();
    let item = items.get(&suit).unwrap();
    let fit = item.proxy().evaluate_to_vec(&base).unwrap();
    let drawn = positions(&app, &worn(&app, pushed)[0].1);
    for (p, &v) in drawn.iter().zip(item.render_vertices()) {
        let e = fit[v as usize];
        let d = (0..3).map(|k| (p[k] - e[k]).powi(2)).sum::<f32>().sqrt();
        assert!(d <= 0.02, "a shoe vertex {d} m off its fit");
    }
}

/// A body drawn at levels of detail wears its items at the same levels: the item entity in the
/// body's first range, a child entity per further level in the body level's range, each level
/// the item simplified at the body's ratio and pushed 2 mm out of the body's level (exactly as
/// the library's pieces give it), reshaped with the body in the same frame, skinned by its
/// joints; on the shared path the levels are shared meshes weighted by the body.
#[test]
fn items_are_drawn_at_the_bodys_levels_of_detail_each_pushed_out_of_its_level() {
    use bevy::camera::visibility::VisibilityRange;
    use bevy::mesh::morph::MeshMorphWeights;
    use bevy_pca_body::geometry::{DEFAULT_LOD_RATIOS, RenderLayout};
    use bevy_pca_body::plugin::{BodyLodMeshes, BodyRender};
    use bevy_pca_body::proxy::BodySurface;
    let mut app = headless_app(ASSETS, BodyModelPlugin::default());
    let model = load_model(&mut app, "bodies/makehuman.pcabody");
    let suit = load_item(&mut app, SUIT);
    let coefficients = vec![1.0, -0.5, 0.5];
    let spawn = |app: &mut App, lod: BodyLod, render: BodyRender| {
        app.world_mut()
            .spawn((
                BodyShape::new(model.clone(), coefficients.clone()),
                lod,
                render,
                BodySkeleton,
                BodyOutfit::new([suit.clone()]),
            ))
            .id()
    };
    let own = spawn(&mut app, BodyLod::default(), BodyRender::OwnMesh);
    let shared = spawn(&mut app, BodyLod::default(), BodyRender::SharedMesh);
    let fixed = spawn(&mut app, BodyLod::fixed(2), BodyRender::OwnMesh);
    settle(&mut app);
    let m = model_of(&app, &model);
    let n = m.vertex_count();
    let item = app
        .world()
        .resource::<Assets<BodyItem>>()
        .get(&suit)
        .unwrap()
        .proxy()
        .clone();
    let body_levels = m
        .levels_of_detail(&RenderLayout::new(m.topology()), &DEFAULT_LOD_RATIOS)
        .unwrap();
    let item_levels = item
        .levels_of_detail(&m, &RenderLayout::new(item.topology()), &DEFAULT_LOD_RATIOS)
        .unwrap();
    assert_eq!(item_levels.len(), 3);
    let mean = m.evaluate_base(&[]).unwrap();
    let on_mean = item.evaluate_to_vec(&mean).unwrap();
    let cover = covered_skin(m.mean(), &on_mean, item.topology(), CoverBand::GARMENT);
    let hidden = outfit_mask_with(m.topology(), m.base_vertex_count(), &[&item], &[&cover]).hidden;
    // what the plugin should draw at level l for the body with `c`, and whether skin shows
    let expected = |l: usize, c: &[f32]| {
        let (body, level) = (&body_levels[l - 1], &item_levels[l - 1]);
        let (triangles, topology) = (body.welded_triangles(), body.welded_topology());
        let drawn: Vec<bool> = triangles
            .iter()
            .map(|t| {
                t.iter()
                    .any(|&v| !hidden[body.model_vertices[v as usize] as usize])
            })
            .collect();
        let push = PushOut::new(&body.gather(m.mean()), &topology, &level.gather(&on_mean));
        let base = m.evaluate_base(c).unwrap();
        let body_now = body.gather(&base[..n]);
        let mut fit = level.gather(&item.evaluate_to_vec(&base).unwrap());
        push.apply(&body_now, &drawn, &mut fit, 0.002);
        let through = BodySurface::new(&body_now, &topology, &drawn)
            .penetration(&fit, 1e-4)
            .inside_drawn;
        (fit, through)
    };
    let check_level = |app: &App, mesh: &Handle<Mesh>, l: usize, c: &[f32]| {
        let (fit, through) = expected(l, c);
        assert_eq!(through, 0, "level {l}: skin through the suit");
        let level = &item_levels[l - 1];
        let drawn = positions(app, mesh);
        assert_eq!(drawn.len(), level.render.vertex_count(), "level {l}");
        for (p, &v) in drawn.iter().zip(&level.render.render_to_model) {
            let e = fit[v as usize];
            assert!(
                (0..3).all(|k| (p[k] - e[k]).abs() < 1e-6),
                "level {l}: {p:?} against {e:?}"
            );
        }
        assert_eq!(index_count(app, mesh), 3 * level.render.triangles.len());
    };
    // the own body: each of its levels has the item's, in the same range, skinned alike
    let levels_of = |app: &App, body: Entity| -> Vec<(usize, Entity)> {
        app.world()
            .get::<BodyLodMeshes>(body)
            .unwrap()
            .entities()
            .collect()
    };
    let items_of = |app: &App, body: Entity| -> (Entity, Vec<Entity>) {
        let state = app.world().get::<BodyOutfitMeshes>(body).unwrap();
        let item = state.entities().next().unwrap();
        (item, state.level_entities().collect())
    };
    // (VisibilityRange has no Debug: compared as its margins)
    let range = |app: &App, e: Entity| {
        app.world()
            .get::<VisibilityRange>(e)
            .map(|r| (r.start_margin.clone(), r.end_margin.clone(), r.use_aabb))
    };
    let (suit_entity, suit_levels) = items_of(&app, own);
    let body_levels_drawn = levels_of(&app, own);
    assert_eq!(suit_levels.len(), 3);
    assert_eq!(range(&app, suit_entity), range(&app, own));
    assert!(range(&app, own).is_some());
    let joints = |app: &App, e: Entity| app.world().get::<SkinnedMesh>(e).unwrap().joints.clone();
    for (&(l, body_level), &item_level) in body_levels_drawn.iter().zip(&suit_levels) {
        assert_eq!(
            range(&app, item_level),
            range(&app, body_level),
            "level {l}"
        );
        assert_eq!(app.world().get::<BodyItemOf>(item_level).unwrap().body, own);
        assert_eq!(joints(&app, item_level), joints(&app, own));
        let mesh = app.world().get::<Mesh3d>(item_level).unwrap().0.clone();
        check_level(&app, &mesh, l, &coefficients);
    }
    // one update reshapes the body's levels and the item's together
    let reshaped = vec![-1.5, 1.0, 0.0, 0.5];
    app.world_mut()
        .get_mut::<BodyShape>(own)
        .unwrap()
        .coefficients = reshaped.clone();
    app.update();
    for (&(l, _), &item_level) in body_levels_drawn.iter().zip(&suit_levels) {
        let mesh = app.world().get::<Mesh3d>(item_level).unwrap().0.clone();
        check_level(&app, &mesh, l, &reshaped);
    }
    // a body drawn at level 2 alone: the item entity draws the item's level 2, nothing else
    let (fixed_item, fixed_levels) = items_of(&app, fixed);
    assert!(fixed_levels.is_empty());
    assert!(range(&app, fixed_item).is_none());
    let mesh = app.world().get::<Mesh3d>(fixed_item).unwrap().0.clone();
    check_level(&app, &mesh, 2, &coefficients);
    // the shared body: its item levels are shared meshes weighted by the body's weights
    let (shared_item, shared_levels) = items_of(&app, shared);
    assert_eq!(shared_levels.len(), 3);
    for (l, &e) in (1..).zip(&shared_levels) {
        match app.world().get::<MeshMorphWeights>(e) {
            Some(MeshMorphWeights::Reference(of)) => assert_eq!(*of, shared),
            other => panic!("the item level draws the body's weights, got {other:?}"),
        }
        let mesh = app.world().get::<Mesh3d>(e).unwrap().0.clone();
        let meshes = app.world().resource::<Assets<Mesh>>();
        let mesh = meshes.get(&mesh).unwrap();
        assert!(mesh.has_morph_targets());
        assert_eq!(
            mesh.count_vertices(),
            item_levels[l - 1].render.vertex_count()
        );
    }
    assert_eq!(range(&app, shared_item), range(&app, shared));
    // dressed again (another item, on the shared path every item entity gets a new mesh): each
    // worn item keeps one entity per level, the old levels go
    let hair = load_item(&mut app, HAIR);
    app.world_mut()
        .get_mut::<BodyOutfit>(shared)
        .unwrap()
        .items
        .push(hair);
    settle(&mut app);
    let mut of_shared = app.world_mut().query::<&BodyItemOf>();
    let drawing = of_shared
        .iter(app.world())
        .filter(|of| of.body == shared)
        .count();
    assert_eq!(
        drawing,
        2 * 4,
        "two items at four levels, nothing left over"
    );
    // taking the levels away (one level again) leaves the item entity alone, whole
    app.world_mut().entity_mut(own).remove::<BodyLod>();
    settle(&mut app);
    let (whole, levels) = items_of(&app, own);
    assert!(levels.is_empty());
    assert!(range(&app, whole).is_none());
    for e in suit_levels {
        assert!(
            app.world().get_entity(e).is_err(),
            "the old level entities are gone"
        );
    }
    check_items_fit_within(&app, own, &m, &[-1.5, 1.0, 0.0, 0.5], 0.03);
}

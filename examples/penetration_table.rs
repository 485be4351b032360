//! How much of each shipped item lies inside its body: the share of its vertices behind the
//! body surface, against the whole body and against the faces that are drawn (those the worn
//! items do not hide: skin that would show through), at rest over random bodies within ±3 σ and
//! over a whole walk cycle on a 1.50 m and a 1.95 m body. Each item is worn with the outfit it
//! belongs to (the suits with the shoes, the rest alone), as MakeHuman hides the body under it.
//!
//! `cargo run --release --example penetration_table -- [BODIES] [PHASES]` (default 200, 64)

use bevy_pca_body::geometry::Measurement;
use bevy_pca_body::io::{read_model, read_proxy};
use bevy_pca_body::proxy::{BodySurface, Proxy, PushOut, base_skin, outfit_mask, surface_skin};
use bevy_pca_body::rig::{Motion, skin_vertices};
use bevy_pca_body::semantic::{Target, TargetOptions};

const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets");

/// The items measured, each with the others it is worn with.
const OUTFITS: [(&str, &[&str]); 8] = [
    (
        "clothes/male_worksuit01/male_worksuit01.mhclo",
        &["clothes/shoes01/shoes01.mhclo"],
    ),
    (
        "clothes/female_sportsuit01/female_sportsuit01.mhclo",
        &["clothes/shoes01/shoes01.mhclo"],
    ),
    ("clothes/shoes01/shoes01.mhclo", &[]),
    ("clothes/fedora01/fedora.mhclo", &[]),
    ("hair/short02/short02.mhclo", &[]),
    ("hair/long01/long01.mhclo", &[]),
    ("eyebrows/eyebrow001/eyebrow001.mhclo", &[]),
    ("eyes/low-poly/low-poly.mhclo", &[]),
];

/// Vertices this far behind the surface count as inside (model units): below it is rounding.
const TOLERANCE: f32 = 1e-4;

/// How far in front of the drawn skin the push-out puts what was behind it (model units).
const MARGIN: f32 = 0.002;

fn item(relative: &str) -> Proxy {
    read_proxy(&std::path::Path::new(ASSETS).join("items").join(relative)).expect("a shipped item")
}

/// (inside the whole body, inside a drawn face, deepest inside a drawn face) summed over bodies.
#[derive(Default)]
struct Tally {
    vertices: usize,
    inside: usize,
    inside_drawn: usize,
    deepest: f32,
    bodies_with_skin_through: usize,
}

impl Tally {
    fn add(&mut self, surface: &BodySurface, item: &[[f32; 3]]) {
        let p = surface.penetration(item, TOLERANCE);
        self.vertices += p.vertices;
        self.inside += p.inside;
        self.inside_drawn += p.inside_drawn;
        self.deepest = self.deepest.max(p.deepest_drawn);
        self.bodies_with_skin_through += usize::from(p.inside_drawn > 0);
    }

    fn row(&self, name: &str, bodies: usize) -> String {
        let share = |n: usize| 100.0 * n as f64 / self.vertices.max(1) as f64;
        format!(
            "| `{name}` | {:.2} % | {:.3} % | {:.1} | {} of {bodies} |",
            share(self.inside),
            share(self.inside_drawn),
            1e3 * self.deepest,
            self.bodies_with_skin_through
        )
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let bodies: usize = args
        .next()
        .map_or(200, |n| n.parse().expect("a body count"));
    let phases: usize = args
        .next()
        .map_or(64, |n| n.parse().expect("a phase count"));
    let model = read_model(&std::path::Path::new(ASSETS).join("bodies/makehuman.pcabody"))
        .expect("the shipped model");
    let skin = base_skin(&model).expect("the shipped model has a rig");
    let outfits: Vec<(Proxy, Vec<Proxy>)> = OUTFITS
        .iter()
        .map(|(name, with)| (item(name), with.iter().map(|w| item(w)).collect()))
        .collect();
    let masks: Vec<Vec<bool>> = outfits
        .iter()
        .map(|(item, with)| {
            let mut worn: Vec<&Proxy> = vec![item];
            worn.extend(with);
            outfit_mask(model.topology(), model.base_vertex_count(), &worn).body_faces
        })
        .collect();
    // the plugin's push-out: each garment vertex bound to its body triangle on the mean body
    let mean = model.evaluate_base(&[]).expect("the mean body");
    let pushes: Vec<Option<PushOut>> = outfits
        .iter()
        .map(|(item, _)| {
            (!item.delete_verts().is_empty()).then(|| {
                let fit = item.evaluate_to_vec(&mean).expect("fits");
                PushOut::new(model.mean(), model.topology(), &fit)
            })
        })
        .collect();
    println!("At rest, {bodies} random bodies within ±3 σ (seed 1):\n");
    println!(
        "| item | inside the body | inside a drawn face | deepest there (mm) | bodies with skin through |"
    );
    println!("| --- | ---: | ---: | ---: | ---: |");
    let mut tallies: Vec<Tally> = outfits.iter().map(|_| Tally::default()).collect();
    let mut pushed: Vec<Tally> = outfits.iter().map(|_| Tally::default()).collect();
    let coefficients = model.sample(1, bodies, Some(3.0)).expect("bodies");
    for c in &coefficients {
        let base = model.evaluate_base(c).expect("a body");
        let body = &base[..model.vertex_count()];
        for (k, (item, _)) in outfits.iter().enumerate() {
            let surface = BodySurface::new(body, model.topology(), &masks[k]);
            let mut fitted = item.evaluate_to_vec(&base).expect("fits");
            tallies[k].add(&surface, &fitted);
            if let Some(push) = &pushes[k] {
                push.apply(body, &masks[k], &mut fitted, MARGIN);
            }
            pushed[k].add(&surface, &fitted);
        }
    }
    for ((name, _), tally) in OUTFITS.iter().zip(&tallies) {
        println!("{}", tally.row(name, bodies));
    }
    println!(
        "\nThe same after the push-out of the garments (the items that hide skin; {:.0} mm in front of the drawn skin):\n",
        1e3 * MARGIN
    );
    println!(
        "| item | inside the body | inside a drawn face | deepest there (mm) | bodies with skin through |"
    );
    println!("| --- | ---: | ---: | ---: | ---: |");
    for ((name, _), tally) in OUTFITS.iter().zip(&pushed) {
        println!("{}", tally.row(name, bodies));
    }
    let walk = Motion::Walk.clip(&model).expect("the walk clip");
    for stature in [1.50f32, 1.95] {
        let c = model
            .fit_targets(
                &[],
                &[Target::new(Measurement::Stature, stature)],
                &TargetOptions::default(),
            )
            .expect("a body of that stature");
        let base = model.evaluate_base(&c).expect("a body");
        let rest = &base[..model.vertex_count()];
        let items: Vec<Vec<[f32; 3]>> = outfits
            .iter()
            .map(|(item, _)| item.evaluate_to_vec(&base).expect("fits"))
            .collect();
        let pushed_items: Vec<Vec<[f32; 3]>> = items
            .iter()
            .zip(&masks)
            .zip(&pushes)
            .map(|((item, drawn), push)| {
                let mut item = item.clone();
                if let Some(push) = push {
                    push.apply(rest, drawn, &mut item, MARGIN);
                }
                item
            })
            .collect();
        let weights: Vec<_> = outfits
            .iter()
            .map(|(item, _)| item.skin(&skin).expect("fits"))
            .collect();
        let body_skin = &model.rig().expect("rig").skin;
        let surface_weights: Vec<_> = pushed_items
            .iter()
            .zip(&outfits)
            .zip(&weights)
            .map(
                |((item, (proxy, _)), own)| match proxy.delete_verts().is_empty() {
                    true => own.clone(),
                    false => surface_skin(rest, model.topology(), body_skin, item),
                },
            )
            .collect();
        let mut tallies: Vec<Tally> = outfits.iter().map(|_| Tally::default()).collect();
        let mut pushed: Vec<Tally> = outfits.iter().map(|_| Tally::default()).collect();
        let mut surface_skinned: Vec<Tally> = outfits.iter().map(|_| Tally::default()).collect();
        let mut posed_body = vec![[0.0; 3]; rest.len()];
        for phase in 0..phases {
            let pose = walk.at_phase(phase as f32 / phases as f32);
            let matrices = model.skinning_matrices(&c, rest, &pose).expect("a pose");
            skin_vertices(
                rest,
                &model.rig().expect("rig").skin,
                &matrices,
                &mut posed_body,
            );
            for k in 0..outfits.len() {
                let surface = BodySurface::new(&posed_body, model.topology(), &masks[k]);
                let mut posed = vec![[0.0; 3]; items[k].len()];
                skin_vertices(&items[k], &weights[k], &matrices, &mut posed);
                tallies[k].add(&surface, &posed);
                skin_vertices(&pushed_items[k], &weights[k], &matrices, &mut posed);
                pushed[k].add(&surface, &posed);
                skin_vertices(&pushed_items[k], &surface_weights[k], &matrices, &mut posed);
                surface_skinned[k].add(&surface, &posed);
            }
        }
        for (label, tallies) in [
            (", MakeHuman's weights", &tallies),
            (", garments pushed out at rest", &pushed),
            (
                ", garments pushed out at rest and skinned as the skin under them",
                &surface_skinned,
            ),
        ] {
            println!(
                "\nWalking, {phases} phases of the walk cycle on a {stature:.2} m body{label}:\n"
            );
            println!(
                "| item | inside the body | inside a drawn face | deepest there (mm) | phases with skin through |"
            );
            println!("| --- | ---: | ---: | ---: | ---: |");
            for ((name, _), tally) in OUTFITS.iter().zip(tallies) {
                println!("{}", tally.row(name, phases));
            }
        }
    }
}

//! How much of each shipped item lies inside its body: the share of its vertices behind the
//! body surface, against the whole body and against the faces that are drawn (those the worn
//! items do not hide: skin that would show through), at rest over random bodies within ±3 σ and
//! over a whole walk cycle on a 1.50 m and a 1.95 m body. Each item is worn with the outfit it
//! belongs to (the suits with the shoes, the rest alone), as MakeHuman hides the body under it.
//! Four treatments side by side: MakeHuman's fit and hiding; the garments pushed out of the
//! drawn skin at rest; that push plus the skin the garments cover hidden too (the plugin's
//! defaults, `BodyOutfit::push_out` and `hide_covered`) on a body with its own mesh; the same on
//! the shared-mesh path, where every body carries one correction made over a set of bodies.
//!
//! `cargo run --release --example penetration_table -- [BODIES] [PHASES]` (default 200, 64)

use bevy_pca_body::core::MeshTopology;
use bevy_pca_body::geometry::{DEFAULT_LOD_RATIOS, LodMesh, Measurement, RenderLayout};
use bevy_pca_body::io::{read_model, read_proxy};
use bevy_pca_body::model::{BodyModel, SkinInfluences};
use bevy_pca_body::proxy::{
    BodySurface, CoverBand, Proxy, PushOut, base_skin, covered_skin, outfit_mask_with,
};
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

fn shipped(relative: &str) -> Proxy {
    read_proxy(&std::path::Path::new(ASSETS).join("items").join(relative)).expect("a shipped item")
}

/// Item vertices inside the body, summed over bodies (or phases).
#[derive(Default, Clone)]
struct Tally {
    vertices: usize,
    inside: usize,
    inside_drawn: usize,
    deepest: f32,
    with_skin_through: usize,
}

impl Tally {
    fn add(&mut self, surface: &BodySurface, item: &[[f32; 3]]) {
        let p = surface.penetration(item, TOLERANCE);
        self.vertices += p.vertices;
        self.inside += p.inside;
        self.inside_drawn += p.inside_drawn;
        self.deepest = self.deepest.max(p.deepest_drawn);
        self.with_skin_through += usize::from(p.inside_drawn > 0);
    }

    fn share(&self, n: usize) -> f64 {
        100.0 * n as f64 / self.vertices.max(1) as f64
    }
}

/// An item's fit at rest and the body faces drawn under it.
type Fit<'a> = (Vec<[f32; 3]>, &'a [bool]);

/// The four treatments compared.
const TREATMENTS: usize = 4;

/// How one item is drawn under each treatment: the body faces drawn, and how its fit is pushed.
struct Worn {
    item: Proxy,
    /// Body faces drawn: MakeHuman's hiding, and with the covered skin hidden too.
    drawn: Vec<bool>,
    drawn_covered: Vec<bool>,
    /// Per base vertex, whether it is hidden (covered skin hidden too).
    hidden_covered: Vec<bool>,
    /// The garment's push-out binding (`None` for items that hide no skin).
    push: Option<PushOut>,
    /// The shared path's correction ([`PushOut::shared_correction`]).
    shared_shift: Vec<[f32; 3]>,
    weights: Vec<SkinInfluences>,
}

impl Worn {
    /// The item on `base` (`[n + h]`) as treatment `t` draws it at rest, and the faces drawn.
    fn fit(&self, base: &[[f32; 3]], n: usize, t: usize) -> Fit<'_> {
        let mut fit = self.item.evaluate_to_vec(base).expect("fits");
        let drawn = if t < 2 {
            &self.drawn
        } else {
            &self.drawn_covered
        };
        match (t, &self.push) {
            (1 | 2, Some(push)) => {
                push.apply(&base[..n], drawn, &mut fit, MARGIN);
            }
            (3, _) => {
                for (p, d) in fit.iter_mut().zip(&self.shared_shift) {
                    *p = std::array::from_fn(|a| p[a] + d[a]);
                }
            }
            _ => {}
        }
        (fit, drawn)
    }
}

fn table(title: &str, counted: &str, names: &[&str], tallies: &[[Tally; TREATMENTS]], of: usize) {
    println!("\n{title}:\n");
    println!(
        "| item | inside the body | inside a drawn face: MakeHuman | pushed out | covered skin hidden + pushed (own mesh) | the same, shared mesh | deepest there, own / shared (mm) | {counted} with skin through, own / shared |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for (name, t) in names.iter().zip(tallies) {
        println!(
            "| `{name}` | {:.2} % | {:.3} % | {:.3} % | {:.3} % | {:.3} % | {:.1} / {:.1} | {} / {} of {of} |",
            t[0].share(t[0].inside),
            t[0].share(t[0].inside_drawn),
            t[1].share(t[1].inside_drawn),
            t[2].share(t[2].inside_drawn),
            t[3].share(t[3].inside_drawn),
            1e3 * t[2].deepest,
            1e3 * t[3].deepest,
            t[2].with_skin_through,
            t[3].with_skin_through,
        );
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
    let n = model.vertex_count();
    let skin = base_skin(&model).expect("the shipped model has a rig");
    let mean = model.evaluate_base(&[]).expect("the mean body");
    let garment = |item: &Proxy| !item.delete_verts().is_empty();
    let cover = |item: &Proxy| -> Vec<u32> {
        match garment(item) {
            true => {
                let fit = item.evaluate_to_vec(&mean).expect("fits");
                covered_skin(model.mean(), &fit, item.topology(), CoverBand::GARMENT)
            }
            false => Vec::new(),
        }
    };
    let body_faces = |worn: &[&Proxy], covered: bool| {
        let covers: Vec<Vec<u32>> = worn
            .iter()
            .map(|w| if covered { cover(w) } else { Vec::new() })
            .collect();
        let covers: Vec<&[u32]> = covers.iter().map(Vec::as_slice).collect();
        outfit_mask_with(model.topology(), model.base_vertex_count(), worn, &covers)
    };
    let outfits: Vec<Worn> = OUTFITS
        .iter()
        .map(|(name, with)| {
            let item = shipped(name);
            let with: Vec<Proxy> = with.iter().map(|w| shipped(w)).collect();
            let mut worn: Vec<&Proxy> = vec![&item];
            worn.extend(&with);
            let on_mean = item.evaluate_to_vec(&mean).expect("fits");
            let push =
                garment(&item).then(|| PushOut::new(model.mean(), model.topology(), &on_mean));
            // the shared path pushes the mean body's fit out of the skin the item alone leaves
            // the shared path's one correction, made over a set of bodies
            let shift = match &push {
                Some(push) => push
                    .shared_correction(
                        &item,
                        &model,
                        &body_faces(&[&item], true).body_faces,
                        MARGIN,
                    )
                    .expect("fits"),
                None => vec![[0.0; 3]; on_mean.len()],
            };
            let covered = body_faces(&worn, true);
            Worn {
                drawn: body_faces(&worn, false).body_faces,
                drawn_covered: covered.body_faces,
                hidden_covered: covered.hidden,
                shared_shift: shift,
                push,
                weights: item.skin(&skin).expect("fits"),
                item,
            }
        })
        .collect();
    let names: Vec<&str> = OUTFITS.iter().map(|(name, _)| *name).collect();
    let fresh =
        || vec![std::array::from_fn::<Tally, TREATMENTS, _>(|_| Tally::default()); outfits.len()];
    let mut rest = fresh();
    for c in &model.sample(1, bodies, Some(3.0)).expect("bodies") {
        let base = model.evaluate_base(c).expect("a body");
        for (worn, tally) in outfits.iter().zip(&mut rest) {
            for (t, tally) in tally.iter_mut().enumerate() {
                let (fit, drawn) = worn.fit(&base, n, t);
                tally.add(&BodySurface::new(&base[..n], model.topology(), drawn), &fit);
            }
        }
    }
    table(
        &format!("At rest, {bodies} random bodies within ±3 σ (seed 1)"),
        "bodies",
        &names,
        &rest,
        bodies,
    );
    let walk = Motion::Walk.clip(&model).expect("the walk clip");
    let body_skin = &model.rig().expect("rig").skin;
    for stature in [1.50f32, 1.95] {
        let c = model
            .fit_targets(
                &[],
                &[Target::new(Measurement::Stature, stature)],
                &TargetOptions::default(),
            )
            .expect("a body of that stature");
        let base = model.evaluate_base(&c).expect("a body");
        let at_rest = &base[..n];
        let fits: Vec<Vec<Fit>> = outfits
            .iter()
            .map(|w| (0..TREATMENTS).map(|t| w.fit(&base, n, t)).collect())
            .collect();
        let mut walking = fresh();
        let mut posed_body = vec![[0.0; 3]; n];
        for phase in 0..phases {
            let pose = walk.at_phase(phase as f32 / phases as f32);
            let matrices = model.skinning_matrices(&c, at_rest, &pose).expect("a pose");
            skin_vertices(at_rest, body_skin, &matrices, &mut posed_body);
            for ((worn, fits), tally) in outfits.iter().zip(&fits).zip(&mut walking) {
                for ((fit, drawn), tally) in fits.iter().zip(tally.iter_mut()) {
                    let surface = BodySurface::new(&posed_body, model.topology(), drawn);
                    let mut posed = vec![[0.0; 3]; fit.len()];
                    skin_vertices(fit, &worn.weights, &matrices, &mut posed);
                    tally.add(&surface, &posed);
                }
            }
        }
        table(
            &format!(
                "Walking, {phases} phases of the walk cycle on a {stature:.2} m body, MakeHuman's weights"
            ),
            "phases",
            &names,
            &walking,
            phases,
        );
    }
    levels_table(&model, &outfits, &names, bodies.min(50));
}

/// At rest at each coarse level of detail: the garments (the plugin's own-mesh defaults) against
/// the body's level, drawn at full detail and at their own level of the same ratio.
fn levels_table(model: &BodyModel, outfits: &[Worn], names: &[&str], bodies: usize) {
    let n = model.vertex_count();
    let body_levels = model
        .levels_of_detail(&RenderLayout::new(model.topology()), &DEFAULT_LOD_RATIOS)
        .expect("the body's levels");
    let garments: Vec<usize> = (0..outfits.len())
        .filter(|&k| !outfits[k].item.delete_verts().is_empty())
        .collect();
    let item_levels: Vec<Vec<LodMesh>> = garments
        .iter()
        .map(|&k| {
            let item = &outfits[k].item;
            item.levels_of_detail(
                model,
                &RenderLayout::new(item.topology()),
                &DEFAULT_LOD_RATIOS,
            )
            .expect("the item's levels")
        })
        .collect();
    println!(
        "\nAt rest at each level of detail, {bodies} random bodies within ±3 σ (seed 1), covered skin hidden and garments pushed out (own mesh): the share of the garment's vertices inside a drawn face of the body's level, the garment at full detail / at its own level of the same ratio / that level pushed out of the body's level (its triangles)\n"
    );
    print!("| item |");
    for (k, level) in body_levels.iter().enumerate() {
        print!(
            " level {} ({} body triangles) |",
            k + 1,
            level.render.triangles.len()
        );
    }
    println!();
    println!("| --- |{}", " ---: |".repeat(body_levels.len()));
    // each level's body as a triangle mesh, and each garment level's push-out against it
    let level_topologies: Vec<MeshTopology> =
        body_levels.iter().map(LodMesh::welded_topology).collect();
    let mean = model.evaluate_base(&[]).expect("the mean body");
    let level_pushes: Vec<Vec<PushOut>> = garments
        .iter()
        .zip(&item_levels)
        .map(|(&k, levels)| {
            let on_mean = outfits[k].item.evaluate_to_vec(&mean).expect("fits");
            body_levels
                .iter()
                .zip(levels)
                .zip(&level_topologies)
                .map(|((body, item), topology)| {
                    PushOut::new(&body.gather(model.mean()), topology, &item.gather(&on_mean))
                })
                .collect()
        })
        .collect();
    let mut tallies = vec![vec![<[Tally; 3]>::default(); body_levels.len()]; garments.len()];
    for c in &model.sample(1, bodies, Some(3.0)).expect("bodies") {
        let base = model.evaluate_base(c).expect("a body");
        for (g, &k) in garments.iter().enumerate() {
            let (fit, _) = outfits[k].fit(&base, n, 2);
            let plain = outfits[k].item.evaluate_to_vec(&base).expect("fits");
            for (l, level) in body_levels.iter().enumerate() {
                let topology = &level_topologies[l];
                let drawn: Vec<bool> = level
                    .welded_triangles()
                    .iter()
                    .map(|t| {
                        t.iter().any(|&v| {
                            !outfits[k].hidden_covered[level.model_vertices[v as usize] as usize]
                        })
                    })
                    .collect();
                let body = level.gather(&base[..n]);
                let surface = BodySurface::new(&body, topology, &drawn);
                tallies[g][l][0].add(&surface, &fit);
                tallies[g][l][1].add(&surface, &item_levels[g][l].gather(&fit));
                let mut pushed = item_levels[g][l].gather(&plain);
                level_pushes[g][l].apply(&body, &drawn, &mut pushed, MARGIN);
                tallies[g][l][2].add(&surface, &pushed);
            }
        }
    }
    for (g, &k) in garments.iter().enumerate() {
        print!("| `{}` |", names[k]);
        for (l, t) in tallies[g].iter().enumerate() {
            print!(
                " {:.3} % / {:.3} % / {:.3} % ({}) |",
                t[0].share(t[0].inside_drawn),
                t[1].share(t[1].inside_drawn),
                t[2].share(t[2].inside_drawn),
                item_levels[g][l].render.triangles.len()
            );
        }
        println!();
    }
}

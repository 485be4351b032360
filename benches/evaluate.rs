//! Evaluating one body of the shipped model (13380 vertices, 20 components): through the
//! upsampling map (the product path), the plain reference map, and the dense baked basis.
#![expect(
    missing_docs,
    reason = "criterion_group! defines an undocumented public function"
)]

use std::hint::black_box;

use bevy_pca_body::geometry::{DEFAULT_LOD_RATIOS, NormalScratch, NormalSolver, RenderLayout};
use bevy_pca_body::io::read_model;
use bevy_pca_body::model::BodyModelScratch;
use criterion::{Criterion, criterion_group, criterion_main};

fn evaluate(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bodies/makehuman.pcabody"
    );
    let sampled = read_model(path.as_ref()).expect("the shipped model");
    let dense = sampled.to_dense();
    let coefficients = sampled.sample(1, 1, Some(3.0)).unwrap().remove(0);
    let mut out = vec![[0.0; 3]; sampled.vertex_count()];
    let mut scratch = BodyModelScratch::default();
    let name = |what: &str| {
        format!(
            "{what} ({} vertices, {} samples, {} components)",
            sampled.vertex_count(),
            sampled.sample_count(),
            sampled.component_count()
        )
    };
    c.bench_function(&name("evaluate through the upsampling map"), |b| {
        b.iter(|| {
            sampled
                .evaluate(black_box(&coefficients), &mut scratch, &mut out)
                .unwrap()
        })
    });
    let (map, _) = sampled.upsampling().expect("a sampled model");
    let mut displacements = vec![[0.0; 3]; sampled.sample_count()];
    c.bench_function(&name("evaluate through the map, plain reference"), |b| {
        b.iter(|| {
            sampled
                .sample_displacements(black_box(&coefficients), &mut displacements)
                .unwrap();
            map.apply(sampled.mean(), &displacements, &mut out);
        })
    });
    c.bench_function(&name("evaluate the dense baked basis"), |b| {
        b.iter(|| {
            dense
                .evaluate(black_box(&coefficients), &mut scratch, &mut out)
                .unwrap()
        })
    });
    let solver = NormalSolver::new(sampled.topology());
    let mut normals = vec![[0.0; 3]; sampled.vertex_count()];
    let mut normal_scratch = NormalScratch::default();
    c.bench_function("area-weighted normals (13378 quads)", |b| {
        b.iter(|| solver.compute(black_box(&out), &mut normal_scratch, &mut normals))
    });
    let quads: Vec<[u32; 4]> = sampled
        .topology()
        .indices
        .chunks_exact(4)
        .map(|q| [q[0], q[1], q[2], q[3]])
        .collect();
    c.bench_function(
        "area-weighted normals, each face added to its corners (the solver before 0.2)",
        |b| b.iter(|| normals_by_scatter(&quads, black_box(&out), &mut normals)),
    );
    let layout = RenderLayout::new(sampled.topology());
    let mut render = vec![[0.0; 3]; layout.vertex_count()];
    c.bench_function("scatter to render vertices (14517)", |b| {
        b.iter(|| layout.scatter(black_box(&out), &mut render))
    });

    // one body as the plugin draws it at each level of detail: positions, welded normals and
    // both scattered to the level's render vertices
    let levels = sampled
        .levels_of_detail(&layout, &DEFAULT_LOD_RATIOS)
        .unwrap();
    let mut render_normals = vec![[0.0; 3]; layout.vertex_count()];
    let mut lanes = vec![glam::Vec3A::ZERO; sampled.vertex_count()];
    c.bench_function(&name("evaluate into 16-byte lanes"), |b| {
        b.iter(|| {
            sampled
                .evaluate_padded(black_box(&coefficients), &mut scratch, &mut lanes)
                .unwrap()
        })
    });
    c.bench_function(
        "area-weighted normals from lanes, at the render vertices (14517)",
        |b| {
            b.iter(|| {
                solver.compute_at(
                    black_box(&lanes),
                    &mut normal_scratch,
                    &layout.render_to_model,
                    &mut render_normals,
                )
            })
        },
    );
    // the plugin's path: positions in lanes, written to the render vertices, and
    // the normals straight to them
    c.bench_function(
        &format!("one body at level 0 ({} triangles)", layout.triangles.len()),
        |b| {
            b.iter(|| {
                sampled
                    .evaluate_padded(black_box(&coefficients), &mut scratch, &mut lanes)
                    .unwrap();
                solver.write_at(
                    &lanes,
                    &mut normal_scratch,
                    &layout.render_to_model,
                    &mut render,
                    &mut render_normals,
                );
            })
        },
    );
    // two bodies at once, side by side in 32-byte lanes (the plugin's pairs)
    let other: Vec<f32> = coefficients.iter().map(|c| -0.5 * c).collect();
    let mut pair = vec![bevy_pca_body::core::LanePair::ZERO; sampled.vertex_count()];
    let mut render_b = render.clone();
    let mut render_normals_b = render_normals.clone();
    c.bench_function(
        &format!(
            "two bodies at level 0 at once ({} triangles each)",
            layout.triangles.len()
        ),
        |b| {
            b.iter(|| {
                sampled
                    .evaluate_pair_padded(
                        [black_box(&coefficients), black_box(&other)],
                        &mut scratch,
                        &mut pair,
                    )
                    .unwrap();
                solver.write_pair_at(
                    &pair,
                    &mut normal_scratch,
                    &layout.render_to_model,
                    [
                        (&mut render, &mut render_normals),
                        (&mut render_b, &mut render_normals_b),
                    ],
                );
            })
        },
    );
    c.bench_function(
        "one body at level 0, the path before lanes (evaluate, normals, two scatters)",
        |b| {
            b.iter(|| {
                sampled
                    .evaluate(black_box(&coefficients), &mut scratch, &mut out)
                    .unwrap();
                solver.compute(&out, &mut normal_scratch, &mut normals);
                layout.scatter(&out, &mut render);
                layout.scatter(&normals, &mut render_normals);
            })
        },
    );
    for (k, level) in levels.iter().enumerate() {
        let shape = sampled.subset(&level.model_vertices).unwrap();
        let mut positions = vec![[0.0; 3]; shape.vertex_count()];
        let mut level_normals = vec![[0.0; 3]; shape.vertex_count()];
        let mut render = vec![[0.0; 3]; level.render.vertex_count()];
        let mut render_normals = vec![[0.0; 3]; level.render.vertex_count()];
        c.bench_function(
            &format!(
                "one body at level {} ({} triangles)",
                k + 1,
                level.render.triangles.len()
            ),
            |b| {
                b.iter(|| {
                    shape
                        .evaluate(black_box(&coefficients), &mut positions)
                        .unwrap();
                    level
                        .normals
                        .compute(&positions, &mut normal_scratch, &mut level_normals);
                    level.render.scatter(&positions, &mut render);
                    level.render.scatter(&level_normals, &mut render_normals);
                })
            },
        );
    }
}

/// The normal solver as it was: each quad's Newell normal added to its four corners, then a
/// normalising pass (kept here to measure the gathering solver against).
fn normals_by_scatter(quads: &[[u32; 4]], positions: &[[f32; 3]], out: &mut [[f32; 3]]) {
    out.fill([0.0; 3]);
    let at = |i: u32| glam::Vec3::from_array(positions[i as usize]);
    for &[a, b, c, d] in quads {
        let n = (at(c) - at(a)).cross(at(d) - at(b));
        for i in [a, b, c, d] {
            let o = &mut out[i as usize];
            o[0] += n.x;
            o[1] += n.y;
            o[2] += n.z;
        }
    }
    for o in out.iter_mut() {
        *o = glam::Vec3::from_array(*o)
            .try_normalize()
            .unwrap_or(glam::Vec3::Y)
            .to_array();
    }
}

criterion_group!(benches, evaluate);
criterion_main!(benches);

//! A body model as morph targets (blend shapes: glTF shape keys, a GPU's morph targets) around a
//! base body: positions are linear in the coefficients, so their targets are exact; normals are
//! not, so theirs are linearised and [`MorphTargets::normal_error`] measures what that costs.

use glam::Vec3;

use crate::geometry::{NormalScratch, NormalSolver};

use super::body_model::{BodyModel, BodyModelError};

/// Components `0..k` of a model as morph targets on a base body, at the model vertices
/// (scatter them to a render layout for a mesh). Target i is one σ of component i: a weight is a
/// coefficient in standard deviations.
#[derive(Clone, Debug, PartialEq)]
pub struct MorphTargets {
    /// The base body's positions, `[n]`, model units.
    pub base_positions: Vec<[f32; 3]>,
    /// The base body's unit area-weighted normals, `[n]`.
    pub base_normals: Vec<[f32; 3]>,
    /// Per target, the position change of one σ, `[k][n]` (exact).
    pub position_deltas: Vec<Vec<[f32; 3]>>,
    /// Per target, the normal change of one σ: half the difference of the unit normals at +1 σ
    /// and −1 σ around the base (a central difference), `[k][n]`.
    pub normal_deltas: Vec<Vec<[f32; 3]>>,
}

/// How far linearised normals turn from the exact ones, in degrees, over the vertices of one or
/// more bodies.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NormalError {
    /// Mean angle.
    pub mean: f32,
    /// The 99th percentile.
    pub p99: f32,
    /// The largest angle, and the model vertex where it is.
    pub max: f32,
    /// Where [`Self::max`] is.
    pub max_vertex: u32,
}

impl BodyModel {
    /// The first `targets` components as morph targets around the body of `base` coefficients
    /// (at most m; missing ones 0).
    ///
    /// # Errors
    /// [`BodyModelError::TooManyCoefficients`] when `targets` or `base` name more components
    /// than the model has; bad base coefficients as for [`Self::evaluate`].
    pub fn morph_targets(
        &self,
        base: &[f32],
        targets: usize,
    ) -> Result<MorphTargets, BodyModelError> {
        if targets > self.component_count() {
            return Err(BodyModelError::TooManyCoefficients {
                found: targets,
                components: self.component_count(),
            });
        }
        let base_positions = self.evaluate_to_vec(base)?;
        let position_deltas = (0..targets)
            .map(|i| self.full_component(i, self.std_devs()[i]))
            .collect();
        Ok(MorphTargets::with_normals(
            base_positions,
            position_deltas,
            &NormalSolver::new(self.topology()),
        ))
    }
}

impl MorphTargets {
    /// The same targets at some of the vertices (`vertices`, model vertex indices, e.g. a level
    /// of detail's), with the normals and their deltas computed over `solver`'s faces (the
    /// subset's own, in subset indices): positions and their deltas are gathered as they are.
    ///
    /// # Panics
    /// If a vertex is not below the model's vertex count, or `solver` names a vertex beyond
    /// `vertices`.
    #[must_use]
    pub fn at_vertices(&self, vertices: &[u32], solver: &NormalSolver) -> MorphTargets {
        let gather = |values: &[[f32; 3]]| -> Vec<[f32; 3]> {
            vertices.iter().map(|&v| values[v as usize]).collect()
        };
        Self::with_normals(
            gather(&self.base_positions),
            self.position_deltas.iter().map(|d| gather(d)).collect(),
            solver,
        )
    }

    /// Targets of these positions (`base_positions` `[v]`, one delta `[v]` per target), with the
    /// base's normals and the normal deltas (central differences over ±1 σ) computed over
    /// `solver`'s faces.
    #[must_use]
    pub fn with_normals(
        base_positions: Vec<[f32; 3]>,
        position_deltas: Vec<Vec<[f32; 3]>>,
        solver: &NormalSolver,
    ) -> Self {
        let mut scratch = NormalScratch::default();
        let mut normals_of = |positions: &[[f32; 3]]| {
            let mut out = vec![[0.0; 3]; positions.len()];
            solver.compute(positions, &mut scratch, &mut out);
            out
        };
        let moved = |delta: &[[f32; 3]], sign: f32| -> Vec<[f32; 3]> {
            base_positions
                .iter()
                .zip(delta)
                .map(|(p, d)| std::array::from_fn(|a| p[a] + sign * d[a]))
                .collect()
        };
        let normal_deltas = position_deltas
            .iter()
            .map(|delta| {
                let up = normals_of(&moved(delta, 1.0));
                let down = normals_of(&moved(delta, -1.0));
                up.iter()
                    .zip(&down)
                    .map(|(u, d)| std::array::from_fn(|a| 0.5 * (u[a] - d[a])))
                    .collect()
            })
            .collect();
        Self {
            base_normals: normals_of(&base_positions),
            base_positions,
            position_deltas,
            normal_deltas,
        }
    }

    /// Number of targets.
    #[must_use]
    pub fn target_count(&self) -> usize {
        self.position_deltas.len()
    }

    /// The body a renderer draws for `weights` (`[≤ k]`, missing ones 0): positions
    /// `base + Σ wᵢ δpᵢ` and normals `normalize(base + Σ wᵢ δnᵢ)` (+Y where that is zero), each
    /// `[n]`.
    ///
    /// # Panics
    /// If `weights` is longer than [`Self::target_count`] or an output is not `[n]`.
    pub fn blend(&self, weights: &[f32], positions: &mut [[f32; 3]], normals: &mut [[f32; 3]]) {
        assert!(
            weights.len() <= self.target_count(),
            "more weights than targets"
        );
        positions.copy_from_slice(&self.base_positions);
        normals.copy_from_slice(&self.base_normals);
        for ((&w, dp), dn) in weights
            .iter()
            .zip(&self.position_deltas)
            .zip(&self.normal_deltas)
        {
            for (p, d) in positions.iter_mut().zip(dp) {
                for a in 0..3 {
                    p[a] += w * d[a];
                }
            }
            for (n, d) in normals.iter_mut().zip(dn) {
                for a in 0..3 {
                    n[a] += w * d[a];
                }
            }
        }
        for n in normals {
            *n = Vec3::from_array(*n)
                .try_normalize()
                .unwrap_or(Vec3::Y)
                .to_array();
        }
    }

    /// The angle between the blended normals of each body in `bodies` (weights as for
    /// [`Self::blend`], around the base these targets were made for) and the exact normals of
    /// that body of `model`, over every vertex of every body.
    ///
    /// # Errors
    /// As [`BodyModel::evaluate`] for a body's weights (as coefficients: the base's plus the
    /// weights).
    ///
    /// # Panics
    /// If a body has more weights than targets, or `model` is not the model these targets were
    /// made from (another vertex count).
    pub fn normal_error(
        &self,
        model: &BodyModel,
        base: &[f32],
        bodies: &[Vec<f32>],
    ) -> Result<NormalError, BodyModelError> {
        let n = self.base_positions.len();
        let solver = NormalSolver::new(model.topology());
        let mut scratch = NormalScratch::default();
        let (mut positions, mut blended, mut exact) =
            (vec![[0.0; 3]; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
        let mut angles = Vec::with_capacity(n * bodies.len());
        let mut worst = (0.0f32, 0u32);
        for weights in bodies {
            let coefficients: Vec<f32> = (0..weights.len().max(base.len()))
                .map(|i| base.get(i).unwrap_or(&0.0) + weights.get(i).unwrap_or(&0.0))
                .collect();
            let body = model.evaluate_to_vec(&coefficients)?;
            self.blend(weights, &mut positions, &mut blended);
            solver.compute(&body, &mut scratch, &mut exact);
            for (v, (b, e)) in blended.iter().zip(&exact).enumerate() {
                let cos = Vec3::from_array(*b)
                    .dot(Vec3::from_array(*e))
                    .clamp(-1.0, 1.0);
                let angle = cos.acos().to_degrees();
                if angle > worst.0 {
                    worst = (angle, v as u32);
                }
                angles.push(angle);
            }
        }
        if angles.is_empty() {
            return Ok(NormalError::default());
        }
        let mean = angles.iter().map(|&a| f64::from(a)).sum::<f64>() / angles.len() as f64;
        let rank = (0.99 * (angles.len() - 1) as f64).round() as usize;
        let p99 = *angles.select_nth_unstable_by(rank, f32::total_cmp).1;
        Ok(NormalError {
            mean: mean as f32,
            p99,
            max: worst.0,
            max_vertex: worst.1,
        })
    }
}

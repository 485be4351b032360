//! Body measurements of a mesh in the model's topology: stature, enclosed volume and mass, and
//! girths taken as a tape measure takes them.
//!
//! Conventions of the shared data: metres, +Y up, +Z to the front, x = 0 the left/right symmetry
//! plane, a closed outward-oriented surface, a standing rest pose.
//!
//! - **stature**: highest minus lowest vertex (m).
//! - **volume**: divergence theorem over the fan-triangulated faces (m³); **mass** = volume ×
//!   density (kg, [`DEFAULT_DENSITY`] unless set).
//! - **chest, waist, hips**: perimeter of the convex hull of the torso's cross-section by the
//!   horizontal plane through a landmark vertex (m). The torso is the connected part of the
//!   section that crosses the symmetry plane, so arms and hands cut by the same plane are left out.
//! - **inseam**: crotch landmark height above the lowest vertex (m).
//!
//! The landmarks are template vertex indices ([`Landmarks::detect`] finds them once, on the
//! model's mean body), so the slice heights follow every body of the model.

use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;

use glam::{DVec2, DVec3, Vec2};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::core::{MeshTopology, UnknownName, first_non_finite, parse_name};

/// Average density of the human body used to turn volume into mass, kg/m³.
pub const DEFAULT_DENSITY: f32 = 985.0;

/// One measurement of a body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Measurement {
    /// Top of the head to the floor, m.
    Stature,
    /// Enclosed volume × density, kg.
    Mass,
    /// Bust/chest girth, m.
    Chest,
    /// Natural waist girth (narrowest torso section), m.
    Waist,
    /// Hip girth at the buttocks' widest point, m.
    Hips,
    /// Crotch height above the floor, m.
    Inseam,
}

impl Measurement {
    /// Every measurement, in the order of [`Measurements::to_vec`].
    pub const ALL: [Measurement; 6] = [
        Measurement::Stature,
        Measurement::Mass,
        Measurement::Chest,
        Measurement::Waist,
        Measurement::Hips,
        Measurement::Inseam,
    ];

    /// The measurements [`BodyModel::edit_measurement`](crate::model::BodyModel::edit_measurement)
    /// holds while it changes one of them (the inseam follows the stature).
    pub const HELD: [Measurement; 5] = [
        Measurement::Stature,
        Measurement::Mass,
        Measurement::Chest,
        Measurement::Waist,
        Measurement::Hips,
    ];

    /// The name used in files, JSON and on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Measurement::Stature => "stature",
            Measurement::Mass => "mass",
            Measurement::Chest => "chest",
            Measurement::Waist => "waist",
            Measurement::Hips => "hips",
            Measurement::Inseam => "inseam",
        }
    }

    /// The unit of the value: `"kg"` for mass, `"m"` for the others.
    #[must_use]
    pub fn unit(self) -> &'static str {
        match self {
            Measurement::Mass => "kg",
            _ => "m",
        }
    }

    /// The values people have, generously bounded (m, or kg for the mass): a value outside is a
    /// mistake (another unit, a typo), not a body to solve for.
    #[must_use]
    pub fn human_range(self) -> std::ops::RangeInclusive<f32> {
        match self {
            Measurement::Stature => 0.3..=3.0,
            Measurement::Mass => 1.0..=700.0,
            Measurement::Chest | Measurement::Waist | Measurement::Hips => 0.1..=3.0,
            Measurement::Inseam => 0.1..=1.6,
        }
    }
}

impl fmt::Display for Measurement {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Measurement {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        const NAMES: [&str; 6] = ["stature", "mass", "chest", "waist", "hips", "inseam"];
        let table = Measurement::ALL.map(|m| (m.name(), m));
        parse_name("measurement", s, &table, &NAMES)
    }
}

/// The measurements of one body (metres, cubic metres, kilograms).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurements {
    /// Highest minus lowest vertex, m.
    pub stature: f32,
    /// Enclosed volume, m³.
    pub volume: f32,
    /// Volume × density, kg.
    pub mass: f32,
    /// Chest girth, m.
    pub chest: f32,
    /// Waist girth, m.
    pub waist: f32,
    /// Hip girth, m.
    pub hips: f32,
    /// Crotch height above the lowest vertex, m.
    pub inseam: f32,
}

impl Measurements {
    /// One measurement.
    #[must_use]
    pub fn get(&self, m: Measurement) -> f32 {
        match m {
            Measurement::Stature => self.stature,
            Measurement::Mass => self.mass,
            Measurement::Chest => self.chest,
            Measurement::Waist => self.waist,
            Measurement::Hips => self.hips,
            Measurement::Inseam => self.inseam,
        }
    }

    /// The values in the order of [`Measurement::ALL`].
    #[must_use]
    pub fn to_vec(&self) -> Vec<f32> {
        Measurement::ALL.iter().map(|&m| self.get(m)).collect()
    }
}

/// What went wrong while measuring.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum MeasureError {
    /// The positions do not match the topology.
    #[error("{found} positions for a mesh of {expected} vertices")]
    VertexCount {
        /// Positions given.
        found: usize,
        /// Vertices of the mesh.
        expected: usize,
    },
    /// A position is NaN or infinite.
    #[error("vertex {0} has a non-finite coordinate")]
    NonFinite(usize),
    /// A landmark names a vertex the mesh does not have.
    #[error("landmark {name} is vertex {index}, but the mesh has {vertices} vertices")]
    LandmarkOutOfRange {
        /// The landmark or girth.
        name: &'static str,
        /// The vertex it names.
        index: u32,
        /// The vertex count of the mesh or model.
        vertices: usize,
    },
    /// The template does not look like a standing body in the expected axes.
    #[error(
        "cannot find the {0} landmark: is the body standing, +Y up, +Z forward, centred on x = 0?"
    )]
    NoLandmark(&'static str),
    /// A horizontal section missed the torso.
    #[error("the section at y = {height} m for the {name} girth does not cross the symmetry plane")]
    NoSection {
        /// The landmark or girth.
        name: &'static str,
        /// Height of the section, m.
        height: f32,
    },
    /// The density is not a positive finite number.
    #[error("density {0} kg/m³ is not a positive finite number")]
    BadDensity(f32),
}

/// Template vertices that fix where the girths and the inseam are taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Landmarks {
    /// The lowest vertex of the symmetry plane (between the legs).
    pub crotch: u32,
    /// The most posterior point of the buttocks: the hip girth is taken at its height.
    pub hips: u32,
    /// A front vertex at the height of the narrowest torso section.
    pub waist: u32,
    /// The most anterior point of the chest (bust point).
    pub chest: u32,
}

impl Landmarks {
    /// Finds the landmarks on a template body (usually the model's mean) by geometric rules:
    /// crotch = lowest vertex on the symmetry plane above the lower fifth of the body; hips =
    /// most posterior vertex in the band from the crotch up to 12 % of stature; chest = most
    /// anterior vertex between 70 % and 78 % of stature, 2–10 % of stature off the symmetry plane
    /// (the bust point, not the belly); waist = the height between the two
    /// with the smallest torso girth.
    pub fn detect(positions: &[[f32; 3]], topology: &MeshTopology) -> Result<Self, MeasureError> {
        check_positions(positions, topology)?;
        let (floor, top) = vertical_extent(positions);
        let stature = top - floor;
        let rel = |p: &[f32; 3]| (p[1] - floor) / stature;
        let midline = |p: &[f32; 3]| p[0].abs() <= 2e-3 * stature;
        let torso_band = |p: &[f32; 3]| p[0].abs() <= 0.12 * stature;
        let best = |name, keep: &dyn Fn(&[f32; 3]) -> bool, score: &dyn Fn(&[f32; 3]) -> f32| {
            positions
                .iter()
                .enumerate()
                .filter(|(_, p)| keep(p))
                .max_by(|a, b| score(a.1).total_cmp(&score(b.1)))
                .map(|(i, _)| i as u32)
                .ok_or(MeasureError::NoLandmark(name))
        };
        let crotch = best("crotch", &|p| midline(p) && rel(p) > 0.2, &|p| -p[1])?;
        let crotch_rel = rel(&positions[crotch as usize]);
        if !(0.3..0.6).contains(&crotch_rel) {
            return Err(MeasureError::NoLandmark("crotch"));
        }
        let hips = best(
            "hips",
            &|p| torso_band(p) && (crotch_rel..crotch_rel + 0.12).contains(&rel(p)),
            &|p| -p[2],
        )?;
        let chest = best(
            "chest",
            &|p| (0.02..0.1).contains(&(p[0].abs() / stature)) && (0.7..0.78).contains(&rel(p)),
            &|p| p[2],
        )?;
        let slicer = Slicer::new(topology);
        let (low, high) = (positions[hips as usize][1], positions[chest as usize][1]);
        let mut narrowest: Option<(f32, f32)> = None;
        for step in 0..=40 {
            let height = low + (high - low) * (0.15 + 0.7 * step as f32 / 40.0);
            if let Some(girth) = slicer.torso_girth(positions, height)
                && narrowest.is_none_or(|(_, g)| girth < g)
            {
                narrowest = Some((height, girth));
            }
        }
        let (height, _) = narrowest.ok_or(MeasureError::NoLandmark("waist"))?;
        let centre_z = 0.5 * (positions[hips as usize][2] + positions[chest as usize][2]);
        let waist = best(
            "waist",
            &|p| midline(p) && p[2] > centre_z && rel(p) > crotch_rel,
            &|p| -(p[1] - height).abs(),
        )?;
        Ok(Self {
            crotch,
            hips,
            waist,
            chest,
        })
    }

    /// Checks every landmark against the vertex count.
    pub fn validate(&self, vertices: usize) -> Result<(), MeasureError> {
        for (name, index) in [
            ("crotch", self.crotch),
            ("hips", self.hips),
            ("waist", self.waist),
            ("chest", self.chest),
        ] {
            if index as usize >= vertices {
                return Err(MeasureError::LandmarkOutOfRange {
                    name,
                    index,
                    vertices,
                });
            }
        }
        Ok(())
    }
}

/// Measures bodies of one topology: the triangulation, the landmarks and the density.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurer {
    slicer: Slicer,
    vertices: usize,
    landmarks: Landmarks,
    density: f32,
}

impl Measurer {
    /// A measurer for meshes of `topology`, validated.
    pub fn new(
        topology: &MeshTopology,
        vertices: usize,
        landmarks: Landmarks,
        density: f32,
    ) -> Result<Self, MeasureError> {
        landmarks.validate(vertices)?;
        if !(density.is_finite() && density > 0.0) {
            return Err(MeasureError::BadDensity(density));
        }
        Ok(Self {
            slicer: Slicer::new(topology),
            vertices,
            landmarks,
            density,
        })
    }

    /// The landmarks in use.
    #[must_use]
    pub fn landmarks(&self) -> Landmarks {
        self.landmarks
    }

    /// Density in kg/m³.
    #[must_use]
    pub fn density(&self) -> f32 {
        self.density
    }

    /// All measurements of a body, `positions` `[n]` in metres.
    pub fn measure(&self, positions: &[[f32; 3]]) -> Result<Measurements, MeasureError> {
        if positions.len() != self.vertices {
            return Err(MeasureError::VertexCount {
                found: positions.len(),
                expected: self.vertices,
            });
        }
        if let Some(v) = first_non_finite(positions) {
            return Err(MeasureError::NonFinite(v));
        }
        let (floor, top) = vertical_extent(positions);
        let volume = self.slicer.volume(positions);
        let girth = |name, landmark: u32| {
            let height = positions[landmark as usize][1];
            self.slicer
                .torso_girth(positions, height)
                .ok_or(MeasureError::NoSection { name, height })
        };
        Ok(Measurements {
            stature: top - floor,
            volume: volume as f32,
            mass: (volume * f64::from(self.density)) as f32,
            chest: girth("chest", self.landmarks.chest)?,
            waist: girth("waist", self.landmarks.waist)?,
            hips: girth("hips", self.landmarks.hips)?,
            inseam: positions[self.landmarks.crotch as usize][1] - floor,
        })
    }
}

fn check_positions(positions: &[[f32; 3]], topology: &MeshTopology) -> Result<(), MeasureError> {
    let expected = topology.indices.iter().max().map_or(0, |&i| i as usize + 1);
    if positions.len() < expected || positions.is_empty() {
        return Err(MeasureError::VertexCount {
            found: positions.len(),
            expected,
        });
    }
    match first_non_finite(positions) {
        Some(v) => Err(MeasureError::NonFinite(v)),
        None => Ok(()),
    }
}

/// Lowest and highest y.
fn vertical_extent(positions: &[[f32; 3]]) -> (f32, f32) {
    positions
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p[1]), hi.max(p[1]))
        })
}

/// The fan-triangulated surface, for volumes and horizontal sections.
#[derive(Clone, Debug, PartialEq)]
struct Slicer {
    triangles: Vec<[u32; 3]>,
}

impl Slicer {
    fn new(topology: &MeshTopology) -> Self {
        Self {
            triangles: topology.triangles(),
        }
    }

    /// Signed enclosed volume `Σ a · (b × c) / 6`, m³ (positive for outward faces).
    fn volume(&self, positions: &[[f32; 3]]) -> f64 {
        let p = |i: u32| DVec3::from(positions[i as usize].map(f64::from));
        let sum: f64 = self
            .triangles
            .iter()
            .map(|&[a, b, c]| p(a).dot(p(b).cross(p(c))))
            .sum();
        sum / 6.0
    }

    /// Convex perimeter (m) of the torso's section by the plane `y = height`: the connected
    /// part of the section that has points on both sides of x = 0 (the longest such part).
    fn torso_girth(&self, positions: &[[f32; 3]], height: f32) -> Option<f32> {
        let section = Section::cut(&self.triangles, positions, height);
        section
            .torso_points()
            .map(|points| convex_perimeter(&points))
    }
}

/// A horizontal section: the points where edges cross the plane and the segments joining them.
struct Section {
    points: Vec<[f32; 2]>,
    segments: Vec<[usize; 2]>,
}

impl Section {
    /// Vertices with `y >= height` count as above, so every crossed triangle gives one segment.
    fn cut(triangles: &[[u32; 3]], positions: &[[f32; 3]], height: f32) -> Self {
        let mut ids: HashMap<(u32, u32), usize> = HashMap::new();
        let mut points = Vec::new();
        let mut segments = Vec::new();
        let above = |i: u32| positions[i as usize][1] >= height;
        for tri in triangles {
            let mut ends = [0usize; 2];
            let mut found = 0;
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                if above(a) == above(b) {
                    continue;
                }
                let key = (a.min(b), a.max(b));
                let id = *ids.entry(key).or_insert_with(|| {
                    let (p, q) = (positions[key.0 as usize], positions[key.1 as usize]);
                    let t = (height - p[1]) / (q[1] - p[1]);
                    points.push([p[0] + t * (q[0] - p[0]), p[2] + t * (q[2] - p[2])]);
                    points.len() - 1
                });
                ends[found] = id;
                found += 1;
            }
            if found == 2 {
                segments.push(ends);
            }
        }
        Self { points, segments }
    }

    /// The points of the longest connected part that crosses x = 0, as (x, z).
    fn torso_points(&self) -> Option<Vec<[f32; 2]>> {
        let mut parent: Vec<usize> = (0..self.points.len()).collect();
        fn root(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        for &[a, b] in &self.segments {
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            parent[ra] = rb;
        }
        // per part: (has x < 0, has x > 0, length)
        let mut parts: HashMap<usize, (bool, bool, f32)> = HashMap::new();
        for &[a, b] in &self.segments {
            let r = root(&mut parent, a);
            let (p, q) = (self.points[a], self.points[b]);
            let entry = parts.entry(r).or_insert((false, false, 0.0));
            entry.0 |= p[0] < 0.0 || q[0] < 0.0;
            entry.1 |= p[0] > 0.0 || q[0] > 0.0;
            entry.2 += Vec2::from(p).distance(Vec2::from(q));
        }
        let (&torso, _) = parts
            .iter()
            .filter(|(_, (left, right, _))| *left && *right)
            .max_by(|a, b| a.1.2.total_cmp(&b.1.2).then(b.0.cmp(a.0)))?;
        let points = (0..self.points.len())
            .filter(|&i| root(&mut parent, i) == torso)
            .map(|i| self.points[i])
            .collect();
        Some(points)
    }
}

/// Perimeter of the convex hull of 2-D points (Andrew's monotone chain), in the points' units.
#[must_use]
pub fn convex_perimeter(points: &[[f32; 2]]) -> f32 {
    let mut p: Vec<[f64; 2]> = points.iter().map(|q| q.map(f64::from)).collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 2 {
        return 0.0;
    }
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    half_hull(p.iter(), &mut hull);
    half_hull(p.iter().rev(), &mut hull);
    let n = hull.len();
    let perimeter: f64 = (0..n)
        .map(|i| DVec2::from(hull[i]).distance(DVec2::from(hull[(i + 1) % n])))
        .sum();
    perimeter as f32
}

/// Appends one chain of the monotone-chain hull (lower for increasing x, upper for decreasing),
/// without its last point (the first of the next chain).
fn half_hull<'a>(points: impl Iterator<Item = &'a [f64; 2]>, hull: &mut Vec<[f64; 2]>) {
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        let o = DVec2::from(o);
        (DVec2::from(a) - o).perp_dot(DVec2::from(b) - o)
    };
    let start = hull.len();
    for &q in points {
        while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
        {
            hull.pop();
        }
        hull.push(q);
    }
    hull.pop();
}

//! `pcabody`: build, inspect and use PCA body-shape models from the command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use bevy_pca_body::fit::{FitOptions, fit_scan, read_markers};
use bevy_pca_body::geometry::{Landmarks, Measurement, Measurements, Measurer};
use bevy_pca_body::io;
use bevy_pca_body::io::{
    GltfExportOptions, read_model, read_obj, read_registered_set, write_model, write_obj,
    write_obj_to,
};
use bevy_pca_body::model::{
    BodyModel, BodyModelScratch, BuildError, BuildOptions, BuildStage, ComponentSelection,
    RegisteredSet, Rig, SamplingMethod, Semantics, ShapeCode, WeightScheme, build_model,
};
use bevy_pca_body::rig::{Motion, Pose, SkeletonError, StillPose, TrainingJoints, fit_rig};
use bevy_pca_body::semantic::{Target, TargetOptions};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

#[derive(Parser)]
#[command(
    name = "pcabody",
    version,
    about = "PCA body-shape models: build, inspect, generate, project"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build a model from registered OBJ meshes (files or folders, read in sorted order).
    Build {
        /// OBJ files or folders of OBJ files.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// The model file to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Keep this many principal components.
        #[arg(long, conflicts_with = "variance")]
        components: Option<usize>,
        /// Keep as many components as explain this fraction of the variance (0 < F ≤ 1).
        #[arg(long)]
        variance: Option<f64>,
        /// Use only the first K meshes.
        #[arg(long)]
        limit: Option<usize>,
        /// Sample vertices for the PCA: a number, or `all` (no upsampling map).
        #[arg(long, default_value = "all")]
        samples: String,
        /// Sampling method: `fps` or `refine` (fps, then error-driven refinement).
        #[arg(long, default_value = "refine")]
        sampling: SamplingMethod,
        /// Neighbours per vertex in the upsampling map.
        #[arg(long, default_value_t = 6)]
        neighbours: usize,
        /// Upsampling weights: `least-squares`, `inverse-distance` or `barycentric` (the source report's).
        #[arg(long, default_value = "least-squares")]
        weights: WeightScheme,
        /// Skip the semantic controls (measurement landmarks and the feature regression).
        #[arg(long)]
        no_semantics: bool,
        /// A CSV file with a `file` column naming each input mesh and extra feature columns
        /// (e.g. the shared data's params.csv) for the feature regression.
        #[arg(long)]
        features: Option<PathBuf>,
        /// The columns of --features to use, comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "gender",
            requires = "features"
        )]
        feature_columns: Vec<String>,
        /// Body density for mass, kg/m³.
        #[arg(long, default_value_t = bevy_pca_body::geometry::DEFAULT_DENSITY)]
        density: f32,
        /// A rig description (MakeHuman's game_engine.json layout): bones, joint rules and skin
        /// weights, stored with a joint regressor.
        #[arg(long)]
        rig: Option<PathBuf>,
        /// Exact joints of the input meshes (heads/tails per file name, as in
        /// game_engine_joints.json): the joint regressor is fitted to them by least squares;
        /// without, it comes from the rig's vertex rules.
        #[arg(long, requires = "rig")]
        joints: Option<PathBuf>,
    },
    /// Export a body as glTF 2.0 binary (GLB): mesh, UVs, skeleton and skin, the leading
    /// components as live morph targets, and clips.
    Export {
        model: PathBuf,
        /// The GLB file to write.
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        body: BodyArgs,
        /// Leading components exported as morph targets (shape keys) PC1…PCK.
        #[arg(long, default_value_t = 10)]
        shape_keys: usize,
        /// No skeleton or skin weights (a model without a rig needs it).
        #[arg(long)]
        no_skin: bool,
        /// Built-in clips to add as animations, comma-separated: idle, walk, wave.
        #[arg(long, value_delimiter = ',')]
        clip: Vec<String>,
        /// `asset.copyright` of the file (the model's licence and provenance); `shipped` is the
        /// shipped model's CC0 notice.
        #[arg(long)]
        copyright: Option<String>,
        /// Print a JSON summary (vertices, joints, targets, animations, bytes).
        #[arg(long)]
        json: bool,
    },
    /// A body as a short shape code (encode), or a code back to a body (decode).
    Code {
        model: PathBuf,
        /// Decode this code instead of encoding.
        #[arg(long, conflicts_with_all = ["coefficients", "alpha", "random"])]
        decode: Option<String>,
        /// With --decode: write the body here (OBJ, or GLB when the name ends in .glb).
        #[arg(short, long, requires = "decode")]
        output: Option<PathBuf>,
        #[command(flatten)]
        body: BodyArgs,
        /// Print one JSON document (code, coefficients).
        #[arg(long)]
        json: bool,
    },
    /// Print each bone's head and tail (metres) for meshes (projected first) or coefficients.
    Joints {
        model: PathBuf,
        /// Registered meshes to project onto the model first.
        #[arg(required_unless_present = "coefficients")]
        meshes: Vec<PathBuf>,
        /// Coefficients in standard deviations, comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            conflicts_with = "meshes"
        )]
        coefficients: Vec<f32>,
        /// Print one JSON document.
        #[arg(long)]
        json: bool,
    },
    /// Measure meshes: stature, volume, mass, chest, waist and hip girths, inseam.
    Measure {
        #[arg(required = true)]
        meshes: Vec<PathBuf>,
        /// Take the landmarks (and density) of this model; without it they are found on each mesh.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Body density for mass, kg/m³ (default: the model's, else 985).
        #[arg(long)]
        density: Option<f32>,
        /// Print one JSON document.
        #[arg(long)]
        json: bool,
    },
    /// Describe a model.
    Info {
        model: PathBuf,
        /// Print one JSON document.
        #[arg(long)]
        json: bool,
    },
    /// Write bodies of the model as OBJ files.
    Generate {
        model: PathBuf,
        /// Output OBJ file, or folder when --count > 1.
        #[arg(short, long)]
        output: PathBuf,
        /// Coefficients in standard deviations, comma-separated.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, conflicts_with_all = ["alpha", "random"])]
        coefficients: Vec<f32>,
        /// The source report's α sliders (scales of the mean's projections), comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            conflicts_with = "random"
        )]
        alpha: Vec<f32>,
        /// Random bodies from N(0, 1) per component.
        #[arg(long)]
        random: bool,
        /// Seed of --random.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Number of random bodies (with --random), at most 1,000,000.
        #[arg(long, default_value_t = 1, requires = "random")]
        count: usize,
        /// Clip random coefficients at ±k standard deviations.
        #[arg(long)]
        clip: Option<f32>,
        /// Write the bodies posed (CPU skinning; the model needs a rig): `rest`, `t-pose`,
        /// `a-pose`, or a clip at a phase in [0, 1): `walk@0.25`, `idle@0.5`, `wave@0.1`.
        #[arg(long)]
        pose: Option<String>,
        #[command(flatten)]
        targets: TargetArgs,
    },
    /// Project registered meshes onto the model: coefficients and reconstruction error.
    Project {
        model: PathBuf,
        #[arg(required = true)]
        meshes: Vec<PathBuf>,
        /// Print one JSON document.
        #[arg(long)]
        json: bool,
        /// Also write each reconstruction as an OBJ into this folder.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Fit the model to range scans (any triangle meshes) with their markers: meshes in the
    /// model's topology.
    Fit {
        model: PathBuf,
        #[arg(required = true)]
        scans: Vec<PathBuf>,
        /// A marker file, or a folder where `scan_XXX.obj` has `markers_XXX.json`.
        #[arg(long)]
        markers: PathBuf,
        /// Folder for the fitted OBJ files (same names as the scans).
        #[arg(short, long)]
        output: PathBuf,
        /// Stop after the model fit (no per-vertex refinement).
        #[arg(long)]
        no_refine: bool,
        /// Units of the scans and their markers (the model's are metres); the fits are written
        /// in the scans' units.
        #[arg(long, value_enum, default_value_t = Units::M)]
        scan_units: Units,
        /// Print one JSON document.
        #[arg(long)]
        json: bool,
    },
    /// Write a morph sequence between two registered meshes (through their coefficients).
    Interpolate {
        model: PathBuf,
        a: PathBuf,
        b: PathBuf,
        /// Number of bodies in the sequence (A first, B last).
        #[arg(long, default_value_t = 10)]
        steps: usize,
        #[arg(short, long)]
        output: PathBuf,
    },
}

/// Exact measurement targets: the body nearest to the given one with these measured values.
#[derive(clap::Args)]
struct TargetArgs {
    /// Stature, m.
    #[arg(long)]
    height: Option<f32>,
    /// Mass, kg.
    #[arg(long)]
    mass: Option<f32>,
    /// Chest girth, m.
    #[arg(long)]
    chest: Option<f32>,
    /// Waist girth, m.
    #[arg(long)]
    waist: Option<f32>,
    /// Hip girth, m.
    #[arg(long)]
    hips: Option<f32>,
    /// Inseam (crotch height), m.
    #[arg(long)]
    inseam: Option<f32>,
}

/// One body chosen on the command line (`export`, `code`): coefficients, the α sliders or a
/// seeded random body, then moved onto any measurement targets.
#[derive(clap::Args)]
struct BodyArgs {
    /// Coefficients in standard deviations, comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, conflicts_with_all = ["alpha", "random"])]
    coefficients: Vec<f32>,
    /// The source report's α sliders, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "random"
    )]
    alpha: Vec<f32>,
    /// A random body from N(0, 1) per component, clipped at ±3 σ.
    #[arg(long)]
    random: bool,
    /// Seed of --random.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    targets: TargetArgs,
}

impl BodyArgs {
    /// The chosen body's coefficients.
    fn coefficients(self, model: &BodyModel) -> Result<Vec<f32>, String> {
        let body = if self.random {
            model
                .sample(self.seed, 1, Some(3.0))
                .map_err(err)?
                .remove(0)
        } else if !self.alpha.is_empty() {
            model.alpha_to_coefficients(&self.alpha).map_err(err)?
        } else {
            self.coefficients
        };
        let targets = self.targets.targets();
        if targets.is_empty() {
            return Ok(body);
        }
        model
            .fit_targets(&body, &targets, &TargetOptions::default())
            .map_err(err)
    }
}

impl TargetArgs {
    fn targets(&self) -> Vec<Target> {
        [
            (Measurement::Stature, self.height),
            (Measurement::Mass, self.mass),
            (Measurement::Chest, self.chest),
            (Measurement::Waist, self.waist),
            (Measurement::Hips, self.hips),
            (Measurement::Inseam, self.inseam),
        ]
        .into_iter()
        .filter_map(|(m, v)| v.map(|v| Target::new(m, v)))
        .collect()
    }
}

fn main() -> ExitCode {
    // an interrupted write leaves no temporary file (the target is untouched either way)
    let cleanup = ctrlc::set_handler(|| bevy_pca_body::core::exit_removing_temporary_files(130));
    if let Err(e) = cleanup {
        eprintln!(
            "warning: no signal handler ({e}): an interrupted write may leave a temporary file"
        );
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

type CliResult = Result<(), String>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// A build error in the tool's words: an out-of-range option named by its flag.
fn build_error(e: BuildError) -> String {
    match e {
        BuildError::InvalidOption {
            option,
            value,
            expected,
        } => format!("--{} must be {expected}, got {value}", option.name()),
        e => e.to_string(),
    }
}

/// Prints `value` as pretty JSON on standard output.
fn print_json(value: &impl Serialize) -> CliResult {
    println!("{}", serde_json::to_string_pretty(value).map_err(err)?);
    Ok(())
}

/// `info --json`.
#[derive(Serialize)]
struct InfoReport<'a> {
    vertices: usize,
    faces: usize,
    uvs: usize,
    components: usize,
    samples: usize,
    training_bodies: u32,
    std_devs: &'a [f32],
    explained_variance: &'a [f32],
    cumulative_variance: &'a [f32],
    file_bytes: u64,
    training_bytes: u64,
    compression_ratio: f64,
    format_version: u32,
    upsampling: Option<UpsamplingReport<'a>>,
    semantics: Option<SemanticsReport<'a>>,
    rig: Option<RigReport<'a>>,
}

/// The rig in `info --json`.
#[derive(Serialize)]
struct RigReport<'a> {
    bones: Vec<&'a str>,
    joint_source: &'a str,
    training_mean_error: Option<f32>,
    training_max_error: Option<f32>,
}

/// The upsampling map in `info --json`.
#[derive(Serialize)]
struct UpsamplingReport<'a> {
    samples: usize,
    neighbours: usize,
    scheme: &'a str,
    sampling: &'a str,
    training_mean_error: f32,
    training_max_error: f32,
}

/// The semantic data in `info --json`.
#[derive(Serialize)]
struct SemanticsReport<'a> {
    features: &'a [String],
    feature_means: &'a [f32],
    density: f32,
    landmarks: Landmarks,
    mean_body: Option<Measurements>,
}

/// One result per input file in `--json` output: `{"file": …, …the report's fields}`.
#[derive(Serialize)]
struct FileReport<T> {
    file: String,
    #[serde(flatten)]
    report: T,
}

/// `fit --json`, per scan.
#[derive(Serialize)]
struct FitReport {
    mean_surface_distance: f32,
    model_mean_surface_distance: f32,
    coefficients: Vec<f32>,
    rotation: [[f32; 3]; 3],
    translation: [f32; 3],
    seconds: f64,
}

fn run(cli: Cli) -> CliResult {
    match cli.command {
        Command::Build {
            inputs,
            output,
            components,
            variance,
            limit,
            samples,
            sampling,
            neighbours,
            weights,
            no_semantics,
            features,
            feature_columns,
            density,
            rig,
            joints,
        } => {
            let samples = match samples.as_str() {
                "all" => None,
                n => Some(
                    n.parse::<usize>()
                        .map_err(|_| format!("--samples must be a number or `all`, got {n:?}"))?,
                ),
            };
            let components = match (components, variance) {
                (_, Some(f)) => ComponentSelection::Variance(f),
                (Some(n), None) => ComponentSelection::Count(n),
                (None, None) => ComponentSelection::Count(20),
            };
            let options = BuildOptions::default()
                .components(components)
                .samples(samples)
                .sampling(sampling)
                .neighbours(neighbours)
                .weights(weights);
            let semantics = (!no_semantics).then_some(SemanticArgs {
                features,
                columns: feature_columns,
                density,
            });
            let rig = rig.map(|rig| RigArgs { rig, joints });
            build(
                &inputs,
                limit,
                &output,
                &options,
                semantics.as_ref(),
                rig.as_ref(),
            )
        }
        Command::Joints {
            model,
            meshes,
            coefficients,
            json,
        } => joints(&model, &meshes, &coefficients, json),
        Command::Code {
            model,
            decode,
            output,
            body,
            json,
        } => {
            let model = read_model(&model).map_err(err)?;
            let body = match &decode {
                Some(code) => code
                    .parse::<ShapeCode>()
                    .and_then(|code| code.decode(&model))
                    .map_err(err)?,
                None => body.coefficients(&model)?,
            };
            let code = ShapeCode::encode(&model, &body).map_err(err)?;
            if let Some(output) = &output {
                check_writable_folder(output)?;
                if output
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("glb"))
                {
                    let options = GltfExportOptions::default().skin(model.rig().is_some());
                    io::write_gltf(output, &model, &body, &options).map_err(err)?;
                } else {
                    let positions = model.evaluate_to_vec(&body).map_err(err)?;
                    let comment = format!("pcabody code {code}\ncoefficients {}", join(&body));
                    write_obj(output, &positions, model.topology(), &comment).map_err(err)?;
                }
            }
            if json {
                return print_json(
                    &serde_json::json!({ "code": code.as_str(), "coefficients": body }),
                );
            }
            match decode {
                Some(_) => println!("{}", join(&body)),
                None => println!("{code}"),
            }
            Ok(())
        }
        Command::Export {
            model,
            output,
            body,
            shape_keys,
            no_skin,
            clip,
            copyright,
            json,
        } => {
            let model = read_model(&model).map_err(err)?;
            let body = body.coefficients(&model)?;
            let clips = clip
                .iter()
                .map(|c| c.parse::<Motion>().map_err(err))
                .collect::<Result<Vec<_>, _>>()?;
            let options = GltfExportOptions::default()
                .shape_keys(shape_keys)
                .skin(!no_skin)
                .clips(clips)
                .copyright(copyright.map(|c| match c.as_str() {
                    "shipped" => io::SHIPPED_MODEL_COPYRIGHT.to_string(),
                    _ => c,
                }));
            check_writable_folder(&output)?;
            let bytes = io::write_gltf(&output, &model, &body, &options).map_err(err)?;
            let summary = ExportReport {
                file: output.display().to_string(),
                vertices: bevy_pca_body::geometry::RenderLayout::new(model.topology())
                    .vertex_count(),
                joints: if options.skin {
                    model.rig().map_or(0, |r| r.bones.len())
                } else {
                    0
                },
                targets: shape_keys,
                animations: options.clips.iter().map(|m| m.name()).collect(),
                bytes,
                coefficients: body,
            };
            if json {
                return print_json(&summary);
            }
            eprintln!(
                "{}: {} vertices, {} joints, {} morph targets, animations [{}], {} bytes",
                summary.file,
                summary.vertices,
                summary.joints,
                summary.targets,
                summary.animations.join(", "),
                summary.bytes
            );
            Ok(())
        }
        Command::Fit {
            model,
            scans,
            markers,
            output,
            no_refine,
            scan_units,
            json,
        } => fit(
            &model,
            &scans,
            &markers,
            &output,
            !no_refine,
            scan_units.metres(),
            json,
        ),
        Command::Measure {
            meshes,
            model,
            density,
            json,
        } => measure(&meshes, model.as_deref(), density, json),
        Command::Info { model, json } => info(&model, json),
        Command::Generate {
            model,
            output,
            coefficients,
            alpha,
            random,
            seed,
            count,
            clip,
            pose,
            targets,
        } => {
            let model = read_model(&model).map_err(err)?;
            let pose = pose.map(|p| parse_pose(&model, &p)).transpose()?;
            let targets = targets.targets();
            // one body at a time: any count runs in the memory of one body
            let chosen: Box<dyn Iterator<Item = Vec<f32>>> = if random {
                check_body_count("--count", count)?;
                Box::new(model.samples(seed, clip).map_err(err)?.take(count))
            } else if !alpha.is_empty() {
                Box::new(std::iter::once(
                    model.alpha_to_coefficients(&alpha).map_err(err)?,
                ))
            } else {
                Box::new(std::iter::once(coefficients))
            };
            let total = if random { count } else { 1 };
            let bodies = chosen.enumerate().map(|(i, body)| {
                if targets.is_empty() {
                    return Ok(body);
                }
                let body = model
                    .fit_targets(&body, &targets, &TargetOptions::default())
                    .map_err(|e| format!("body {i}: {e}"))?;
                let measured = model.measure(&body).map_err(err)?;
                eprintln!("body {i}: {}", describe(&measured));
                Ok(body)
            });
            write_bodies(&model, bodies, total, &output, pose.as_ref(), |i| {
                format!("body_{i:03}.obj")
            })
        }
        Command::Project {
            model,
            meshes,
            json,
            output,
        } => project(&model, &meshes, json, output.as_deref()),
        Command::Interpolate {
            model,
            a,
            b,
            steps,
            output,
        } => {
            if steps < 2 {
                return Err("--steps must be at least 2".into());
            }
            check_body_count("--steps", steps)?;
            let model = read_model(&model).map_err(err)?;
            let ca = model
                .project(&read_obj(&a).map_err(err)?.positions)
                .map_err(err)?
                .coefficients;
            let cb = model
                .project(&read_obj(&b).map_err(err)?.positions)
                .map_err(err)?
                .coefficients;
            let bodies = (0..steps).map(|i| {
                model
                    .interpolate(&cb, &ca, i as f32 / (steps - 1) as f32)
                    .map_err(err)
            });
            std::fs::create_dir_all(&output).map_err(|e| format!("{}: {e}", output.display()))?;
            write_bodies(&model, bodies, steps, &output, None, |i| {
                format!("step_{i:03}.obj")
            })
        }
    }
}

fn spinner(message: &str) -> ProgressBar {
    let bar = ProgressBar::new_spinner().with_message(message.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(100));
    bar
}

/// What `build` needs for the semantic controls.
struct SemanticArgs {
    features: Option<PathBuf>,
    columns: Vec<String>,
    density: f32,
}

fn build(
    inputs: &[PathBuf],
    limit: Option<usize>,
    output: &Path,
    options: &BuildOptions,
    semantics: Option<&SemanticArgs>,
    rig: Option<&RigArgs>,
) -> CliResult {
    if let Some(args) = semantics
        && !(args.density.is_finite() && args.density > 0.0)
    {
        return Err(format!(
            "--density must be a positive number of kg/m³, got {}",
            args.density
        ));
    }
    check_writable_folder(output)?;
    let start = Instant::now();
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_message("reading");
    let set = read_registered_set(inputs, limit, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })
    .map_err(err)?;
    bar.finish_and_clear();
    let read_seconds = start.elapsed().as_secs_f64();
    // wall time of each stage after reading, for the summary line
    let mut stages: Vec<(&str, f64)> = vec![("read", read_seconds)];
    let mut lap = Instant::now();
    let mut time_stage = |name: &'static str, stages: &mut Vec<(&str, f64)>| {
        stages.push((name, lap.elapsed().as_secs_f64()));
        lap = Instant::now();
    };
    let stage = spinner("building");
    let model = build_model(&set, options, &mut |s| {
        stage.set_message(match s {
            BuildStage::Sampling { round, rounds } if rounds > 0 => {
                format!("sampling (refinement round {round}/{rounds})")
            }
            BuildStage::Sampling { .. } => "sampling".into(),
            BuildStage::Pca => "PCA".into(),
            BuildStage::Upsampling => "upsampling map".into(),
        });
    })
    .map_err(build_error)?;
    time_stage("model", &mut stages);
    let model = match semantics {
        None => model,
        Some(args) => {
            stage.set_message("measuring the training bodies");
            let extra = match &args.features {
                Some(csv) => feature_columns(csv, &args.columns, &set.paths)?,
                None => Vec::new(),
            };
            match Semantics::build(&model, &set.bodies, &extra, args.density) {
                Ok(semantics) => model.with_semantics(Some(semantics)).map_err(err)?,
                Err(e) if args.features.is_none() => {
                    eprintln!(
                        "warning: no semantic controls: {e} (--no-semantics skips this step)"
                    );
                    model
                }
                Err(e) => return Err(format!("semantic controls: {e}")),
            }
        }
    };
    if semantics.is_some() {
        time_stage("semantics", &mut stages);
    }
    let model = match rig {
        None => model,
        Some(args) => {
            stage.set_message("fitting the joint regressor");
            let rig = build_rig(&model, &set, args)?;
            model.with_rig(Some(rig)).map_err(err)?
        }
    };
    stage.finish_and_clear();
    if let ComponentSelection::Count(asked) = options.components
        && model.component_count() < asked
    {
        eprintln!(
            "warning: {} components asked for, the data has {} above the numerical null space",
            asked,
            model.component_count()
        );
    }
    if rig.is_some() {
        time_stage("rig", &mut stages);
    }
    write_model(output, &model).map_err(err)?;
    time_stage("write", &mut stages);
    let cumulative = model.cumulative_variance();
    let stages: Vec<String> = stages
        .iter()
        .map(|(name, seconds)| format!("{name} {seconds:.2} s"))
        .collect();
    eprintln!(
        "{}: {} bodies, {} vertices, {} components ({:.2} % of the variance), {} samples; {}, total {:.2} s",
        output.display(),
        set.bodies.len(),
        model.vertex_count(),
        model.component_count(),
        100.0 * cumulative.last().copied().unwrap_or(0.0),
        model.sample_count(),
        stages.join(", "),
        start.elapsed().as_secs_f64()
    );
    if let Some((_, info)) = model.upsampling() {
        eprintln!(
            "upsampling ({}, {}): training mean error {:.3} mm, max {:.3} mm",
            info.scheme,
            info.sampling,
            1e3 * info.training_mean_error,
            1e3 * info.training_max_error
        );
    }
    if let Some(rig) = model.rig() {
        let r = &rig.joints;
        let fit = match (r.training_mean_error, r.training_max_error) {
            (Some(mean), Some(max)) => format!(
                ": training joint error mean {:.3} mm, max {:.3} mm",
                1e3 * mean,
                1e3 * max
            ),
            _ => String::new(),
        };
        eprintln!(
            "rig: {} bones, joint regressor from {}{fit}",
            rig.bones.len(),
            r.source
        );
    }
    Ok(())
}

/// What `build` needs for the rig.
struct RigArgs {
    rig: PathBuf,
    joints: Option<PathBuf>,
}

/// The rig of a freshly built model: the rig file's bones and skin, the joint regressor fitted to
/// the exact joints of the inputs (matched by file name) or from the rig's vertex rules.
fn build_rig(model: &BodyModel, set: &RegisteredSet, args: &RigArgs) -> Result<Rig, String> {
    let source = io::read_rig_source(&args.rig).map_err(err)?;
    let Some(joints_path) = &args.joints else {
        return fit_rig(model, &source, None).map_err(|e| format!("{}: {e}", args.rig.display()));
    };
    let names: Vec<&str> = source.bones.iter().map(|b| b.name.as_str()).collect();
    let exact = io::read_exact_joints(joints_path, &names).map_err(err)?;
    let training = set
        .paths
        .iter()
        .zip(&set.bodies)
        .map(|(path, body)| {
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
            let joints = name.as_ref().and_then(|n| exact.get(n)).ok_or_else(|| {
                format!(
                    "{}: no joints for {} (every input needs its exact joints)",
                    joints_path.display(),
                    path.display()
                )
            })?;
            Ok(TrainingJoints { body, joints })
        })
        .collect::<Result<Vec<_>, String>>()?;
    fit_rig(model, &source, Some(&training)).map_err(|e| format!("{}: {e}", args.rig.display()))
}

/// `--pose NAME` or `--pose CLIP@PHASE`.
fn parse_pose(model: &BodyModel, given: &str) -> Result<Pose, String> {
    match given.split_once('@') {
        None => given
            .parse::<StillPose>()
            .map_err(err)?
            .pose(model)
            .map_err(err),
        Some((clip, phase)) => {
            let phase: f32 = phase
                .parse()
                .ok()
                .filter(|p: &f32| (0.0..1.0).contains(p))
                .ok_or_else(|| format!("--pose {given}: the phase must be a number in [0, 1)"))?;
            let clip = clip
                .parse::<Motion>()
                .map_err(err)?
                .clip(model)
                .map_err(err)?;
            Ok(clip.at_phase(phase))
        }
    }
}

/// `export --json`.
#[derive(Serialize)]
struct ExportReport {
    file: String,
    vertices: usize,
    joints: usize,
    targets: usize,
    animations: Vec<&'static str>,
    bytes: u64,
    coefficients: Vec<f32>,
}

/// `joints --json`, per body.
#[derive(Serialize)]
struct JointsReport {
    bones: Vec<BoneReport>,
}

/// One bone in `joints --json`.
#[derive(Serialize)]
struct BoneReport {
    name: String,
    parent: Option<String>,
    head: [f32; 3],
    tail: [f32; 3],
}

fn joints(path: &Path, meshes: &[PathBuf], coefficients: &[f32], as_json: bool) -> CliResult {
    let model = read_model(path).map_err(err)?;
    let rig = model
        .rig()
        .ok_or_else(|| format!("{}: {}", path.display(), SkeletonError::NoRig))?;
    let bodies: Vec<(String, Vec<f32>)> = if meshes.is_empty() {
        vec![("--coefficients".into(), coefficients.to_vec())]
    } else {
        let projector = model.projector().map_err(err)?;
        meshes
            .iter()
            .map(|mesh| {
                let positions = read_obj(mesh).map_err(err)?.positions;
                let projection = projector
                    .project(&positions)
                    .map_err(|e| format!("{}: {e}", mesh.display()))?;
                Ok((mesh.display().to_string(), projection.coefficients))
            })
            .collect::<Result<_, String>>()?
    };
    let mut reports = Vec::new();
    for (file, coefficients) in bodies {
        let points = model
            .joints(&coefficients)
            .map_err(|e| format!("{file}: {e}"))?;
        let bones = rig
            .bones
            .iter()
            .enumerate()
            .map(|(b, bone)| BoneReport {
                name: bone.name.clone(),
                parent: bone.parent.map(|p| rig.bones[usize::from(p)].name.clone()),
                head: points[2 * b],
                tail: points[2 * b + 1],
            })
            .collect();
        reports.push(FileReport {
            file,
            report: JointsReport { bones },
        });
    }
    if as_json {
        return print_json(&reports);
    }
    for report in &reports {
        println!("{}", report.file);
        for bone in &report.report.bones {
            let [hx, hy, hz] = bone.head;
            let [tx, ty, tz] = bone.tail;
            println!(
                "  {:<12} head {hx:8.4} {hy:8.4} {hz:8.4}  tail {tx:8.4} {ty:8.4} {tz:8.4}",
                bone.name
            );
        }
    }
    Ok(())
}

fn info(path: &Path, as_json: bool) -> CliResult {
    let model = read_model(path).map_err(err)?;
    let file_bytes = std::fs::metadata(path)
        .map_err(|e| format!("{}: {e}", path.display()))?
        .len();
    let training_bytes = model.training_set_bytes();
    let compression = training_bytes as f64 / file_bytes as f64;
    let cumulative = model.cumulative_variance();
    if as_json {
        let report = InfoReport {
            vertices: model.vertex_count(),
            faces: model.topology().face_count(),
            uvs: model.topology().uvs.len(),
            components: model.component_count(),
            samples: model.sample_count(),
            training_bodies: model.training_bodies(),
            std_devs: model.std_devs(),
            explained_variance: model.explained_variance(),
            cumulative_variance: &cumulative,
            file_bytes,
            training_bytes,
            compression_ratio: compression,
            format_version: io::FORMAT_VERSION,
            upsampling: model.upsampling().map(|(map, info)| UpsamplingReport {
                samples: model.sample_count(),
                neighbours: map.neighbours(),
                scheme: &info.scheme,
                sampling: &info.sampling,
                training_mean_error: info.training_mean_error,
                training_max_error: info.training_max_error,
            }),
            semantics: model.semantics().map(|s| SemanticsReport {
                features: &s.regression.names,
                feature_means: &s.regression.feature_means,
                density: s.density,
                landmarks: s.landmarks,
                mean_body: model.measure(&[]).ok(),
            }),
            rig: model.rig().map(|r| RigReport {
                bones: r.bones.iter().map(|b| b.name.as_str()).collect(),
                joint_source: &r.joints.source,
                training_mean_error: r.joints.training_mean_error,
                training_max_error: r.joints.training_max_error,
            }),
        };
        return print_json(&report);
    }
    println!("{}", path.display());
    println!(
        "  {} vertices, {} faces, {} UVs, {} training bodies",
        model.vertex_count(),
        model.topology().face_count(),
        model.topology().uvs.len(),
        model.training_bodies()
    );
    println!(
        "  {} bytes on disk; the training meshes take {} bytes: compression {:.1}×",
        file_bytes, training_bytes, compression
    );
    match model.upsampling() {
        Some((map, info)) => println!(
            "  {} samples, upsampling map with {} neighbours ({}, {}): training mean error {:.3} mm, max {:.3} mm",
            model.sample_count(),
            map.neighbours(),
            info.scheme,
            info.sampling,
            1e3 * info.training_mean_error,
            1e3 * info.training_max_error
        ),
        None => println!("  all vertices sampled (no upsampling map)"),
    }
    if let Some(rig) = model.rig() {
        println!(
            "  rig: {} bones, joint regressor from {}",
            rig.bones.len(),
            rig.joints.source
        );
    }
    println!(
        "  {:>4} {:>12} {:>10} {:>11}",
        "PC", "std dev (m)", "variance", "cumulative"
    );
    for (i, ((s, e), c)) in model
        .std_devs()
        .iter()
        .zip(model.explained_variance())
        .zip(&cumulative)
        .enumerate()
    {
        println!(
            "  {:>4} {:>12.4} {:>9.3} % {:>9.3} %",
            i + 1,
            s,
            100.0 * e,
            100.0 * c
        );
    }
    Ok(())
}

/// The output file in `dir` of each input (its file name, `fallback` without one), refusing two
/// inputs that would share an output and an output that is one of the inputs.
fn output_paths(inputs: &[PathBuf], dir: &Path, fallback: &str) -> Result<Vec<PathBuf>, String> {
    // each path resolved once (not once per input × output pair)
    let resolved = |p: &Path| p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
    let resolved_inputs: Vec<PathBuf> = inputs.iter().map(|p| resolved(p)).collect();
    let outputs: Vec<PathBuf> = inputs
        .iter()
        .map(|p| dir.join(p.file_name().unwrap_or(fallback.as_ref())))
        .collect();
    for (i, out) in outputs.iter().enumerate() {
        if let Some(j) = outputs[..i].iter().position(|o| o == out) {
            return Err(format!(
                "{} and {} would both be written to {}",
                inputs[j].display(),
                inputs[i].display(),
                out.display()
            ));
        }
        let out_resolved = resolved(out);
        if let Some(k) = resolved_inputs
            .iter()
            .position(|input| *input == out_resolved)
        {
            return Err(format!(
                "{} would overwrite the input {}",
                out.display(),
                inputs[k].display()
            ));
        }
    }
    Ok(outputs)
}

/// Fails early, before any work, when `output` cannot be written: its folder is missing or is
/// not a folder, or `output` itself is a folder.
fn check_writable_folder(output: &Path) -> CliResult {
    let dir = match output.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(format!(
            "{}: the folder {} does not exist",
            output.display(),
            dir.display()
        ));
    }
    if output.is_dir() {
        return Err(format!("{}: is a folder, not a file", output.display()));
    }
    Ok(())
}

/// The most bodies one `generate` or `interpolate` writes (about 1.3 TB of OBJ files for the
/// shipped model): beyond it a count is taken for a mistake.
const MAX_BODIES: usize = 1_000_000;

fn check_body_count(flag: &str, count: usize) -> CliResult {
    if count > MAX_BODIES {
        return Err(format!(
            "{flag} {count} is more than the {MAX_BODIES} bodies one run writes"
        ));
    }
    Ok(())
}

/// Writes `total` bodies as they come (one body in memory at a time): to `output` itself for
/// one body unless it is a folder, else into the folder `output` as `name(i)`. Many bodies get
/// a progress bar and, up front, the disk space they will take.
fn write_bodies(
    model: &BodyModel,
    bodies: impl Iterator<Item = Result<Vec<f32>, String>>,
    total: usize,
    output: &Path,
    pose: Option<&Pose>,
    name: impl Fn(usize) -> String,
) -> CliResult {
    let single = total == 1 && !output.is_dir();
    if !single {
        std::fs::create_dir_all(output).map_err(|e| format!("{}: {e}", output.display()))?;
    }
    let mut positions = vec![[0.0f32; 3]; model.vertex_count()];
    let mut scratch = BodyModelScratch::default();
    let quiet = total > 10;
    let bar = ProgressBar::hidden();
    for (i, coefficients) in bodies.enumerate() {
        let coefficients = coefficients?;
        match pose {
            None => model
                .evaluate(&coefficients, &mut scratch, &mut positions)
                .map_err(err),
            Some(pose) => model
                .pose(&coefficients, pose)
                .map(|p| positions = p)
                .map_err(err),
        }
        .map_err(|e| format!("body {i}: {e}"))?;
        let path = if single {
            output.to_path_buf()
        } else {
            output.join(name(i))
        };
        let comment = format!("generated by pcabody\ncoefficients {}", join(&coefficients));
        if i == 0 && quiet {
            let mut bytes = Vec::new();
            write_obj_to(&mut bytes, &positions, model.topology(), &comment).map_err(err)?;
            eprintln!(
                "writing {total} bodies to {}: about {:.1} GB",
                output.display(),
                bytes.len() as f64 * total as f64 / 1e9
            );
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            bar.set_length(total as u64);
            bar.set_style(
                ProgressStyle::with_template("writing [{bar:30}] {pos}/{len} ({eta} left)")
                    .expect("a valid template")
                    .progress_chars("=> "),
            );
        }
        write_obj(&path, &positions, model.topology(), &comment).map_err(err)?;
        if quiet {
            bar.inc(1);
        } else {
            eprintln!("{}", path.display());
        }
    }
    bar.finish_and_clear();
    Ok(())
}

fn join(values: &[f32]) -> String {
    values
        .iter()
        .map(|v| format!("{v:.4}"))
        .collect::<Vec<_>>()
        .join(",")
}

fn project(path: &Path, meshes: &[PathBuf], as_json: bool, output: Option<&Path>) -> CliResult {
    let model = read_model(path).map_err(err)?;
    let outputs = match output {
        Some(dir) => output_paths(meshes, dir, "mesh.obj")?,
        None => Vec::new(),
    };
    if let Some(dir) = output {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let mut results = Vec::new();
    let projector = model.projector().map_err(err)?;
    for (i, mesh_path) in meshes.iter().enumerate() {
        let mesh = read_obj(mesh_path).map_err(err)?;
        let projection = projector
            .project(&mesh.positions)
            .map_err(|e| format!("{}: {e}", mesh_path.display()))?;
        if let Some(out) = outputs.get(i) {
            let reconstruction = model
                .evaluate_to_vec(&projection.coefficients)
                .map_err(err)?;
            let comment = format!(
                "projection of {}\ncoefficients {}",
                mesh_path.display(),
                join(&projection.coefficients)
            );
            write_obj(out, &reconstruction, model.topology(), &comment).map_err(err)?;
        }
        if !as_json {
            println!(
                "{}: mean error {:.3} mm, max {:.3} mm, rms {:.3} mm; coefficients {}",
                mesh_path.display(),
                1e3 * projection.mean_error,
                1e3 * projection.max_error,
                1e3 * projection.rms_error,
                join(&projection.coefficients)
            );
        }
        results.push(FileReport {
            file: mesh_path.display().to_string(),
            report: projection,
        });
    }
    if as_json {
        print_json(&results)?;
    }
    Ok(())
}

/// One line of measurements.
fn describe(m: &Measurements) -> String {
    format!(
        "stature {:.4} m, mass {:.2} kg ({:.2} L), chest {:.3} m, waist {:.3} m, hips {:.3} m, inseam {:.3} m",
        m.stature,
        m.mass,
        1e3 * m.volume,
        m.chest,
        m.waist,
        m.hips,
        m.inseam
    )
}

fn measure(
    meshes: &[PathBuf],
    model: Option<&Path>,
    density: Option<f32>,
    as_json: bool,
) -> CliResult {
    let model = model.map(read_model).transpose().map_err(err)?;
    let shared = match &model {
        Some(model) => {
            let measurer = model.measurer().map_err(err)?;
            let density = density.unwrap_or(measurer.density());
            Some(
                Measurer::new(
                    model.topology(),
                    model.vertex_count(),
                    measurer.landmarks(),
                    density,
                )
                .map_err(err)?,
            )
        }
        None => None,
    };
    let mut results = Vec::new();
    for path in meshes {
        let named = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
        let mesh = read_obj(path).map_err(err)?;
        let measured = match &shared {
            Some(measurer) => measurer.measure(&mesh.positions),
            None => Landmarks::detect(&mesh.positions, &mesh.topology)
                .and_then(|landmarks| {
                    Measurer::new(
                        &mesh.topology,
                        mesh.positions.len(),
                        landmarks,
                        density.unwrap_or(bevy_pca_body::geometry::DEFAULT_DENSITY),
                    )
                })
                .and_then(|measurer| measurer.measure(&mesh.positions)),
        }
        .map_err(|e| named(&e))?;
        if !as_json {
            println!("{}: {}", path.display(), describe(&measured));
        }
        results.push(FileReport {
            file: path.display().to_string(),
            report: measured,
        });
    }
    if as_json {
        print_json(&results)?;
    }
    Ok(())
}

/// The named columns of a CSV feature file, one value per input mesh (matched by file name).
fn feature_columns(
    csv: &Path,
    columns: &[String],
    meshes: &[PathBuf],
) -> Result<Vec<(String, Vec<f64>)>, String> {
    let text = std::fs::read_to_string(csv).map_err(|e| format!("{}: {e}", csv.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| format!("{}: empty file", csv.display()))?
        .split(',')
        .map(str::trim)
        .collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| format!("{}: no column {name:?}", csv.display()))
    };
    let file_column = column("file")?;
    let wanted = columns
        .iter()
        .map(|c| column(c))
        .collect::<Result<Vec<_>, _>>()?;
    let mut rows = std::collections::HashMap::new();
    for (n, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != header.len() {
            return Err(format!(
                "{} line {}: {} cells, the header has {}",
                csv.display(),
                n + 2,
                cells.len(),
                header.len()
            ));
        }
        let values = wanted
            .iter()
            .map(|&c| {
                cells[c]
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        format!(
                            "{} line {}: {} = {:?} is not a finite number",
                            csv.display(),
                            n + 2,
                            header[c],
                            cells[c]
                        )
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        rows.insert(cells[file_column].to_string(), values);
    }
    let mut out: Vec<(String, Vec<f64>)> =
        columns.iter().map(|c| (c.clone(), Vec::new())).collect();
    for mesh in meshes {
        let name = mesh
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let values = rows
            .get(&name)
            .ok_or_else(|| format!("{}: no row for {name:?}", csv.display()))?;
        for (column, &v) in out.iter_mut().zip(values) {
            column.1.push(v);
        }
    }
    Ok(out)
}

/// The marker file of `scan`: `markers` itself, or in the folder `markers`, `markers_XXX.json`
/// for `scan_XXX.obj` (else `<scan stem>.json`).
fn marker_file(markers: &Path, scan: &Path) -> PathBuf {
    if !markers.is_dir() {
        return markers.to_path_buf();
    }
    let stem = scan
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    match stem.strip_prefix("scan_") {
        Some(id) => markers.join(format!("markers_{id}.json")),
        None => markers.join(format!("{stem}.json")),
    }
}

/// Length units of `fit --scan-units`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Units {
    /// Metres.
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
}

impl Units {
    /// One unit in metres.
    fn metres(self) -> f32 {
        match self {
            Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
        }
    }
}

/// `points` times `factor`, in place.
fn scale(points: &mut [[f32; 3]], factor: f32) {
    for c in points.as_flattened_mut() {
        *c *= factor;
    }
}

fn fit(
    model_path: &Path,
    scans: &[PathBuf],
    markers: &Path,
    output: &Path,
    refine: bool,
    unit: f32,
    as_json: bool,
) -> CliResult {
    let model = read_model(model_path).map_err(err)?;
    let outputs = output_paths(scans, output, "fit.obj")?;
    std::fs::create_dir_all(output).map_err(|e| format!("{}: {e}", output.display()))?;
    let options = FitOptions::default().refine(refine);
    let bar = ProgressBar::new(scans.len() as u64).with_style(
        ProgressStyle::with_template("fitting {msg} [{bar:30}] {pos}/{len}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let mut results = Vec::new();
    for (scan_path, out) in scans.iter().zip(&outputs) {
        bar.set_message(scan_path.display().to_string());
        let named = |e: &dyn std::fmt::Display| format!("{}: {e}", scan_path.display());
        let mut scan = read_obj(scan_path).map_err(err)?;
        let mut markers = read_markers(&marker_file(markers, scan_path)).map_err(err)?;
        scale(&mut scan.positions, unit);
        for marker in &mut markers {
            scale(std::slice::from_mut(&mut marker.position), unit);
        }
        let mut fitted = fit_scan(&model, &scan, &markers, &options).map_err(|e| named(&e))?;
        scale(&mut fitted.positions, 1.0 / unit);
        let comment = format!(
            "fit of {} by pcabody\ncoefficients {}",
            scan_path.display(),
            join(&fitted.coefficients)
        );
        write_obj(out, &fitted.positions, model.topology(), &comment).map_err(err)?;
        bar.inc(1);
        if !as_json {
            bar.suspend(|| {
                println!(
                    "{}: scan → fit {:.3} mm (model fit {:.3} mm), {:.2} s",
                    scan_path.display(),
                    1e3 * fitted.mean_surface_distance,
                    1e3 * fitted.model_mean_surface_distance,
                    fitted.seconds
                )
            });
        }
        results.push(FileReport {
            file: scan_path.display().to_string(),
            report: FitReport {
                mean_surface_distance: fitted.mean_surface_distance,
                model_mean_surface_distance: fitted.model_mean_surface_distance,
                coefficients: fitted.coefficients,
                rotation: fitted.rotation,
                translation: fitted.translation,
                seconds: fitted.seconds,
            },
        });
    }
    bar.finish_and_clear();
    if as_json {
        print_json(&results)?;
    }
    Ok(())
}

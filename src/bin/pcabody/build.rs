//! `pcabody build`: a model from registered OBJ meshes, with its semantic controls, rig and helper
//! points.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use bevy_pca_body::io;
use bevy_pca_body::io::{read_registered_set, write_model};
use bevy_pca_body::model::{
    BodyModel, BuildError, BuildOptions, BuildStage, ComponentSelection, HelperPoints,
    RegisteredSet, Rig, SamplingMethod, Semantics, TrainingPoints, WeightScheme, build_model,
    fit_points,
};
use bevy_pca_body::rig::{RigFitError, RigSource, TrainingJoints, fit_rig, skin_influences};
use indicatif::{ProgressBar, ProgressStyle};

use crate::common::{CliResult, check_not_an_input, check_writable_folder, err};

#[derive(clap::Args)]
pub(crate) struct Args {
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
    /// A folder with the exact helper points of each input mesh (an OBJ of `v` lines of the same
    /// file name, e.g. the shared data's `helpers/`): stored as points linear in the
    /// coefficients, fitted by least squares, which MakeHuman's clothes and hair are tied to.
    #[arg(long)]
    helpers: Option<PathBuf>,
    /// Skin weights over the base mesh with its helpers (MPFB2's `{"weights": {bone: …}}`
    /// layout, e.g. weights.game_engine.json): the helpers' weights are stored with them.
    #[arg(long, requires_all = ["helpers", "rig"])]
    helper_skin: Option<PathBuf>,
}

pub(crate) fn run(args: Args) -> CliResult {
    let Args {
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
        helpers,
        helper_skin,
    } = args;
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
    let helpers = helpers.map(|folder| HelperArgs {
        folder,
        skin: helper_skin,
    });
    let given: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    check_not_an_input(&output, &given)?;
    build(
        &inputs,
        limit,
        &output,
        &options,
        semantics.as_ref(),
        rig.as_ref(),
        helpers.as_ref(),
    )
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
    helpers: Option<&HelperArgs>,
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
    if limit == Some(0) {
        return Err("--limit 0 keeps no meshes: a model needs at least 2".into());
    }
    // the rig's files are read before any work: a broken one is named at once
    let rig_files = rig.map(read_rig_files).transpose()?;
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
    let model = match (rig, &rig_files) {
        (Some(args), Some(files)) => {
            stage.set_message("fitting the joint regressor");
            let rig = build_rig(&model, &set, args, files)?;
            model.with_rig(Some(rig)).map_err(err)?
        }
        _ => model,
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
    let model = match helpers {
        None => model,
        Some(args) => {
            let helpers = build_helpers(&model, &set, args)?;
            model.with_helpers(Some(helpers)).map_err(err)?
        }
    };
    if helpers.is_some() {
        time_stage("helpers", &mut stages);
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
    if let Some(helpers) = model.helpers() {
        let p = &helpers.points;
        eprintln!(
            "helpers: {} points{}: training error mean {:.3} mm, max {:.3} mm",
            helpers.len(),
            if helpers.skin.is_some() {
                " with skin weights"
            } else {
                ""
            },
            1e3 * p.training_mean_error.unwrap_or(0.0),
            1e3 * p.training_max_error.unwrap_or(0.0)
        );
    }
    Ok(())
}

/// What `build` needs for the helper points.
struct HelperArgs {
    folder: PathBuf,
    skin: Option<PathBuf>,
}

/// The helper points of a freshly built model: fitted to each input's exact helpers (the file of
/// the same name in the folder), with their skin weights when a weights file is given.
fn build_helpers(
    model: &BodyModel,
    set: &RegisteredSet,
    args: &HelperArgs,
) -> Result<HelperPoints, String> {
    let points: Vec<Vec<[f32; 3]>> = set
        .paths
        .iter()
        .map(|path| {
            let name = path
                .file_name()
                .ok_or_else(|| format!("{} has no file name", path.display()))?;
            io::read_obj_points(&args.folder.join(name)).map_err(err)
        })
        .collect::<Result<_, _>>()?;
    let count = points[0].len();
    let training: Vec<TrainingPoints> = set
        .bodies
        .iter()
        .zip(&points)
        .map(|(body, points)| TrainingPoints { body, points })
        .collect();
    let regressor = fit_points(model, count, &training, "exact helpers")
        .map_err(|e| format!("{}: {e}", args.folder.display()))?;
    let skin = match (&args.skin, model.rig()) {
        (Some(path), Some(rig)) => {
            let names: Vec<&str> = rig.bones.iter().map(|b| b.name.as_str()).collect();
            let weights = io::read_bone_weights(path, &names).map_err(err)?;
            let n = model.vertex_count();
            if weights.len() != n + count {
                return Err(format!(
                    "{}: weights for {} vertices, the model has {n} and {count} helpers",
                    path.display(),
                    weights.len()
                ));
            }
            let skin = skin_influences(&weights[n..], rig.bones.len())
                .map_err(|e| format!("{}: helper {e}", path.display()))?;
            Some(skin)
        }
        _ => None,
    };
    Ok(HelperPoints {
        points: regressor,
        skin,
    })
}

/// What `build` needs for the rig.
struct RigArgs {
    rig: PathBuf,
    joints: Option<PathBuf>,
}

/// The rig file and, where given, the exact joints file, read.
struct RigFiles {
    source: RigSource,
    exact: Option<HashMap<String, Vec<[f32; 3]>>>,
}

fn read_rig_files(args: &RigArgs) -> Result<RigFiles, String> {
    let source = io::read_rig_source(&args.rig).map_err(err)?;
    let exact = match &args.joints {
        Some(path) => {
            let names: Vec<&str> = source.bones.iter().map(|b| b.name.as_str()).collect();
            Some(io::read_exact_joints(path, &names).map_err(err)?)
        }
        None => None,
    };
    Ok(RigFiles { source, exact })
}

/// The rig of a freshly built model: the rig file's bones and skin, the joint regressor fitted to
/// the exact joints of the inputs (matched by file name) or from the rig's vertex rules.
fn build_rig(
    model: &BodyModel,
    set: &RegisteredSet,
    args: &RigArgs,
    files: &RigFiles,
) -> Result<Rig, String> {
    let source = &files.source;
    let (Some(joints_path), Some(exact)) = (&args.joints, &files.exact) else {
        return fit_rig(model, source, None).map_err(|e| format!("{}: {e}", args.rig.display()));
    };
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
    fit_rig(model, source, Some(&training)).map_err(|e| match e {
        // bad joints are the joints file's, of the body named by its file
        RigFitError::BadTrainingJoints { body, reason } => format!(
            "{}: the joints of {}: {reason}",
            joints_path.display(),
            set.paths[body].display()
        ),
        e => format!("{}: {e}", args.rig.display()),
    })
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

//! `pcabody`: build, inspect and use PCA body-shape models from the command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use bevy_pca_body::{
    BodyModel, BuildOptions, BuildStage, ComponentSelection, SamplingMethod, WeightScheme,
    build_model, format, read_model, read_obj, read_registered_set, write_model, write_obj,
};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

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
        /// Number of random bodies.
        #[arg(long, default_value_t = 1)]
        count: usize,
        /// Clip random coefficients at ±k standard deviations.
        #[arg(long)]
        clip: Option<f32>,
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

fn main() -> ExitCode {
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
            let options = BuildOptions {
                components,
                samples,
                sampling,
                neighbours,
                weights,
            };
            build(&inputs, limit, &output, &options)
        }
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
        } => {
            let model = read_model(&model).map_err(err)?;
            let bodies = if random {
                model.sample(seed, count, clip)
            } else if !alpha.is_empty() {
                vec![model.alpha_to_coefficients(&alpha).map_err(err)?]
            } else {
                vec![coefficients]
            };
            write_bodies(&model, &bodies, &output, |i| format!("body_{i:03}.obj"))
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
            let model = read_model(&model).map_err(err)?;
            let ca = model
                .project(&read_obj(&a).map_err(err)?.positions)
                .map_err(err)?
                .coefficients;
            let cb = model
                .project(&read_obj(&b).map_err(err)?.positions)
                .map_err(err)?
                .coefficients;
            let bodies = (0..steps)
                .map(|i| model.interpolate(&cb, &ca, i as f32 / (steps - 1) as f32))
                .collect::<Result<Vec<_>, _>>()
                .map_err(err)?;
            std::fs::create_dir_all(&output).map_err(|e| format!("{}: {e}", output.display()))?;
            write_bodies(&model, &bodies, &output, |i| format!("step_{i:03}.obj"))
        }
    }
}

fn spinner(message: &str) -> ProgressBar {
    let bar = ProgressBar::new_spinner().with_message(message.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(100));
    bar
}

fn build(
    inputs: &[PathBuf],
    limit: Option<usize>,
    output: &Path,
    options: &BuildOptions,
) -> CliResult {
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
    .map_err(err)?;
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
    write_model(output, &model).map_err(err)?;
    let cumulative = model.cumulative_variance();
    eprintln!(
        "{}: {} bodies, {} vertices, {} components ({:.2} % of the variance), {} samples; read {:.2} s, total {:.2} s",
        output.display(),
        set.bodies.len(),
        model.vertex_count(),
        model.component_count(),
        100.0 * cumulative.last().copied().unwrap_or(0.0),
        model.sample_count(),
        read_seconds,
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
    let upsampling = model.upsampling().map(|(map, info)| {
        json!({
            "samples": model.sample_count(),
            "neighbours": map.neighbours(),
            "scheme": info.scheme,
            "sampling": info.sampling,
            "training_mean_error": info.training_mean_error,
            "training_max_error": info.training_max_error,
        })
    });
    if as_json {
        let doc = json!({
            "vertices": model.vertex_count(),
            "faces": model.topology().face_count(),
            "uvs": model.topology().uvs.len(),
            "components": model.component_count(),
            "samples": model.sample_count(),
            "training_bodies": model.training_bodies(),
            "std_devs": model.std_devs(),
            "explained_variance": model.explained_variance(),
            "cumulative_variance": cumulative,
            "file_bytes": file_bytes,
            "training_bytes": training_bytes,
            "compression_ratio": compression,
            "format_version": format::FORMAT_VERSION,
            "upsampling": upsampling,
        });
        println!("{}", serde_json::to_string_pretty(&doc).map_err(err)?);
        return Ok(());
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

fn write_bodies(
    model: &BodyModel,
    bodies: &[Vec<f32>],
    output: &Path,
    name: impl Fn(usize) -> String,
) -> CliResult {
    let single = bodies.len() == 1 && !output.is_dir();
    if !single {
        std::fs::create_dir_all(output).map_err(|e| format!("{}: {e}", output.display()))?;
    }
    for (i, coefficients) in bodies.iter().enumerate() {
        let positions = model.evaluate_to_vec(coefficients).map_err(err)?;
        let path = if single {
            output.to_path_buf()
        } else {
            output.join(name(i))
        };
        let comment = format!("generated by pcabody\ncoefficients {}", join(coefficients));
        write_obj(&path, &positions, model.topology(), &comment).map_err(err)?;
        eprintln!("{}", path.display());
    }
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
    if let Some(dir) = output {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let mut results = Vec::new();
    for mesh_path in meshes {
        let mesh = read_obj(mesh_path).map_err(err)?;
        let projection = model
            .project(&mesh.positions)
            .map_err(|e| format!("{}: {e}", mesh_path.display()))?;
        if let Some(dir) = output {
            let reconstruction = model
                .evaluate_to_vec(&projection.coefficients)
                .map_err(err)?;
            let name = mesh_path
                .file_name()
                .map_or_else(|| "mesh.obj".into(), |n| n.to_owned());
            let comment = format!(
                "projection of {}\ncoefficients {}",
                mesh_path.display(),
                join(&projection.coefficients)
            );
            write_obj(&dir.join(name), &reconstruction, model.topology(), &comment).map_err(err)?;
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
        results.push(json!({
            "file": mesh_path.display().to_string(),
            "coefficients": projection.coefficients,
            "mean_error": projection.mean_error,
            "max_error": projection.max_error,
            "rms_error": projection.rms_error,
        }));
    }
    if as_json {
        println!("{}", serde_json::to_string_pretty(&results).map_err(err)?);
    }
    Ok(())
}

//! `pcabody`: build, inspect and use PCA body-shape models from the command line.

mod bind;
mod build;
mod code;
mod common;
mod export;
mod fit;
mod generate;
mod info;
mod interpolate;
mod joints;
mod measure;
mod project;
mod retarget;
mod wear;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::common::CliResult;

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
    Build(build::Args),
    /// Export a body as glTF 2.0 binary (GLB): mesh, UVs, skeleton and skin, the leading
    /// components as live morph targets, and clips.
    Export(export::Args),
    /// A body as a short shape code (encode), or a code back to a body (decode).
    Code(code::Args),
    /// Print each bone's head and tail (metres) for meshes (projected first) or coefficients.
    Joints(joints::Args),
    /// Measure meshes: stature, volume, mass, chest, waist and hip girths, inseam.
    Measure(measure::Args),
    /// Describe a model.
    Info(info::Args),
    /// Write bodies of the model as OBJ files.
    Generate(generate::Args),
    /// Project registered meshes onto the model: coefficients and reconstruction error.
    Project(project::Args),
    /// Fit the model to range scans (any triangle meshes) with their markers: meshes in the
    /// model's topology.
    Fit(fit::Args),
    /// Write a morph sequence between two registered meshes (through their coefficients).
    Interpolate(interpolate::Args),
    /// Bind any mesh modelled around the mean body to the model: a `.mhclo` that makes it follow
    /// every body, as `generate --wear` and the plugin wear it.
    Bind(bind::Args),
    /// Carry a BVH clip (motion capture, another rig's) onto the model's rig: the mapping used,
    /// and the clip as BVH on the model's skeleton.
    Retarget(retarget::Args),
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

fn run(cli: Cli) -> CliResult {
    match cli.command {
        Command::Build(args) => build::run(args),
        Command::Export(args) => export::run(args),
        Command::Code(args) => code::run(args),
        Command::Joints(args) => joints::run(args),
        Command::Measure(args) => measure::run(args),
        Command::Info(args) => info::run(args),
        Command::Generate(args) => generate::run(args),
        Command::Project(args) => project::run(args),
        Command::Fit(args) => fit::run(args),
        Command::Interpolate(args) => interpolate::run(args),
        Command::Bind(args) => bind::run(args),
        Command::Retarget(args) => retarget::run(args),
    }
}

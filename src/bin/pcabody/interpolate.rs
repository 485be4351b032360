//! `pcabody interpolate`: a morph sequence between two registered meshes, through their
//! coefficients.

use std::path::{Path, PathBuf};

use crate::common::{
    CliResult, check_body_count, check_is_a_body, check_not_an_input, err, read_body_mesh,
    read_model_named, write_bodies,
};

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    a: PathBuf,
    b: PathBuf,
    /// Number of bodies in the sequence (A first, B last).
    #[arg(long, default_value_t = 10)]
    steps: usize,
    #[arg(short, long)]
    output: PathBuf,
}

pub(crate) fn run(args: Args) -> CliResult {
    let Args {
        model,
        a,
        b,
        steps,
        output,
    } = args;
    if steps < 2 {
        return Err("--steps must be at least 2".into());
    }
    check_body_count("--steps", steps)?;
    for i in 0..steps {
        check_not_an_input(&output.join(step_name(i)), &[&model, &a, &b])?;
    }
    let model = read_model_named(&model)?;
    let coefficients = |mesh: &Path| -> Result<Vec<f32>, String> {
        let projection = model
            .project(&read_body_mesh(&model, mesh)?)
            .map_err(|e| format!("{}: {e}", mesh.display()))?;
        check_is_a_body(&model, mesh, &projection)?;
        Ok(projection.coefficients)
    };
    let (ca, cb) = (coefficients(&a)?, coefficients(&b)?);
    let bodies = (0..steps).map(|i| {
        model
            .interpolate(&cb, &ca, i as f32 / (steps - 1) as f32)
            .map_err(err)
    });
    std::fs::create_dir_all(&output).map_err(|e| format!("{}: {e}", output.display()))?;
    write_bodies(&model, bodies, steps, &output, None, None, step_name).map(drop)
}

/// The file name of step `i` in the output folder.
fn step_name(i: usize) -> String {
    format!("step_{i:03}.obj")
}

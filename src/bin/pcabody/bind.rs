//! `pcabody bind`: a binding (`.mhclo`) for any mesh modelled around the model's mean body.

use std::path::PathBuf;

use bevy_pca_body::io::{read_obj, write_proxy};
use bevy_pca_body::proxy::{BindOptions, DEFAULT_Z_DEPTH, bind};

use crate::common::{CliResult, check_not_an_input, err, read_model_named};

#[derive(clap::Args)]
pub(crate) struct Args {
    model: PathBuf,
    /// The garment: an OBJ modelled around the model's mean body (e.g. on `pcabody export`'s
    /// mean body in Blender), in the model's units.
    garment: PathBuf,
    /// The `.mhclo` to write; its `obj_file` names the garment relative to it.
    #[arg(short, long)]
    output: PathBuf,
    /// The item's name (default: the garment's file stem).
    #[arg(long)]
    name: Option<String>,
    /// Its layer: higher is outer (MakeHuman: 50 for clothes, 5 for shoes and eyebrows).
    #[arg(long, default_value_t = DEFAULT_Z_DEPTH)]
    z_depth: i32,
    /// Hide body vertices within this distance (metres) behind the garment; 0 hides only those
    /// it touches, `none` hides nothing.
    #[arg(long, default_value = "0.02")]
    hide_within: String,
}

pub(crate) fn run(args: Args) -> CliResult {
    check_not_an_input(&args.output, &[&args.model, &args.garment])?;
    let hide_within = match args.hide_within.as_str() {
        "none" => None,
        d => Some(d.parse::<f32>().map_err(|_| {
            format!("--hide-within must be a distance in metres or `none`, got {d:?}")
        })?),
    };
    let model = read_model_named(&args.model)?;
    let mesh = read_obj(&args.garment).map_err(err)?;
    let name = args.name.unwrap_or_else(|| {
        args.garment
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "item".into())
    });
    let options = BindOptions::default()
        .name(name)
        .z_depth(args.z_depth)
        .hide_within(hide_within);
    let item = bind(&model, &mesh.positions, mesh.topology, &options)
        .map_err(|e| format!("{}: {e}", args.garment.display()))?;
    let obj_file = relative_to(&args.garment, &args.output);
    write_proxy(&args.output, &item, &obj_file).map_err(err)?;
    eprintln!(
        "{}: {} vertices bound, {} body vertices hidden",
        args.output.display(),
        item.vertex_count(),
        item.delete_verts().len()
    );
    Ok(())
}

/// `target` as a path relative to `file`'s folder when it lies in it, else absolute.
fn relative_to(target: &std::path::Path, file: &std::path::Path) -> String {
    let absolute = |p: &std::path::Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let target = absolute(target);
    let folder = absolute(file);
    let folder = folder.parent().unwrap_or(std::path::Path::new(""));
    match target.strip_prefix(folder) {
        Ok(relative) => relative.to_string_lossy().into_owned(),
        Err(_) => target.to_string_lossy().into_owned(),
    }
}

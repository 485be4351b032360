//! Headless use, as a tool or a server would: load the model through Bevy's asset system with
//! `MinimalPlugins` (no window, no GPU) and write a few bodies as OBJ files.
//!
//! `cargo run --example generate -- [OUT_DIR] [COUNT]` (default `generated`, 4)

use bevy::asset::{AssetPlugin, AssetServer, Assets, Handle};
use bevy::prelude::*;
use bevy_pca_body::model::BodyModel;
use bevy_pca_body::plugin::BodyModelPlugin;

fn main() {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(args.next().unwrap_or_else(|| "generated".into()));
    let count: u64 = args
        .next()
        .map_or(4, |c| c.parse().expect("COUNT is a number"));
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        // the crate's own assets/ unless BEVY_ASSET_ROOT says otherwise
        match std::env::var_os("BEVY_ASSET_ROOT") {
            Some(_) => AssetPlugin::default(),
            None => AssetPlugin {
                file_path: concat!(env!("CARGO_MANIFEST_DIR"), "/assets").into(),
                ..Default::default()
            },
        },
        bevy::mesh::MeshPlugin,
        BodyModelPlugin::default(),
    ));
    app.finish();
    app.cleanup();
    let handle: Handle<BodyModel> = app
        .world()
        .resource::<AssetServer>()
        .load("bodies/makehuman.pcabody");
    let model = loop {
        app.update();
        if let Some(model) = app.world().resource::<Assets<BodyModel>>().get(&handle) {
            break model.clone();
        }
        if let Some(bevy::asset::LoadState::Failed(err)) = app
            .world()
            .resource::<AssetServer>()
            .get_load_state(&handle)
        {
            eprintln!("error: {err}");
            std::process::exit(1);
        }
    };
    std::fs::create_dir_all(&out).expect("the output folder can be created");
    for seed in 0..count {
        let coefficients = model.sample(seed, 1, Some(2.5)).unwrap().remove(0);
        let positions = model
            .evaluate_to_vec(&coefficients)
            .expect("sampled coefficients are valid");
        let path = out.join(format!("body_seed{seed}.obj"));
        let comment = format!("bevy_pca_body generate example, seed {seed}");
        bevy_pca_body::io::write_obj(&path, &positions, model.topology(), &comment)
            .expect("the OBJ can be written");
        println!("{}", path.display());
    }
}

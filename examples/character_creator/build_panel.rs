//! The source report's build panel (`--train-dir`): k models, sample points and components,
//! a rebuild on a background thread with a progress bar, and the finished model swapped in live.

use std::sync::{Arc, Mutex};

use bevy::prelude::*;
use bevy_egui::egui;
use bevy_pca_body::io::read_registered_set;
use bevy_pca_body::model::{BodyModel, BuildOptions, ComponentSelection, build_model};
use bevy_pca_body::plugin::BodyShape;

use crate::state::Creator;

/// The source report's build panel: how many models k to load, how many sample points.
pub struct TrainPanel {
    dir: std::path::PathBuf,
    models: usize,
    samples: usize,
    components: usize,
    job: Option<Arc<Mutex<Job>>>,
}

impl TrainPanel {
    /// The panel for the registered bodies in `dir`, at the report's defaults.
    pub fn new(dir: std::path::PathBuf) -> Self {
        Self {
            dir,
            models: 25,
            samples: 1500,
            components: 20,
            job: None,
        }
    }
}

#[derive(Default)]
struct Job {
    progress: f32,
    stage: String,
    result: Option<Result<BodyModel, String>>,
}

/// The report's GUI: k models, sample points, rebuild in the background with a progress bar.
pub fn build_panel(ui: &mut egui::Ui, train: &mut TrainPanel) {
    ui.heading("Build the model");
    ui.label(format!("from {}", train.dir.display()));
    let running = train.job.is_some();
    ui.add_enabled_ui(!running, |ui| {
        ui.add(egui::Slider::new(&mut train.models, 2..=200).text("models k"));
        ui.add(
            egui::Slider::new(&mut train.samples, 100..=13380)
                .logarithmic(true)
                .text("sample points"),
        );
        ui.add(egui::Slider::new(&mut train.components, 1..=60).text("components"));
        if ui.button("Rebuild").clicked() {
            let job = Arc::new(Mutex::new(Job {
                stage: "reading".into(),
                ..default()
            }));
            let (dir, k, samples, components) = (
                train.dir.clone(),
                train.models,
                train.samples,
                train.components,
            );
            let worker = job.clone();
            std::thread::spawn(move || {
                let set_progress = |p: f32, stage: &str| {
                    if let Ok(mut j) = worker.lock() {
                        j.progress = p;
                        j.stage = stage.into();
                    }
                };
                let result = read_registered_set(&[dir], Some(k), &|done, total| {
                    set_progress(0.5 * done as f32 / total as f32, "reading")
                })
                .map_err(|e| e.to_string())
                .and_then(|set| {
                    let options = BuildOptions::default()
                        .components(ComponentSelection::Count(components))
                        .samples(Some(samples));
                    build_model(&set, &options, &mut |stage| {
                        set_progress(0.75, &format!("{stage:?}"))
                    })
                    .map_err(|e| e.to_string())
                });
                if let Ok(mut j) = worker.lock() {
                    j.progress = 1.0;
                    j.result = Some(result);
                }
            });
            train.job = Some(job);
        }
    });
    if let Some(job) = &train.job
        && let Ok(j) = job.lock()
    {
        ui.add(egui::ProgressBar::new(j.progress).text(j.stage.clone()));
    }
}

/// Swaps a finished rebuild into the model asset: every entity using it reshapes.
pub fn finish_rebuild(
    mut creator: ResMut<Creator>,
    mut models: ResMut<Assets<BodyModel>>,
    mut shapes: Query<&mut BodyShape>,
) {
    let creator = &mut *creator;
    let Some(train) = &mut creator.train else {
        return;
    };
    let Some(job) = &train.job else { return };
    let result = job.lock().ok().and_then(|mut j| j.result.take());
    let Some(result) = result else { return };
    train.job = None;
    creator.status = match result {
        Ok(model) => {
            let text = format!(
                "rebuilt: {} bodies, {} samples, {} components",
                model.training_bodies(),
                model.sample_count(),
                model.component_count()
            );
            // a model with fewer components must not get more coefficients than it has
            for mut shape in &mut shapes {
                if shape.coefficients.len() > model.component_count() {
                    shape.coefficients.truncate(model.component_count());
                }
            }
            if models.insert(&creator.model, model).is_err() {
                "could not swap the model in".into()
            } else {
                text
            }
        }
        Err(e) => format!("rebuild failed: {e}"),
    };
}

//! The wardrobe: the shipped items, worn or not, several at once.

use bevy::prelude::*;
use bevy_egui::egui;
use bevy_pca_body::plugin::{BodyItem, BodyOutfit};

use crate::common::wardrobe::{ITEMS, stem};

/// Every shipped item's handle and whether the body wears it, in [`ITEMS`] order.
#[derive(Default)]
pub struct Wardrobe {
    pub items: Vec<(Handle<BodyItem>, bool)>,
}

impl Wardrobe {
    /// Loads the shipped items; those whose file stem is in `worn` are worn from the start.
    pub fn load(server: &AssetServer, worn: &[String]) -> Self {
        Self {
            items: ITEMS
                .iter()
                .map(|(_, path, _)| (server.load(*path), worn.iter().any(|w| w == stem(path))))
                .collect(),
        }
    }

    /// The outfit of the items worn.
    pub fn outfit(&self) -> BodyOutfit {
        BodyOutfit::new(
            self.items
                .iter()
                .filter(|(_, worn)| *worn)
                .map(|(h, _)| h.clone()),
        )
    }

    /// The wardrobe section: one toggle per item. Returns the new outfit when one changed.
    pub fn section(&mut self, ui: &mut egui::Ui) -> Option<BodyOutfit> {
        ui.heading("Wardrobe");
        let mut changed = false;
        ui.horizontal_wrapped(|ui| {
            for ((_, worn), (label, _, _)) in self.items.iter_mut().zip(ITEMS) {
                changed |= ui.toggle_value(worn, label).changed();
            }
        });
        changed.then(|| self.outfit())
    }
}

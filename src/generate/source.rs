//! Where a generation's motion came from, as the manifest records it.

use serde::{Deserialize, Serialize};

/// The human motion a generation used, as the manifest records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Source {
    /// A human library window, translated by the animal D_t.
    Library {
        /// Its dataset window id.
        id: String,
        /// Its caption that matched best.
        caption: String,
        /// Cosine similarity of that caption to the prompt's human version.
        similarity: f32,
        /// Its place among the matches (0 = best), chosen by the seed.
        rank: usize,
        /// First frame used (20 fps).
        start_frame: usize,
        /// Used mirrored left to right: the window shows the other side than the prompt names.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        mirrored: bool,
    },
    /// An animal training window (real animal motion, decoded on the species).
    AnimalLibrary {
        /// Its dataset window id.
        id: String,
        /// Its caption that matched best.
        caption: String,
        /// Cosine similarity of that caption's human version to the prompt's human version.
        similarity: f32,
        /// Its place among the matches (0 = best), chosen by the seed.
        rank: usize,
        /// First frame used (20 fps).
        start_frame: usize,
        /// Used mirrored left to right: the window shows the other side than the prompt names.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        mirrored: bool,
    },
    /// The user's file.
    File {
        /// Its path as given.
        path: String,
    },
    /// No human motion: D_t rolled out from the text.
    TextOnly {
        /// Why.
        reason: String,
    },
}

impl Source {
    /// Whether the source motion was used mirrored left to right.
    pub fn mirrored(&self) -> bool {
        match self {
            Source::Library { mirrored, .. } | Source::AnimalLibrary { mirrored, .. } => *mirrored,
            Source::File { .. } | Source::TextOnly { .. } => false,
        }
    }
}

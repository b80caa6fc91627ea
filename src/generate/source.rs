//! Where a generation's motion came from, as the manifest records it.

use serde::{Deserialize, Serialize};

/// A library window a generation used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pick {
    /// Its dataset window id.
    pub id: String,
    /// Its caption that matched best.
    pub caption: String,
    /// Cosine similarity of that caption (its human version, for animal windows) to the
    /// prompt's human version.
    pub similarity: f32,
    /// Its place among the matches (0 = best), chosen by the seed.
    pub rank: usize,
    /// First frame used (20 fps).
    pub start_frame: usize,
    /// Used mirrored left to right: the window shows the other side than the prompt names.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub mirrored: bool,
    /// Played at this fraction of its rate (absent: as captured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pace: Option<f64>,
}

/// The human motion a generation used, as the manifest records it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Source {
    /// A human library window, translated by the animal D_t.
    Library(Pick),
    /// An animal training window (real animal motion, replayed on the species).
    AnimalLibrary(Pick),
    /// Captured animal frames played as they are (a change or hold of posture).
    Captured {
        /// The capture's id.
        id: String,
        /// First frame used (20 fps).
        start_frame: usize,
        /// Frames used (20 fps).
        frames: usize,
        /// Used mirrored left to right.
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
    /// The library window used, if any.
    pub fn pick(&self) -> Option<&Pick> {
        match self {
            Source::Library(p) | Source::AnimalLibrary(p) => Some(p),
            Source::Captured { .. } | Source::File { .. } | Source::TextOnly { .. } => None,
        }
    }

    /// A short label for reports: `human <id>`, `animal <id>`, `file <path>` or `text-only`.
    pub fn label(&self) -> String {
        match self {
            Source::Library(p) => format!("human {}", p.id),
            Source::AnimalLibrary(p) => format!("animal {}", p.id),
            Source::Captured { id, .. } => format!("captured {id}"),
            Source::File { path } => format!("file {path}"),
            Source::TextOnly { .. } => "text-only".into(),
        }
    }

    /// Whether the source motion was used mirrored left to right.
    pub fn mirrored(&self) -> bool {
        match self {
            Source::Captured { mirrored, .. } => *mirrored,
            _ => self.pick().is_some_and(|p| p.mirrored),
        }
    }
}

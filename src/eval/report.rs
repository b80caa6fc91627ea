//! The evaluation report: Markdown tables laid out like the paper's Table 1 (one per protocol),
//! and a JSON file with every number.

use std::fmt::Write;

use serde::Serialize;

use super::protocol::{Row, Settings};

/// Columns of the tables, in order, and whether lower is better.
const COLUMNS: [(&str, &str); 11] = [
    ("R@1", "↑"),
    ("R@2", "↑"),
    ("R@3", "↑"),
    ("FID", "↓"),
    ("MM-Dist", "↓"),
    ("Diversity", "→"),
    ("MModality", "↑"),
    ("skate", "↓"),
    ("penetration cm", "↓"),
    ("jitter", "↓"),
    ("bone error", "↓"),
];

/// Everything an evaluation measured.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// omg version.
    pub omg_version: String,
    /// The command line.
    pub command: String,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Checkpoint name and hash.
    pub checkpoint: String,
    /// Evaluator settings and its own retrieval quality.
    pub evaluator: serde_json::Value,
    /// Settings.
    pub settings: Settings,
    /// Items per protocol.
    pub items: Vec<(String, usize)>,
    /// Rows per protocol.
    pub protocols: Vec<(String, Vec<Row>)>,
    /// Systems asked for but not evaluated, with the reason.
    pub missing: Vec<(String, String)>,
}

impl Report {
    /// The Markdown report.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# omg evaluation\n");
        let _ = writeln!(
            s,
            "`{}` — omg {}, checkpoint {}, {:.0} s. Means over {} repetitions ± the 95 % \
             confidence interval. R-precision in batches of {}; Diversity over {} pairs; \
             MModality over {} texts × {} seeds. Motion and text embeddings come from the \
             independent evaluator (`models/evaluator`), never from the generator.\n",
            self.command,
            self.omg_version,
            self.checkpoint,
            self.seconds,
            self.settings.repetitions,
            self.settings.batch,
            self.settings.diversity_pairs,
            self.settings.mm_texts,
            self.settings.mm_seeds
        );
        let _ = writeln!(s, "Evaluator retrieval on the real test split (text → motion, first caption of each window, among all windows of its domain): `{}`\n", self.evaluator["quality"]);
        for ((name, rows), (_, n)) in self.protocols.iter().zip(&self.items) {
            let _ = writeln!(s, "## {name} ({n} prompts)\n");
            let _ = write!(s, "| system |");
            for (c, dir) in COLUMNS {
                let _ = write!(s, " {c} {dir} |");
            }
            let _ = writeln!(s);
            let _ = writeln!(s, "|---|{}", "---:|".repeat(COLUMNS.len()));
            for r in rows {
                let _ = write!(s, "| {} |", r.system);
                for (c, _) in COLUMNS {
                    match r.metrics.get(c) {
                        Some(m) => {
                            let _ = write!(s, " {:.3} ± {:.3} |", m.mean, m.ci);
                        }
                        None => {
                            let _ = write!(s, " – |");
                        }
                    }
                }
                let _ = writeln!(s);
            }
            let _ = writeln!(s);
        }
        if !self.missing.is_empty() {
            let _ = writeln!(s, "## Not evaluated\n");
            for (name, why) in &self.missing {
                let _ = writeln!(s, "- {name}: {why}");
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(
            s,
            "Columns: R@k, the fraction of motions whose own prompt is among the k nearest of a \
             batch's prompts; FID against real animal motion (the animal test split in \
             distribution, all animal motion out of distribution); MM-Dist, the mean distance \
             of a motion to its prompt; Diversity, the mean distance of random pairs (closer \
             to real motion's is better); MModality, the mean distance among one prompt's \
             generations under different seeds; skate, the horizontal speed of paws in contact \
             (body heights per second); penetration, the mean depth of the lowest paw under the \
             floor; jitter, the mean jerk (body heights per s³); bone error, the largest \
             relative change of a bone's length."
        );
        s
    }
}

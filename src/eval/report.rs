//! The evaluation report: Markdown tables laid out like the paper's Table 1 (one per protocol),
//! and a JSON file with every number.

use std::fmt::Write;

use serde::Serialize;

use super::metrics::{Better, Metric};
use super::protocol::{Row, Settings};

/// The paper's Table 1 claims, checked on the out-of-distribution protocol: (metric, system
/// expected better, system expected worse).
const CLAIMS: [(Metric, &str, &str); 6] = [
    (Metric::R3, "full", "retrieval"),
    (Metric::MmDist, "full", "retrieval"),
    (Metric::R3, "full-train-humans", "retrieval"),
    (Metric::MmDist, "full-train-humans", "retrieval"),
    (Metric::R3, "full", "animal-only"),
    (Metric::MmDist, "full", "animal-only"),
];

/// Systems that are not the full model or a retrained variant of it (an ablation, another
/// training seed), so stay out of the Table 3 layout.
const NOT_ABLATIONS: [&str; 7] = [
    "real",
    "retrieval",
    "human-source",
    "full-train-humans",
    "full-raw",
    "text-only",
    "animal-only",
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
    /// The composed-prompt protocol on the full model, when it ran.
    pub composed: Option<super::composed::Summary>,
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
        self.evaluator_quality(&mut s);
        for ((name, rows), (_, n)) in self.protocols.iter().zip(&self.items) {
            let _ = writeln!(s, "## {name} ({n} prompts)\n");
            let _ = write!(s, "| system |");
            for c in Metric::COLUMNS {
                let heading = format!("{} {}", c.name(), c.arrow());
                let _ = write!(s, " {} |", heading.trim_end());
            }
            let _ = writeln!(s);
            let _ = writeln!(s, "|---|{}", "---:|".repeat(Metric::COLUMNS.len()));
            for r in rows {
                let _ = write!(s, "| {} |", r.system);
                for c in Metric::COLUMNS {
                    match r.metrics.get(&c) {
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
        self.claims(&mut s);
        self.composed(&mut s);
        self.ablations(&mut s);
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
             relative change of a bone's length (0 by construction: omg poses by rotations on \
             fixed offsets); text-only %, the prompts for which no human motion matched well \
             enough, so the model rolled D_t out from the text alone."
        );
        s
    }

    /// The evaluator's own text → motion retrieval on the real test split, as a table.
    fn evaluator_quality(&self, s: &mut String) {
        let Some(q) = self.evaluator["quality"].as_object() else {
            return;
        };
        let _ = writeln!(
            s,
            "The evaluator's own text → motion retrieval on the real test split (the first \
             caption of each window ranks all windows of its domain):\n"
        );
        let _ = writeln!(s, "| domain | windows | top-1 | top-3 | chance top-1 |");
        let _ = writeln!(s, "|---|---:|---:|---:|---:|");
        for (domain, v) in q {
            let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
            let _ = writeln!(
                s,
                "| {domain} | {} | {:.3} | {:.3} | {:.3} |",
                v["motions"],
                f("top1"),
                f("top3"),
                f("chance_top1")
            );
        }
        let _ = writeln!(s);
    }

    /// The rows of the out-of-distribution protocol, if it ran.
    fn out_of_distribution(&self) -> Option<&[Row]> {
        self.protocols
            .iter()
            .find(|(name, _)| name == "out-of-distribution")
            .map(|(_, rows)| rows.as_slice())
    }

    /// The composed-prompt protocol ([`super::composed`]), if it ran.
    fn composed(&self, s: &mut String) {
        let Some(c) = &self.composed else {
            return;
        };
        let verdict = match c.ratio >= super::composed::BAR {
            true => "meets",
            false => "misses",
        };
        let _ = writeln!(
            s,
            "## Composed prompts (timelines of two out-of-distribution captions)\n\n\
             {} timelines `caption A # seconds; caption B # seconds`, each caption as long as its \
             human test clip, generated as `omg generate` composes them (the full model); each \
             segment cut out and scored against its own caption, beside the same captions \
             generated alone at the same lengths and seeds. For example: `{}`.\n",
            c.timelines,
            c.examples.first().map_or("", String::as_str)
        );
        let _ = writeln!(s, "| segments | R@3 ↑ |\n|---|---:|");
        let _ = writeln!(
            s,
            "| cut from the timelines | {:.3} ± {:.3} |\n| generated alone | {:.3} ± {:.3} |\n",
            c.r3_composed.mean, c.r3_composed.ci, c.r3_alone.mean, c.r3_alone.ci
        );
        let _ = writeln!(
            s,
            "Ratio {:.3}: {verdict} the bar of {} × alone.\n",
            c.ratio,
            super::composed::BAR
        );
        let p = &c.real.p95;
        let _ = writeln!(
            s,
            "Joins ({}, ±{} s windows at 20 fps): mean peak jerk {:.0} h/s³, area under jerk \
             {:.1} h/s², skate {:.3} h/s; within the real dog captures' 95th percentile \
             ({:.0}, {:.1}, {:.3} over {} windows): {} / {} / {} of {}.\n",
            c.joins,
            super::joins::WINDOW,
            c.mean.peak_jerk,
            c.mean.area_under_jerk,
            c.mean.skate,
            p.peak_jerk,
            p.area_under_jerk,
            p.skate,
            c.real.windows,
            c.within[0],
            c.within[1],
            c.within[2],
            c.joins
        );
    }

    /// The paper's Table 3 layout: the full model and its ablations (every retrained variant but
    /// the animal-only baseline, so other training seeds too) on out-of-distribution R@1,
    /// MM-Dist and Diversity.
    fn ablations(&self, s: &mut String) {
        let Some(rows) = self.out_of_distribution() else {
            return;
        };
        let picked: Vec<&Row> = rows
            .iter()
            .filter(|r| !NOT_ABLATIONS.contains(&r.key.as_str()))
            .collect();
        if !picked.iter().any(|r| r.key != "full") {
            return;
        }
        let _ = writeln!(
            s,
            "## Ablations, out of distribution (the paper's Table 3)\n\n\
             | configuration | R@1 ↑ | MM-Dist ↓ | Diversity |\n|---|---:|---:|---:|"
        );
        for r in picked {
            let _ = write!(s, "| {} |", r.system);
            for c in [Metric::R1, Metric::MmDist, Metric::Diversity] {
                if let Some(m) = r.metrics.get(&c) {
                    let _ = write!(s, " {:.3} ± {:.3} |", m.mean, m.ci);
                }
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s);
    }

    /// The paper's out-of-distribution claims against these numbers.
    fn claims(&self, s: &mut String) {
        let Some(rows) = self.out_of_distribution() else {
            return;
        };
        let stat = |key: &str, metric: Metric| {
            rows.iter()
                .find(|r| r.key == key)
                .and_then(|r| r.metrics.get(&metric))
        };
        let mut lines = Vec::new();
        for (metric, better, worse) in CLAIMS {
            let (Some(a), Some(b)) = (stat(better, metric), stat(worse, metric)) else {
                continue;
            };
            let lower = metric.better() == Better::Lower;
            let holds = if lower {
                a.mean < b.mean
            } else {
                a.mean > b.mean
            };
            let apart = (a.mean - b.mean).abs() > a.ci + b.ci;
            let verdict = match (holds, apart) {
                (true, true) => "holds",
                (true, false) => "holds, within the confidence intervals",
                (false, true) => "**does not hold**",
                (false, false) => "does not hold, within the confidence intervals",
            };
            lines.push(format!(
                "- {better} {} {worse} on {} ({:.3} ± {:.3} vs {:.3} ± {:.3}): {verdict}",
                if lower { "below" } else { "above" },
                metric.name(),
                a.mean,
                a.ci,
                b.mean,
                b.ci
            ));
        }
        if lines.is_empty() {
            return;
        }
        let _ = writeln!(
            s,
            "## The paper's claims, out of distribution\n\nIn the paper's Table 1 the full \
             model beats text-to-motion models trained on animal data alone (MDM, \
             MotionDiffuse, T2M-GPT, MotionGPT) most clearly out of distribution. The same \
             claim against nearest-neighbour retrieval and the animal-only model of the same \
             network — higher R@3, lower MM-Dist:\n"
        );
        for l in lines {
            let _ = writeln!(s, "{l}");
        }
        let _ = writeln!(
            s,
            "\nWhat the full model draws on here: its human library holds every human window, \
             the test split's too, so an out-of-distribution prompt's source is usually the \
             captured motion its caption was written for (the paper's inference from \"a ground \
             truth motion\", §3.2; the `human library motion` row scores those sources). \
             Retrieval draws on the animal training windows only. The row `human library \
             without the test split` is the full model with those clips out of its reach: the \
             human training clip whose caption fits best drives each prompt instead."
        );
        let _ = writeln!(s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::protocol::Stat;

    fn row(key: &str, r3: (f64, f64), mm: (f64, f64)) -> Row {
        let mut metrics = std::collections::BTreeMap::new();
        for (k, (mean, ci)) in [
            (Metric::R1, r3),
            (Metric::R3, r3),
            (Metric::MmDist, mm),
            (Metric::Diversity, mm),
        ] {
            metrics.insert(k, Stat { mean, ci });
        }
        Row {
            key: key.into(),
            system: format!("system {key}"),
            metrics,
            prompts: Vec::new(),
        }
    }

    fn report(rows: Vec<Row>) -> Report {
        Report {
            omg_version: "0".into(),
            command: "omg eval".into(),
            seconds: 1.0,
            checkpoint: "test".into(),
            evaluator: serde_json::Value::Null,
            settings: Settings {
                repetitions: 2,
                batch: 32,
                diversity_pairs: 10,
                mm_texts: 1,
                mm_seeds: 2,
                max_items: 10,
            },
            items: vec![("out-of-distribution".into(), 5)],
            protocols: vec![("out-of-distribution".into(), rows)],
            missing: vec![],
            composed: None,
        }
    }

    #[test]
    fn claims_say_whether_they_hold_and_whether_the_intervals_overlap() {
        let md = report(vec![
            row("full", (0.2, 0.01), (1.3, 0.01)),
            row("retrieval", (0.4, 0.01), (1.1, 0.01)),
            row("animal-only", (0.19, 0.02), (1.5, 0.01)),
        ])
        .markdown();
        assert!(md.contains(
            "- full above retrieval on R@3 (0.200 ± 0.010 vs 0.400 ± 0.010): **does not hold**"
        ));
        assert!(md.contains(
            "- full below retrieval on MM-Dist (1.300 ± 0.010 vs 1.100 ± 0.010): **does not hold**"
        ));
        assert!(md.contains(
            "- full above animal-only on R@3 (0.200 ± 0.010 vs 0.190 ± 0.020): holds, within the confidence intervals"
        ));
        assert!(md.contains(
            "- full below animal-only on MM-Dist (1.300 ± 0.010 vs 1.500 ± 0.010): holds\n"
        ));
        // No ablation rows, no Table 3.
        assert!(!md.contains("Table 3)"));
    }

    #[test]
    fn ablations_get_the_table_3_layout_and_missing_systems_no_claims() {
        let md = report(vec![
            row("full", (0.2, 0.01), (1.3, 0.01)),
            row("no-ee", (0.1, 0.01), (1.4, 0.01)),
            row("full-seed8", (0.3, 0.01), (1.2, 0.01)),
            row("text-only", (0.05, 0.01), (1.5, 0.01)),
        ])
        .markdown();
        assert!(md.contains("| system no-ee | 0.100 ± 0.010 | 1.400 ± 0.010 | 1.400 ± 0.010 |"));
        let table3 = md.split("Table 3)").nth(1).unwrap();
        assert!(table3.contains("| system full-seed8 | 0.300"), "{md}");
        assert!(!table3.contains("system text-only"), "{md}");
        assert!(!md.contains("The same claim"), "{md}");
    }
}

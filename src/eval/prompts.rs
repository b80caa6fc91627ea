//! Where the full model loses to retrieval, prompt by prompt: each prompt's mean distance to its
//! text (the MM-Dist of that prompt alone) for the full model and for retrieval, grouped by the
//! actions the prompt names ([`crate::text::cues`]) and listed one by one, worst first, with the
//! source the full model's seed 0 drew on (`eval-prompts.md`).
//!
//! A protocol's MM-Dist is the mean of these distances, so a group's share of the gap is the sum
//! of its prompts' differences over the protocol's prompt count.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde::Serialize;

use super::protocol::Row;
use crate::text::cues::{cues, Action};

/// One prompt's score in one row.
#[derive(Clone, Debug, Serialize)]
pub struct PromptScore {
    /// The prompt.
    pub text: String,
    /// Mean distance between its motion's and its text's embeddings over the repetitions.
    pub distance: f64,
    /// Where a model's motion came from with seed 0 ([`crate::generate::Source::label`]).
    pub source: Option<String>,
}

/// The system compared ([`Row::key`]) and the baseline it is compared with.
const COMPARED: (&str, &str) = ("full", "retrieval");

/// The actions `text` names, joined by `+` (`walk+turn`), or `none`.
fn group(text: &str) -> String {
    let names: Vec<&str> = cues(text).actions().map(Action::name).collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join("+")
    }
}

/// One prompt of both rows: (text, full, retrieval, full's source).
type Pair<'a> = (&'a str, f64, f64, Option<&'a str>);

/// The Markdown page for `protocols` (name and rows of each); a protocol without both the full
/// and the retrieval row says so.
pub fn markdown(protocols: &[(String, Vec<Row>)]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# omg evaluation, prompt by prompt\n");
    let _ = writeln!(
        s,
        "Each prompt's distance to its text in the evaluator's space (its own MM-Dist, mean over \
         the repetitions), the full model against nearest-neighbour retrieval. A group's share is \
         the sum of its prompts' differences over all the protocol's prompts: the shares add up \
         to the difference of the two MM-Dist values. Written by `omg eval` beside `eval.md`.\n"
    );
    for (name, rows) in protocols {
        let _ = writeln!(s, "## {name}\n");
        let find = |key: &str| rows.iter().find(|r| r.key == key);
        let (Some(full), Some(base)) = (find(COMPARED.0), find(COMPARED.1)) else {
            let _ = writeln!(
                s,
                "Not compared: the evaluation had no full or no retrieval row.\n"
            );
            continue;
        };
        let pairs: Vec<Pair> = full
            .prompts
            .iter()
            .zip(&base.prompts)
            .map(|(f, b)| (f.text.as_str(), f.distance, b.distance, f.source.as_deref()))
            .collect();
        groups(&mut s, &pairs);
        prompts(&mut s, &pairs);
    }
    s
}

/// The table of action groups, the largest share of the gap first.
fn groups(s: &mut String, pairs: &[Pair]) {
    let mut by: BTreeMap<String, (usize, f64, f64)> = BTreeMap::new();
    for &(text, f, b, _) in pairs {
        let g = by.entry(group(text)).or_default();
        *g = (g.0 + 1, g.1 + f, g.2 + b);
    }
    let n = pairs.len().max(1) as f64;
    let mut groups: Vec<(String, (usize, f64, f64))> = by.into_iter().collect();
    groups.sort_by(|a, b| (b.1 .1 - b.1 .2).total_cmp(&(a.1 .1 - a.1 .2)));
    let _ = writeln!(
        s,
        "| actions named | prompts | full | retrieval | share of the MM-Dist gap |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|");
    for (g, (k, f, b)) in &groups {
        let m = *k as f64;
        let _ = writeln!(
            s,
            "| {g} | {k} | {:.3} | {:.3} | {:+.4} |",
            f / m,
            b / m,
            (f - b) / n
        );
    }
    let (f, b) = pairs.iter().fold((0.0, 0.0), |a, p| (a.0 + p.1, a.1 + p.2));
    let _ = writeln!(
        s,
        "| all | {} | {:.3} | {:.3} | {:+.4} |\n",
        pairs.len(),
        f / n,
        b / n,
        (f - b) / n
    );
}

/// Every prompt, the one the full model loses most on first.
fn prompts(s: &mut String, pairs: &[Pair]) {
    let mut sorted: Vec<&Pair> = pairs.iter().collect();
    sorted.sort_by(|a, b| (b.1 - b.2).total_cmp(&(a.1 - a.2)));
    let _ = writeln!(
        s,
        "| prompt | full | retrieval | full − retrieval | full's source (seed 0) |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---|");
    for (text, f, b, source) in sorted {
        let _ = writeln!(
            s,
            "| {text} | {f:.3} | {b:.3} | {:+.3} | {} |",
            f - b,
            source.unwrap_or("–")
        );
    }
    let _ = writeln!(s);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(key: &str, scores: &[(&str, f64)]) -> Row {
        Row {
            key: key.into(),
            system: key.into(),
            metrics: BTreeMap::new(),
            prompts: scores
                .iter()
                .map(|&(t, d)| PromptScore {
                    text: t.into(),
                    distance: d,
                    source: Some(format!("human {t}")),
                })
                .collect(),
        }
    }

    #[test]
    fn groups_share_the_gap_and_the_worst_prompt_comes_first() {
        let prompts = [
            ("a dog walks", 1.0),
            ("a dog walks slowly", 1.2),
            ("a dog turns left", 0.8),
        ];
        let base = [
            ("a dog walks", 0.9),
            ("a dog walks slowly", 0.9),
            ("a dog turns left", 1.0),
        ];
        let rows = vec![row("full", &prompts), row("retrieval", &base)];
        let md = markdown(&[("out-of-distribution".into(), rows)]);
        // walk: (2.2 - 1.8) / 3 = +0.1333; turn: (0.8 - 1.0) / 3 = -0.0667; all: +0.0667.
        let walk = md
            .find("| walk | 2 | 1.100 | 0.900 | +0.1333 |")
            .expect(&md);
        let turn = md
            .find("| turn | 1 | 0.800 | 1.000 | -0.0667 |")
            .expect(&md);
        assert!(walk < turn, "{md}");
        assert!(md.contains("| all | 3 | 1.000 | 0.933 | +0.0667 |"), "{md}");
        let slowly = md
            .find("| a dog walks slowly | 1.200 | 0.900 | +0.300 |")
            .expect(&md);
        let left = md.find("| a dog turns left |").expect(&md);
        assert!(slowly < left, "{md}");
        let lone = markdown(&[("in-distribution".into(), vec![row("full", &prompts)])]);
        assert!(lone.contains("Not compared"), "{lone}");
    }
}

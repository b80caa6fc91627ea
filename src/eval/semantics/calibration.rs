//! The checks run on real motion: the animal windows whose labels hold one action (lie, stand,
//! sit, walk, a walk with one turn) should pass that action's check, and the windows of the other
//! actions should mostly fail it. This is what says the checks measure what they claim.

use serde::Serialize;

use crate::data::canonical;
use crate::data::store::Dataset;
use crate::error::{Error, Result};

use super::checks::{judge, measure, Expect, Side};

/// One check on real windows.
#[derive(Clone, Debug, Serialize)]
pub struct Calibration {
    /// The check.
    pub expect: Expect,
    /// The window labels it is run on (all of them, and only them).
    pub actions: Vec<String>,
    /// Windows with those labels that pass.
    pub passed: usize,
    /// Windows with those labels.
    pub windows: usize,
    /// Windows with the other labels of this table that pass (false positives).
    pub others_passed: usize,
    /// Windows with the other labels.
    pub others: usize,
}

/// The labelled window sets and their checks.
fn sets() -> Vec<(Expect, Vec<&'static str>)> {
    vec![
        (Expect::LieDown, vec!["lie"]),
        (Expect::StandStill, vec!["stand"]),
        (Expect::Sit, vec!["sit"]),
        (Expect::Walk, vec!["walk"]),
        (Expect::Turn(Side::Left), vec!["walk", "turn-left"]),
        (Expect::Turn(Side::Right), vec!["walk", "turn-right"]),
    ]
}

/// Every check of [`sets`] on the `animal` windows of `dataset` (all splits).
pub fn calibrate(dataset: &Dataset) -> Result<Vec<Calibration>> {
    let missing = || Error::Argument("the dataset has no 'animal' domain".into());
    let index = dataset.index.domains.get("animal").ok_or_else(missing)?;
    let domain = dataset.domains.get("animal").ok_or_else(missing)?;
    let skeleton = &domain.skeleton.skeleton;
    let sets = sets();
    // (set index, measures) of every window whose labels are exactly one set's.
    let mut measured = Vec::new();
    for w in &index.windows {
        let Some(k) = sets.iter().position(|(_, a)| w.actions == *a) else {
            continue;
        };
        let clip = canonical::window(skeleton, &domain.clips[w.clip], w.start, w.len)?;
        measured.push((k, measure(skeleton, &clip)));
    }
    Ok(sets
        .iter()
        .enumerate()
        .map(|(k, (expect, actions))| {
            let pass = |m| judge(*expect, m, None).0;
            let (mine, other): (Vec<_>, Vec<_>) = measured.iter().partition(|(j, _)| *j == k);
            Calibration {
                expect: *expect,
                actions: actions.iter().map(|a| a.to_string()).collect(),
                passed: mine.iter().filter(|(_, m)| pass(m)).count(),
                windows: mine.len(),
                others_passed: other.iter().filter(|(_, m)| pass(m)).count(),
                others: other.len(),
            }
        })
        .collect())
}

/// The calibration as a Markdown table.
pub fn markdown(rows: &[Calibration]) -> String {
    let mut s = String::from(
        "The checks on real dog motion (the animal windows labelled with one action): that \
         action's windows should pass, the other labels' windows should fail.\n\n\
         | check | labels | pass | of | other labels passing | of |\n|---|---|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.expect.name(),
            r.actions.join(" + "),
            r.passed,
            r.windows,
            r.others_passed,
            r.others
        ));
    }
    s
}

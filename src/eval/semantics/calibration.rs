//! The checks run on real motion: the animal windows labelled with an action (only lying, only
//! sitting, a walk with one turn; or any window holding a jump, a rear or a beg) should pass that
//! action's check, and the windows without any of its labels should mostly fail it. This is what
//! says the checks measure what they claim.

use serde::Serialize;

use crate::data::canonical;
use crate::data::store::{Dataset, DomainKind};
use crate::error::Result;

use super::checks::{judge, measure, Expect, Side};

/// One check on real windows.
#[derive(Clone, Debug, Serialize)]
pub struct Calibration {
    /// The check.
    pub expect: Expect,
    /// The window labels it is run on.
    pub actions: Vec<String>,
    /// Whether a window must have exactly these labels (else any one of them).
    pub exactly: bool,
    /// Windows with those labels that pass.
    pub passed: usize,
    /// Windows with those labels.
    pub windows: usize,
    /// Windows with none of the labels that pass (false positives).
    pub others_passed: usize,
    /// Windows with none of the labels.
    pub others: usize,
}

/// The labelled window sets and their checks: (check, labels, exactly these labels).
fn sets() -> Vec<(Expect, Vec<&'static str>, bool)> {
    vec![
        (Expect::LieDown, vec!["lie"], true),
        (Expect::StandStill, vec!["stand"], true),
        (Expect::Sit, vec!["sit"], true),
        (Expect::Walk, vec!["walk"], true),
        (Expect::Turn(Side::Left), vec!["walk", "turn-left"], true),
        (Expect::Turn(Side::Right), vec!["walk", "turn-right"], true),
        (Expect::Jump, vec!["jump"], false),
        (Expect::RearUp, vec!["rear", "beg"], false),
    ]
}

/// Every check of [`sets`] on the `animal` windows of `dataset` (all splits).
pub fn calibrate(dataset: &Dataset) -> Result<Vec<Calibration>> {
    let (index, domain) = dataset.domain(DomainKind::Animal);
    let skeleton = &domain.skeleton.skeleton;
    let mut measured = Vec::new();
    for w in &index.windows {
        let clip = canonical::window(skeleton, &domain.clips[w.clip], w.start, w.len)?;
        measured.push((&w.actions, measure(skeleton, &clip)));
    }
    Ok(sets()
        .into_iter()
        .map(|(expect, actions, exactly)| {
            let pass = |m| judge(expect, m, None).0;
            let mine = |a: &Vec<String>| {
                if exactly {
                    *a == actions
                } else {
                    a.iter().any(|x| actions.contains(&x.as_str()))
                }
            };
            let none = |a: &Vec<String>| !a.iter().any(|x| actions.contains(&x.as_str()));
            let count = |f: &dyn Fn(&Vec<String>) -> bool, passing: bool| {
                measured
                    .iter()
                    .filter(|(a, m)| f(a) && (!passing || pass(m)))
                    .count()
            };
            Calibration {
                expect,
                actions: actions.iter().map(|a| a.to_string()).collect(),
                exactly,
                passed: count(&mine, true),
                windows: count(&mine, false),
                others_passed: count(&none, true),
                others: count(&none, false),
            }
        })
        .collect())
}

/// The calibration as a Markdown table.
pub fn markdown(rows: &[Calibration]) -> String {
    let mut s = String::from(
        "The checks on real dog motion (the dataset's animal windows, by their labels): the \
         labelled windows should pass, the windows with none of the labels should fail (lying and \
         sitting windows also stand still, and turning walks also walk).\n\n\
         | check | labels | pass | of | windows without the labels passing | of |\n\
         |---|---|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.expect.name(),
            if r.exactly {
                format!("only {}", r.actions.join(" + "))
            } else {
                format!("any of {}", r.actions.join(", "))
            },
            r.passed,
            r.windows,
            r.others_passed,
            r.others
        ));
    }
    s
}

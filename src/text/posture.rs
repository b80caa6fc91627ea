//! What a segment of a prompt asks of the body's posture: a state to be in ("sits", "lying on
//! the floor", every gait and gesture, which are done standing), or a change from one state to
//! another ("sits down", "lies down", "stands up", "gets up").
//!
//! A change word starts from the posture before it: standing unless an earlier segment left the
//! body elsewhere. "stands up" and "gets up" as the first thing a prompt says start seated (the
//! dog captures' most common way up); "sits up" starts lying.

use super::cues::{cues, Action};

/// A resting posture of the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Posture {
    /// On all four legs (walking, running and turning are done standing).
    Standing,
    /// On its haunches, front legs straight.
    Seated,
    /// Body on the floor.
    Lying,
}

impl Posture {
    /// The posture's name in reports and manifests.
    pub fn name(self) -> &'static str {
        match self {
            Posture::Standing => "standing",
            Posture::Seated => "seated",
            Posture::Lying => "lying",
        }
    }
}

/// What one segment asks of the posture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Intent {
    /// Be in this posture throughout (a state, or an action done in it).
    Hold(Posture),
    /// Go from `from` (the posture before, when `None`) to `to`.
    Change {
        /// The posture it starts in, when the words say ("sits up" starts lying).
        from: Option<Posture>,
        /// The posture it ends in.
        to: Posture,
    },
    /// Nothing about posture ("wags its tail", "falls asleep"): keep the one before.
    Keep,
}

impl Intent {
    /// The posture the segment ends in, given the one before.
    pub fn end(self, before: Posture) -> Posture {
        match self {
            Intent::Hold(p) | Intent::Change { to: p, .. } => p,
            Intent::Keep => before,
        }
    }

    /// The posture a prompt starting with this segment starts in.
    pub fn first(self) -> Posture {
        match self {
            Intent::Hold(p) => p,
            Intent::Change { from: Some(p), .. } => p,
            Intent::Change {
                to: Posture::Standing,
                ..
            } => Posture::Seated,
            Intent::Change { .. } | Intent::Keep => Posture::Standing,
        }
    }
}

/// Verbs of getting up: with "up" they end standing.
const RISE: [&str; 6] = ["stands", "stand", "standing", "gets", "get", "getting"];

/// Words that rise on their own.
const RISES: [&str; 3] = ["rises", "rise", "rising"];

/// The posture intent of `text`.
pub fn intent(text: &str) -> Intent {
    let lower = text.to_lowercase();
    let words: Vec<&str> = lower
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .collect();
    let has = |w: &str| words.contains(&w);
    let c = cues(text);
    let after = |verbs: &[&str], particle: &str| {
        words
            .windows(2)
            .any(|p| verbs.contains(&p[0]) && p[1] == particle)
    };
    if c.has(Action::Sit) {
        return match (has("down") || has("back"), has("up")) {
            (true, _) => Intent::Change {
                from: None,
                to: Posture::Seated,
            },
            (false, true) => Intent::Change {
                from: Some(Posture::Lying),
                to: Posture::Seated,
            },
            _ => Intent::Hold(Posture::Seated),
        };
    }
    if c.has(Action::Lie) {
        return match has("down") {
            true => Intent::Change {
                from: None,
                to: Posture::Lying,
            },
            false => Intent::Hold(Posture::Lying),
        };
    }
    // "stands up on its hind legs" rears, from standing.
    let rears = c.has(Action::Rear);
    if !rears && after(&RISE, "up")
        || words.iter().any(|w| RISES.contains(w))
        || after(&["gets"], "to")
    {
        return Intent::Change {
            from: None,
            to: Posture::Standing,
        };
    }
    if c.actions().next().is_some() {
        return Intent::Hold(Posture::Standing);
    }
    Intent::Keep
}

#[cfg(test)]
mod tests {
    use super::*;
    use Posture::*;

    #[test]
    fn changes_states_and_actions_are_told_apart() {
        let change = |to| Intent::Change { from: None, to };
        assert_eq!(intent("a dog sits down"), change(Seated));
        assert_eq!(intent("a puppy plops down on its rear"), change(Seated));
        assert_eq!(intent("the cat sits"), Intent::Hold(Seated));
        assert_eq!(intent("a wolf lies down"), change(Lying));
        assert_eq!(intent("a dog lying on the floor"), Intent::Hold(Lying));
        assert_eq!(intent("a dog stands up"), change(Standing));
        assert_eq!(intent("the horse gets up"), change(Standing));
        assert_eq!(
            intent("a dog sits up"),
            Intent::Change {
                from: Some(Lying),
                to: Seated
            }
        );
        assert_eq!(intent("a dog walks forward"), Intent::Hold(Standing));
        assert_eq!(
            intent("a bear stands up on its hind legs"),
            Intent::Hold(Standing)
        );
        assert_eq!(intent("a dog stands still"), Intent::Hold(Standing));
        assert_eq!(intent("a dog wags its tail"), Intent::Keep);
    }

    #[test]
    fn a_change_starts_where_the_words_or_the_segment_before_leave_it() {
        assert_eq!(intent("a dog sits down").first(), Standing);
        assert_eq!(intent("a dog stands up").first(), Seated);
        assert_eq!(intent("a dog sits up").first(), Lying);
        assert_eq!(intent("a dog falls asleep").end(Lying), Lying);
    }
}

//! Captions: several phrasings per window, for human clips from the Bandai content × style labels
//! and for dog windows from the detected actions (see [`super::detect`]).
//!
//! Choices are deterministic: variant `k` of window `seed` picks subjects and wordings by index.

use super::detect::Action;

/// Captions written per window.
pub const PER_WINDOW: usize = 3;

const HUMAN_SUBJECTS: [(&str, &str); 6] = [
    ("a person", "their"),
    ("someone", "their"),
    ("a man", "his"),
    ("a woman", "her"),
    ("the person", "their"),
    ("a human", "their"),
];

/// Phrasings of a Bandai content label; `{p}` stands for the subject's possessive pronoun.
fn human_content(content: &str) -> Option<[&'static str; 3]> {
    Some(match content {
        "walk" => ["walks forward", "walks ahead", "takes a few steps forward"],
        "run" => ["runs forward", "jogs forward", "runs ahead"],
        "dash" => ["dashes forward", "sprints forward", "runs forward fast"],
        "walk-back" => ["walks backward", "steps backward", "walks backwards"],
        "walk-left" => [
            "walks to the left",
            "steps sideways to the left",
            "moves to {p} left",
        ],
        "walk-right" => [
            "walks to the right",
            "steps sideways to the right",
            "moves to {p} right",
        ],
        "walk-turn-left" => [
            "walks and turns left",
            "walks forward and turns to the left",
            "turns left while walking",
        ],
        "walk-turn-right" => [
            "walks and turns right",
            "walks forward and turns to the right",
            "turns right while walking",
        ],
        "bow" => ["bows", "bows down", "takes a bow"],
        "bye" => [
            "waves goodbye",
            "waves a hand to say goodbye",
            "says goodbye with a wave",
        ],
        "byebye" => [
            "waves bye-bye",
            "waves goodbye eagerly",
            "waves to say bye-bye",
        ],
        "guide" => [
            "gestures to show the way",
            "guides someone with a hand gesture",
            "points the way with {p} hand",
        ],
        "respond" => [
            "responds to someone",
            "reacts in reply",
            "answers someone with a gesture",
        ],
        "call" => [
            "calls someone over",
            "beckons someone to come",
            "calls out and waves someone over",
        ],
        "punch" => ["throws a punch", "punches forward", "punches with {p} fist"],
        "kick" => ["kicks", "kicks forward", "does a kick"],
        "slash" => [
            "makes a slashing motion",
            "slashes with {p} arm",
            "swings {p} arm as if slashing",
        ],
        "dance-long" => ["dances", "dances for a while", "performs a dance"],
        "dance-short" => ["does a short dance", "dances briefly", "dances a little"],
        "wave-both-hands" => [
            "waves both hands",
            "waves with both hands",
            "raises both hands and waves",
        ],
        "wave-left-hand" => [
            "waves {p} left hand",
            "waves with {p} left hand",
            "raises {p} left hand and waves",
        ],
        "wave-right-hand" => [
            "waves {p} right hand",
            "waves with {p} right hand",
            "raises {p} right hand and waves",
        ],
        "raise-up-both-hands" => [
            "raises both hands",
            "lifts both hands up",
            "puts both hands up in the air",
        ],
        "raise-up-left-hand" => [
            "raises {p} left hand",
            "lifts {p} left hand up",
            "puts {p} left hand up in the air",
        ],
        "raise-up-right-hand" => [
            "raises {p} right hand",
            "lifts {p} right hand up",
            "puts {p} right hand up in the air",
        ],
        _ => return None,
    })
}

/// Adverbial phrasings of a Bandai style label (empty for "normal").
fn human_style(style: &str) -> Option<[&'static str; 3]> {
    Some(match style {
        "normal" => ["", "", ""],
        "happy" => ["happily", "in a happy way", "cheerfully"],
        "sad" => ["sadly", "in a sad way", "gloomily"],
        "angry" => ["angrily", "in an angry way", "furiously"],
        "proud" => ["proudly", "in a proud way", "with pride"],
        "not-confident" => ["timidly", "without confidence", "hesitantly"],
        "masculinity" | "masculine" => [
            "in a masculine way",
            "in a manly manner",
            "with a masculine style",
        ],
        "feminine" => [
            "in a feminine way",
            "in a feminine manner",
            "with a feminine style",
        ],
        "childish" => ["in a childish way", "like a child", "childishly"],
        "old" | "elderly" => [
            "like an old person",
            "in an elderly way",
            "like an elderly person",
        ],
        "tired" | "exhausted" => ["in a tired way", "wearily", "as if exhausted"],
        "active" => ["energetically", "actively", "in a lively way"],
        "musical" => ["rhythmically", "in a musical way", "as if to music"],
        "giant" => [
            "like a giant",
            "with heavy, giant-like movements",
            "like a huge giant",
        ],
        "chimpira" => [
            "like a thug",
            "in a thuggish way",
            "with a hoodlum's swagger",
        ],
        "youthful" => ["youthfully", "in a youthful way", "like a young person"],
        _ => return None,
    })
}

/// Whether a Bandai content / style label has captions.
pub fn known_human_labels(content: &str, style: &str) -> bool {
    human_content(content).is_some() && human_style(style).is_some()
}

/// `PER_WINDOW` captions of a human clip labelled `content` × `style`; `seed` varies the wording.
pub fn human(content: &str, style: &str, seed: u64) -> Vec<String> {
    let (Some(verbs), Some(styles)) = (human_content(content), human_style(style)) else {
        return Vec::new();
    };
    (0..PER_WINDOW)
        .map(|k| {
            let pick = seed as usize + k;
            let (subject, pronoun) = HUMAN_SUBJECTS[pick % HUMAN_SUBJECTS.len()];
            let verb = verbs[k % 3].replace("{p}", pronoun);
            let adverb = styles[(pick / 2 + k) % 3];
            if adverb.is_empty() {
                format!("{subject} {verb}")
            } else {
                format!("{subject} {verb} {adverb}")
            }
        })
        .collect()
}

const DOG_SUBJECTS: [&str; 6] = [
    "a dog",
    "the dog",
    "a puppy",
    "a pup",
    "a hound",
    "the canine",
];

fn dog_phrase(action: Action, label: Option<&str>) -> [&'static str; 3] {
    match (action, label) {
        (Action::Jump, Some("stepup_jump")) => [
            "jumps up onto a step",
            "leaps up onto a ledge",
            "hops up onto a raised step",
        ],
        (Action::Jump, Some("jump_down")) => [
            "jumps down from a ledge",
            "leaps down to the ground",
            "hops down off a step",
        ],
        (Action::Jump, Some("hop")) => ["hops", "hops around", "bounces on its feet"],
        (Action::Stand, _) => ["stands still", "stands in place", "stays standing"],
        (Action::Walk, _) => ["walks forward", "walks along", "strolls forward"],
        (Action::Trot, _) => ["trots forward", "trots along", "jogs forward"],
        (Action::Run, _) => ["runs forward", "gallops", "runs fast"],
        (Action::Backward, _) => ["moves backward", "backs up", "steps backward"],
        (Action::Sideways, _) => ["moves sideways", "steps to the side", "sidesteps"],
        (Action::TurnLeft, _) => ["turns left", "turns to the left", "turns toward its left"],
        (Action::TurnRight, _) => [
            "turns right",
            "turns to the right",
            "turns toward its right",
        ],
        (Action::Sit, _) => ["sits", "sits on the ground", "stays seated"],
        (Action::SitDown, _) => [
            "sits down",
            "lowers itself into a sit",
            "settles into a sitting position",
        ],
        (Action::StandUp, _) => ["stands up", "gets up", "rises to its feet"],
        (Action::Lie, _) => [
            "lies on the ground",
            "lies still on the floor",
            "stays lying down",
        ],
        (Action::LieDown, _) => [
            "lies down",
            "lies down on the floor",
            "drops down to lie on the ground",
        ],
        (Action::Jump, _) => ["jumps", "leaps", "makes a jump"],
        (Action::Beg, _) => [
            "begs with its front paws raised",
            "sits up and begs",
            "raises its front paws to beg",
        ],
        (Action::Rear, _) => [
            "rears up on its hind legs",
            "stands up on its hind legs",
            "rises onto its hind legs",
        ],
        (Action::Shake, _) => ["shakes itself", "shakes its body", "gives its body a shake"],
    }
}

/// The actions worth saying, in order: a state right after the transition into it is dropped,
/// direction and turns are said once, at most three in all.
fn dog_story(actions: &[Action]) -> Vec<Action> {
    let mut out: Vec<Action> = Vec::new();
    for &a in actions {
        let redundant = matches!(
            (out.last(), a),
            (Some(Action::SitDown), Action::Sit)
                | (Some(Action::LieDown), Action::Lie)
                | (Some(Action::StandUp), Action::Stand)
        );
        if !redundant && !matches!(a, Action::TurnLeft | Action::TurnRight) {
            out.push(a);
        }
    }
    let gaits = |a: &Action| matches!(a, Action::Walk | Action::Trot | Action::Run);
    if out.iter().any(gaits) {
        // Direction words replace the gait's "forward".
        if let Some(pos) = out
            .iter()
            .position(|a| matches!(a, Action::Backward | Action::Sideways))
        {
            let dir = out.remove(pos);
            if let Some(g) = out.iter().position(gaits) {
                out[g] = dir;
            }
        }
    } else {
        out.retain(|a| !matches!(a, Action::Backward | Action::Sideways));
    }
    if let Some(t) = actions
        .iter()
        .find(|a| matches!(a, Action::TurnLeft | Action::TurnRight))
    {
        out.push(*t);
    }
    if out.len() > 3 {
        // Keep the first two and the turn (or the last action).
        let last = *out.last().expect("non-empty");
        out.truncate(2);
        out.push(last);
    }
    out
}

/// `PER_WINDOW` captions of a dog window with `actions`; `label` is the clip's coarse label when
/// it covers this window.
pub fn dog(actions: &[Action], label: Option<&str>, seed: u64) -> Vec<String> {
    let story = dog_story(actions);
    (0..PER_WINDOW)
        .map(|k| {
            let pick = seed as usize + k;
            let subject = DOG_SUBJECTS[pick % DOG_SUBJECTS.len()];
            if story.is_empty() {
                return format!("{subject} moves around");
            }
            let phrases: Vec<&str> = story
                .iter()
                .enumerate()
                .map(|(i, a)| dog_phrase(*a, label)[(k + i) % 3])
                .collect();
            let body = match phrases.as_slice() {
                [a] => a.to_string(),
                [a, b] => match k % 3 {
                    0 => format!("{a} and then {b}"),
                    1 => format!("{a}, then {b}"),
                    _ => format!("{a} before it {b}"),
                },
                [a, b, c, ..] => match k % 2 {
                    0 => format!("{a}, {b} and then {c}"),
                    _ => format!("{a}, then {b}, then {c}"),
                },
                [] => unreachable!("story is not empty"),
            };
            format!("{subject} {body}")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn human_captions_keep_left_and_right() {
        let c = human("wave-left-hand", "tired", 2);
        assert_eq!(c.len(), PER_WINDOW);
        assert!(
            c.iter()
                .all(|s| s.contains("left hand") && !s.contains("right")),
            "{c:?}"
        );
        assert!(c[0].starts_with("a man waves his left hand"), "{c:?}");
        assert!(human("fly", "normal", 0).is_empty());
    }

    #[test]
    fn dog_captions_tell_the_story_in_order() {
        let c = dog(
            &[Action::Walk, Action::SitDown, Action::Sit, Action::TurnLeft],
            None,
            0,
        );
        assert_eq!(
            c[0],
            "a dog walks forward, lowers itself into a sit and then turns toward its left"
        );
        let back = dog(&[Action::Walk, Action::Backward], None, 1);
        assert!(
            back[0].contains("backs up") || back[0].contains("backward"),
            "{back:?}"
        );
        let j = dog(&[Action::Jump], Some("stepup_jump"), 0);
        assert!(j[0].contains("onto"), "{j:?}");
        let distinct: std::collections::HashSet<_> = c.iter().collect();
        assert_eq!(distinct.len(), PER_WINDOW);
    }
}

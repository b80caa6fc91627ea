//! The shape of a path a segment names: "runs in a circle", "trots in circles", "walks in a
//! figure eight", "trots in a zigzag", or a body turn ("turns right"). Generation bends the
//! segment's path to it ([`crate::generate::shape`]); a path shape's words are taken out of
//! the text whose cues rank the motion, so the gait ("runs") picks it and the shape only bends
//! its path.

use super::cues::Side;
use super::words::{find_words, squeeze};

/// A path shape over one segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// Full turns of the heading, all to one side (`None`: the seed picks the side).
    Circle {
        /// Full turns over the segment.
        laps: u8,
        /// The side it turns to.
        side: Option<Side>,
    },
    /// One turn to a side, then one to the other.
    FigureEight {
        /// The side of the first loop.
        side: Option<Side>,
    },
    /// Heading swinging from side to side.
    Zigzag,
    /// One turn of the body to a side ("turns right", "makes a left turn", "turns around").
    Turn {
        /// The turn, degrees (90 for a side, 180 for around).
        degrees: u16,
        /// The side (`None`: "turns around", the seed picks the side).
        side: Option<Side>,
    },
}

/// Phrases that name a shape, longest first, each with the shape it names.
const PHRASES: [(&str, Shape); 14] = [
    ("in a figure eight", FIGURE_EIGHT),
    ("in a figure of eight", FIGURE_EIGHT),
    ("in a figure 8", FIGURE_EIGHT),
    ("in figure eights", FIGURE_EIGHT),
    ("around in circles", CIRCLES),
    ("round in circles", CIRCLES),
    ("in circles", CIRCLES),
    ("around in a circle", CIRCLE),
    ("round in a circle", CIRCLE),
    ("in a full circle", CIRCLE),
    ("in a circle", CIRCLE),
    ("in a zigzag", Shape::Zigzag),
    ("in zigzags", Shape::Zigzag),
    ("zigzagging", Shape::Zigzag),
];

const CIRCLE: Shape = Shape::Circle {
    laps: 1,
    side: None,
};
const CIRCLES: Shape = Shape::Circle {
    laps: 2,
    side: None,
};
const FIGURE_EIGHT: Shape = Shape::FigureEight { side: None };

/// Words after a shape that name its side.
const SIDES: [(&str, Side); 8] = [
    ("to the left", Side::Left),
    ("to the right", Side::Right),
    ("counterclockwise", Side::Left),
    ("counter-clockwise", Side::Left),
    ("anticlockwise", Side::Left),
    ("anti-clockwise", Side::Left),
    ("clockwise", Side::Right),
    ("leftward", Side::Left),
];

/// Verbs of a body turn.
const TURN_VERBS: [&str; 6] = ["turns", "turn", "turning", "pivots", "pivot", "swings"];

/// What may follow a turn verb and what it makes of it (words between the verb and these may
/// only be [`TURN_FILLER`]).
const TURN_WAYS: [(&str, u16, Option<Side>); 7] = [
    ("left", 90, Some(Side::Left)),
    ("right", 90, Some(Side::Right)),
    ("leftward", 90, Some(Side::Left)),
    ("rightward", 90, Some(Side::Right)),
    ("around", 180, None),
    ("round", 180, None),
    ("back", 180, None),
];

/// Words allowed between a turn verb and its way ("turns to the right", "turns all the way
/// around", "turns toward its left"); anything else ("turns its head left") is no body turn.
const TURN_FILLER: [&str; 8] = [
    "to", "the", "toward", "towards", "its", "all", "way", "sharply",
];

/// The body turn `lower` names, if any: a turn verb followed by a way, or "a left / right
/// turn", "a u-turn".
fn turn(lower: &str) -> Option<Shape> {
    let words: Vec<&str> = lower
        .split(|c: char| !(c.is_alphanumeric() || c == '-'))
        .filter(|w| !w.is_empty())
        .collect();
    let shape = |degrees, side| Shape::Turn { degrees, side };
    for (i, w) in words.iter().enumerate() {
        if *w == "u-turn" {
            return Some(shape(180, None));
        }
        // "makes a left turn"
        if matches!(*w, "turn" | "turns") && i > 0 {
            match words[i - 1] {
                "left" => return Some(shape(90, Some(Side::Left))),
                "right" => return Some(shape(90, Some(Side::Right))),
                _ => {}
            }
        }
        if !TURN_VERBS.contains(w) {
            continue;
        }
        for next in &words[i + 1..] {
            if let Some(&(_, degrees, side)) = TURN_WAYS.iter().find(|(way, ..)| way == next) {
                return Some(shape(degrees, side));
            }
            if !TURN_FILLER.contains(next) {
                break;
            }
        }
    }
    None
}

/// The shape `text` names, if any, and the text to rank motion by: without a path shape's words
/// (a body turn keeps its words: they pick a turning motion).
pub fn shape(text: &str) -> Option<(Shape, String)> {
    let lower = text.to_lowercase();
    path_shape(text, &lower).or_else(|| turn(&lower).map(|t| (t, text.to_string())))
}

/// The path shape `text` (lower-cased: `lower`) names, and `text` without its words.
fn path_shape(text: &str, lower: &str) -> Option<(Shape, String)> {
    let (at, len, mut shape) = PHRASES
        .iter()
        .find_map(|&(words, shape)| find_words(lower, words).map(|at| (at, words.len(), shape)))?;
    let mut end = at + len;
    // A side right after the shape's words belongs to it (and goes with them).
    let side = SIDES.iter().find_map(|&(words, side)| {
        let rest = lower[end..].trim_start();
        rest.starts_with(words).then(|| {
            end = lower.len() - rest.len() + words.len();
            side
        })
    });
    match &mut shape {
        Shape::Circle { side: s, .. } | Shape::FigureEight { side: s } => *s = side,
        Shape::Zigzag | Shape::Turn { .. } => {}
    }
    let rest = squeeze(&format!("{} {}", &text[..at], &text[end..]));
    Some((shape, rest.replace(" ,", ",").replace(" .", ".")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circles_and_their_sides_are_read_and_taken_out() {
        assert_eq!(
            shape("a dog runs in a circle"),
            Some((CIRCLE, "a dog runs".to_string()))
        );
        assert_eq!(
            shape("The horse trots around in circles to the left."),
            Some((
                Shape::Circle {
                    laps: 2,
                    side: Some(Side::Left)
                },
                "The horse trots.".to_string()
            ))
        );
        assert_eq!(
            shape("a cat walks in a circle clockwise"),
            Some((
                Shape::Circle {
                    laps: 1,
                    side: Some(Side::Right)
                },
                "a cat walks".to_string()
            ))
        );
        assert_eq!(
            shape("a wolf walks in a figure eight").map(|s| s.0),
            Some(FIGURE_EIGHT)
        );
        assert_eq!(
            shape("a fox trots in a zigzag").map(|s| s.0),
            Some(Shape::Zigzag)
        );
    }

    #[test]
    fn body_turns_are_read_and_keep_their_words() {
        let t = |text: &str| shape(text).map(|(s, rest)| (s, rest == text));
        let turn = |degrees, side| Some((Shape::Turn { degrees, side }, true));
        assert_eq!(t("a dog turns right"), turn(90, Some(Side::Right)));
        assert_eq!(t("the horse turns to the left"), turn(90, Some(Side::Left)));
        assert_eq!(t("a cat makes a left turn"), turn(90, Some(Side::Left)));
        assert_eq!(t("a wolf runs, then turns around"), turn(180, None));
        assert_eq!(t("a dog makes a u-turn"), turn(180, None));
        assert_eq!(t("a dog turns its head left"), None);
        assert_eq!(t("a dog walks back"), None);
        // A path shape wins over a turn in it.
        assert_eq!(shape("a dog turns in a circle").map(|s| s.0), Some(CIRCLE));
    }

    #[test]
    fn other_words_are_no_shape() {
        assert_eq!(shape("a dog walks forward"), None);
        assert_eq!(shape("a dog walks in a circular pen"), None);
    }
}

//! The shape of a path a segment names: "runs in a circle", "trots in circles", "walks in a
//! figure eight", "zigzags across the field". Generation bends the segment's path to it
//! ([`crate::generate::shape`]); the words are taken out of the text whose cues rank the
//! motion, so the gait ("runs") picks it and the shape only bends its path.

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

/// The shape `text` names, if any, and `text` without its words (for retrieval).
pub fn shape(text: &str) -> Option<(Shape, String)> {
    let lower = text.to_lowercase();
    let (at, len, mut shape) = PHRASES
        .iter()
        .find_map(|&(words, shape)| find_words(&lower, words).map(|at| (at, words.len(), shape)))?;
    let mut end = at + len;
    // "zigzags" as a verb: the gait is the rest of the sentence's ("a dog zigzags" walks).
    let side = SIDES.iter().find_map(|&(words, side)| {
        let rest = lower[end..].trim_start();
        rest.starts_with(words).then(|| {
            end = lower.len() - rest.len() + words.len();
            side
        })
    });
    match &mut shape {
        Shape::Circle { side: s, .. } | Shape::FigureEight { side: s } => *s = side,
        Shape::Zigzag => {}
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
    fn other_words_are_no_shape() {
        assert_eq!(shape("a dog walks forward"), None);
        assert_eq!(shape("a dog walks in a circular pen"), None);
        assert_eq!(shape("a dog turns right"), None);
    }
}

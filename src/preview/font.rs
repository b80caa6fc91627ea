//! A 5×7 pixel bitmap font for printable ASCII (codes 32..=126), used to
//! draw captions into preview images.
//!
//! Every glyph was drawn by hand for this project; none is copied from
//! another font. A glyph is 7 rows of 5 pixels, each row a `u8` whose
//! bit 4 is the leftmost pixel and bit 0 the rightmost. Capitals, digits
//! and ascenders use all 7 rows, with the baseline on the bottom row;
//! lowercase letters are 5 rows high, and the descenders of `g`, `j`, `p`,
//! `q` and `y` are fitted inside the cell by raising their bowls.

/// Width of a glyph, in pixels.
pub const WIDTH: usize = 5;

/// Height of a glyph, in pixels.
pub const HEIGHT: usize = 7;

/// Horizontal step from one glyph to the next, in pixels: the glyph width
/// plus one blank column.
pub const ADVANCE: usize = 6;

/// Code of the first character in the table (space).
const FIRST: u32 = 32;

/// Code of the last character in the table (tilde).
const LAST: u32 = 126;

/// Rows of each glyph, top to bottom, for ' ' (32) through '~' (126).
// Kept one glyph to a line so the binary rows can be read at a glance.
#[rustfmt::skip]
const GLYPHS: [[u8; 7]; 95] = [
    [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000], // space
    [0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00100], // !
    [0b01010, 0b01010, 0b01010, 0b00000, 0b00000, 0b00000, 0b00000], // "
    [0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010], // #
    [0b00100, 0b01111, 0b10100, 0b01110, 0b00101, 0b11110, 0b00100], // $
    [0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011], // %
    [0b01100, 0b10010, 0b10100, 0b01000, 0b10101, 0b10010, 0b01101], // &
    [0b00100, 0b00100, 0b01000, 0b00000, 0b00000, 0b00000, 0b00000], // '
    [0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010], // (
    [0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000], // )
    [0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000], // *
    [0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000], // +
    [0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000], // ,
    [0b00000, 0b00000, 0b00000, 0b01110, 0b00000, 0b00000, 0b00000], // -
    [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100], // .
    [0b00001, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b10000], // /
    [0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110], // 0
    [0b00100, 0b01100, 0b10100, 0b00100, 0b00100, 0b00100, 0b11111], // 1
    [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111], // 2
    [0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110], // 3
    [0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010], // 4
    [0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110], // 5
    [0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110], // 6
    [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000], // 7
    [0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110], // 8
    [0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100], // 9
    [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000], // :
    [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b00100, 0b01000], // ;
    [0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010], // <
    [0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000], // =
    [0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000], // >
    [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100], // ?
    [0b01110, 0b10001, 0b10111, 0b10101, 0b10111, 0b10000, 0b01110], // @
    [0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001], // A
    [0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110], // B
    [0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110], // C
    [0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100], // D
    [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111], // E
    [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000], // F
    [0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111], // G
    [0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001], // H
    [0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110], // I
    [0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100], // J
    [0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001], // K
    [0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111], // L
    [0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001], // M
    [0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001], // N
    [0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110], // O
    [0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000], // P
    [0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101], // Q
    [0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001], // R
    [0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110], // S
    [0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100], // T
    [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110], // U
    [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100], // V
    [0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010], // W
    [0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001], // X
    [0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100, 0b00100], // Y
    [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111], // Z
    [0b01110, 0b01000, 0b01000, 0b01000, 0b01000, 0b01000, 0b01110], // [
    [0b10000, 0b10000, 0b01000, 0b00100, 0b00010, 0b00001, 0b00001], // \
    [0b01110, 0b00010, 0b00010, 0b00010, 0b00010, 0b00010, 0b01110], // ]
    [0b00100, 0b01010, 0b10001, 0b00000, 0b00000, 0b00000, 0b00000], // ^
    [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111], // _
    [0b01000, 0b00100, 0b00010, 0b00000, 0b00000, 0b00000, 0b00000], // `
    [0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111], // a
    [0b10000, 0b10000, 0b11110, 0b10001, 0b10001, 0b10001, 0b11110], // b
    [0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110], // c
    [0b00001, 0b00001, 0b01111, 0b10001, 0b10001, 0b10001, 0b01111], // d
    [0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110], // e
    [0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000], // f
    [0b00000, 0b00000, 0b01111, 0b10001, 0b01111, 0b00001, 0b01110], // g
    [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001], // h
    [0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110], // i
    [0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b10010, 0b01100], // j
    [0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010], // k
    [0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110], // l
    [0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10001, 0b10001], // m
    [0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001], // n
    [0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110], // o
    [0b00000, 0b00000, 0b11110, 0b10001, 0b11110, 0b10000, 0b10000], // p
    [0b00000, 0b00000, 0b01111, 0b10001, 0b01111, 0b00001, 0b00001], // q
    [0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000], // r
    [0b00000, 0b00000, 0b01111, 0b10000, 0b01110, 0b00001, 0b11110], // s
    [0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110], // t
    [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101], // u
    [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100], // v
    [0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010], // w
    [0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001], // x
    [0b00000, 0b00000, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110], // y
    [0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111], // z
    [0b00011, 0b00100, 0b00100, 0b01000, 0b00100, 0b00100, 0b00011], // {
    [0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100], // |
    [0b11000, 0b00100, 0b00100, 0b00010, 0b00100, 0b00100, 0b11000], // }
    [0b00000, 0b00000, 0b01000, 0b10101, 0b00010, 0b00000, 0b00000], // ~
];

/// Returns the rows of `c`, top to bottom, each with bit 4 as the leftmost
/// pixel. A character outside printable ASCII (32..=126) gets the glyph of
/// `'?'`.
#[must_use]
pub fn glyph(c: char) -> [u8; 7] {
    let code = u32::from(c);
    let code = if (FIRST..=LAST).contains(&code) {
        code
    } else {
        u32::from('?')
    };
    GLYPHS[(code - FIRST) as usize]
}

/// Returns the `(x, y)` of every set pixel of `c`, row by row: `x` in
/// `0..WIDTH` counted from the left, `y` in `0..HEIGHT` counted from the top.
pub fn pixels(c: char) -> impl Iterator<Item = (usize, usize)> {
    let rows = glyph(c);
    (0..HEIGHT).flat_map(move |y| {
        (0..WIDTH)
            .filter(move |&x| (rows[y] >> (WIDTH - 1 - x)) & 1 == 1)
            .map(move |x| (x, y))
    })
}

/// Returns the width in pixels of `text` drawn on one line at scale 1:
/// `ADVANCE` per character (not byte) less the trailing blank column, or 0
/// for empty text.
#[must_use]
pub fn text_width(text: &str) -> usize {
    match text.chars().count() {
        0 => 0,
        n => ADVANCE * n - 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn printable() -> impl Iterator<Item = char> {
        (b' '..=b'~').map(char::from)
    }

    #[test]
    fn table_covers_printable_ascii() {
        assert_eq!(GLYPHS.len(), (LAST - FIRST + 1) as usize);
        assert_eq!(printable().count(), GLYPHS.len());
    }

    #[test]
    fn every_glyph_but_space_has_pixels_within_width() {
        for c in printable() {
            let rows = glyph(c);
            assert!(rows.iter().all(|&r| r <= 0b11111), "{c:?} too wide");
            if c != ' ' {
                assert!(rows.iter().any(|&r| r != 0), "{c:?} is blank");
            }
        }
    }

    #[test]
    fn space_is_empty() {
        assert_eq!(glyph(' '), [0; 7]);
        assert_eq!(pixels(' ').count(), 0);
    }

    #[test]
    fn all_glyphs_are_distinct() {
        let chars: Vec<char> = printable().collect();
        for (i, &a) in chars.iter().enumerate() {
            for &b in &chars[i + 1..] {
                assert_ne!(glyph(a), glyph(b), "{a:?} and {b:?} look the same");
            }
        }
    }

    #[test]
    fn lowercase_l_one_and_capital_i_differ() {
        assert_ne!(glyph('l'), glyph('1'));
        assert_ne!(glyph('l'), glyph('I'));
        assert_ne!(glyph('1'), glyph('I'));
        assert_ne!(glyph('|'), glyph('l'));
    }

    #[test]
    fn other_chars_map_to_question_mark() {
        for c in ['é', '\n', '\u{7f}', '\u{1f}', '日'] {
            assert_eq!(glyph(c), glyph('?'), "{c:?}");
        }
        assert_ne!(glyph('?'), glyph('A'));
    }

    #[test]
    fn text_width_counts_chars() {
        assert_eq!(text_width(""), 0);
        assert_eq!(text_width("a"), WIDTH);
        assert_eq!(text_width("ab"), 11);
        assert_eq!(text_width("éé"), 11);
    }

    #[test]
    fn pixels_match_rows() {
        for c in printable() {
            let rows = glyph(c);
            let mut rebuilt = [0u8; 7];
            for (x, y) in pixels(c) {
                assert!(x < WIDTH && y < HEIGHT, "{c:?} at ({x}, {y})");
                rebuilt[y] |= 1 << (WIDTH - 1 - x);
            }
            assert_eq!(rebuilt, rows, "{c:?}");
        }
        assert!(pixels('|').all(|(x, _)| x == 2));
        assert!(pixels('_').all(|(_, y)| y == HEIGHT - 1));
    }

    #[test]
    fn period_sits_on_the_bottom_rows() {
        let dots: Vec<_> = pixels('.').collect();
        assert!(!dots.is_empty());
        assert!(dots.iter().all(|&(_, y)| y >= HEIGHT - 2), "{dots:?}");
    }
}

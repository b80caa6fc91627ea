//! Structured mutation of seed files: a small deterministic generator, byte edits, and text edits
//! that know about numbers, lines and words (the shapes of BVH, TOML and `.npy` headers).

pub use omg::rng::Rng;

/// One of `items`, chosen by `rng`.
pub fn pick<'a, T>(rng: &mut Rng, items: &'a [T]) -> &'a T {
    &items[rng.below(items.len())]
}

/// Numbers that break parsers and the arithmetic after them.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1",
    "2",
    "3",
    "0.5",
    "1e308",
    "-1e308",
    "1e300",
    "5e-324",
    "1e-9",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "18446744073709551615",
    "18446744073709551616",
    "2000000000",
    "4294967296",
    "-2147483649",
    "9999999999999999999999",
    "65536",
    "196",
    "1000000",
    "0x10",
    "1_000",
    "+",
    "-",
    ".",
    "",
];

/// Bytes worth writing over others.
const BYTES: &[u8] = b"\n\r\t \0{}[]\"'=,.-+#09eE\xff\xc3";

/// Applies random edits to `seed`: one in half the cases (most inputs survive one edit, so the
/// code past the parser runs), up to eight in the others.
pub fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut out = seed.to_vec();
    let edits = if rng.below(2) == 0 {
        1
    } else {
        1 + rng.below(8)
    };
    for _ in 0..edits {
        match rng.below(10) {
            0 => flip_bit(&mut out, rng),
            1 => set_byte(&mut out, rng),
            2 => delete_range(&mut out, rng),
            3 => duplicate_range(&mut out, rng),
            4 | 5 => replace_number(&mut out, rng),
            6 => line_edit(&mut out, rng),
            7 => swap_words(&mut out, rng),
            8 => truncate(&mut out, rng),
            _ => insert_number(&mut out, rng),
        }
    }
    out
}

fn flip_bit(b: &mut [u8], rng: &mut Rng) {
    if !b.is_empty() {
        let i = rng.below(b.len());
        b[i] ^= 1 << rng.below(8);
    }
}

fn set_byte(b: &mut [u8], rng: &mut Rng) {
    if !b.is_empty() {
        let i = rng.below(b.len());
        b[i] = *pick(rng, BYTES);
    }
}

/// A range of up to 64 bytes, or up to a tenth of the input.
fn range(len: usize, rng: &mut Rng) -> (usize, usize) {
    let start = rng.below(len + 1);
    let most = (len / 10).max(64);
    let end = (start + rng.below(most + 1)).min(len);
    (start, end)
}

fn delete_range(b: &mut Vec<u8>, rng: &mut Rng) {
    let (s, e) = range(b.len(), rng);
    b.drain(s..e);
}

fn duplicate_range(b: &mut Vec<u8>, rng: &mut Rng) {
    let (s, e) = range(b.len(), rng);
    let copy = b[s..e].to_vec();
    let at = rng.below(b.len() + 1);
    b.splice(at..at, copy);
}

fn truncate(b: &mut Vec<u8>, rng: &mut Rng) {
    let keep = rng.below(b.len() + 1);
    b.truncate(keep);
}

/// Byte spans of the numbers in `b` (digits with sign, point and exponent).
fn numbers(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let mut s = i;
            if s > 0 && b[s - 1] == b'-' {
                s -= 1;
            }
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'.' || b[i] == b'-') {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn replace_number(b: &mut Vec<u8>, rng: &mut Rng) {
    let spans = numbers(b);
    if spans.is_empty() {
        return insert_number(b, rng);
    }
    let (s, e) = *pick(rng, &spans);
    b.splice(s..e, pick(rng, NUMBERS).bytes());
}

fn insert_number(b: &mut Vec<u8>, rng: &mut Rng) {
    let at = rng.below(b.len() + 1);
    let text = format!(" {} ", pick(rng, NUMBERS));
    b.splice(at..at, text.into_bytes());
}

/// Deletes, duplicates (up to a thousand times) or swaps whole lines.
fn line_edit(b: &mut Vec<u8>, rng: &mut Rng) {
    let mut lines: Vec<Vec<u8>> = b.split(|&c| c == b'\n').map(<[u8]>::to_vec).collect();
    if lines.is_empty() {
        return;
    }
    let i = rng.below(lines.len());
    match rng.below(3) {
        0 => {
            lines.remove(i);
        }
        1 => {
            let times = *pick(rng, &[1usize, 2, 10, 1000]);
            let line = lines[i].clone();
            for _ in 0..times {
                lines.insert(i, line.clone());
            }
        }
        _ => {
            let j = rng.below(lines.len());
            lines.swap(i, j);
        }
    }
    *b = lines.join(&b'\n');
}

/// Copies one word of the input over another (keys onto other keys, names onto values).
fn swap_words(b: &mut Vec<u8>, rng: &mut Rng) {
    let mut words = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_alphabetic() || b[i] == b'_' {
            let s = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            words.push((s, i));
        } else {
            i += 1;
        }
    }
    if words.len() < 2 {
        return;
    }
    let (fs, fe) = *pick(rng, &words);
    let (ts, te) = *pick(rng, &words);
    let word = b[fs..fe].to_vec();
    b.splice(ts..te, word);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_mutants() {
        let seed = b"OFFSET 0 10 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n";
        let (mut a, mut b) = (Rng(7), Rng(7));
        for _ in 0..100 {
            assert_eq!(mutate(seed, &mut a), mutate(seed, &mut b));
        }
    }
}

//! File names from prompts. A slug holds only `a-z`, `0-9` and single `-`, at most [`MAX_LEN`]
//! characters, so no prompt can make a path leave the output folder (`../`, `/`, `\`, NUL and
//! drive letters all become `-` or vanish). Prompts that lose characters on the way (non-ASCII
//! text, truncation) or that would share a slug get the first 8 hex digits of their SHA-256
//! appended, so different prompts never share a file.

use std::collections::HashMap;

use sha2::{Digest, Sha256};

/// Longest slug before the hash suffix.
pub const MAX_LEN: usize = 48;

/// The plain slug of `prompt` and whether it lost information beyond case and punctuation.
fn plain(prompt: &str) -> (String, bool) {
    let mut out = String::new();
    let mut lossy = false;
    for c in prompt.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else {
            lossy |= !c.is_ascii();
            if !out.ends_with('-') && !out.is_empty() {
                out.push('-');
            }
        }
    }
    while out.ends_with('-') {
        out.pop();
    }
    if out.len() > MAX_LEN {
        out.truncate(MAX_LEN);
        while out.ends_with('-') {
            out.pop();
        }
        lossy = true;
    }
    (out, lossy)
}

/// `slug` with the first `digits` hex digits of `prompt`'s SHA-256 appended (none for 0).
fn with_hash(slug: &str, prompt: &str, digits: usize) -> String {
    if digits == 0 {
        return slug.to_string();
    }
    let hash = format!("{:x}", Sha256::digest(prompt.as_bytes()));
    let hash = &hash[..digits.min(hash.len())];
    if slug.is_empty() {
        format!("prompt-{hash}")
    } else {
        format!("{slug}-{hash}")
    }
}

/// Hex digits of the hash suffix a slug gets first.
const HASH_DIGITS: usize = 8;

/// The slug of each of a job's `prompts`, all different by construction: a prompt whose slug
/// lost information, or that two prompts share, gets [`HASH_DIGITS`] of its hash; slugs that
/// still meet (a prompt that spells out another's suffix, two hashes with the same first
/// digits) get a suffix, or a longer one, until none does. Errors with the index of a prompt
/// listed twice.
pub fn slugs(prompts: &[String]) -> Result<Vec<String>, (usize, String)> {
    let mut first: HashMap<&str, usize> = HashMap::new();
    for (i, p) in prompts.iter().enumerate() {
        if let Some(j) = first.insert(p.as_str(), i) {
            return Err((
                i,
                format!("prompt {p:?} is listed twice (also entry {})", j + 1),
            ));
        }
    }
    let plain: Vec<(String, bool)> = prompts.iter().map(|p| plain(p)).collect();
    let mut count: HashMap<&str, usize> = HashMap::new();
    for (s, _) in &plain {
        *count.entry(s.as_str()).or_default() += 1;
    }
    let mut digits: Vec<usize> = plain
        .iter()
        .map(|(s, lossy)| {
            if *lossy || s.is_empty() || count[s.as_str()] > 1 {
                HASH_DIGITS
            } else {
                0
            }
        })
        .collect();
    loop {
        let out: Vec<String> = plain
            .iter()
            .zip(prompts)
            .zip(&digits)
            .map(|(((s, _), p), &d)| with_hash(s, p, d))
            .collect();
        let mut holders: HashMap<&str, Vec<usize>> = HashMap::new();
        for (i, s) in out.iter().enumerate() {
            holders.entry(s.as_str()).or_default().push(i);
        }
        let clashing: Vec<usize> = holders
            .into_values()
            .filter(|h| h.len() > 1)
            .flatten()
            .collect();
        if clashing.is_empty() {
            return Ok(out);
        }
        for i in clashing {
            // Distinct prompts have distinct full hashes, so this ends by 64 digits at most.
            digits[i] = if digits[i] == 0 {
                HASH_DIGITS
            } else {
                2 * digits[i]
            };
        }
    }
}

/// Whether `name` can be a job's folder: 1 to 64 of `A-Z a-z 0-9 - _ .`, not starting with `.`.
pub fn is_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(p: &str) -> String {
        slugs(&[p.to_string()]).unwrap().remove(0)
    }

    #[test]
    fn slugs_are_plain_and_distinct() {
        assert_eq!(one("A dog walks, then sits!"), "a-dog-walks-then-sits");
        for nasty in [
            "../../etc/passwd",
            "/abs/path",
            "C:\\\\windows",
            "a\0b",
            "..",
            "",
            "日本の犬が走る",
            &"long ".repeat(100),
        ] {
            let s = one(nasty);
            assert!(!s.is_empty() && s.len() <= MAX_LEN + 9, "{nasty:?} → {s}");
            assert!(s
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'));
            assert!(!s.starts_with('-') && !s.contains("--"), "{s}");
        }
        let two = slugs(&["A dog runs".into(), "a dog runs!".into()]).unwrap();
        assert_ne!(two[0], two[1]);
        assert!(slugs(&["x".into(), "x".into()]).is_err());
        assert!(is_name("walk_cycles-2") && !is_name("../x") && !is_name(".hidden"));
    }

    #[test]
    fn a_prompt_that_spells_another_prompts_suffix_gets_a_file_of_its_own() {
        // "a dog walks é" loses its é, so its slug is "a-dog-walks-" + 8 hex digits; a second
        // prompt that is exactly that slug must not land on the same file.
        let lossy = "a dog walks é".to_string();
        let taken = one(&lossy);
        assert!(taken.starts_with("a-dog-walks-") && taken.len() == 12 + HASH_DIGITS);
        for order in [
            [lossy.clone(), taken.clone()],
            [taken.clone(), lossy.clone()],
        ] {
            let s = slugs(&order).unwrap();
            assert_ne!(s[0], s[1], "{order:?}");
        }
        // Alone, the spelled-out prompt keeps its plain slug.
        assert_eq!(one(&taken), taken);
    }

    #[test]
    fn slugs_stay_distinct_when_hash_prefixes_meet() {
        // Both lose their accents to the slug "a-dog", and their SHA-256 hashes share the
        // first 8 hex digits (25f87270; found by search): the clash takes 16.
        let pair = ["a dog ñßüåééü".to_string(), "a dog ßåßøåßß".to_string()];
        assert_eq!(one(&pair[0]), one(&pair[1]));
        let s = slugs(&pair).unwrap();
        assert_ne!(s[0], s[1]);
        assert!(s.iter().all(|s| s.len() == "a-dog-".len() + 16), "{s:?}");
    }
}

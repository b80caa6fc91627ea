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

fn with_hash(slug: &str, prompt: &str) -> String {
    let hash = format!("{:x}", Sha256::digest(prompt.as_bytes()));
    if slug.is_empty() {
        format!("prompt-{}", &hash[..8])
    } else {
        format!("{slug}-{}", &hash[..8])
    }
}

/// The slug of each of a job's `prompts`, all different. Errors with the index of a prompt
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
    Ok(plain
        .iter()
        .zip(prompts)
        .map(|((s, lossy), p)| {
            if *lossy || s.is_empty() || count[s.as_str()] > 1 {
                with_hash(s, p)
            } else {
                s.clone()
            }
        })
        .collect())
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
}

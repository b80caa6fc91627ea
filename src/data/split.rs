//! Train/test splits by whole clip, stratified by label, fixed by a hash of the clip name.
//!
//! Within each label, clips are ordered by the FNV-1a hash of their name and the first
//! `round(0.15 × count)` go to the test split (none for labels with fewer than 4 clips). The same
//! clip names always give the same split, whatever order the files are read in.

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

/// Which split a clip belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Trained on.
    Train,
    /// Held out for evaluation.
    Test,
}

impl Split {
    /// `"train"` or `"test"`, as in `index.json` and report keys.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Test => "test",
        }
    }
}

impl fmt::Display for Split {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Fraction of clips per label held out for testing.
pub const TEST_FRACTION: f64 = 0.15;

/// 64-bit FNV-1a hash of `text`.
pub fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// For each `(name, label)`, whether the clip is in the test split.
pub fn test_split(clips: &[(&str, &str)]) -> Vec<bool> {
    let mut groups: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, (_, label)) in clips.iter().enumerate() {
        groups.entry(label).or_default().push(i);
    }
    let mut out = vec![false; clips.len()];
    for members in groups.values_mut() {
        if members.len() < 4 {
            continue;
        }
        members.sort_by_key(|&i| (fnv1a(clips[i].0), clips[i].0));
        let take = (members.len() as f64 * TEST_FRACTION).round() as usize;
        for &i in &members[..take] {
            out[i] = true;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_is_stratified_and_order_free() {
        let names: Vec<String> = (0..20).map(|i| format!("clip{i}")).collect();
        let mut clips: Vec<(&str, &str)> = names.iter().map(|n| (n.as_str(), "walk")).collect();
        clips.push(("only", "rare"));
        let a = test_split(&clips);
        assert_eq!(a.iter().filter(|t| **t).count(), 3);
        assert!(!a[20], "a label with one clip stays in training");
        let mut rev = clips.clone();
        rev.reverse();
        let b = test_split(&rev);
        for (i, c) in clips.iter().enumerate() {
            let j = rev.iter().position(|r| r == c).unwrap();
            assert_eq!(a[i], b[j]);
        }
    }
}

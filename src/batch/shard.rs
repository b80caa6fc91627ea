//! Shards: `--shard I/N` runs the tasks whose job-file index is `I − 1` modulo `N`, so `N`
//! machines split a job file without talking to each other.

use std::fmt;
use std::str::FromStr;

use crate::error::Error;

use super::jobs::{JobFile, Task};

/// The `index`-th of `count` equal parts of a job file's tasks (1 ≤ index ≤ count).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which part, from 1.
    pub index: usize,
    /// How many parts.
    pub count: usize,
}

impl Shard {
    /// Whether the task at job-file position `task_index` belongs to this shard.
    pub fn holds(self, task_index: usize) -> bool {
        task_index % self.count == self.index - 1
    }

    /// `I-of-N`, the shard's tag in file names.
    pub fn tag(self) -> String {
        format!("{}-of-{}", self.index, self.count)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = Error;

    /// Parses `I/N` with 1 ≤ I ≤ N.
    fn from_str(text: &str) -> Result<Shard, Error> {
        let parsed = text.split_once('/').and_then(|(i, n)| {
            Some((
                i.trim().parse::<usize>().ok()?,
                n.trim().parse::<usize>().ok()?,
            ))
        });
        match parsed {
            Some((index, count)) if count >= 1 && (1..=count).contains(&index) => {
                Ok(Shard { index, count })
            }
            _ => Err(Error::Argument(format!(
                "--shard {text:?}: expected I/N with 1 ≤ I ≤ N, e.g. 2/8"
            ))),
        }
    }
}

/// The tasks of `file` a run does: all, or the shard's.
pub fn selected(file: &JobFile, shard: Option<Shard>) -> Vec<&Task> {
    file.tasks
        .iter()
        .filter(|t| shard.is_none_or(|s| s.holds(t.index)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_split_the_tasks_between_them() {
        let s: Shard = "2/3".parse().unwrap();
        assert_eq!(
            (s.index, s.count, s.to_string(), s.tag()),
            (2, 3, "2/3".into(), "2-of-3".into())
        );
        let held: Vec<usize> = (0..7).filter(|&i| s.holds(i)).collect();
        assert_eq!(held, [1, 4]);
        for bad in ["0/3", "4/3", "1/0", "x/2", "2", ""] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains("expected I/N with 1 ≤ I ≤ N"), "{bad}: {e}");
        }
    }
}

//! Shards: `--shard I/N` runs the tasks whose job-file index is `I − 1` modulo `N`, so `N`
//! machines split a job file without talking to each other. `--shard auto` reads `I` and `N`
//! from the array job a farm scheduler runs it in ([`from_environment`]).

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

/// Where a shard was read from: the scheduler and the variables that said it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Found {
    /// The shard.
    pub shard: Shard,
    /// The scheduler (`Slurm`, `Grid Engine`, `Kubernetes`, `OMG_SHARD`).
    pub scheduler: &'static str,
    /// The variables read, `NAME=value`, in the order read.
    pub variables: Vec<String>,
}

impl fmt::Display for Found {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "shard {} from {} ({})",
            self.shard,
            self.scheduler,
            self.variables.join(", ")
        )
    }
}

/// The variables [`from_environment`] looks for, for messages.
pub const LOOKED_FOR: &str = "SLURM_ARRAY_TASK_ID with OMG_SHARD_COUNT, \
     SLURM_ARRAY_TASK_MIN/MAX or SLURM_ARRAY_TASK_COUNT (Slurm), SGE_TASK_ID with SGE_TASK_FIRST/LAST/STEPSIZE (Grid Engine), \
     JOB_COMPLETION_INDEX with OMG_SHARD_COUNT (Kubernetes indexed Jobs), OMG_SHARD=I/N";

/// The shard of the array job this process runs in, read through `var` (the environment):
/// Slurm (`SLURM_ARRAY_TASK_ID` as the shard of `OMG_SHARD_COUNT` when that is set, as
/// `omg farm slurm` scripts set it; else within `SLURM_ARRAY_TASK_MIN`..`MAX`, or from 1 with
/// `SLURM_ARRAY_TASK_COUNT`, and an array with a step other than 1 is refused), Grid Engine
/// (`SGE_TASK_ID` within `SGE_TASK_FIRST`..`LAST` by `SGE_TASK_STEPSIZE`), a Kubernetes
/// indexed Job (`JOB_COMPLETION_INDEX` from 0, with the count in `OMG_SHARD_COUNT`, which the
/// Job's manifest sets to its `completions`), or `OMG_SHARD=I/N`. `Ok(None)` when none is set;
/// an error when one is set but incomplete or out of range, or two disagree.
pub fn from_environment(var: &dyn Fn(&str) -> Option<String>) -> Result<Option<Found>, Error> {
    // What was read since the last scheduler, `NAME=value`.
    let read = std::cell::RefCell::new(Vec::new());
    let get = |name: &str| -> Option<String> {
        let v = var(name).filter(|v| !v.trim().is_empty())?;
        read.borrow_mut().push(format!("{name}={v}"));
        Some(v)
    };
    let mut found: Vec<Found> = Vec::new();
    let number = |name: &str, v: &str| -> Result<i64, Error> {
        v.trim().parse::<i64>().map_err(|_| {
            Error::Argument(format!("--shard auto: {name}={v:?} is not a whole number"))
        })
    };
    let bad = |what: String| Error::Argument(format!("--shard auto: {what}"));
    let mut push = |scheduler: &'static str, index: i64, count: i64| {
        let variables = read.take();
        if count < 1 || index < 1 || index > count {
            return Err(bad(format!(
                "{} gives shard {index} of {count} (expected 1 ≤ I ≤ N)",
                variables.join(", ")
            )));
        }
        found.push(Found {
            shard: Shard {
                index: index as usize,
                count: count as usize,
            },
            scheduler,
            variables,
        });
        Ok(())
    };
    if let Some(id) = get("SLURM_ARRAY_TASK_ID") {
        let id = number("SLURM_ARRAY_TASK_ID", &id)?;
        // With the shard count given, the task ID is the shard index, so an array of some
        // shards only (`sbatch --array=2,5`) redoes just those.
        let given = get("OMG_SHARD_COUNT");
        if let Some(step) = get("SLURM_ARRAY_TASK_STEP").filter(|_| given.is_none()) {
            if number("SLURM_ARRAY_TASK_STEP", &step)? != 1 {
                return Err(bad(format!(
                    "a Slurm array with step {step} (use --array=1-N, step 1)"
                )));
            }
        }
        let (min, max) = (get("SLURM_ARRAY_TASK_MIN"), get("SLURM_ARRAY_TASK_MAX"));
        let (index, count) = match (given, min, max) {
            (Some(count), _, _) => (id, number("OMG_SHARD_COUNT", &count)?),
            (None, Some(min), Some(max)) => {
                let (min, max) = (
                    number("SLURM_ARRAY_TASK_MIN", &min)?,
                    number("SLURM_ARRAY_TASK_MAX", &max)?,
                );
                (id - min + 1, max - min + 1)
            }
            _ => match get("SLURM_ARRAY_TASK_COUNT") {
                Some(c) => (id, number("SLURM_ARRAY_TASK_COUNT", &c)?),
                None => {
                    return Err(bad(
                        "SLURM_ARRAY_TASK_ID is set but neither SLURM_ARRAY_TASK_MIN/MAX nor \
                         SLURM_ARRAY_TASK_COUNT"
                            .into(),
                    ))
                }
            },
        };
        push("Slurm", index, count)?;
    }
    read.borrow_mut().clear();
    if let Some(id) = get("SGE_TASK_ID").filter(|v| v.trim() != "undefined") {
        let id = number("SGE_TASK_ID", &id)?;
        let first = get("SGE_TASK_FIRST").map_or(Ok(1), |v| number("SGE_TASK_FIRST", &v))?;
        let step = get("SGE_TASK_STEPSIZE").map_or(Ok(1), |v| number("SGE_TASK_STEPSIZE", &v))?;
        let Some(last) = get("SGE_TASK_LAST") else {
            return Err(bad("SGE_TASK_ID is set but SGE_TASK_LAST is not".into()));
        };
        let last = number("SGE_TASK_LAST", &last)?;
        let step = step.max(1);
        push(
            "Grid Engine",
            (id - first) / step + 1,
            (last - first) / step + 1,
        )?;
    }
    read.borrow_mut().clear();
    if let Some(index) = get("JOB_COMPLETION_INDEX") {
        let index = number("JOB_COMPLETION_INDEX", &index)?;
        let Some(count) = get("OMG_SHARD_COUNT") else {
            return Err(bad(
                "JOB_COMPLETION_INDEX is set but OMG_SHARD_COUNT is not (set it to the Job's \
                 completions)"
                    .into(),
            ));
        };
        let count = number("OMG_SHARD_COUNT", &count)?;
        push("Kubernetes", index + 1, count)?;
    }
    read.borrow_mut().clear();
    if let Some(text) = get("OMG_SHARD") {
        let shard: Shard = text.parse().map_err(|_| {
            bad(format!(
                "OMG_SHARD={text:?}: expected I/N with 1 ≤ I ≤ N, e.g. 2/8"
            ))
        })?;
        push("OMG_SHARD", shard.index as i64, shard.count as i64)?;
    }
    if let Some(other) = found.iter().find(|f| f.shard != found[0].shard) {
        return Err(bad(format!("{} disagrees with {}", found[0], other)));
    }
    Ok(found.into_iter().next())
}

/// The shard a run does for `--shard` `flag` (`I/N`, `auto`, or absent), with the environment
/// read through `var`: `auto` needs a scheduler's array index ([`from_environment`]); an explicit
/// `I/N` must agree with one when it is there (two shards with one index would redo each other's
/// tasks). Returns the shard and, when the environment gave or confirmed it, where from.
pub fn resolve(
    flag: Option<&str>,
    var: &dyn Fn(&str) -> Option<String>,
) -> Result<(Option<Shard>, Option<Found>), Error> {
    match flag.map(str::trim) {
        None => Ok((None, None)),
        Some("auto") => match from_environment(var)? {
            Some(found) => Ok((Some(found.shard), Some(found))),
            None => Err(Error::Argument(format!(
                "--shard auto: no scheduler's array index in the environment (looked for \
                 {LOOKED_FOR}); pass --shard I/N"
            ))),
        },
        Some(text) => {
            let shard: Shard = text.parse()?;
            match from_environment(var)? {
                Some(found) if found.shard != shard => Err(Error::Argument(format!(
                    "--shard {shard} disagrees with the environment's {found}; use --shard auto \
                     or drop the variable"
                ))),
                found => Ok((Some(shard), found)),
            }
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

    /// An environment of `pairs`.
    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let map: std::collections::HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k: &str| map.get(k).cloned()
    }

    #[test]
    fn schedulers_array_indices_become_shards() {
        type Case<'a> = (&'a [(&'a str, &'a str)], &'a str, (usize, usize));
        let cases: &[Case] = &[
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "3"),
                    ("SLURM_ARRAY_TASK_MIN", "1"),
                    ("SLURM_ARRAY_TASK_MAX", "4"),
                ],
                "Slurm",
                (3, 4),
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "0"),
                    ("SLURM_ARRAY_TASK_MIN", "0"),
                    ("SLURM_ARRAY_TASK_MAX", "7"),
                ],
                "Slurm",
                (1, 8),
            ),
            (
                // `sbatch --array=2` of a 4-shard script: the ID is the shard.
                &[
                    ("SLURM_ARRAY_TASK_ID", "2"),
                    ("SLURM_ARRAY_TASK_MIN", "2"),
                    ("SLURM_ARRAY_TASK_MAX", "2"),
                    ("OMG_SHARD_COUNT", "4"),
                ],
                "Slurm",
                (2, 4),
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "2"),
                    ("SLURM_ARRAY_TASK_COUNT", "5"),
                ],
                "Slurm",
                (2, 5),
            ),
            (
                &[
                    ("SGE_TASK_ID", "5"),
                    ("SGE_TASK_FIRST", "1"),
                    ("SGE_TASK_LAST", "9"),
                    ("SGE_TASK_STEPSIZE", "2"),
                ],
                "Grid Engine",
                (3, 5),
            ),
            (
                &[("JOB_COMPLETION_INDEX", "0"), ("OMG_SHARD_COUNT", "4")],
                "Kubernetes",
                (1, 4),
            ),
            (&[("OMG_SHARD", "2/3")], "OMG_SHARD", (2, 3)),
        ];
        for (pairs, scheduler, (index, count)) in cases {
            let found = from_environment(&env(pairs)).unwrap().unwrap();
            assert_eq!(found.scheduler, *scheduler);
            assert_eq!(
                found.shard,
                Shard {
                    index: *index,
                    count: *count
                },
                "{pairs:?}"
            );
            assert!(found.to_string().contains(pairs[0].0), "{found}");
        }
        assert_eq!(from_environment(&env(&[])).unwrap(), None);
        assert_eq!(
            from_environment(&env(&[("SGE_TASK_ID", "undefined")])).unwrap(),
            None
        );
    }

    #[test]
    fn incomplete_out_of_range_and_conflicting_environments_are_refused() {
        for (pairs, expect) in [
            (
                &[("SLURM_ARRAY_TASK_ID", "3")][..],
                "neither SLURM_ARRAY_TASK_MIN/MAX",
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "9"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                ][..],
                "gives shard 9 of 4",
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "x"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                ][..],
                "\"x\" is not a whole number",
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "1"),
                    ("SLURM_ARRAY_TASK_COUNT", "4"),
                    ("SLURM_ARRAY_TASK_STEP", "2"),
                ][..],
                "step 2",
            ),
            (
                &[("JOB_COMPLETION_INDEX", "1")][..],
                "OMG_SHARD_COUNT is not",
            ),
            (&[("OMG_SHARD", "0/3")][..], "OMG_SHARD=\"0/3\""),
            (
                &[
                    ("OMG_SHARD", "1/3"),
                    ("JOB_COMPLETION_INDEX", "1"),
                    ("OMG_SHARD_COUNT", "3"),
                ][..],
                "disagrees",
            ),
        ] {
            let e = from_environment(&env(pairs)).unwrap_err().to_string();
            assert!(e.contains(expect), "{pairs:?}: {e}");
        }
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert_eq!(
            resolve(Some("auto"), &slurm).unwrap().0,
            Some(Shard { index: 2, count: 4 })
        );
        assert_eq!(
            resolve(Some("2/4"), &slurm).unwrap().0,
            Some(Shard { index: 2, count: 4 })
        );
        let e = resolve(Some("3/4"), &slurm).unwrap_err().to_string();
        assert!(
            e.contains("--shard 3/4 disagrees with the environment's shard 2/4 from Slurm"),
            "{e}"
        );
        let e = resolve(Some("auto"), &env(&[])).unwrap_err().to_string();
        assert!(
            e.contains("no scheduler's array index") && e.contains("SLURM_ARRAY_TASK_ID"),
            "{e}"
        );
        assert_eq!(resolve(None, &slurm).unwrap(), (None, None));
    }
}

//! Render-farm submission files for a job file (`omg farm slurm|openjd`): the scheduler runs one
//! `omg batch --shard` per array task, then `omg manifest merge` (and `omg report` when the job
//! file makes previews) once every shard has succeeded.
//!
//! - [`slurm`]: an `sbatch` array script, a merge script and `submit.sh` that chains them.
//! - [`openjd`]: an Open Job Description job template (specification 2023-09), as AWS Deadline
//!   Cloud runs it.
//!
//! The files name absolute paths (the omg binary, the job file, the output folder, the text
//! model) as seen from the machine that wrote them: the farm's nodes must see the same paths
//! (shared storage), or the user edits them (the OpenJD template takes them as job parameters).

pub mod openjd;
pub mod slurm;

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// What a farm submission runs. Paths are absolute.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    /// The `omg` binary the nodes run.
    pub omg: PathBuf,
    /// The job file.
    pub job_file: PathBuf,
    /// The batch's output folder on shared storage.
    pub out: PathBuf,
    /// The text model folder.
    pub text_model: PathBuf,
    /// How many shards (array tasks), ≥ 1.
    pub shards: usize,
    /// CPU cores per shard; also its `omg batch --jobs`.
    pub cpus: usize,
    /// Memory per shard, MiB.
    pub memory_mib: u64,
    /// The scheduler's name for the job.
    pub name: String,
    /// Whether the job file makes previews, so the merge step also builds the dailies page.
    pub previews: bool,
    /// The command that wrote the files, for their header.
    pub command: String,
}

/// Memory a shard asks for by default, MiB: a measured peak of 273 MiB resident (one shard of
/// `pipelines/farm.toml`, with or without previews, 1 or 2 jobs; the text model and the network
/// weights are most of it) with room to spare.
pub const DEFAULT_MEMORY_MIB: u64 = 1024;

/// A file to write, relative to the templates folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct File {
    /// Its name.
    pub name: String,
    /// Its text.
    pub text: String,
    /// Whether it is run directly (mode 0755).
    pub executable: bool,
}

impl Plan {
    /// Checks the plan's numbers and paths.
    pub fn check(&self) -> Result<()> {
        check_sizes(self.shards, self.cpus, self.memory_mib)?;
        for (what, path) in self.paths() {
            let text = utf8(path, what)?;
            if !path.is_absolute() {
                return Err(Error::Argument(format!(
                    "{what} {text}: the farm's files need an absolute path"
                )));
            }
            if text.contains('\n') || text.contains('\0') {
                return Err(Error::Argument(format!(
                    "{what} {text:?}: a path with a line break cannot go into a farm script"
                )));
            }
        }
        Ok(())
    }

    /// The plan's paths with what each is.
    fn paths(&self) -> [(&'static str, &Path); 4] {
        [
            ("the omg binary", &self.omg),
            ("the job file", &self.job_file),
            ("the output folder", &self.out),
            ("the text model", &self.text_model),
        ]
    }

    /// The shard manifests the merge step reads, in order.
    pub fn shard_manifests(&self) -> Vec<PathBuf> {
        (1..=self.shards)
            .map(|i| {
                self.out
                    .join(format!("manifest.shard-{i}-of-{}.json", self.shards))
            })
            .collect()
    }
}

/// Checks a plan's sizes: at least one shard and one core, and 256 MiB.
pub fn check_sizes(shards: usize, cpus: usize, memory_mib: u64) -> Result<()> {
    if shards == 0 {
        return Err(Error::Argument(
            "--shards 0: expected at least 1 shard".into(),
        ));
    }
    if cpus == 0 {
        return Err(Error::Argument("--cpus 0: expected at least 1".into()));
    }
    if memory_mib < 256 {
        return Err(Error::Argument(format!(
            "--memory {memory_mib} MiB: a shard needs at least 256 MiB (about 273 MiB measured)"
        )));
    }
    Ok(())
}

/// `path` as text, or an error naming it as `what`.
pub(crate) fn utf8<'a>(path: &'a Path, what: &str) -> Result<&'a str> {
    path.to_str().ok_or_else(|| {
        Error::Argument(format!(
            "{what} {}: not valid UTF-8, which a farm script cannot hold",
            path.display()
        ))
    })
}

/// `text` quoted for a POSIX shell: in single quotes, each `'` as `'\''`.
pub fn shell_quote(text: &str) -> String {
    let safe = !text.is_empty()
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c));
    if safe {
        text.to_string()
    } else {
        format!("'{}'", text.replace('\'', r"'\''"))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A plan for tests.
    pub fn plan(shards: usize, previews: bool) -> Plan {
        Plan {
            omg: "/opt/omg/bin/omg".into(),
            job_file: "/shared/jobs/farm's.toml".into(),
            out: "/shared/out/farm".into(),
            text_model: "/shared/models/all-MiniLM-L6-v2".into(),
            shards,
            cpus: 4,
            memory_mib: DEFAULT_MEMORY_MIB,
            name: "omg-farm".into(),
            previews,
            command: "omg farm slurm farm.toml --shards 4".into(),
        }
    }

    #[test]
    fn shell_quoting_survives_quotes_and_spaces() {
        assert_eq!(shell_quote("/a/b.toml"), "/a/b.toml");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("farm's"), r"'farm'\''s'");
        assert_eq!(shell_quote(""), "''");
        assert_eq!(shell_quote("$HOME"), "'$HOME'");
    }

    #[test]
    fn plans_with_bad_numbers_or_paths_are_refused() {
        assert!(plan(4, false).check().is_ok());
        let zero = Plan {
            shards: 0,
            ..plan(4, false)
        };
        assert!(zero.check().unwrap_err().to_string().contains("--shards 0"));
        let relative = Plan {
            out: "out/farm".into(),
            ..plan(4, false)
        };
        let text = relative.check().unwrap_err().to_string();
        assert!(
            text.contains("out/farm") && text.contains("absolute"),
            "{text}"
        );
        let small = Plan {
            memory_mib: 100,
            ..plan(4, false)
        };
        assert!(small.check().unwrap_err().to_string().contains("256 MiB"));
        assert_eq!(
            plan(2, false).shard_manifests(),
            vec![
                PathBuf::from("/shared/out/farm/manifest.shard-1-of-2.json"),
                PathBuf::from("/shared/out/farm/manifest.shard-2-of-2.json")
            ]
        );
    }
}

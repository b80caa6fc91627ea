//! The running lock of a batch: `.omg/running-<shard>.json` in the output folder, held while a
//! run (or one shard of it) writes there, so that two machines given the same shard by mistake
//! do not both write one shard's journal and manifest.
//!
//! The holder renews the file's modification time every [`RENEW`]; a lock is taken over when
//! its holder is gone: a process of this host that no longer runs, a lock not renewed for
//! [`STALE`] (its machine died), or the same scheduler task run again (a Slurm requeue). A
//! second live run of the same shard is refused with who holds it.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::io::atomic::{gone_here, host, write_atomic};

/// How often the holder renews its lock.
pub const RENEW: Duration = Duration::from_secs(10);

/// A lock not renewed for this long belongs to a run that is gone.
pub const STALE: Duration = Duration::from_secs(60);

/// Who holds a lock: the lock file's contents.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Holder {
    /// Host name, as [`host`] gives it.
    pub host: String,
    /// Process id on that host.
    pub pid: u32,
    /// The scheduler task it runs as (`slurm 1234_3`), when one says.
    pub task: Option<String>,
    /// When it started, seconds since the Unix epoch.
    pub started: u64,
}

impl Holder {
    /// This process, running as the scheduler task that `var` tells of.
    pub fn this(var: &dyn Fn(&str) -> Option<String>) -> Holder {
        Holder {
            host: host().to_string(),
            pid: std::process::id(),
            task: scheduler_task(var),
            started: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
        }
    }
}

/// The scheduler's name for the task this process runs as, the same when the task is requeued:
/// Slurm's array job and index (or job id).
pub fn scheduler_task(var: &dyn Fn(&str) -> Option<String>) -> Option<String> {
    match (var("SLURM_ARRAY_JOB_ID"), var("SLURM_ARRAY_TASK_ID")) {
        (Some(job), Some(index)) => Some(format!("slurm {job}_{index}")),
        _ => var("SLURM_JOB_ID").map(|job| format!("slurm {job}")),
    }
}

/// A held lock; dropping it stops the renewal and removes the file.
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
    /// The folders it made (`.omg`, and the output folder when it was not there), innermost
    /// first: removed again on drop when they are empty, so a run that fails before writing
    /// leaves nothing behind.
    made: Vec<PathBuf>,
    stop: Option<mpsc::Sender<()>>,
    renewer: Option<JoinHandle<()>>,
}

/// Why a lock file does not stop this run, if it does not.
fn gone(holder: &Holder, age: Duration, me: &Holder) -> bool {
    let dead_here = holder.host == me.host && holder.pid != me.pid && gone_here(holder.pid);
    let requeued = holder.task.is_some() && holder.task == me.task;
    dead_here || requeued || age > STALE
}

impl Lock {
    /// Takes the lock `name` (`running-2-of-4.json`) in `out/.omg` for `me`, or fails naming
    /// the live run that holds it.
    pub fn acquire(out: &Path, name: &str, me: &Holder) -> Result<Lock> {
        let dir = out.join(".omg");
        let made: Vec<PathBuf> = [dir.clone(), out.to_path_buf()]
            .into_iter()
            .filter(|d| !d.exists())
            .collect();
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        let path = dir.join(name);
        let bytes = serde_json::to_vec_pretty(me).expect("a holder serialises");
        let created = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path);
        match created {
            Ok(mut file) => {
                use std::io::Write;
                file.write_all(&bytes).map_err(|e| Error::io(&path, e))?;
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let text = std::fs::read_to_string(&path).unwrap_or_default();
                let age = std::fs::metadata(&path)
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| SystemTime::now().duration_since(t).ok())
                    .unwrap_or_default();
                match serde_json::from_str::<Holder>(&text) {
                    Ok(holder) if !gone(&holder, age, me) => {
                        return Err(Error::Argument(busy(&path, &holder, age)))
                    }
                    // Unreadable: a holder killed while writing it.
                    _ => write_atomic(&path, &bytes)?,
                }
            }
            Err(e) => return Err(Error::io(&path, e)),
        }
        let (stop, stopped) = mpsc::channel::<()>();
        let renewed = path.clone();
        let renewer = std::thread::spawn(move || {
            while let Err(mpsc::RecvTimeoutError::Timeout) = stopped.recv_timeout(RENEW) {
                if let Ok(file) = std::fs::File::options().write(true).open(&renewed) {
                    let _ = file.set_modified(SystemTime::now());
                }
            }
        });
        Ok(Lock {
            path,
            made,
            stop: Some(stop),
            renewer: Some(renewer),
        })
    }
}

/// The message for a lock held by a live run.
fn busy(path: &Path, holder: &Holder, age: Duration) -> String {
    let task = holder
        .task
        .as_ref()
        .map_or(String::new(), |t| format!(", as {t}"));
    format!(
        "{} is held by a run that is still writing this output folder (host {}, pid {}{task}; \
         renewed {} s ago): two machines were given the same shard? Give each its own --shard \
         I/N; if that run is dead on another machine, wait {} s or remove the file",
        path.display(),
        holder.host,
        holder.pid,
        age.as_secs(),
        STALE.as_secs()
    )
}

impl Drop for Lock {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(t) = self.renewer.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.path);
        for d in &self.made {
            // Fails, as it should, unless the folder is empty.
            let _ = std::fs::remove_dir(d);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn none(_: &str) -> Option<String> {
        None
    }

    #[cfg(unix)]
    #[test]
    fn a_live_holder_refuses_and_a_released_lock_is_free() {
        let dir = tempfile::tempdir().unwrap();
        let me = Holder::this(&none);
        let held = Lock::acquire(dir.path(), "running-2-of-4.json", &me).unwrap();
        let lock = dir.path().join(".omg/running-2-of-4.json");
        let written: Holder = serde_json::from_slice(&std::fs::read(&lock).unwrap()).unwrap();
        assert_eq!(written, me);
        // A second process of this host that is running (its PID is this one's parent).
        let other = Holder {
            pid: std::os::unix::process::parent_id(),
            ..me.clone()
        };
        let err = Lock::acquire(dir.path(), "running-2-of-4.json", &other).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("running-2-of-4.json is held by a run"),
            "{text}"
        );
        assert!(text.contains(&format!("pid {}", me.pid)), "{text}");
        // Another shard's lock is another file.
        drop(Lock::acquire(dir.path(), "running-1-of-4.json", &other).unwrap());
        drop(held);
        assert!(!lock.exists());
        drop(Lock::acquire(dir.path(), "running-2-of-4.json", &other).unwrap());
    }

    #[test]
    fn a_lock_in_a_new_folder_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let held = Lock::acquire(&out, "running-all.json", &Holder::this(&none)).unwrap();
        assert!(out.join(".omg/running-all.json").is_file());
        drop(held);
        assert!(!out.exists());
    }

    #[test]
    fn gone_holders_are_taken_over() {
        let me = Holder::this(&none);
        let fresh = Duration::from_secs(1);
        let dead_here = Holder {
            pid: 4_194_304,
            ..me.clone()
        };
        if Path::new("/proc/self").exists() {
            assert!(gone(&dead_here, fresh, &me));
        }
        let elsewhere = Holder {
            host: "render-node-07".into(),
            pid: 4_194_304,
            ..me.clone()
        };
        assert!(!gone(&elsewhere, fresh, &me));
        assert!(gone(&elsewhere, STALE + fresh, &me));
        let slurm = |name: &str| match name {
            "SLURM_ARRAY_JOB_ID" => Some("812".to_string()),
            "SLURM_ARRAY_TASK_ID" => Some("3".to_string()),
            "SLURM_JOB_ID" => Some("815".to_string()),
            _ => None,
        };
        let requeued = Holder::this(&slurm);
        assert_eq!(requeued.task.as_deref(), Some("slurm 812_3"));
        let before = Holder {
            host: "render-node-07".into(),
            ..requeued.clone()
        };
        assert!(gone(&before, fresh, &requeued));
        assert!(!gone(&before, fresh, &me));
    }

    #[test]
    fn a_torn_lock_file_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join(".omg")).unwrap();
        std::fs::write(dir.path().join(".omg/running-all.json"), b"{\"host\": \"no").unwrap();
        let me = Holder::this(&none);
        let held = Lock::acquire(dir.path(), "running-all.json", &me).unwrap();
        let written: Holder = serde_json::from_slice(
            &std::fs::read(dir.path().join(".omg/running-all.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(written, me);
        drop(held);
    }
}

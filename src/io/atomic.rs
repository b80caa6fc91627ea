//! Atomic file output: write a temporary file beside the target, then rename it into place.
//!
//! A reader never sees a half-written file, and a failure leaves any previous file untouched.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` atomically, creating missing parent directories.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let name = path
        .file_name()
        .ok_or_else(|| Error::Argument(format!("{}: not a file path", path.display())))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Whether `name` is one of [`write_atomic`]'s temporary files, `.NAME.tmp-PID-N`; its PID.
fn temp_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix('.')?;
    let (_, tail) = rest.rsplit_once(".tmp-")?;
    let (pid, n) = tail.split_once('-')?;
    n.parse::<u64>().ok()?;
    pid.parse().ok()
}

/// Removes the temporary files [`write_atomic`] left anywhere under `dir` when its process was
/// killed: those whose process no longer runs, as `/proc` tells (where there is no `/proc`,
/// nothing is removed, so a live writer never loses its file). Symbolic links are not followed.
/// Returns how many were removed.
pub fn remove_stale(dir: &Path) -> usize {
    if !Path::new("/proc/self").exists() {
        return 0;
    }
    let mut removed = 0;
    for (path, kind) in tree(dir) {
        let pid = path
            .file_name()
            .and_then(|n| temp_pid(&n.to_string_lossy()));
        let Some(pid) = pid.filter(|_| kind.is_file()) else {
            continue;
        };
        let alive = Path::new("/proc").join(pid.to_string()).exists();
        if !alive && std::fs::remove_file(&path).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Every entry below `dir` (not `dir` itself) with its type, in name order within each folder,
/// folders before their contents; symbolic links are listed, never followed. Unreadable
/// folders are skipped.
pub fn tree(dir: &Path) -> Vec<(PathBuf, std::fs::FileType)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        let mut entries: Vec<_> = entries
            .flatten()
            .filter_map(|e| Some((e.path(), e.file_type().ok()?)))
            .collect();
        entries.sort_by(|a, b| a.0.cmp(&b.0));
        for (path, kind) in entries {
            if kind.is_dir() {
                stack.push(path.clone());
            }
            out.push((path, kind));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_temp_files_go_and_live_ones_stay() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("job/dog");
        std::fs::create_dir_all(&sub).unwrap();
        // PID 4194304 is above Linux's pid_max, so no process has it.
        let dead = sub.join(".a-dog-walks-s0.glb.tmp-4194304-7");
        let live = sub.join(format!(".a-dog-walks-s0.bvh.tmp-{}-0", std::process::id()));
        let other = sub.join(".hidden.tmp-notes");
        for p in [&dead, &live, &other] {
            std::fs::write(p, b"x").unwrap();
        }
        let removed = remove_stale(dir.path());
        if Path::new("/proc/self").exists() {
            assert_eq!(removed, 1);
            assert!(!dead.exists());
        }
        assert!(live.exists() && other.exists());
        assert_eq!(temp_pid(".x.usda.tmp-12-3"), Some(12));
        assert_eq!(temp_pid("x.usda.tmp-12-3"), None);
        assert_eq!(temp_pid(".x.tmp-12"), None);
    }
}

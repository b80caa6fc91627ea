//! Atomic file output: write a temporary file beside the target, then rename it into place.
//!
//! A reader never sees a half-written file, and a failure leaves any previous file untouched.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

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
        ".{}.tmp-{}-{}-{}",
        name.to_string_lossy(),
        host(),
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

/// This machine's host name as temporary file names carry it: `[A-Za-z0-9.-]` only (other
/// characters become `_`), `host` where the system does not tell.
pub fn host() -> &'static str {
    static HOST: OnceLock<String> = OnceLock::new();
    HOST.get_or_init(|| {
        let name = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .or_else(|| std::env::var("HOSTNAME").ok())
            .or_else(|| std::env::var("COMPUTERNAME").ok())
            .map(|n| n.trim().to_string())
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| "host".to_string());
        name.chars()
            .map(|c| match c {
                'A'..='Z' | 'a'..='z' | '0'..='9' | '.' | '-' => c,
                _ => '_',
            })
            .collect()
    })
}

/// Whether `name` is one of [`write_atomic`]'s temporary files, `.NAME.tmp-HOST-PID-N`; its
/// host and PID.
fn temp_owner(name: &str) -> Option<(&str, u32)> {
    let rest = name.strip_prefix('.')?;
    let (_, tail) = rest.rsplit_once(".tmp-")?;
    let mut parts = tail.rsplitn(3, '-');
    parts.next()?.parse::<u64>().ok()?;
    let pid = parts.next()?.parse().ok()?;
    let host = parts.next().filter(|h| !h.is_empty())?;
    Some((host, pid))
}

/// Whether process `pid` of this host has ended, as `/proc` tells; `false` where there is no
/// `/proc` (nothing can be told, so nothing is taken from a writer that may be live).
pub fn gone_here(pid: u32) -> bool {
    Path::new("/proc/self").exists() && !Path::new("/proc").join(pid.to_string()).exists()
}

/// Removes the temporary files [`write_atomic`] left anywhere under `dir` when its process was
/// killed: those written on this host whose process no longer runs, as `/proc` tells. Files
/// of other hosts are left alone (on shared storage their writers may be running), and where
/// there is no `/proc` nothing is removed, so a live writer never loses its file. Symbolic
/// links are not followed. Returns how many were removed.
pub fn remove_stale(dir: &Path) -> usize {
    if !Path::new("/proc/self").exists() {
        return 0;
    }
    let mut removed = 0;
    for (path, kind) in tree(dir) {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Some((owner, pid)) = temp_owner(&name).filter(|_| kind.is_file()) else {
            continue;
        };
        if owner == host() && gone_here(pid) && std::fs::remove_file(&path).is_ok() {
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
        let me = host();
        // PID 4194304 is above Linux's pid_max, so no process has it.
        let dead = sub.join(format!(".a-dog-walks-s0.glb.tmp-{me}-4194304-7"));
        let live = sub.join(format!(
            ".a-dog-walks-s0.bvh.tmp-{me}-{}-0",
            std::process::id()
        ));
        // Another machine's writer on shared storage: its PID means nothing here.
        let elsewhere = sub.join(".a-dog-walks-s0.usda.tmp-render-node-07-4194304-2");
        let other = sub.join(".hidden.tmp-notes");
        for p in [&dead, &live, &elsewhere, &other] {
            std::fs::write(p, b"x").unwrap();
        }
        let removed = remove_stale(dir.path());
        if Path::new("/proc/self").exists() {
            assert_eq!(removed, 1);
            assert!(!dead.exists());
        }
        assert!(live.exists() && elsewhere.exists() && other.exists());
        assert_eq!(
            temp_owner(".x.usda.tmp-node-3.farm-12-3"),
            Some(("node-3.farm", 12))
        );
        assert_eq!(temp_owner("x.usda.tmp-h-12-3"), None);
        assert_eq!(temp_owner(".x.tmp-12-3"), None);
        assert_eq!(temp_owner(".x.tmp-12"), None);
    }

    #[test]
    fn temporary_files_carry_this_host() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.bvh");
        write_atomic(&path, b"x").unwrap();
        assert!(!host().is_empty());
        assert!(host()
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '_'));
        assert_eq!(std::fs::read(&path).unwrap(), b"x");
    }
}

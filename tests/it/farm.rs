//! Farm use through the real binary: `omg farm slurm|openjd` files and their bad input, and the
//! running lock that stops two machines given the same shard from writing one shard's journal
//! and manifest. (The schedulers themselves run these files in tests/python/test_farm.py.)

use std::path::Path;

use super::util::{have_text_model, omg, scratch, text};

const JOBS: &str = "[defaults]\nseconds = 1\nformats = ['bvh']\n[[job]]\nname = 'a'\n\
                    prompts = ['a dog walks', 'a dog sits down']\nspecies = ['dog', 'fox']\n";

fn write_jobs(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("jobs.toml");
    std::fs::write(&p, JOBS).unwrap();
    p
}

#[test]
fn farm_writes_scheduler_files_that_name_every_shard() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let jobs = write_jobs(dir.path());
    let out = dir.path().join("out");
    let args = |scheduler| {
        vec![
            "farm".to_string(),
            scheduler,
            jobs.display().to_string(),
            "--shards".into(),
            "3".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let run = |scheduler: &str| {
        let a = args(scheduler.to_string());
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        omg(&refs)
    };
    let slurm = run("slurm");
    assert!(slurm.status.success(), "{}", text(&slurm));
    let folder = out.join("farm/slurm");
    let shards = std::fs::read_to_string(folder.join("shards.sbatch")).unwrap();
    assert!(shards.contains("#SBATCH --array=1-3\n"), "{shards}");
    assert!(
        shards.contains(&format!("--out {}", out.display())),
        "{shards}"
    );
    assert!(
        folder.join("logs").is_dir(),
        "sbatch needs the log folder to exist"
    );
    let merge = std::fs::read_to_string(folder.join("merge.sbatch")).unwrap();
    assert!(merge.contains("manifest.shard-3-of-3.json"), "{merge}");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(folder.join("submit.sh"))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o111, 0o111, "submit.sh is not executable");
    }
    let listed = String::from_utf8_lossy(&slurm.stdout);
    assert_eq!(listed.lines().count(), 4, "{listed}");
    let openjd = run("openjd");
    assert!(openjd.status.success(), "{}", text(&openjd));
    let template = std::fs::read_to_string(out.join("farm/openjd/template.yaml")).unwrap();
    assert!(template.contains("range: \"1-3\""), "{template}");
    // Only the farm's files: no output of the batch yet.
    let entries: Vec<_> = std::fs::read_dir(&out).unwrap().flatten().collect();
    assert_eq!(entries.len(), 1, "{entries:?}");
}

#[test]
fn bad_farm_arguments_exit_2_and_write_nothing() {
    let dir = scratch();
    let jobs = write_jobs(dir.path());
    let out = dir.path().join("out");
    for (extra, message) in [
        (
            &["--shards", "0"][..],
            "--shards 0: expected at least 1 shard",
        ),
        (
            &["--shards", "2", "--cpus", "0"][..],
            "--cpus 0: expected at least 1",
        ),
        (&["--shards", "2", "--memory", "64"][..], "--memory 64 MiB"),
    ] {
        let mut args = vec![
            "farm",
            "slurm",
            jobs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        let r = omg(&args);
        assert_eq!(r.status.code(), Some(2), "{}", text(&r));
        assert!(text(&r).contains(message), "{}", text(&r));
        assert!(!out.exists());
    }
    // The shard a farm task passes: out of range, or zero shards.
    for shard in ["5/4", "0/4", "1/0", "two/4"] {
        let r = omg(&[
            "batch",
            jobs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--shard",
            shard,
            "--dry-run",
        ]);
        assert_eq!(r.status.code(), Some(2), "{shard}: {}", text(&r));
        assert!(
            text(&r).contains("expected I/N with 1 ≤ I ≤ N"),
            "{}",
            text(&r)
        );
    }
    let missing = omg(&["farm", "slurm", "nope.toml", "--shards", "2"]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(text(&missing).contains("nope.toml"), "{}", text(&missing));
}

#[cfg(target_os = "linux")]
#[test]
fn a_second_run_of_a_live_shard_is_refused_and_a_dead_ones_lock_is_taken_over() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let jobs = write_jobs(dir.path());
    let out = dir.path().join("out");
    let lock = out.join(".omg/running-2-of-2.json");
    std::fs::create_dir_all(lock.parent().unwrap()).unwrap();
    let host = omg::io::atomic::host();
    // A live process of this host (the test itself) holds shard 2: another machine given the
    // same shard by mistake.
    let holder = |pid: u32| {
        format!("{{\"host\": \"{host}\", \"pid\": {pid}, \"task\": null, \"started\": 0}}")
    };
    std::fs::write(&lock, holder(std::process::id())).unwrap();
    let args = [
        "batch",
        jobs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--shard",
        "2/2",
    ];
    let refused = omg(&args);
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused));
    let said = text(&refused);
    assert!(
        said.contains("running-2-of-2.json is held by a run") && said.contains("same shard"),
        "{said}"
    );
    assert!(!out.join("manifest.shard-2-of-2.json").exists());
    // Shard 1 is not held.
    let other = omg(&[
        "batch",
        jobs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--shard",
        "1/2",
    ]);
    assert!(other.status.success(), "{}", text(&other));
    // The holder died (PID 4194304 is above Linux's pid_max): the lock is taken over.
    std::fs::write(&lock, holder(4_194_304)).unwrap();
    let resumed = omg(&args);
    assert!(resumed.status.success(), "{}", text(&resumed));
    assert!(out.join("manifest.shard-2-of-2.json").is_file());
    assert!(
        !out.join(".omg").exists(),
        "the lock or journal was left behind"
    );
}

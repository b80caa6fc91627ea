//! `omg generate` and `omg batch` through the real binary with the shipped checkpoint: files and
//! manifest, exact frame counts, feet on the floor, determinism across `--jobs`, resume after a
//! kill, shards and their merge, failures that spare other tasks, safe file names, and job-file
//! errors with line and column, text-only rollouts that vary by seed. Needs the text model
//! (skipped with a reason otherwise).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

use omg::batch::manifest::Manifest;
use omg::data::canonical;
use omg::io::bvh;
use omg::motion::fk;

use super::util::{data_dir, generate_bvh, have_text_model, omg, scratch, text, tree};

fn write(dir: &Path, name: &str, body: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

fn batch(jobs: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "batch",
        jobs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    omg(&args)
}

const SMALL: &str = r#"
[defaults]
seconds = 2
fps = 24
formats = ["bvh", "glb"]
seeds = [0, 1]

[[job]]
name = "walks"
prompts = ["a dog walks forward", "a dog sits down"]
species = ["dog", "horse"]

[[job]]
name = "cats"
seconds = 1.5
fps = 30
formats = ["usda"]
in_place = true
prompts = ["a cat runs fast"]
species = ["cat"]
seeds = [3]
"#;

#[test]
fn text_only_rollouts_vary_by_seed_and_repeat_exactly() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let run = |seed: &str, name: &str| {
        let args = [
            "a dog trots forward",
            "--species",
            "dog",
            "--text-only",
            "--seed",
            seed,
            "--formats",
            "bvh",
        ];
        let file = generate_bvh(&args, &dir.path().join(name));
        fk::positions(&file.skeleton, &file.clip)
    };
    let (plain, a, b) = (run("0", "s0"), run("1", "s1"), run("1", "s1-again"));
    assert_eq!(a, b, "seed 1 twice gave two motions");
    let moved = plain
        .iter()
        .zip(&a)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f64::max);
    assert!(
        moved > 1e-3,
        "seed 1 changes the rollout by {moved} m at most"
    );
}

#[test]
fn generate_writes_files_of_the_asked_length_on_the_floor() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    for (seconds, fps, frames) in [("2.5", "24", 60usize), ("12", "25", 300)] {
        let out = dir.path().join(format!("g{fps}"));
        let r = omg(&[
            "generate",
            "a dog trots forward",
            "--species",
            "wolf",
            "--seconds",
            seconds,
            "--fps",
            fps,
            "--seed",
            "5",
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", text(&r));
        let m = Manifest::read(&out.join("manifest.json")).unwrap();
        let t = &m.tasks[0];
        assert_eq!((t.frames, t.species.as_str(), t.seed), (frames, "wolf", 5));
        assert_eq!(t.files.len(), 3);
        for f in &t.files {
            let bytes = std::fs::read(out.join(&f.path)).unwrap();
            assert_eq!(omg::batch::manifest::sha256(&bytes), f.sha256);
        }
        let file = bvh::read(&out.join(&t.files[0].path), Default::default()).unwrap();
        assert_eq!(file.clip.frames(), frames);
        assert!((file.clip.fps() - fps.parse::<f64>().unwrap()).abs() < 1e-6);
        let skel = omg::species::find("wolf").unwrap().skeleton().unwrap();
        let lows = canonical::lowest_contacts(&skel, &file.clip.scaled(1.0));
        let lowest = lows.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(lowest > -1e-4, "a paw is {lowest} m below the floor");
        let positions = fk::positions(&file.skeleton, &file.clip);
        let n = file.skeleton.len();
        let moved = (1..frames)
            .map(|f| positions[f * n + 7].distance(positions[7]))
            .fold(0.0, f64::max);
        assert!(moved > 0.01, "joint 7 never moves more than {moved} m");
        if frames == 300 {
            assert!(t.repeats >= 1, "12 s is longer than the model's window");
        }
    }
}

#[test]
fn batch_is_deterministic_across_jobs_and_resumes_and_shards() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let jobs = write(dir.path(), "jobs.toml", SMALL);
    let one = dir.path().join("one");
    let two = dir.path().join("two");
    let r = batch(&jobs, &one, &["--jobs", "1"]);
    assert!(r.status.success(), "{}", text(&r));
    let r = batch(&jobs, &two, &["--jobs", "2"]);
    assert!(r.status.success(), "{}", text(&r));
    let a = tree(&one);
    assert_eq!(
        a.len(),
        2 * 2 * 2 * 2 + 1 + 1,
        "{:?}",
        a.keys().collect::<Vec<_>>()
    );
    assert!(a.contains_key("walks/horse/a-dog-sits-down-s1.glb"));
    assert!(a.contains_key("cats/cat/a-cat-runs-fast-s3.usda"));
    assert!(a == tree(&two), "--jobs 1 and --jobs 2 differ");
    let m = Manifest::read(&one.join("manifest.json")).unwrap();
    assert_eq!(m.tasks.len(), 9);
    let cat = m.tasks.iter().find(|t| t.species == "cat").unwrap();
    assert_eq!((cat.frames, cat.in_place), (45, true));

    // A second run skips everything and leaves the bytes as they were.
    let r = batch(&jobs, &one, &["--progress", "json"]);
    assert!(r.status.success(), "{}", text(&r));
    let events = String::from_utf8_lossy(&r.stdout).to_string();
    assert!(events.contains("\"skipped\":9"), "{events}");
    assert!(a == tree(&one));
    // A damaged file is redone.
    std::fs::write(one.join("walks/dog/a-dog-walks-forward-s0.bvh"), b"broken").unwrap();
    let r = batch(&jobs, &one, &["--progress", "json"]);
    assert!(
        String::from_utf8_lossy(&r.stdout).contains("\"skipped\":8"),
        "{}",
        text(&r)
    );
    assert!(a == tree(&one));

    // Shards into one folder, merged, equal the full run.
    let sharded = dir.path().join("sharded");
    for i in 1..=3 {
        let r = batch(&jobs, &sharded, &["--shard", &format!("{i}/3")]);
        assert!(r.status.success(), "{}", text(&r));
    }
    let parts: Vec<String> = (1..=3)
        .map(|i| {
            sharded
                .join(format!("manifest.shard-{i}-of-3.json"))
                .display()
                .to_string()
        })
        .collect();
    let merged = sharded.join("manifest.json");
    let mut args = vec!["manifest", "merge"];
    args.extend(parts.iter().map(String::as_str));
    args.extend(["-o", merged.to_str().unwrap()]);
    let r = omg(&args);
    assert!(r.status.success(), "{}", text(&r));
    let mut b = tree(&sharded);
    for i in 1..=3 {
        b.remove(&format!("manifest.shard-{i}-of-3.json"));
    }
    assert!(a == b, "shards ∪ merge differ from one run");
    // A missing shard is an error.
    let r = omg(&[
        "manifest",
        "merge",
        &parts[0],
        "-o",
        merged.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(String::from_utf8_lossy(&r.stderr).contains("a shard is missing"));
}

#[test]
fn a_killed_batch_resumes_to_the_same_result() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let jobs = write(
        dir.path(),
        "jobs.toml",
        r#"
[defaults]
seconds = 3
seeds = [0, 1, 2, 3, 4, 5]
[[job]]
name = "many"
prompts = ["a dog walks forward", "a dog runs fast", "a dog walks backwards"]
species = ["dog", "fox", "cat"]
"#,
    );
    let full = dir.path().join("full");
    let r = batch(&jobs, &full, &["--jobs", "1"]);
    assert!(r.status.success(), "{}", text(&r));
    let killed = dir.path().join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_omg"))
        .args([
            "batch",
            jobs.to_str().unwrap(),
            "--out",
            killed.to_str().unwrap(),
        ])
        .args(["--jobs", "1", "--progress", "json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut done = 0;
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        if line.unwrap().contains("\"task_done\"") {
            done += 1;
            if done == 5 {
                child.kill().unwrap();
                break;
            }
        }
    }
    child.wait().unwrap();
    assert!(
        !killed.join("manifest.json").exists(),
        "killed before the end"
    );
    let r = batch(&jobs, &killed, &["--jobs", "2", "--progress", "json"]);
    assert!(r.status.success(), "{}", text(&r));
    let skipped: usize = String::from_utf8_lossy(&r.stdout)
        .lines()
        .find(|l| l.contains("\"started\""))
        .and_then(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .and_then(|v| v["skipped"].as_u64())
        .unwrap() as usize;
    assert!(skipped >= 5, "resumed run skipped only {skipped}");
    assert!(tree(&full) == tree(&killed), "resumed result differs");
}

#[test]
fn a_failing_task_spares_the_others_and_exits_1() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let jobs = write(
        dir.path(),
        "jobs.toml",
        r#"
[defaults]
seconds = 1
formats = ["glb"]
[[job]]
name = "good"
prompts = ["a dog walks"]
species = ["dog"]
[[job]]
name = "bad"
prompts = ["a dog walks"]
species = ["dog", "fox"]
"#,
    );
    let out = dir.path().join("out");
    // A folder where a task's file goes: that task cannot write its output.
    for s in ["dog", "fox"] {
        std::fs::create_dir_all(out.join(format!("bad/{s}/a-dog-walks-s0.glb"))).unwrap();
    }
    for progress in ["auto", "none"] {
        let r = batch(&jobs, &out, &["--progress", progress, "--force"]);
        assert_eq!(r.status.code(), Some(1), "{}", text(&r));
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            err.contains("task bad/fox/a-dog-walks-s0 failed"),
            "{progress}: {err}"
        );
        let m = Manifest::read(&out.join("manifest.json")).unwrap();
        let status: Vec<_> = m.tasks.iter().map(|t| format!("{:?}", t.status)).collect();
        assert_eq!(status, ["Done", "Failed", "Failed"]);
        assert!(out.join("good/dog/a-dog-walks-s0.glb").is_file());
    }
}

#[test]
fn a_run_removes_the_temp_files_a_killed_run_left() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let jobs = write(
        dir.path(),
        "jobs.toml",
        "[defaults]\nseconds = 1\nformats = ['bvh']\n[[job]]\nname = 'a'\nprompts = ['a dog walks']\nspecies = ['dog']\n",
    );
    let out = dir.path().join("out");
    std::fs::create_dir_all(out.join("a/dog")).unwrap();
    // As `write_atomic` names them; PID 4194304 is above Linux's pid_max, so it is not running.
    let host = omg::io::atomic::host();
    let stale = out.join(format!("a/dog/.a-dog-walks-s0.bvh.tmp-{host}-4194304-0"));
    std::fs::write(&stale, b"half a file").unwrap();
    // Another farm node's temporary file on the same shared folder: its writer may be running.
    let remote = out.join("a/dog/.a-dog-walks-s1.bvh.tmp-other-node-4194304-0");
    std::fs::write(&remote, b"being written").unwrap();
    let r = batch(&jobs, &out, &[]);
    assert!(r.status.success(), "{}", text(&r));
    if std::path::Path::new("/proc/self").exists() {
        assert!(!stale.exists());
    }
    assert!(remote.exists(), "another host's temporary file was removed");
    assert!(out.join("a/dog/a-dog-walks-s0.bvh").is_file());
}

#[cfg(unix)]
#[test]
fn symbolic_links_inside_the_output_folder_are_refused_unless_allowed() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let jobs = write(
        dir.path(),
        "jobs.toml",
        "[defaults]\nseconds = 1\nformats = ['bvh']\n[[job]]\nname = 'a'\nprompts = ['a dog walks']\nspecies = ['dog']\n",
    );
    let out = dir.path().join("out");
    let outside = dir.path().join("outside");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    std::os::unix::fs::symlink(&outside, out.join("a")).unwrap();
    let r = batch(&jobs, &out, &[]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("is a symbolic link") && err.contains("--allow-symlinks"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_dir(&outside).unwrap().count(),
        0,
        "wrote through the link"
    );
    assert!(!out.join("manifest.json").exists());
    let r = batch(&jobs, &out, &["--allow-symlinks"]);
    assert!(r.status.success(), "{}", text(&r));
    assert!(outside.join("dog/a-dog-walks-s0.bvh").is_file());
}

#[test]
fn a_job_file_past_the_task_limit_is_refused_before_it_expands() {
    let dir = scratch();
    let jobs = write(
        dir.path(),
        "many.toml",
        "[[job]]\nname = 'a'\nprompts = ['a dog walks', 'a dog runs']\nspecies = ['dog', 'fox']\n\
         seeds = [0, 1, 2]\n",
    );
    let run = |limit: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_omg"))
            .env("OMG_MAX_TASKS", limit)
            .args(["batch", jobs.to_str().unwrap(), "--dry-run"])
            .output()
            .unwrap()
    };
    let r = run("10");
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("many.toml:2:8: job 'a' brings the file to 12 tasks, over the limit of 10"),
        "{err}"
    );
    assert!(run("12").status.success());
}

#[test]
fn bad_human_motion_files_stop_the_run_before_anything_is_written() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    write(dir.path(), "broken.bvh", "HIERARCHY\nROOT Hips\n{\n");
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    npy.extend_from_slice(b"garbage");
    std::fs::write(dir.path().join("garbage.npy"), npy).unwrap();
    let nan: Vec<f32> = (0..10 * 22 * 3)
        .map(|i| {
            if i == 100 {
                f32::NAN
            } else {
                (i % 7) as f32 * 0.1
            }
        })
        .collect();
    omg::io::npy::write_f32(&dir.path().join("nan.npy"), &[10, 22, 3], &nan).unwrap();
    for (file, want) in [
        ("broken.bvh", "broken.bvh"),
        ("garbage.npy", "garbage.npy"),
        ("nan.npy", "nan.npy: frame 1 joint"),
    ] {
        let jobs = write(
            dir.path(),
            "jobs.toml",
            &format!(
                "[defaults]\nseconds = 1\n[[job]]\nname = 'good'\nprompts = ['a dog walks']\n\
                 species = ['dog']\n[[job]]\nname = 'bad'\nhuman_motion = '{file}'\n\
                 prompts = ['a dog walks']\nspecies = ['dog']\n"
            ),
        );
        let out = dir.path().join(format!("out-{file}"));
        let r = batch(&jobs, &out, &["--progress", "none"]);
        assert_eq!(r.status.code(), Some(2), "{file}: {}", text(&r));
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains(want), "{file}: want {want:?}: {err}");
        assert!(!out.exists(), "{file}: wrote output");
    }
}

#[test]
fn prompts_never_make_paths_outside_the_output_folder() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let long = "a dog walks ".repeat(40);
    let jobs = write(
        dir.path(),
        "jobs.toml",
        &format!(
            r#"
[defaults]
seconds = 1
formats = ["bvh"]
[[job]]
name = "names"
prompts = ["../../escape a dog walks", "/etc/passwd dog", "C:\\dog runs", "{long}", "犬が歩く", "un chien marche à côté"]
species = ["dog"]
"#
        ),
    );
    let out = dir.path().join("out");
    let r = batch(&jobs, &out, &[]);
    assert!(r.status.success(), "{}", text(&r));
    let files = tree(&out);
    assert_eq!(files.len(), 7, "{:?}", files.keys().collect::<Vec<_>>());
    for name in files.keys().filter(|k| k.ends_with(".bvh")) {
        let stem = name.strip_prefix("names/dog/").expect("inside names/dog");
        assert!(stem.len() <= 70, "{stem}");
        assert!(
            stem.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '.'),
            "{stem}"
        );
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "only jobs.toml and out/"
    );
}

#[test]
fn prompts_whose_slugs_would_meet_get_files_of_their_own() {
    if !have_text_model() {
        return;
    }
    // "a dog walks é" loses its accent, so its slug is "a-dog-walks-994cba94" (the first 8 hex
    // digits of its SHA-256): the second prompt spells that slug out.
    let dir = scratch();
    let jobs = write(
        dir.path(),
        "jobs.toml",
        r#"
[defaults]
seconds = 1
formats = ["bvh"]
[[job]]
name = "clash"
prompts = ["a dog walks é", "a dog walks 994cba94"]
species = ["dog"]
"#,
    );
    let out = dir.path().join("out");
    let r = batch(&jobs, &out, &[]);
    assert!(r.status.success(), "{}", text(&r));
    let m = Manifest::read(&out.join("manifest.json")).unwrap();
    let mut paths: Vec<&str> = m
        .tasks
        .iter()
        .flat_map(|t| t.files.iter().map(|f| f.path.as_str()))
        .collect();
    paths.sort();
    paths.dedup();
    assert_eq!(paths.len(), 2, "{paths:?}");
    assert_eq!(tree(&out).keys().filter(|k| k.ends_with(".bvh")).count(), 2);
    let before = tree(&out);
    let r = batch(&jobs, &out, &["--progress", "json"]);
    let events = String::from_utf8_lossy(&r.stdout).to_string();
    assert!(events.contains("\"skipped\":2"), "{events}");
    assert!(before == tree(&out));

    // Job names that differ only in case would share a folder on macOS and Windows.
    let jobs = write(
        dir.path(),
        "case.toml",
        "[[job]]\nname = \"Walk\"\nprompts = [\"a dog walks\"]\nspecies = [\"dog\"]\n\
         [[job]]\nname = \"walk\"\nprompts = [\"a dog runs\"]\nspecies = [\"dog\"]\n",
    );
    let r = batch(&jobs, &dir.path().join("case"), &[]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        e.contains("case.toml:6:8") && e.contains("'walk' is used twice (as 'Walk'"),
        "{e}"
    );
    assert!(!dir.path().join("case").exists());
}

#[test]
fn shard_auto_reads_the_schedulers_array_index() {
    // A dry run lists a shard's tasks without the text model.
    let dir = scratch();
    let jobs = write(dir.path(), "jobs.toml", SMALL);
    let out = dir.path().join("out");
    let run = |shard: &str, env: &[(&str, &str)]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_omg"));
        c.args([
            "batch",
            jobs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--dry-run", "--shard", shard])
        .current_dir(super::util::root());
        for k in [
            "SLURM_ARRAY_TASK_ID",
            "SLURM_ARRAY_TASK_MIN",
            "SLURM_ARRAY_TASK_MAX",
            "SLURM_ARRAY_TASK_COUNT",
            "SLURM_ARRAY_TASK_STEP",
            "SGE_TASK_ID",
            "JOB_COMPLETION_INDEX",
            "OMG_SHARD_COUNT",
            "OMG_SHARD",
        ] {
            c.env_remove(k);
        }
        c.envs(env.iter().copied()).output().unwrap()
    };
    let explicit = run("2/4", &[]);
    assert!(explicit.status.success(), "{}", text(&explicit));
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "2"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_MAX", "4"),
    ];
    let k8s = [("JOB_COMPLETION_INDEX", "1"), ("OMG_SHARD_COUNT", "4")];
    for (env, name) in [(&slurm[..], "Slurm"), (&k8s[..], "Kubernetes")] {
        let auto = run("auto", env);
        assert!(auto.status.success(), "{}", text(&auto));
        assert_eq!(auto.stdout, explicit.stdout, "{name}");
        let said = String::from_utf8_lossy(&auto.stderr);
        assert!(
            said.contains(&format!("omg: shard 2/4 from {name}")),
            "{said}"
        );
    }
    // Nothing to read, or a --shard that disagrees with the scheduler: exit 2, nothing written.
    let none = run("auto", &[]);
    assert_eq!(none.status.code(), Some(2), "{}", text(&none));
    assert!(String::from_utf8_lossy(&none.stderr).contains("no scheduler's array index"));
    let clash = run("3/4", &slurm);
    assert_eq!(clash.status.code(), Some(2), "{}", text(&clash));
    assert!(String::from_utf8_lossy(&clash.stderr).contains("--shard 3/4 disagrees"));
    assert!(!out.exists());
}

#[test]
fn bad_job_files_name_line_and_column_and_write_nothing() {
    let dir = scratch();
    let cases: [(&str, &str, &str); 9] = [
        (
            "[defaults]\nfsp = 30\n[[job]]\nname='a'\nprompts=['x']\nspecies=['dog']\n",
            ":2:1:",
            "unknown field `fsp`",
        ),
        (
            "[[job]]\nname = 'a'\nprompts = ['a dog walks']\nspecies = ['dgo']\n",
            ":4:12:",
            "did you mean 'dog'",
        ),
        (
            "[[job]]\nname = 'a'\nprompts = ['  ']\nspecies = ['dog']\n",
            ":3:12:",
            "prompt is empty",
        ),
        (
            "[[job]]\nname = 'a'\nprompts = [\"x\\u0000y\"]\nspecies = ['dog']\n",
            ":3:12:",
            "control character",
        ),
        (
            "[defaults]\nseconds = -1\n[[job]]\nname = 'a'\nprompts = ['x']\nspecies = ['dog']\n",
            ":2:11:",
            "seconds = -1",
        ),
        (
            "[defaults]\nfps = 'fast'\n[[job]]\nname = 'a'\nprompts = ['x']\nspecies = ['dog']\n",
            ":2:7:",
            "expected f64",
        ),
        (
            "[[job]]\nname = '../up'\nprompts = ['x']\nspecies = ['dog']\n",
            ":2:8:",
            "not a plain folder name",
        ),
        (
            "[[job]]\nname = 'a'\nprompts = ['x']\nspecies = ['dog']\nseeds = [-1]\n",
            ":5:10:",
            "-1",
        ),
        (
            "[[job]]\nname = 'a'\nprompts = []\nspecies = ['dog']\n",
            ":3:11:",
            "has no prompts",
        ),
    ];
    for (i, (body, at, what)) in cases.iter().enumerate() {
        let jobs = write(dir.path(), &format!("bad{i}.toml"), body);
        let out = dir.path().join(format!("out{i}"));
        let r = batch(&jobs, &out, &[]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "case {i}: {}", text(&r));
        assert!(
            err.contains(&format!("bad{i}.toml{at}")),
            "case {i}: want {at}: {err}"
        );
        assert!(err.contains(what), "case {i}: want {what:?}: {err}");
        assert!(!out.exists(), "case {i} wrote output");
    }
}

#[test]
fn bad_generate_flags_name_the_flag_and_write_nothing() {
    let dir = scratch();
    let cases: [(&[&str], &str); 5] = [
        (
            &["--seconds", "0.05"],
            "--seconds 0.05 (expected 0.1 to 600)",
        ),
        (&["--fps", "500"], "--fps 500 (expected 1 to 240)"),
        (
            &["--formats", "bvh,fbx"],
            "--formats [\"fbx\"]: unknown format",
        ),
        (
            &["--checkpoint", "nowhere"],
            "--checkpoint \"nowhere\": no model.safetensors",
        ),
        (
            &["--human-motion", "nowhere.bvh"],
            "--human-motion \"nowhere.bvh\": no such file",
        ),
    ];
    for (i, (flags, want)) in cases.iter().enumerate() {
        let out = dir.path().join(format!("out{i}"));
        let args = [&["generate", "a dog walks", "--species", "dog"], *flags].concat();
        let r = omg(&[&args[..], &["-o", out.to_str().unwrap()]].concat());
        assert_eq!(r.status.code(), Some(2), "case {i}: {}", text(&r));
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains(want), "case {i}: want {want:?}: {err}");
        assert!(!out.exists(), "case {i} wrote output");
    }
    // The same limits hold in a job file and are printed by `omg settings`.
    let jobs = dir.path().join("short.toml");
    std::fs::write(
        &jobs,
        "[[job]]\nname = 'a'\nprompts = ['x']\nspecies = ['dog']\nseconds = 0.05\n",
    )
    .unwrap();
    let r = batch(&jobs, &dir.path().join("short"), &[]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(String::from_utf8_lossy(&r.stderr).contains("short.toml:5:11: seconds = 0.05"));
    let r = omg(&["settings", "--json"]);
    let s: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(s["seconds_range"], serde_json::json!([0.1, 600.0]), "{s}");
    assert_eq!(
        s["formats"],
        serde_json::json!(["bvh", "glb", "usda"]),
        "{s}"
    );
}

#[test]
fn every_allowed_duration_generates_its_frames() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    // A three-frame human capture (0.15 s at 20 fps): too short to blend into its repeats.
    let pose: [[f32; 3]; 22] = [
        [0.0, 0.9, 0.0],
        [0.1, 0.8, 0.0],
        [-0.1, 0.8, 0.0],
        [0.0, 1.0, 0.0],
        [0.1, 0.45, 0.0],
        [-0.1, 0.45, 0.0],
        [0.0, 1.1, 0.0],
        [0.1, 0.08, 0.0],
        [-0.1, 0.08, 0.0],
        [0.0, 1.2, 0.0],
        [0.1, 0.02, 0.1],
        [-0.1, 0.02, 0.1],
        [0.0, 1.4, 0.0],
        [0.08, 1.35, 0.0],
        [-0.08, 1.35, 0.0],
        [0.0, 1.55, 0.0],
        [0.18, 1.38, 0.0],
        [-0.18, 1.38, 0.0],
        [0.45, 1.38, 0.0],
        [-0.45, 1.38, 0.0],
        [0.7, 1.38, 0.0],
        [-0.7, 1.38, 0.0],
    ];
    let values: Vec<f32> = (0..3)
        .flat_map(|t| {
            pose.iter()
                .flat_map(move |p| [p[0], p[1], p[2] + 0.05 * t as f32])
        })
        .collect();
    let npy = dir.path().join("three.npy");
    omg::io::npy::write_f32(&npy, &[3, 22, 3], &values).unwrap();
    let sources: [&[&str]; 3] = [
        &[],
        &["--text-only"],
        &["--human-motion", npy.to_str().unwrap()],
    ];
    for (i, source) in sources.iter().enumerate() {
        for (seconds, fps, frames) in [
            ("0.1", "1", 1),
            ("0.1", "30", 3),
            ("1", "1", 1),
            ("2.5", "24", 60),
        ] {
            let out = dir.path().join(format!("out{i}-{seconds}-{fps}"));
            let args = [
                &[
                    "generate",
                    "a dog waves its paw",
                    "--species",
                    "dog",
                    "--formats",
                    "bvh",
                ][..],
                &[
                    "--seconds",
                    seconds,
                    "--fps",
                    fps,
                    "-o",
                    out.to_str().unwrap(),
                ],
                source,
            ]
            .concat();
            let r = omg(&args);
            assert!(r.status.success(), "{args:?}: {}", text(&r));
            let m = Manifest::read(&out.join("manifest.json")).unwrap();
            assert_eq!(m.tasks[0].frames, frames, "{args:?}");
            let bvh = omg::io::bvh::read(&out.join(&m.tasks[0].files[0].path), Default::default())
                .unwrap();
            assert_eq!(bvh.clip.frames(), frames, "{args:?}");
        }
    }
}

#[test]
fn human_motion_files_drive_the_animal() {
    let Some(data) = data_dir() else { return };
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let cmu = data.join("human-cmu/01_01.bvh");
    let bandai = std::fs::read_dir(data.join("human-bandai"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.is_dir())
        .and_then(|d| {
            std::fs::read_dir(d)
                .unwrap()
                .flatten()
                .map(|e| e.path())
                .find(|p| p.extension().is_some_and(|x| x == "bvh"))
        })
        .expect("a Bandai BVH");
    // An SMPL-22 position array made from the CMU clip's joints.
    let file = bvh::read(&cmu, Default::default()).unwrap();
    let names = [
        "Hips",
        "LeftUpLeg",
        "RightUpLeg",
        "LowerBack",
        "LeftLeg",
        "RightLeg",
        "Spine",
        "LeftFoot",
        "RightFoot",
        "Spine1",
        "LeftToeBase",
        "RightToeBase",
        "Neck",
        "LeftShoulder",
        "RightShoulder",
        "Head",
        "LeftArm",
        "RightArm",
        "LeftForeArm",
        "RightForeArm",
        "LeftHand",
        "RightHand",
    ];
    let ids: Vec<usize> = names
        .iter()
        .map(|n| file.skeleton.find(n).unwrap().0)
        .collect();
    let p = fk::positions(&file.skeleton, &file.clip);
    let n = file.skeleton.len();
    let frames = 120.min(file.clip.frames());
    let p = &p;
    let values: Vec<f32> = (0..frames)
        .flat_map(|f| ids.iter().flat_map(move |&j| p[f * n + j].to_array()))
        .map(|v| (v * 0.056) as f32)
        .collect();
    let npy = dir.path().join("walk.npy");
    omg::io::npy::write_f32(&npy, &[frames, 22, 3], &values).unwrap();
    for (i, motion) in [cmu.as_path(), bandai.as_path(), npy.as_path()]
        .into_iter()
        .enumerate()
    {
        let out = dir.path().join(format!("out{i}"));
        let r = omg(&[
            "generate",
            "a fox walks",
            "--species",
            "fox",
            "--seconds",
            "2",
            "--formats",
            "bvh",
            "--human-motion",
            motion.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}: {}", motion.display(), text(&r));
        let m = Manifest::read(&out.join("manifest.json")).unwrap();
        let src = serde_json::to_value(&m.tasks[0].human_motion).unwrap();
        assert_eq!(src["kind"], "file", "{src}");
    }
    // A rig with other names needs a joint map, and the error says so.
    let odd = dir.path().join("odd.bvh");
    let body = std::fs::read_to_string(&cmu)
        .unwrap()
        .replace("LeftUpLeg", "ThighL");
    std::fs::write(&odd, body).unwrap();
    let out = dir.path().join("odd");
    let args = [
        "generate",
        "a fox walks",
        "--species",
        "fox",
        "--seconds",
        "1",
        "--human-motion",
    ];
    let r = omg(&[
        &args[..],
        &[odd.to_str().unwrap(), "-o", out.to_str().unwrap()],
    ]
    .concat());
    // Bad input: refused before anything runs or is written.
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("--joint-map"),
        "{}",
        text(&r)
    );
    assert!(!out.exists());
}

#[test]
fn previews_are_listed_with_their_hashes_and_a_rerun_keeps_them() {
    if !have_text_model() {
        eprintln!("skipping: the text model is not installed (scripts/setup.sh)");
        return;
    }
    let dir = scratch();
    let job = dir.path().join("job.toml");
    std::fs::write(
        &job,
        "[defaults]\nseconds = 1\nfps = 10\nformats = [\"bvh\"]\n\n[[job]]\nname = \"p\"\nprompts = [\"a dog walks\"]\nspecies = [\"dog\", \"cat\"]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let args = [
        "batch",
        job.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--previews",
        "--progress",
        "none",
    ];
    let run = omg(&args);
    assert!(run.status.success(), "{}", text(&run));
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    for task in manifest["tasks"].as_array().unwrap() {
        let files = task["files"].as_array().unwrap();
        let formats: Vec<&str> = files
            .iter()
            .map(|f| f["format"].as_str().unwrap())
            .collect();
        assert_eq!(formats, ["bvh", "png", "gif"], "{task}");
        for f in files {
            let bytes = std::fs::read(out.join(f["path"].as_str().unwrap())).unwrap();
            assert_eq!(f["sha256"], omg::batch::manifest::sha256(&bytes).as_str());
        }
    }
    let page = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(page.matches("class=\"card\"").count(), 2);
    // A rerun finds every task done, previews included, and rewrites nothing.
    let before = tree(&out);
    let again = omg(&args);
    assert!(again.status.success(), "{}", text(&again));
    assert_eq!(tree(&out), before);
}

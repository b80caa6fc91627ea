//! `omg train` on the real dataset with the smoke preset: it writes a complete checkpoint, the
//! same seed gives the same weights, `--resume` continues bit for bit, and bad configs fail before
//! training. Needs the real data and the text model (skipped with a reason otherwise).

use std::path::{Path, PathBuf};

use super::util::{build_dataset, data_dir, have_text_model, omg, scratch, text};

fn train(config: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "train",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    omg(&args)
}

/// A scratch folder holding a two-clip dataset of the real data at the returned path, or `None`
/// without the data or the text model (the helpers print why).
fn smoke_dataset() -> Option<(tempfile::TempDir, PathBuf)> {
    let data = data_dir()?;
    if !have_text_model() {
        return None;
    }
    let dir = scratch();
    let ds = dir.path().join("ds");
    build_dataset(&data, &ds, 2);
    Some((dir, ds))
}

#[test]
fn smoke_training_is_deterministic_and_resumes_bit_for_bit() {
    let Some((dir, ds)) = smoke_dataset() else {
        return;
    };
    let config = dir.path().join("smoke.toml");
    std::fs::write(
        &config,
        format!(
            "preset = \"smoke\"\ndataset = {:?}\nsteps = 12\nlog_every = 4\ncheckpoint_every = 6\n",
            ds
        ),
    )
    .unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let run_a = train(&config, &a, &["--evaluate-only"]);
    assert_eq!(
        run_a.status.code(),
        Some(2),
        "evaluating a missing checkpoint must fail: {}",
        text(&run_a)
    );
    let run_a = train(&config, &a, &[]);
    assert!(run_a.status.success(), "{}", text(&run_a));
    for f in [
        "model.safetensors",
        "weights.safetensors",
        "optimizer.safetensors",
        "stats.safetensors",
        "state.json",
        "config.json",
        "log.jsonl",
        "loss.svg",
        "eval.json",
        "human-library.json",
        "human-library.safetensors",
        "skeletons/animal.toml",
    ] {
        assert!(a.join(f).is_file(), "checkpoint lacks {f}");
    }
    let out = String::from_utf8_lossy(&run_a.stdout);
    assert!(
        out.contains("animal autoencoder, test split: mean joint position error"),
        "{out}"
    );
    let log = std::fs::read_to_string(a.join("log.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 3);
    assert!(log.contains("\"ee\"") && log.contains("\"clip_swap\""));
    // Half the steps, then resume to the end: the same bytes as one straight run.
    let half = train(&config, &b, &["--steps", "6"]);
    assert!(half.status.success(), "{}", text(&half));
    let rest = train(&config, &b, &["--resume", b.to_str().unwrap()]);
    assert!(rest.status.success(), "{}", text(&rest));
    for f in [
        "model.safetensors",
        "weights.safetensors",
        "optimizer.safetensors",
    ] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs after --resume"
        );
    }
}

#[test]
fn mirroring_trains_on_every_window_and_its_mirror_image() {
    let Some((dir, ds)) = smoke_dataset() else {
        return;
    };
    let windows = |mirror: bool| {
        let config = dir.path().join(format!("m{mirror}.toml"));
        let body = format!("preset = \"smoke\"\ndataset = {ds:?}\nsteps = 2\nmirror = {mirror}\n");
        std::fs::write(&config, body).unwrap();
        let run = train(&config, &dir.path().join(format!("m{mirror}")), &[]);
        assert!(run.status.success(), "{}", text(&run));
        let out = String::from_utf8_lossy(&run.stdout).to_string();
        let line = (out.lines())
            .find(|l| l.starts_with("trained on "))
            .unwrap_or_else(|| panic!("no window count in\n{out}"))
            .to_string();
        let n: Vec<usize> = line.split(' ').filter_map(|w| w.parse().ok()).collect();
        assert_eq!(n.len(), 2, "{line}");
        (n[0], n[1], line)
    };
    let (h, a, _) = windows(false);
    let (hm, am, line) = windows(true);
    assert!(h > 0 && a > 0);
    assert_eq!((hm, am), (2 * h, 2 * a), "{line}");
    assert!(line.ends_with("(each with its mirror image)"), "{line}");
}

#[test]
fn balanced_sampling_reports_each_action_with_its_windows() {
    let Some((dir, ds)) = smoke_dataset() else {
        return;
    };
    let config = dir.path().join("balanced.toml");
    let body = format!("preset = \"smoke\"\ndataset = {ds:?}\nsteps = 2\nbalance = 0.5\n");
    std::fs::write(&config, body).unwrap();
    let run = train(&config, &dir.path().join("balanced"), &[]);
    assert!(run.status.success(), "{}", text(&run));
    let out = String::from_utf8_lossy(&run.stdout).to_string();
    let total: usize = (out.lines())
        .find(|l| l.starts_with("trained on "))
        .and_then(|l| l.split(' ').filter_map(|w| w.parse().ok()).nth(1))
        .unwrap_or_else(|| panic!("no window count in\n{out}"));
    let line = (out.lines())
        .find(|l| l.starts_with("animal windows drawn with weight n^-0.5"))
        .unwrap_or_else(|| panic!("no action counts in\n{out}"));
    let counts: Vec<usize> = line
        .split(": ")
        .nth(1)
        .unwrap()
        .split(", ")
        .map(|e| e.rsplit(' ').next().unwrap().parse().unwrap())
        .collect();
    // A window names one action or more, so the counts add up to at least the windows.
    assert!(
        counts.iter().sum::<usize>() >= total,
        "{line} ({total} windows)"
    );
    assert!(counts.windows(2).all(|p| p[0] >= p[1]), "{line}");
}

#[test]
fn init_fine_tunes_from_a_checkpoint_under_another_config() {
    let Some((dir, ds)) = smoke_dataset() else {
        return;
    };
    let write = |name: &str, extra: &str| {
        let path = dir.path().join(name);
        let head = format!("preset = \"smoke\"\ndataset = {ds:?}\nsteps = 4\n");
        std::fs::write(&path, head + extra).unwrap();
        path
    };
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    let run = train(&write("a.toml", ""), &a, &[]);
    assert!(run.status.success(), "{}", text(&run));
    // Another crop, seed and a learning rate too small to move the weights: the fine-tune's
    // exported weights are the start's, where a fresh run of the same config (another seed, so
    // another initialisation) is elsewhere.
    let tiny = write("tiny.toml", "crop_frames = 40\nseed = 8\nlr = 1e-12\n");
    let run = train(&tiny, &b, &["--init", a.to_str().unwrap()]);
    assert!(run.status.success(), "{}", text(&run));
    let run = train(&tiny, &c, &[]);
    assert!(run.status.success(), "{}", text(&run));
    let load = |d: &Path| {
        candle_core::safetensors::load(d.join("model.safetensors"), &candle_core::Device::Cpu)
            .unwrap()
    };
    let (wa, wb, wc) = (load(&a), load(&b), load(&c));
    let gap = |x: &candle_core::Tensor, y: &candle_core::Tensor| -> f32 {
        (x - y)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar()
            .unwrap()
    };
    let (mut near, mut far) = (0f32, 0f32);
    for (name, w) in &wa {
        near = near.max(gap(w, &wb[name]));
        far = far.max(gap(w, &wc[name]));
    }
    assert!(near < 1e-5 && far > 1e-2, "init {near}, fresh {far}");
    // A network of another shape is refused, naming the weight.
    let wide = write("wide.toml", "[model]\nlatent_dim = 24\n");
    let run = train(
        &wide,
        &dir.path().join("d"),
        &["--init", a.to_str().unwrap()],
    );
    assert_eq!(run.status.code(), Some(2), "{}", text(&run));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("model.safetensors") && err.contains("has shape"),
        "{err}"
    );
}

#[test]
fn bad_training_configs_fail_before_training() {
    let dir = scratch();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "preset = \"default\"\n[model]\njoint_width = 3\n").unwrap();
    let out = train(&cfg, &dir.path().join("o"), &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("[model] has no key 'joint_width'"),
        "{}",
        text(&out)
    );
    std::fs::write(&cfg, "preset = \"default\"\nstepz = 3\n").unwrap();
    let out = train(&cfg, &dir.path().join("o"), &[]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("bad.toml:2"),
        "{}",
        text(&out)
    );
    std::fs::write(&cfg, "preset = \"huge\"\n").unwrap();
    let out = train(&cfg, &dir.path().join("o"), &[]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("unknown preset 'huge'"),
        "{}",
        text(&out)
    );
    std::fs::write(&cfg, "preset = \"smoke\"\ndataset = \"/no/such/dataset\"\n").unwrap();
    let out = train(&cfg, &dir.path().join("o"), &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("/no/such/dataset: no dataset here"),
        "{}",
        text(&out)
    );
}

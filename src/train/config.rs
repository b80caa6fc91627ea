//! Training configuration files (`pipelines/train-*.toml`): a preset plus overrides.
//!
//! ```toml
//! preset = "default"        # default | paper | smoke
//! dataset = "data/omg"      # built by `omg data build`
//! steps = 2000
//! [model]                   # any field of ModelConfig, e.g. lambda_ee = 0.0 for ablation C
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::autoencoder::POOL;
use crate::model::ModelConfig;

/// Everything a training run needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// The preset the defaults came from.
    pub preset: String,
    /// The dataset folder (relative paths are relative to the config file's folder's parent, i.e.
    /// the repository root for files in `pipelines/`).
    pub dataset: PathBuf,
    /// Optimizer steps.
    pub steps: usize,
    /// Windows per domain per step.
    pub batch: usize,
    /// Longest training crop in frames (a random span of each window; 196 keeps whole windows).
    pub crop_frames: usize,
    /// Adam learning rate.
    pub lr: f64,
    /// Decoupled weight decay.
    pub weight_decay: f64,
    /// Decay of the exponential moving average of the weights (the exported weights).
    pub ema_decay: f64,
    /// Seed of initialisation and batch sampling.
    pub seed: u64,
    /// Steps between log lines.
    pub log_every: usize,
    /// Steps between checkpoints.
    pub checkpoint_every: usize,
    /// Train on every window's left–right mirror image too, its captions' left and right
    /// swapped ([`crate::motion::mirror`], [`crate::text::prompt::mirrored`]).
    #[serde(default)]
    pub mirror: bool,
    /// Balance of the sampling over actions, 0 to 1: a window is drawn with weight `n^-balance`,
    /// `n` the number of training windows of its domain whose captions name its rarest action
    /// ([`crate::text::cues`]). 0 draws every window alike.
    #[serde(default)]
    pub balance: f64,
    /// The network.
    pub model: ModelConfig,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    preset: String,
    dataset: Option<PathBuf>,
    steps: Option<usize>,
    batch: Option<usize>,
    crop_frames: Option<usize>,
    lr: Option<f64>,
    weight_decay: Option<f64>,
    ema_decay: Option<f64>,
    seed: Option<u64>,
    log_every: Option<usize>,
    checkpoint_every: Option<usize>,
    mirror: Option<bool>,
    balance: Option<f64>,
    model: Option<toml::Table>,
}

impl TrainConfig {
    /// The named preset: `default` (the shipped checkpoint, 2-core CPU), `paper` (the paper's
    /// widths, batch 256, 30k steps) or `smoke` (20 tiny steps).
    pub fn preset(name: &str) -> Result<TrainConfig> {
        let base = TrainConfig {
            preset: name.to_string(),
            dataset: PathBuf::from("data/omg"),
            steps: 2000,
            batch: 8,
            crop_frames: 96,
            lr: 4e-4,
            weight_decay: 0.0,
            ema_decay: 0.99,
            seed: 7,
            log_every: 10,
            checkpoint_every: 250,
            mirror: false,
            balance: 0.0,
            model: ModelConfig::default_cpu(),
        };
        Ok(match name {
            "default" => base,
            "paper" => TrainConfig {
                steps: 30_000,
                batch: 256,
                crop_frames: 196,
                lr: 1e-4,
                checkpoint_every: 1000,
                model: ModelConfig::paper(),
                ..base
            },
            "smoke" => TrainConfig {
                steps: 20,
                batch: 4,
                crop_frames: 48,
                log_every: 5,
                checkpoint_every: 10,
                model: ModelConfig::smoke(),
                ..base
            },
            other => {
                return Err(Error::Argument(format!(
                    "unknown preset '{other}' (expected default, paper or smoke)"
                )))
            }
        })
    }

    /// Reads a config file: its preset, then its overrides. Unknown keys are errors.
    pub fn load(path: &Path) -> Result<TrainConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let line_of = |e: &toml::de::Error| {
            e.span().map_or(1, |s| {
                text[..s.start.min(text.len())].matches('\n').count() + 1
            })
        };
        let file: File = toml::from_str(&text)
            .map_err(|e| Error::parse(path, line_of(&e), e.message().to_lowercase()))?;
        let mut cfg =
            TrainConfig::preset(&file.preset).map_err(|e| Error::invalid(path, e.to_string()))?;
        if let Some(d) = file.dataset {
            let base = path
                .parent()
                .and_then(Path::parent)
                .unwrap_or(Path::new("."));
            cfg.dataset = if d.is_absolute() { d } else { base.join(d) };
        }
        macro_rules! take {
            ($($f:ident),*) => { $( if let Some(v) = file.$f { cfg.$f = v; } )* };
        }
        take!(
            steps,
            batch,
            crop_frames,
            lr,
            weight_decay,
            ema_decay,
            seed,
            log_every,
            checkpoint_every,
            mirror,
            balance
        );
        if let Some(overrides) = file.model {
            let mut table = toml::Table::try_from(&cfg.model).expect("model config serialises");
            for (k, v) in overrides {
                if !table.contains_key(&k) {
                    let known: Vec<&String> = table.keys().collect();
                    return Err(Error::invalid(
                        path,
                        format!(
                            "[model] has no key '{k}' (known: {})",
                            known
                                .iter()
                                .map(|s| s.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
                table.insert(k, v);
            }
            cfg.model = table.try_into().map_err(|e: toml::de::Error| {
                Error::invalid(path, format!("[model]: {}", e.message()))
            })?;
        }
        cfg.check().map_err(|(key, message)| {
            Error::parse(path, line_of_key(&text, key), format!("{key} {message}"))
        })?;
        Ok(cfg)
    }

    /// Checks every setting; on failure the key and what is wrong with it.
    pub fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        let m = &self.model;
        let positive = [
            ("steps", self.steps),
            ("batch", self.batch),
            ("log_every", self.log_every),
            ("checkpoint_every", self.checkpoint_every),
            ("joint_dim", m.joint_dim),
            ("temporal_dim", m.temporal_dim),
            ("latent_dim", m.latent_dim),
            ("layers", m.layers),
            ("joint_heads", m.joint_heads),
            ("temporal_heads", m.temporal_heads),
            ("decoder_dim", m.decoder_dim),
            ("decoder_heads", m.decoder_heads),
            ("decoder_layers", m.decoder_layers),
        ];
        for (key, v) in positive {
            if v == 0 {
                return Err((key, "= 0 (expected at least 1)".into()));
            }
        }
        for (key, dim, heads) in [
            ("joint_dim", m.joint_dim, m.joint_heads),
            ("temporal_dim", m.temporal_dim, m.temporal_heads),
            ("decoder_dim", m.decoder_dim, m.decoder_heads),
        ] {
            if dim % heads != 0 {
                return Err((
                    key,
                    format!("= {dim} is not a multiple of its {heads} heads"),
                ));
            }
        }
        if !(40..=196).contains(&self.crop_frames) {
            return Err((
                "crop_frames",
                format!("= {} (expected 40 to 196)", self.crop_frames),
            ));
        }
        if m.max_frames % POOL != 0 || m.max_frames < self.crop_frames {
            return Err((
                "max_frames",
                format!(
                    "= {} (expected a multiple of {POOL}, at least crop_frames {})",
                    m.max_frames, self.crop_frames
                ),
            ));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(("lr", format!("= {} (expected a positive number)", self.lr)));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            let wd = self.weight_decay;
            return Err(("weight_decay", format!("= {wd} (expected 0 or more)")));
        }
        if !(0.0..=1.0).contains(&self.balance) {
            let b = self.balance;
            return Err(("balance", format!("= {b} (expected 0 to 1)")));
        }
        if !(0.0..1.0).contains(&self.ema_decay) {
            let e = self.ema_decay;
            return Err(("ema_decay", format!("= {e} (expected 0 to below 1)")));
        }
        for (key, v) in [
            ("lambda_clip", m.lambda_clip),
            ("lambda_trec", m.lambda_trec),
            ("lambda_cons", m.lambda_cons),
            ("lambda_clip_swap", m.lambda_clip_swap),
            ("lambda_ee", m.lambda_ee),
            ("lambda_ee_pos", m.lambda_ee_pos),
            ("lambda_ground", m.lambda_ground),
            ("lambda_posture", m.lambda_posture),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, format!("= {v} (expected 0 or more)")));
            }
        }
        let need = self.memory_estimate();
        if let Some(have) = available_memory() {
            if need > have {
                return Err((
                    "batch",
                    format!(
                        "= {} × crop_frames {} needs about {:.1} GB of memory and this machine \
                         has {:.1} GB available (lower batch or crop_frames)",
                        self.batch,
                        self.crop_frames,
                        need / 1e9,
                        have / 1e9
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Peak memory of a training run, bytes: 0.25 GB plus 0.42 MB per window frame at the
    /// default widths (measured on this project's machine: 538 MB at batch 8, 1.50 GB at batch
    /// 32, 96 frames), scaled by the joint width × layers against the default's.
    pub fn memory_estimate(&self) -> f64 {
        let m = &self.model;
        let width = (m.joint_dim * m.layers) as f64 / 16.0;
        let temporal = (m.temporal_dim as f64 / 96.0).max(1.0);
        let frames = self.batch as f64 * self.crop_frames as f64;
        0.25e9 + frames * 0.42e6 * width.max(1.0) * temporal.sqrt()
    }
}

/// Memory the system can give a new process, bytes (`MemAvailable` in `/proc/meminfo`;
/// `None` where that is not readable).
fn available_memory() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// The 1-based line of the first `key = …` in `text` (1 when the key is not in the file: the
/// value came from the preset).
fn line_of_key(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| {
            l.trim_start()
                .strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map_or(1, |i| i + 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::HeadKind;

    fn load(text: &str) -> Result<TrainConfig> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, text).unwrap();
        TrainConfig::load(&path)
    }

    #[test]
    fn the_latent_head_is_checked_not_guessed() {
        let mlp = load("preset = \"default\"\n[model]\nlatent_head = \"mlp\"\n").unwrap();
        assert_eq!(mlp.model.latent_head, HeadKind::Mlp);
        let err = load("preset = \"default\"\n[model]\nlatent_head = \"mpl\"\n").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("c.toml") && msg.contains("mpl") && msg.contains("mlp"),
            "{msg}"
        );
    }

    #[test]
    fn the_end_effector_position_weight_defaults_to_off() {
        let cfg = load("preset = \"default\"\n").unwrap();
        assert_eq!(cfg.model.lambda_ee_pos, 0.0);
        let on = load("preset = \"default\"\n[model]\nlambda_ee_pos = 30.0\n").unwrap();
        assert_eq!(on.model.lambda_ee_pos, 30.0);
    }

    #[test]
    fn every_setting_is_checked_with_its_line() {
        let cases = [
            ("log_every = 0\n", 2, "log_every = 0 (expected at least 1)"),
            ("checkpoint_every = 0\n", 2, "checkpoint_every = 0"),
            ("[model]\njoint_heads = 0\n", 3, "joint_heads = 0"),
            (
                "[model]\ntemporal_dim = 98\n",
                3,
                "temporal_dim = 98 is not a multiple of its 4 heads",
            ),
            ("batch = 1000000000\n", 2, "needs about"),
            ("lr = -1\n", 2, "lr = -1"),
            ("ema_decay = 1.5\n", 2, "ema_decay = 1.5"),
            ("balance = 2\n", 2, "balance = 2 (expected 0 to 1)"),
            ("[model]\nlambda_ee = -3\n", 3, "lambda_ee = -3"),
        ];
        for (extra, line, want) in cases {
            let err = load(&format!("preset = \"default\"\n{extra}"))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains(&format!("c.toml:{line}:")) && err.contains(want),
                "{extra}: {err}"
            );
        }
        assert!(TrainConfig::preset("default").unwrap().check().is_ok());
    }
}

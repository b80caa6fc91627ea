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
            checkpoint_every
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
        if cfg.batch == 0 || cfg.steps == 0 || cfg.lr.is_nan() || cfg.lr <= 0.0 {
            return Err(Error::invalid(path, "steps, batch and lr must be positive"));
        }
        if !(40..=196).contains(&cfg.crop_frames) {
            return Err(Error::invalid(
                path,
                format!("crop_frames {} (expected 40 to 196)", cfg.crop_frames),
            ));
        }
        Ok(cfg)
    }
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
}

//! The independent evaluator: a text–motion retrieval model (TMR-style symmetric InfoNCE) that
//! shares no weights with the generator. Motions go through [`super::features`] (one feature set
//! for humans and animals), a linear embedding, a small transformer with padding masks and a
//! masked mean; texts are the frozen 384-d sentence embeddings through one linear projection.
//! Both land on the unit sphere of [`EMBED`] dimensions.
//!
//! Files (`models/evaluator/`): `evaluator.safetensors` and `evaluator.json` (settings and the
//! retrieval quality measured when it was trained).

use std::path::Path;

use candle_core::{DType, Device, Module, Tensor, D};
use candle_nn::{linear, Linear, VarBuilder, VarMap};
use serde::{Deserialize, Serialize};

use crate::error::ce;
use crate::error::{Error, Result};
use crate::model::fused;
use crate::model::layers::{AttentionMask, Transformer};
use crate::model::weights::{init_vars, set_weights, sorted_vars};
use crate::rng::Rng;
use crate::train::adam::{Adam, AdamConfig};

use super::features::DIM;

/// Width of the shared embedding space.
pub const EMBED: usize = 64;

/// Longest motion in feature frames (196 canonical frames at stride 4).
pub const MAX_FRAMES: usize = 49;

/// Evaluator settings and the quality it reached.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvaluatorConfig {
    /// Transformer width.
    pub width: usize,
    /// Transformer layers.
    pub layers: usize,
    /// Attention heads.
    pub heads: usize,
    /// InfoNCE temperature.
    pub temperature: f64,
    /// Optimizer steps.
    pub steps: usize,
    /// Pairs per batch.
    pub batch: usize,
    /// Learning rate.
    pub lr: f64,
    /// Seed of initialisation and sampling.
    pub seed: u64,
    /// Retrieval quality on the test split, filled in after training.
    #[serde(default)]
    pub quality: serde_json::Value,
}

impl Default for EvaluatorConfig {
    fn default() -> Self {
        EvaluatorConfig {
            width: 64,
            layers: 2,
            heads: 4,
            temperature: 0.1,
            steps: 1500,
            batch: 64,
            lr: 5e-4,
            seed: 11,
            quality: serde_json::Value::Null,
        }
    }
}

/// The evaluator network.
pub struct Evaluator {
    /// Its settings.
    pub cfg: EvaluatorConfig,
    varmap: VarMap,
    input: Linear,
    tf: Transformer,
    motion_out: Linear,
    text_out: Linear,
    /// The device of its variables (the `VarBuilder`'s).
    device: Device,
}

/// One training or evaluation sample: motion features and a text embedding.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Feature frames.
    pub motion: Vec<[f32; DIM]>,
    /// Text embeddings of its captions (384 each).
    pub texts: Vec<Vec<f32>>,
}

fn unit(x: &Tensor) -> candle_core::Result<Tensor> {
    x.broadcast_div(&(x.sqr()?.sum_keepdim(D::Minus1)? + 1e-12)?.sqrt()?)
}

impl Evaluator {
    /// A freshly initialised evaluator.
    pub fn new(cfg: EvaluatorConfig) -> Result<Evaluator> {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &crate::model::device());
        let w = cfg.width;
        let e = Evaluator {
            device: vb.device().clone(),
            input: linear(DIM, w, vb.pp("input")).map_err(ce)?,
            tf: Transformer::new(w, cfg.heads, cfg.layers, vb.pp("tf")).map_err(ce)?,
            motion_out: linear(w, EMBED, vb.pp("motion_out")).map_err(ce)?,
            text_out: linear(crate::model::network::TEXT_DIM, EMBED, vb.pp("text_out"))
                .map_err(ce)?,
            varmap,
            cfg,
        };
        init_vars(&e.varmap, e.cfg.seed)?;
        Ok(e)
    }

    /// Unit motion embeddings `(n, EMBED)` of motions (each cut to [`MAX_FRAMES`]).
    pub fn embed_motions(&self, motions: &[&[[f32; DIM]]]) -> Result<Tensor> {
        fused::inference(|| self.motion_tensor(motions)).map_err(ce)
    }

    fn motion_tensor(&self, motions: &[&[[f32; DIM]]]) -> candle_core::Result<Tensor> {
        let dev = &self.device;
        let t = motions
            .iter()
            .map(|m| m.len().min(MAX_FRAMES))
            .max()
            .unwrap_or(1)
            .max(1);
        let b = motions.len();
        let mut x = vec![0f32; b * t * DIM];
        let mut mask = vec![0f32; b * t];
        for (i, m) in motions.iter().enumerate() {
            for (f, row) in m.iter().take(t).enumerate() {
                x[(i * t + f) * DIM..(i * t + f + 1) * DIM].copy_from_slice(row);
                mask[i * t + f] = 1.0;
            }
        }
        let x = Tensor::from_vec(x, (b, t, DIM), dev)?;
        let mask = Tensor::from_vec(mask, (b, t), dev)?;
        let h = self.input.forward(&x)?;
        let h = self.tf.forward(&h, &AttentionMask::padding(&mask))?;
        let m = mask.unsqueeze(2)?;
        let pooled = h
            .broadcast_mul(&m)?
            .sum(1)?
            .broadcast_div(&m.sum(1)?.clamp(1.0, f64::MAX)?)?;
        unit(&self.motion_out.forward(&pooled)?)
    }

    /// Unit text embeddings `(n, EMBED)` of sentence embeddings (384 each).
    pub fn embed_texts(&self, texts: &[&[f32]]) -> Result<Tensor> {
        self.text_tensor(texts).map_err(ce)
    }

    fn text_tensor(&self, texts: &[&[f32]]) -> candle_core::Result<Tensor> {
        let flat: Vec<f32> = texts.iter().flat_map(|t| t.iter().copied()).collect();
        let x = Tensor::from_vec(
            flat,
            (texts.len(), crate::model::network::TEXT_DIM),
            &self.device,
        )?;
        unit(&self.text_out.forward(&x)?)
    }

    /// Trains on `samples` (their captions chosen at random each step), calling `report` with
    /// (step, loss) every 50 steps.
    pub fn train(&mut self, samples: &[Sample], mut report: impl FnMut(usize, f32)) -> Result<()> {
        if samples.len() < 2 {
            return Err(Error::Argument(
                "the evaluator needs at least 2 samples".into(),
            ));
        }
        let mut adam = Adam::new(
            sorted_vars(&self.varmap),
            AdamConfig {
                lr: self.cfg.lr,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
                weight_decay: 0.0,
            },
        )
        .map_err(ce)?;
        let mut rng = Rng(self.cfg.seed ^ 0xe7a1);
        let n = self.cfg.batch.min(samples.len());
        for step in 1..=self.cfg.steps {
            // Distinct samples per batch, so the only positive of a motion is its own text.
            let mut pick: Vec<usize> = (0..samples.len()).collect();
            for i in 0..n {
                let j = i + rng.below(pick.len() - i);
                pick.swap(i, j);
            }
            let chosen: Vec<&Sample> = pick[..n].iter().map(|&i| &samples[i]).collect();
            let motions: Vec<&[[f32; DIM]]> = chosen.iter().map(|s| s.motion.as_slice()).collect();
            let texts: Vec<&[f32]> = chosen
                .iter()
                .map(|s| s.texts[rng.below(s.texts.len())].as_slice())
                .collect();
            let loss = (|| -> candle_core::Result<Tensor> {
                let m = self.motion_tensor(&motions)?;
                let t = self.text_tensor(&texts)?;
                let logits = (m.matmul(&t.t()?)? / self.cfg.temperature)?;
                let labels = Tensor::arange(0u32, n as u32, &self.device)?;
                let a = candle_nn::loss::cross_entropy(&logits, &labels)?;
                let b = candle_nn::loss::cross_entropy(&logits.t()?.contiguous()?, &labels)?;
                (a + b)? / 2.0
            })()
            .map_err(ce)?;
            let grads = loss.backward().map_err(ce)?;
            adam.step(&grads).map_err(ce)?;
            if step % 50 == 0 || step == self.cfg.steps {
                report(step, loss.to_scalar::<f32>().map_err(ce)?);
            }
        }
        Ok(())
    }

    /// Writes `evaluator.safetensors` and `evaluator.json` into `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let path = dir.join("evaluator.safetensors");
        let data = self.varmap.data().lock().expect("varmap lock");
        let mut pairs: Vec<(&String, &Tensor)> =
            data.iter().map(|(k, v)| (k, v.as_tensor())).collect();
        pairs.sort_by(|a, b| a.0.cmp(b.0));
        let bytes = safetensors::serialize(pairs, None)
            .map_err(|e| Error::invalid(&path, format!("cannot serialise the evaluator: {e}")))?;
        drop(data);
        crate::io::atomic::write_atomic(&path, &bytes)?;
        let mut json = serde_json::to_vec_pretty(&self.cfg).expect("config");
        json.push(b'\n');
        crate::io::atomic::write_atomic(&dir.join("evaluator.json"), &json)
    }

    /// Reads an evaluator written by [`Evaluator::save`].
    pub fn load(dir: &Path) -> Result<Evaluator> {
        let json = dir.join("evaluator.json");
        let text = std::fs::read_to_string(&json).map_err(|e| Error::io(&json, e))?;
        let cfg: EvaluatorConfig = serde_json::from_str(&text)
            .map_err(|e| Error::invalid(&json, format!("bad evaluator settings: {e}")))?;
        let e = Evaluator::new(cfg)?;
        let path = dir.join("evaluator.safetensors");
        let weights = candle_core::safetensors::load(&path, &e.device)
            .map_err(|err| Error::invalid(&path, err.to_string()))?;
        set_weights(&e.varmap, &weights, &path)?;
        Ok(e)
    }
}

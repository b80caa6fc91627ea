//! The sentence encoder: all-MiniLM-L6-v2 (BERT, 6 layers, 384-d) in candle, with the
//! sentence-transformers recipe: pad to the longest sentence of the batch, truncate at 256 tokens,
//! mean-pool the real tokens, L2-normalise.
//!
//! Where the model comes from: an explicit directory (`--text-model`), then `OMG_TEXT_MODEL`, then
//! the directory `scripts/setup.sh` installs it to ([`default_dir`]). Nothing is downloaded at run
//! time.

use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use candle_transformers::models::bert::{BertModel, Config};
use sha2::{Digest, Sha256};
use tokenizers::{PaddingParams, PaddingStrategy, Tokenizer, TruncationParams};

use crate::error::{Error, Result};

/// Width of an embedding.
pub const DIM: usize = 384;

/// Longest input in tokens, as sentence-transformers' `max_seq_length`.
pub const MAX_TOKENS: usize = 256;

/// The command that installs the model where omg looks for it.
pub const INSTALL_HINT: &str = "scripts/setup.sh (from the omg repository) installs it";

/// Where `scripts/setup.sh` installs the model: `$OMG_HOME/text-model`, else
/// `$XDG_DATA_HOME/omg/text-model`, else `~/.local/share/omg/text-model`.
pub fn default_dir() -> Option<PathBuf> {
    let home = std::env::var_os("OMG_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("XDG_DATA_HOME").map(|d| PathBuf::from(d).join("omg")))
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share/omg")))?;
    Some(home.join("text-model"))
}

/// The model directory to use: `explicit`, then `OMG_TEXT_MODEL`, then [`default_dir`]. It must
/// hold `config.json`, `tokenizer.json` and `model.safetensors`.
pub fn locate(explicit: Option<&Path>) -> Result<PathBuf> {
    let (dir, how) = match (explicit, std::env::var_os("OMG_TEXT_MODEL")) {
        (Some(d), _) => (d.to_path_buf(), "--text-model"),
        (None, Some(d)) => (PathBuf::from(d), "OMG_TEXT_MODEL"),
        (None, None) => (
            default_dir().ok_or_else(|| {
                Error::Argument(format!(
                    "no text model: set OMG_TEXT_MODEL or HOME; {INSTALL_HINT}"
                ))
            })?,
            "the default location",
        ),
    };
    for f in ["config.json", "tokenizer.json", "model.safetensors"] {
        if !dir.join(f).is_file() {
            return Err(Error::invalid(
                dir.join(f),
                format!("text model file missing (model directory from {how}); {INSTALL_HINT}"),
            ));
        }
    }
    Ok(dir)
}

/// A loaded sentence encoder.
pub struct TextEncoder {
    model: BertModel,
    tokenizer: Tokenizer,
    device: Device,
    hash: String,
}

fn candle_err(path: &Path) -> impl Fn(candle_core::Error) -> Error + '_ {
    move |e| Error::invalid(path, format!("text model: {e}"))
}

impl TextEncoder {
    /// Loads the model in `dir` on the CPU.
    pub fn load(dir: &Path) -> Result<TextEncoder> {
        let config_path = dir.join("config.json");
        let text = std::fs::read_to_string(&config_path).map_err(|e| Error::io(&config_path, e))?;
        let config: Config = serde_json::from_str(&text)
            .map_err(|e| Error::parse(&config_path, e.line(), e.to_string()))?;
        let weights_path = dir.join("model.safetensors");
        let weights = std::fs::read(&weights_path).map_err(|e| Error::io(&weights_path, e))?;
        let mut hasher = Sha256::new();
        hasher.update(&weights);
        hasher.update(text.as_bytes());
        let tok_path = dir.join("tokenizer.json");
        let tok_bytes = std::fs::read(&tok_path).map_err(|e| Error::io(&tok_path, e))?;
        hasher.update(&tok_bytes);
        let hash = format!("{:x}", hasher.finalize());
        let device = Device::Cpu;
        let vb = VarBuilder::from_buffered_safetensors(weights, DType::F32, &device)
            .map_err(candle_err(&weights_path))?;
        let model = BertModel::load(vb, &config).map_err(candle_err(&weights_path))?;
        let mut tokenizer = Tokenizer::from_bytes(&tok_bytes)
            .map_err(|e| Error::invalid(&tok_path, format!("tokenizer: {e}")))?;
        tokenizer.with_padding(Some(PaddingParams {
            strategy: PaddingStrategy::BatchLongest,
            ..Default::default()
        }));
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: MAX_TOKENS,
                ..Default::default()
            }))
            .map_err(|e| Error::invalid(&tok_path, format!("tokenizer: {e}")))?;
        Ok(TextEncoder {
            model,
            tokenizer,
            device,
            hash,
        })
    }

    /// SHA-256 (hex) of the weights, config and tokenizer: the cache key of this model.
    pub fn model_hash(&self) -> &str {
        &self.hash
    }

    /// Embeddings of `texts`, one batch: `texts.len()` unit vectors of [`DIM`] floats.
    pub fn embed(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>> {
        if texts.is_empty() {
            return Ok(Vec::new());
        }
        let fail = |e: String| Error::Argument(format!("text encoder: {e}"));
        let enc = self
            .tokenizer
            .encode_batch(texts.to_vec(), true)
            .map_err(|e| fail(e.to_string()))?;
        let (b, t) = (enc.len(), enc[0].get_ids().len());
        let ids: Vec<u32> = enc.iter().flat_map(|e| e.get_ids().to_vec()).collect();
        let mask: Vec<u32> = enc
            .iter()
            .flat_map(|e| e.get_attention_mask().to_vec())
            .collect();
        let run = || -> candle_core::Result<Vec<Vec<f32>>> {
            let ids = Tensor::from_vec(ids, (b, t), &self.device)?;
            let mask = Tensor::from_vec(mask, (b, t), &self.device)?;
            let types = ids.zeros_like()?;
            let hidden = self.model.forward(&ids, &types, Some(&mask))?;
            let m = mask.to_dtype(DType::F32)?.unsqueeze(2)?;
            let summed = hidden.broadcast_mul(&m)?.sum(1)?;
            let mean = summed.broadcast_div(&m.sum(1)?)?;
            let norm = mean.sqr()?.sum_keepdim(1)?.sqrt()?;
            mean.broadcast_div(&norm)?.to_vec2::<f32>()
        };
        run().map_err(|e| fail(e.to_string()))
    }

    /// Embeddings of `texts` in batches of `batch`.
    pub fn embed_batched(&self, texts: &[&str], batch: usize) -> Result<Vec<Vec<f32>>> {
        let mut out = Vec::with_capacity(texts.len());
        for chunk in texts.chunks(batch.max(1)) {
            out.extend(self.embed(chunk)?);
        }
        Ok(out)
    }
}

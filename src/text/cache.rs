//! A content-addressed embedding cache: one file per (model, text), so batch runs and training
//! embed each distinct text once, and concurrent processes share it safely (atomic writes).
//!
//! Layout: `DIR/<model hash>/<sha256(text) hex>.f32`, each 384 little-endian f32.

use std::collections::HashMap;
use std::path::PathBuf;

use sha2::{Digest, Sha256};

use crate::error::Result;
use crate::io::atomic::write_atomic;

use super::encoder::{TextEncoder, DIM};

/// The cache directory: `$OMG_CACHE`, else `$XDG_CACHE_HOME/omg`, else `~/.cache/omg`, plus
/// `embeddings`.
pub fn default_dir() -> Option<PathBuf> {
    let base = std::env::var_os("OMG_CACHE")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("XDG_CACHE_HOME").map(|d| PathBuf::from(d).join("omg")))
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/omg")))?;
    Some(base.join("embeddings"))
}

/// Embeds texts through an on-disk cache (or only in memory when `dir` is `None`).
pub struct CachedEncoder<'a> {
    encoder: &'a TextEncoder,
    dir: Option<PathBuf>,
    memory: HashMap<String, Vec<f32>>,
    /// Texts embedded by the model (not found in the cache) so far.
    pub computed: usize,
}

fn key(text: &str) -> String {
    format!("{:x}", Sha256::digest(text.as_bytes()))
}

impl<'a> CachedEncoder<'a> {
    /// A cache for `encoder` under `dir` (files go to `dir/<model hash>/`).
    pub fn new(encoder: &'a TextEncoder, dir: Option<PathBuf>) -> CachedEncoder<'a> {
        let dir = dir.map(|d| d.join(encoder.model_hash()));
        CachedEncoder {
            encoder,
            dir,
            memory: HashMap::new(),
            computed: 0,
        }
    }

    fn load(&self, text: &str) -> Option<Vec<f32>> {
        let bytes = std::fs::read(self.dir.as_ref()?.join(format!("{}.f32", key(text)))).ok()?;
        (bytes.len() == DIM * 4).then(|| {
            bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        })
    }

    /// Embeddings of `texts`, computing only those not cached (in batches of 64).
    pub fn embed(&mut self, texts: &[&str]) -> Result<Vec<Vec<f32>>> {
        let mut missing: Vec<&str> = Vec::new();
        for t in texts {
            if !self.memory.contains_key(*t) {
                match self.load(t) {
                    Some(v) => {
                        self.memory.insert(t.to_string(), v);
                    }
                    None if !missing.contains(t) => missing.push(t),
                    None => {}
                }
            }
        }
        let fresh = self.encoder.embed_batched(&missing, 64)?;
        self.computed += missing.len();
        for (t, v) in missing.iter().zip(fresh) {
            if let Some(dir) = &self.dir {
                let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
                write_atomic(&dir.join(format!("{}.f32", key(t))), &bytes)?;
            }
            self.memory.insert(t.to_string(), v);
        }
        Ok(texts.iter().map(|t| self.memory[*t].clone()).collect())
    }
}

//! A trained checkpoint ready for generation: the network with its EMA weights, the two domains'
//! skeletons and feature statistics, and the human motion library.
//!
//! The shipped `models/default` is compiled into the binary, so `omg generate` works with no
//! files beside it; `--checkpoint DIR` reads the same files from a folder that `omg train`
//! wrote. The checkpoint's identity in manifests is the SHA-256 of the files it is made of.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::Tensor;
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::model::network::Network;
use crate::model::weights::{build_network, set_weights};
use crate::model::ModelConfig;
use crate::motion::skeleton_file::{self, SkeletonFile};

use super::postures::Postures;
use super::retrieval::Library;

/// The files a checkpoint is read from, in the order they are hashed.
pub const FILES: [&str; 9] = [
    "config.json",
    "model.safetensors",
    "stats.safetensors",
    "skeletons/human.toml",
    "skeletons/animal.toml",
    "human-library.json",
    "human-library.safetensors",
    "animal-library.json",
    "animal-library.safetensors",
];

/// The last files of [`FILES`] that a checkpoint folder may lack (checkpoints written before the
/// animal library existed): generation then draws on the human library alone.
const OPTIONAL: usize = 2;

/// The shipped checkpoint, compiled in.
const EMBEDDED: [&[u8]; 9] = [
    include_bytes!("../../models/default/config.json"),
    include_bytes!("../../models/default/model.safetensors"),
    include_bytes!("../../models/default/stats.safetensors"),
    include_bytes!("../../models/default/skeletons/human.toml"),
    include_bytes!("../../models/default/skeletons/animal.toml"),
    include_bytes!("../../models/default/human-library.json"),
    include_bytes!("../../models/default/human-library.safetensors"),
    include_bytes!("../../models/default/animal-library.json"),
    include_bytes!("../../models/default/animal-library.safetensors"),
];

/// Feature statistics of one domain: mean and standard deviation per slot, `(J+1) × 6`.
#[derive(Clone, Debug)]
pub struct Stats {
    /// Mean per slot and feature.
    pub mean: Vec<[f32; 6]>,
    /// Standard deviation per slot and feature.
    pub std: Vec<[f32; 6]>,
}

/// The part of a checkpoint's `config.json` (a training config) that inference reads.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
pub struct Trained {
    /// Widths, depths and loss weights of the network.
    pub model: ModelConfig,
    /// The training seed.
    pub seed: u64,
}

/// A checkpoint loaded for inference.
pub struct Checkpoint {
    /// `default` for the compiled-in checkpoint, else the folder it was read from.
    pub name: String,
    /// SHA-256 (hex) over the checkpoint's files.
    pub sha256: String,
    /// What the checkpoint's training config says about the network.
    pub config: Trained,
    /// The network with the EMA weights.
    pub net: Network,
    /// The human skeleton the human autoencoder was trained on.
    pub human: SkeletonFile,
    /// The animal skeleton the animal autoencoder was trained on (species share its topology).
    pub animal: SkeletonFile,
    /// Human feature statistics.
    pub human_stats: Stats,
    /// Animal feature statistics.
    pub animal_stats: Stats,
    /// The human motion library (E_h latents).
    pub library: Library,
    /// The animal motion library (E_a latents of the animal training windows; empty for a
    /// checkpoint folder written before it existed).
    pub animal_library: Library,
    /// The animal library's postures, see [`Checkpoint::postures`].
    postures: std::sync::OnceLock<Postures>,
}

impl Checkpoint {
    /// The compiled-in default checkpoint, or the one in `dir`.
    pub fn load(dir: Option<&Path>) -> Result<Checkpoint> {
        match dir {
            None => {
                let files: Vec<(PathBuf, Vec<u8>)> = FILES
                    .iter()
                    .zip(EMBEDDED)
                    .map(|(name, bytes)| (PathBuf::from("<default>").join(name), bytes.to_vec()))
                    .collect();
                Checkpoint::from_files("default".into(), files)
            }
            Some(dir) => {
                if !dir.join("model.safetensors").is_file() {
                    return Err(Error::invalid(
                        dir,
                        "not a checkpoint folder (expected model.safetensors, stats.safetensors, \
                         skeletons/ and human-library.* (and animal-library.*) as `omg train` writes them)",
                    ));
                }
                let mut files = Vec::new();
                for (i, name) in FILES.iter().enumerate() {
                    let path = dir.join(name);
                    if i >= FILES.len() - OPTIONAL && !path.exists() {
                        break;
                    }
                    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
                    files.push((path, bytes));
                }
                if files.len() == FILES.len() - 1 {
                    let path = dir.join(FILES[FILES.len() - 1]);
                    return Err(Error::invalid(
                        &path,
                        "is missing (the animal library is a pair)",
                    ));
                }
                Checkpoint::from_files(dir.display().to_string(), files)
            }
        }
    }

    fn from_files(name: String, files: Vec<(PathBuf, Vec<u8>)>) -> Result<Checkpoint> {
        let mut hash = Sha256::new();
        for (file, (_, bytes)) in FILES.iter().zip(&files) {
            hash.update(file.as_bytes());
            hash.update((bytes.len() as u64).to_le_bytes());
            hash.update(bytes);
        }
        let sha256 = format!("{:x}", hash.finalize());
        let mut files = files.into_iter();
        let mut next = || files.next().expect("the required files");
        let [config, model, stats, human, animal, lib_json, lib_tensors] = [(); 7].map(|_| next());
        let animal_lib = match (files.next(), files.next()) {
            (Some(json), Some(tensors)) => Some((json, tensors)),
            _ => None,
        };
        let text = |(path, bytes): &(PathBuf, Vec<u8>)| -> Result<String> {
            String::from_utf8(bytes.clone()).map_err(|_| Error::invalid(path, "is not UTF-8 text"))
        };
        let config: Trained = serde_json::from_str(&text(&config)?)
            .map_err(|e| Error::invalid(&config.0, format!("bad config: {e}")))?;
        let human = skeleton_file::parse(&text(&human)?, &human.0)?;
        let animal = skeleton_file::parse(&text(&animal)?, &animal.0)?;
        let (varmap, net) = build_network(
            &config.model,
            config.seed,
            &human.skeleton,
            &animal.skeleton,
        )?;
        let weights = tensors(&model)?;
        set_weights(&varmap, &weights, &model.0)?;
        let stats_map = tensors(&stats)?;
        let domain_stats = |domain: &str, joints: usize| -> Result<Stats> {
            let get = |what: &str| -> Result<Vec<[f32; 6]>> {
                let key = format!("{domain}.{what}");
                let t = stats_map
                    .get(&key)
                    .ok_or_else(|| Error::invalid(&stats.0, format!("no tensor '{key}'")))?;
                let rows: Vec<Vec<f32>> = t
                    .to_vec2()
                    .map_err(|e| Error::invalid(&stats.0, format!("'{key}': {e}")))?;
                if rows.len() != joints + 1 || rows.iter().any(|r| r.len() != 6) {
                    return Err(Error::invalid(
                        &stats.0,
                        format!("'{key}' is not ({} × 6)", joints + 1),
                    ));
                }
                Ok(rows
                    .iter()
                    .map(|r| [r[0], r[1], r[2], r[3], r[4], r[5]])
                    .collect())
            };
            Ok(Stats {
                mean: get("mean")?,
                std: get("std")?,
            })
        };
        let human_stats = domain_stats("human", human.skeleton.len())?;
        let animal_stats = domain_stats("animal", animal.skeleton.len())?;
        let library = Library::parse(
            &lib_json.1,
            &lib_json.0,
            &lib_tensors.1,
            &lib_tensors.0,
            config.model.latent_dim,
        )?;
        let animal_library = match &animal_lib {
            Some((json, tensors)) => Library::parse(
                &json.1,
                &json.0,
                &tensors.1,
                &tensors.0,
                config.model.latent_dim,
            )?,
            None => Library::empty(config.model.latent_dim),
        };
        Ok(Checkpoint {
            name,
            sha256,
            config,
            net,
            human,
            animal,
            human_stats,
            animal_stats,
            library,
            animal_library,
            postures: std::sync::OnceLock::new(),
        })
    }

    /// The posture database of the animal library's captured motion, built on first use; an
    /// empty one when the library keeps no captured motion (or it does not fit the skeleton).
    pub fn postures(&self) -> &Postures {
        self.postures.get_or_init(|| {
            Postures::of(&self.animal_library, &self.animal.skeleton).unwrap_or_default()
        })
    }
}

/// The tensors of a safetensors file's bytes.
fn tensors((path, bytes): &(PathBuf, Vec<u8>)) -> Result<HashMap<String, Tensor>> {
    candle_core::safetensors::load_buffer(bytes, &crate::model::device())
        .map_err(|e| Error::invalid(path, format!("not a safetensors file: {e}")))
}

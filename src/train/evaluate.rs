//! Reconstruction error of each autoencoder on a split: mean joint position error in centimetres
//! after FK, comparing each window with its encode → decode on the same skeleton.

use std::path::Path;

use candle_core::{Device, Tensor};

use crate::data::canonical;
use crate::data::store::Dataset;
use crate::error::{ce, Error, Result};
use crate::model::network::Network;
use crate::motion::fk;

use crate::model::features::{normalised, offsets_of, unpack};
use crate::model::weights::{build_network, set_weights};

use super::config::TrainConfig;

/// The network of `cfg` with the weights of `dir/model.safetensors` (the EMA weights).
pub fn load_network(cfg: &TrainConfig, dataset: &Dataset, dir: &Path) -> Result<Network> {
    let (varmap, net) = build_network(
        &cfg.model,
        cfg.seed,
        &dataset.domains["human"].skeleton.skeleton,
        &dataset.domains["animal"].skeleton.skeleton,
    )?;
    let path = dir.join("model.safetensors");
    let weights = candle_core::safetensors::load(&path, &Device::Cpu)
        .map_err(|e| Error::invalid(&path, e.to_string()))?;
    set_weights(&varmap, &weights, &path)?;
    Ok(net)
}

/// Mean joint position error (cm) of `domain`'s autoencoder over the windows of `split`.
pub fn reconstruction_cm(
    net: &Network,
    dataset: &Dataset,
    domain: &str,
    split: &str,
) -> Result<(f64, f64)> {
    let index = &dataset.index.domains[domain];
    let d = &dataset.domains[domain];
    let skeleton = &d.skeleton.skeleton;
    let ae = if domain == "human" {
        &net.human.ae
    } else {
        &net.animal.ae
    };
    let slots = skeleton.len() + 1;
    let dev = Device::Cpu;
    let offsets = Tensor::from_vec(offsets_of(skeleton), (1, slots, 3), &dev).map_err(ce)?;
    let c = ae.encode_offsets(&offsets).map_err(ce)?;
    let (mut total, mut relative, mut count) = (0.0, 0.0, 0usize);
    for w in index
        .windows
        .iter()
        .filter(|w| index.clips[w.clip].split == split)
    {
        let clip = canonical::window(skeleton, &d.clips[w.clip], w.start, w.len)?;
        let t = clip.frames().div_ceil(4) * 4;
        let mut x = normalised(&clip, &d.mean, &d.std);
        x.resize(t * slots * 6, 0.0);
        let mut mask = vec![0f32; t];
        mask[..clip.frames()].iter_mut().for_each(|m| *m = 1.0);
        let xt = Tensor::from_vec(x, (1, t, slots, 6), &dev).map_err(ce)?;
        let mt = Tensor::from_vec(mask, (1, t), &dev).map_err(ce)?;
        let (z, _) = ae.encode(&xt, &c, &mt).map_err(ce)?;
        let y = ae.decode(&z, &c, &mt).map_err(ce)?.squeeze(0).map_err(ce)?;
        let y: Vec<Vec<Vec<f32>>> = y.to_vec3().map_err(ce)?;
        let rebuilt = unpack(&y[..clip.frames()], &d.mean, &d.std)?;
        let a = fk::positions(skeleton, &clip);
        let b = fk::positions(skeleton, &rebuilt);
        total += a.iter().zip(&b).map(|(p, q)| p.distance(*q)).sum::<f64>();
        let n = skeleton.len();
        for (fa, fb) in a.chunks(n).zip(b.chunks(n)) {
            relative += fa
                .iter()
                .zip(fb)
                .map(|(p, q)| (*p - fa[0]).distance(*q - fb[0]))
                .sum::<f64>();
        }
        count += a.len();
    }
    let c = count.max(1) as f64;
    Ok((100.0 * total / c, 100.0 * relative / c))
}

//! Reconstruction error of each autoencoder on a split: mean joint position error in centimetres
//! after FK, comparing each window with its encode → decode on the same skeleton.

use std::path::Path;

use candle_core::{Device, Tensor};
use glam::DVec3;

use crate::data::canonical;
use crate::data::features::root_track;
use crate::data::store::Dataset;
use crate::error::{Error, Result};
use crate::model::network::Network;
use crate::motion::rotation::sixd_to_quat;
use crate::motion::{fk, Clip};

use super::batch::{normalised, offsets_of};
use super::config::TrainConfig;
use super::{build_network, ce, set_weights};

/// The network of `cfg` with the weights of `dir/model.safetensors` (the EMA weights).
pub fn load_network(cfg: &TrainConfig, dataset: &Dataset, dir: &Path) -> Result<Network> {
    let (varmap, net) = build_network(
        cfg,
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

/// A clip from denormalised model features `[frame][slot][6]`.
pub fn unpack(frames: &[Vec<Vec<f32>>], mean: &[[f32; 6]], std: &[[f32; 6]]) -> Result<Clip> {
    let slots = mean.len();
    let (mut rot, mut root) = (Vec::new(), Vec::new());
    for f in frames {
        let v = |s: usize, i: usize| f[s][i] as f64 * std[s][i] as f64 + mean[s][i] as f64;
        for s in 0..slots - 1 {
            rot.push(sixd_to_quat([
                v(s, 0),
                v(s, 1),
                v(s, 2),
                v(s, 3),
                v(s, 4),
                v(s, 5),
            ]));
        }
        root.push(DVec3::new(
            v(slots - 1, 0),
            v(slots - 1, 1),
            v(slots - 1, 2),
        ));
    }
    Clip::new(canonical::FPS, slots - 1, root_track(&root), rot)
}

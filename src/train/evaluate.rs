//! Reconstruction error of each autoencoder on a split: mean joint position error in centimetres
//! after FK, comparing each window with its encode → decode on the same skeleton; and
//! [`complete`], which turns a trained folder into a loadable checkpoint.

use std::path::Path;

use candle_core::Tensor;

use crate::data::canonical;
use crate::data::split::Split;
use crate::data::store::{Dataset, DomainKind};
use crate::error::{ce, Error, Result};
use crate::model::fused;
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
        &dataset.domains.human.skeleton.skeleton,
        &dataset.domains.animal.skeleton.skeleton,
    )?;
    let path = dir.join("model.safetensors");
    let weights = candle_core::safetensors::load(&path, net.device())
        .map_err(|e| Error::invalid(&path, e.to_string()))?;
    set_weights(&varmap, &weights, &path)?;
    Ok(net)
}

/// One autoencoder's reconstruction error on one split.
#[derive(Clone, Debug, PartialEq)]
pub struct Reconstruction {
    /// Which autoencoder.
    pub domain: DomainKind,
    /// Which windows.
    pub split: Split,
    /// Mean joint position error, centimetres.
    pub cm: f64,
    /// The same relative to the root, centimetres.
    pub root_relative_cm: f64,
}

/// Completes the checkpoint `omg train` wrote into `dir` (its `model.safetensors`, config and
/// statistics) so generation can load it: `eval.json` (each autoencoder's reconstruction error on
/// the test and train splits) and the human and animal motion libraries (`<domain>-library.*`,
/// captions embedded with `encoder`). Returns the reconstruction errors and each library's
/// window count.
pub fn complete(
    cfg: &TrainConfig,
    dataset: &Dataset,
    dir: &Path,
    encoder: &mut crate::text::cache::CachedEncoder,
) -> Result<(Vec<Reconstruction>, [usize; 2])> {
    let net = load_network(cfg, dataset, dir)?;
    let mut report = serde_json::Map::new();
    let mut errors = Vec::new();
    for domain in [DomainKind::Human, DomainKind::Animal] {
        for split in [Split::Test, Split::Train] {
            let (cm, rel) = reconstruction_cm(&net, dataset, domain, split)?;
            let r = |v: f64| serde_json::json!((v * 100.0).round() / 100.0);
            report.insert(format!("{domain}_{split}_mpjpe_cm"), r(cm));
            report.insert(format!("{domain}_{split}_root_relative_mpjpe_cm"), r(rel));
            errors.push(Reconstruction {
                domain,
                split,
                cm,
                root_relative_cm: rel,
            });
        }
    }
    let eval = serde_json::to_vec_pretty(&report).expect("report serialises");
    crate::io::atomic::write_atomic(&dir.join("eval.json"), &eval)?;
    let windows = [
        crate::model::library::write(dataset, &net, DomainKind::Human, encoder, dir)?,
        crate::model::library::write(dataset, &net, DomainKind::Animal, encoder, dir)?,
    ];
    Ok((errors, windows))
}

/// Mean joint position error (cm) of `domain`'s autoencoder over the windows of `split`.
pub fn reconstruction_cm(
    net: &Network,
    dataset: &Dataset,
    domain: DomainKind,
    split: Split,
) -> Result<(f64, f64)> {
    let (index, d) = dataset.domain(domain);
    let skeleton = &d.skeleton.skeleton;
    let ae = &net.domain(domain).ae;
    let slots = skeleton.len() + 1;
    let dev = net.device();
    let offsets = Tensor::from_vec(offsets_of(skeleton), (1, slots, 3), dev).map_err(ce)?;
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
        let xt = Tensor::from_vec(x, (1, t, slots, 6), dev).map_err(ce)?;
        let mt = Tensor::from_vec(mask, (1, t), dev).map_err(ce)?;
        let y = fused::inference(|| {
            let (z, _) = ae.encode(&xt, &c, &mt)?;
            ae.decode(&z, &c, &mt)?.squeeze(0)
        })
        .map_err(ce)?;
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

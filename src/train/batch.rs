//! Training data in memory: every window's normalised features, its caption embeddings and, for
//! human windows, the embeddings of its captions with the subject swapped to each species; and the
//! seeded sampling of batches.

use candle_core::{Device, Result, Tensor};

use crate::data::canonical;
use crate::data::split::Split;
use crate::data::store::{Dataset, DomainKind};
use crate::error::{Error, Result as OmgResult};
use crate::model::features::{normalised, offsets_of};
use crate::model::network::{DomainBatch, Kinematic};
use crate::motion::{mirror, Skeleton};
use crate::rng::Rng;
use crate::text::prompt::mirrored;

/// One domain's training windows.
pub struct Windows {
    /// Normalised features per window, `len × (J+1) × 6` floats.
    pub features: Vec<Vec<f32>>,
    /// Frames per window.
    pub lengths: Vec<usize>,
    /// Caption embedding rows per window (into `texts`).
    pub captions: Vec<Vec<usize>>,
    /// Slots per frame (J+1).
    pub slots: usize,
    /// Offsets `(J+1) × 3` (root slots zero), metres.
    pub offsets: Vec<f32>,
}

/// The windows of `split` in `domain` of `dataset`, normalised with the dataset's statistics;
/// captions are registered in `texts` (index = embedding row). With `mirror` each window is
/// followed by its left–right mirror image, captioned with left and right swapped.
pub fn windows(
    dataset: &Dataset,
    domain: DomainKind,
    split: Split,
    mirror: bool,
    texts: &mut Vec<String>,
) -> OmgResult<Windows> {
    let (index, d) = dataset.domain(domain);
    let skeleton = &d.skeleton.skeleton;
    let slots = skeleton.len() + 1;
    let (mut features, mut lengths, mut captions) = (Vec::new(), Vec::new(), Vec::new());
    for w in &index.windows {
        if index.clips[w.clip].split != split {
            continue;
        }
        let clip = canonical::window(skeleton, &d.clips[w.clip], w.start, w.len)?;
        let mut register = |caps: Vec<String>| -> Vec<usize> {
            caps.into_iter()
                .map(|c| {
                    texts.push(c);
                    texts.len() - 1
                })
                .collect()
        };
        features.push(normalised(&clip, &d.mean, &d.std));
        lengths.push(w.len);
        captions.push(register(w.captions.clone()));
        if mirror {
            let flipped = mirror::mirror(skeleton, &clip)?;
            features.push(normalised(&flipped, &d.mean, &d.std));
            lengths.push(w.len);
            captions.push(register(w.captions.iter().map(|c| mirrored(c)).collect()));
        }
    }
    Ok(Windows {
        features,
        lengths,
        captions,
        slots,
        offsets: offsets_of(skeleton),
    })
}

/// Picks `n` windows, takes a random span of at most `crop` frames of each, pads them to the
/// longest (rounded up to a multiple of 4) and returns the batch with caption rows
/// `(window, caption)`.
pub fn sample(
    w: &Windows,
    n: usize,
    crop: usize,
    rng: &mut Rng,
    embeddings: &Tensor,
    device: &Device,
) -> Result<(DomainBatch, Vec<(usize, usize)>)> {
    let picks: Vec<usize> = (0..n).map(|_| rng.below(w.features.len())).collect();
    let caps: Vec<(usize, usize)> = picks
        .iter()
        .map(|&i| (i, rng.below(w.captions[i].len())))
        .collect();
    let spans: Vec<(usize, usize)> = picks
        .iter()
        .map(|&i| {
            let len = w.lengths[i].min(crop);
            (rng.below(w.lengths[i] - len + 1), len)
        })
        .collect();
    let t = spans.iter().map(|s| s.1).max().unwrap_or(4).div_ceil(4) * 4;
    let stride = w.slots * 6;
    let mut x = vec![0f32; n * t * stride];
    let mut mask = vec![0f32; n * t];
    for (b, (&i, &(start, len))) in picks.iter().zip(&spans).enumerate() {
        x[b * t * stride..(b * t + len) * stride]
            .copy_from_slice(&w.features[i][start * stride..(start + len) * stride]);
        mask[b * t..b * t + len].iter_mut().for_each(|m| *m = 1.0);
    }
    let rows: Vec<u32> = caps.iter().map(|&(i, c)| w.captions[i][c] as u32).collect();
    let text = embeddings.index_select(&Tensor::from_vec(rows, n, device)?, 0)?;
    let offsets =
        Tensor::from_vec(w.offsets.clone(), (1, w.slots, 3), device)?.repeat((n, 1, 1))?;
    Ok((
        DomainBatch {
            x: Tensor::from_vec(x, (n, t, w.slots, 6), device)?,
            mask: Tensor::from_vec(mask, (n, t), device)?,
            offsets,
            text,
        },
        caps,
    ))
}

/// The FK description of `skeleton` with feature statistics `mean`/`std` `(J+1) × 6`.
pub fn kinematic(
    skeleton: &Skeleton,
    mean: &[[f32; 6]],
    std: &[[f32; 6]],
    device: &Device,
) -> OmgResult<Kinematic> {
    let roles = skeleton.roles().ok_or_else(|| Error::Skeleton {
        skeleton: skeleton.name().to_string(),
        message: "training needs roles (primal joints, end effectors)".into(),
    })?;
    let j = skeleton.len();
    let offsets: Vec<f32> = skeleton
        .joints()
        .iter()
        .flat_map(|jt| jt.offset.as_vec3().to_array())
        .collect();
    let rest = skeleton.rest_positions();
    let floor = canonical::lowest_contacts(
        skeleton,
        &crate::motion::Clip::rest(
            skeleton,
            crate::data::canonical::FPS,
            1,
            skeleton.joints()[0].offset,
        )?,
    )[0];
    let height = rest[roles.primal[3].0].y - floor;
    let ee: Vec<u32> = roles.end_effectors.iter().map(|e| e.0 as u32).collect();
    let clearance: Vec<f32> = roles
        .end_effectors
        .iter()
        .map(|e| (rest[e.0].y - floor) as f32)
        .collect();
    let flat = |v: &[[f32; 6]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let err = |e: candle_core::Error| Error::Argument(format!("kinematic tensors: {e}"));
    Ok(Kinematic {
        parents: skeleton
            .joints()
            .iter()
            .map(|jt| jt.parent.map(|p| p.0))
            .collect(),
        offsets: Tensor::from_vec(offsets, (j, 3), device).map_err(err)?,
        end_effectors: Tensor::from_vec(ee.clone(), ee.len(), device).map_err(err)?,
        clearance: Tensor::from_vec(clearance, ee.len(), device).map_err(err)?,
        height,
        root_height: rest[0].y - floor,
        mean: Tensor::from_vec(flat(mean), (j + 1, 6), device).map_err(err)?,
        std: Tensor::from_vec(flat(std), (j + 1, 6), device).map_err(err)?,
    })
}

//! Training data in memory: every window's normalised features, its caption embeddings and, for
//! human windows, the embeddings of its captions with the subject swapped to each species; and the
//! seeded sampling of batches.

use std::collections::BTreeMap;

use candle_core::{Device, Result, Tensor};

use crate::data::canonical;
use crate::data::split::Split;
use crate::data::store::{Dataset, DomainKind};
use crate::error::{Error, Result as OmgResult};
use crate::model::features::{normalised, offsets_of};
use crate::model::network::{DomainBatch, Kinematic};
use crate::motion::{mirror, Skeleton};
use crate::rng::Rng;
use crate::text::cues::{cues, Action};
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
    /// Running sums of the windows' sampling weights (see [`Windows::balance`]); empty draws
    /// every window alike.
    pub cumulative: Vec<f64>,
}

impl Windows {
    /// Whether each window walks: its captions (rows of `texts`) name walking, and nothing but
    /// walking and turning (the windows the posture prior compares, see
    /// [`crate::model::losses::posture`]).
    pub fn walking(&self, texts: &[String]) -> Vec<bool> {
        self.captions
            .iter()
            .map(|rows| {
                let named = named_actions(rows, texts);
                named.contains(&Action::Walk)
                    && named
                        .iter()
                        .all(|a| matches!(a, Action::Walk | Action::Turn))
            })
            .collect()
    }

    /// The mean normalised features `slots × 6` over every frame of the windows `which` marks
    /// (zeros when it marks none).
    pub fn mean_pose(&self, which: &[bool]) -> Vec<f32> {
        let stride = self.slots * 6;
        let mut sum = vec![0f64; stride];
        let mut frames = 0usize;
        for (f, _) in self.features.iter().zip(which).filter(|(_, &w)| w) {
            for row in f.chunks_exact(stride) {
                for (s, v) in sum.iter_mut().zip(row) {
                    *s += *v as f64;
                }
                frames += 1;
            }
        }
        sum.iter()
            .map(|s| (s / frames.max(1) as f64) as f32)
            .collect()
    }

    /// Weighs each window by `n^-alpha`, `n` the number of windows whose captions (rows of
    /// `texts`) name its rarest action (windows that name none count as one action, "none");
    /// `alpha = 0` keeps uniform draws. Returns each action with its window count, most
    /// frequent first.
    pub fn balance(&mut self, texts: &[String], alpha: f64) -> Vec<(String, usize)> {
        let sets: Vec<Vec<Option<Action>>> = self
            .captions
            .iter()
            .map(|rows| {
                let mut set: Vec<Option<Action>> =
                    named_actions(rows, texts).into_iter().map(Some).collect();
                if set.is_empty() {
                    set.push(None);
                }
                set
            })
            .collect();
        let mut counts: BTreeMap<Option<Action>, usize> = BTreeMap::new();
        for a in sets.iter().flatten() {
            *counts.entry(*a).or_default() += 1;
        }
        self.cumulative.clear();
        if alpha > 0.0 {
            let mut total = 0.0;
            for set in &sets {
                let rarest = set.iter().map(|a| counts[a]).min().unwrap_or(1);
                total += (rarest as f64).powf(-alpha);
                self.cumulative.push(total);
            }
        }
        let mut listed: Vec<(String, usize)> = counts
            .iter()
            .map(|(a, &n)| (a.map_or("none", Action::name).to_string(), n))
            .collect();
        listed.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
        listed
    }

    /// One window index, drawn by the weights of [`Windows::balance`].
    fn draw(&self, rng: &mut Rng) -> usize {
        match self.cumulative.last() {
            None => rng.below(self.features.len()),
            Some(&total) => {
                let u = rng.unit() * total;
                self.cumulative
                    .partition_point(|&c| c <= u)
                    .min(self.features.len() - 1)
            }
        }
    }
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
        cumulative: Vec::new(),
    })
}

/// The actions the captions `rows` (rows of `texts`) of one window name, each once, sorted.
fn named_actions(rows: &[usize], texts: &[String]) -> Vec<Action> {
    let mut named: Vec<Action> = rows
        .iter()
        .flat_map(|&r| cues(&texts[r]).actions().collect::<Vec<_>>())
        .collect();
    named.sort();
    named.dedup();
    named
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
    let picks: Vec<usize> = (0..n).map(|_| w.draw(rng)).collect();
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Windows with one caption each, no motion: enough to weigh and draw.
    fn captioned(texts: &[&str]) -> (Windows, Vec<String>) {
        let w = Windows {
            features: vec![Vec::new(); texts.len()],
            lengths: vec![1; texts.len()],
            captions: (0..texts.len()).map(|i| vec![i]).collect(),
            slots: 1,
            offsets: Vec::new(),
            cumulative: Vec::new(),
        };
        (w, texts.iter().map(|t| t.to_string()).collect())
    }

    #[test]
    fn balancing_draws_a_rare_action_as_often_as_a_common_one() {
        let mut texts = vec!["a dog walks forward"; 9];
        texts.push("a dog jumps");
        let (mut w, texts) = captioned(&texts);
        let draws = |w: &Windows| {
            let mut rng = Rng(3);
            (0..20_000).filter(|_| w.draw(&mut rng) == 9).count() as f64 / 20_000.0
        };
        let counts = w.balance(&texts, 0.0);
        assert_eq!(
            counts,
            vec![("walk".to_string(), 9), ("jump".to_string(), 1)]
        );
        assert!(w.cumulative.is_empty());
        assert!((draws(&w) - 0.1).abs() < 0.02, "uniform: {}", draws(&w));
        w.balance(&texts, 1.0);
        assert!((draws(&w) - 0.5).abs() < 0.02, "balanced: {}", draws(&w));
        w.balance(&texts, 0.5);
        let want = 1.0 / (1.0 + 9.0 * 9f64.powf(-0.5));
        assert!(
            (draws(&w) - want).abs() < 0.02,
            "square root: {}",
            draws(&w)
        );
    }

    #[test]
    fn a_window_is_weighed_by_its_rarest_action() {
        let (mut w, texts) = captioned(&[
            "a dog walks",
            "a dog walks",
            "a dog walks",
            "a dog walks and then sits",
            "a dog barks",
        ]);
        let counts = w.balance(&texts, 1.0);
        assert_eq!(
            counts,
            vec![
                ("walk".to_string(), 4),
                ("none".to_string(), 1),
                ("sit".to_string(), 1)
            ]
        );
        let weights: Vec<f64> = std::iter::once(w.cumulative[0])
            .chain(w.cumulative.windows(2).map(|p| p[1] - p[0]))
            .collect();
        assert_eq!(weights, vec![0.25, 0.25, 0.25, 1.0, 1.0]);
    }
}

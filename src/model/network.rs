//! The whole model and its training objective (paper Eq. 1–6).
//!
//! `L = L_ae(human) + L_ae(animal) + L_cross`, with `L_ae = L_jrec + λ1·L_CLIP + λ2·L_trec` and
//! `L_cross = λ3·L_cons + λ4·L_CLIP(swapped) + λ5·L_ee`. Unlike the authors' code, every
//! reconstruction and velocity term is masked, end-effector velocities are divided by body height,
//! and the weights multiply their terms.

use crate::data::store::DomainKind;
use candle_core::{Result, Tensor};
use candle_nn::VarBuilder;

use super::autoencoder::{MotionAutoencoder, POOL};
use super::layers::{linear, Linear};
use super::losses::{
    cosine_loss, ee_displacement, ee_positions, ee_velocity, gait_target, ground, masked_mse,
    posture,
};
use super::profile::{scope, Block};
use super::text_decoder::TextDecoder;
use super::{FrontPaws, HeadKind, ModelConfig};
use crate::motion::skeleton::PRIMAL_SLOTS;

/// Width of the text space.
pub const TEXT_DIM: usize = 384;

/// The latent head E_t: a linear map of the latent's mean over its valid frames
/// `(batch, L, 7, f_z)` → `(batch, 384)`. Averaging is linear, so this is a linear head on the
/// flattened latent (the paper's choice) that works for any clip length instead of a fixed 49.
pub enum LatentHead {
    /// One linear map (the paper's choice).
    Linear(Linear),
    /// Linear → GELU → linear (ablation B).
    Mlp(Linear, Linear),
}

impl LatentHead {
    fn new(cfg: &ModelConfig, vb: VarBuilder) -> Result<LatentHead> {
        let input = PRIMAL_SLOTS * cfg.latent_dim;
        Ok(match cfg.latent_head {
            HeadKind::Mlp => LatentHead::Mlp(
                linear(input, 512, vb.pp("fc1"))?,
                linear(512, TEXT_DIM, vb.pp("fc2"))?,
            ),
            HeadKind::Linear => LatentHead::Linear(linear(input, TEXT_DIM, vb.pp("fc"))?),
        })
    }

    /// Text-space vector of latent `z` with latent mask `mask` `(batch, L)`.
    pub fn forward(&self, z: &Tensor, mask: &Tensor) -> Result<Tensor> {
        let _block = scope(Block::LatentHead);
        let (b, l, k, f) = z.dims4()?;
        let summed = z.broadcast_mul(&mask.reshape((b, l, 1, 1))?)?.sum(1)?;
        let count = mask
            .sum_keepdim(1)?
            .clamp(1.0, f64::MAX)?
            .reshape((b, 1, 1))?;
        let flat = summed.broadcast_div(&count)?.reshape((b, k * f))?;
        match self {
            LatentHead::Linear(l) => l.forward(&flat),
            LatentHead::Mlp(a, b2) => b2.forward(&a.forward(&flat)?.gelu_erf()?),
        }
    }
}

/// One domain's autoencoder, head and text decoder.
pub struct Domain {
    /// The motion autoencoder.
    pub ae: MotionAutoencoder,
    /// E_t.
    pub head: LatentHead,
    /// D_t of this domain.
    pub text: TextDecoder,
}

impl Domain {
    fn new(
        joints: usize,
        primal: [usize; PRIMAL_SLOTS],
        cfg: &ModelConfig,
        vb: VarBuilder,
    ) -> Result<Domain> {
        Ok(Domain {
            ae: MotionAutoencoder::new(joints, primal, cfg, vb.pp("ae"))?,
            head: LatentHead::new(cfg, vb.pp("head"))?,
            text: TextDecoder::new(cfg, TEXT_DIM, vb.pp("text"))?,
        })
    }
}

/// The two domains.
pub struct Network {
    /// Model widths and loss weights.
    pub cfg: ModelConfig,
    /// Human autoencoder, head and D_t.
    pub human: Domain,
    /// Animal autoencoder, head and D_t.
    pub animal: Domain,
    /// The device of its variables (the `VarBuilder`'s).
    device: candle_core::Device,
}

impl Network {
    /// The autoencoder, head and D_t of domain `kind`.
    pub fn domain(&self, kind: DomainKind) -> &Domain {
        match kind {
            DomainKind::Human => &self.human,
            DomainKind::Animal => &self.animal,
        }
    }

    /// A network for a human skeleton with `human_joints` joints and an animal one with
    /// `animal_joints`, with their primal joints.
    pub fn new(
        cfg: &ModelConfig,
        human: (usize, [usize; PRIMAL_SLOTS]),
        animal: (usize, [usize; PRIMAL_SLOTS]),
        vb: VarBuilder,
    ) -> Result<Network> {
        Ok(Network {
            cfg: cfg.clone(),
            human: Domain::new(human.0, human.1, cfg, vb.pp("human"))?,
            animal: Domain::new(animal.0, animal.1, cfg, vb.pp("animal"))?,
            device: vb.device().clone(),
        })
    }

    /// The device its variables live on: inputs must be built there.
    pub fn device(&self) -> &candle_core::Device {
        &self.device
    }

    /// Latent frames of the longest clip.
    pub fn max_latent(&self) -> usize {
        self.cfg.max_frames / POOL
    }
}

/// One domain's part of a batch.
pub struct DomainBatch {
    /// Normalised features `(batch, frames, J+1, 6)`, frames a multiple of 4.
    pub x: Tensor,
    /// Frame mask `(batch, frames)`, 1 valid.
    pub mask: Tensor,
    /// Skeleton offsets `(batch, J+1, 3)` (root slot zero), metres.
    pub offsets: Tensor,
    /// Caption embeddings `(batch, 384)`.
    pub text: Tensor,
}

/// What the end-effector loss needs of a skeleton: FK inputs and body height.
#[derive(Clone)]
pub struct Kinematic {
    /// Parent of each joint.
    pub parents: Vec<Option<usize>>,
    /// Offsets `(J, 3)`, metres.
    pub offsets: Tensor,
    /// End effectors, in the paired order: right and left foot (hind paw), head, right and left
    /// hand (front paw).
    pub end_effectors: Tensor,
    /// Rest height of each end effector above the floor `(E,)`, metres: its height when planted.
    pub clearance: Tensor,
    /// Standing height used to make velocities scale free, metres.
    pub height: f64,
    /// Rest height of the root above the floor, metres.
    pub root_height: f64,
    /// Feature mean `(J+1, 6)` and standard deviation, to denormalise.
    pub mean: Tensor,
    /// Standard deviation `(J+1, 6)`.
    pub std: Tensor,
}

/// A training batch: human and animal windows, subject-swapped human captions and the species
/// the human motion is translated to.
pub struct Batch {
    /// Human windows.
    pub human: DomainBatch,
    /// Animal windows.
    pub animal: DomainBatch,
    /// Embeddings of the human captions with the subject swapped to `species` `(batch, 384)`.
    pub swapped_text: Tensor,
    /// Offsets of the species `(batch, J_a+1, 3)`.
    pub species_offsets: Tensor,
    /// FK of the human skeleton.
    pub human_fk: Kinematic,
    /// FK of the species skeleton.
    pub species_fk: Kinematic,
    /// What the posture prior holds the translated walks to, when it is on.
    pub posture: Option<PostureTarget>,
}

/// The posture prior's target for one batch ([`losses::posture`]).
#[derive(Clone, Debug)]
pub struct PostureTarget {
    /// 1 for each human window that walks (its captions name walking and turning only), else 0:
    /// `(batch,)`.
    pub walking: Tensor,
    /// The animal data's mean pose while walking, normalised features `(slots, 6)`.
    pub pose: Tensor,
}

/// Every loss term of one step (a line of a checkpoint's `log.jsonl`; terms newer than a log
/// read back as 0).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Terms {
    /// Human reconstruction.
    pub jrec_h: f32,
    /// Human latent ↔ caption.
    pub clip_h: f32,
    /// Human reconstruction through D_t.
    pub trec_h: f32,
    /// Animal reconstruction.
    pub jrec_a: f32,
    /// Animal latent ↔ caption.
    pub clip_a: f32,
    /// Animal reconstruction through D_t.
    pub trec_a: f32,
    /// Latent consistency of the translated animal.
    pub cons: f32,
    /// Human latent ↔ subject-swapped caption (animal head).
    pub clip_swap: f32,
    /// End-effector velocities, human vs translated animal.
    pub ee: f32,
    /// End-effector displacements from their mean pose, human vs translated animal.
    pub ee_pos: f32,
    /// Ground contact, human's lowest foot vs translated animal's lowest front and hind paw.
    pub ground: f32,
    /// The translated walks' mean pose against the animal data's walking pose.
    pub posture: f32,
    /// The weighted sum.
    pub total: f32,
}

impl Terms {
    /// How many terms [`Terms::named`] lists.
    pub const COUNT: usize = 13;

    /// Every term with its name in the log, the weighted sum first.
    pub fn named(&self) -> [(&'static str, f32); Terms::COUNT] {
        [
            ("total", self.total),
            ("jrec_h", self.jrec_h),
            ("jrec_a", self.jrec_a),
            ("trec_h", self.trec_h),
            ("trec_a", self.trec_a),
            ("clip_h", self.clip_h),
            ("clip_a", self.clip_a),
            ("cons", self.cons),
            ("clip_swap", self.clip_swap),
            ("ee", self.ee),
            ("ee_pos", self.ee_pos),
            ("ground", self.ground),
            ("posture", self.posture),
        ]
    }
}

impl Network {
    /// The training objective on `batch`: the total (for backprop) and every term.
    pub fn losses(&self, batch: &Batch) -> Result<(Tensor, Terms)> {
        let cfg = &self.cfg;
        let mut terms = Terms::default();
        // Each domain's reconstruction terms from its decoded motions.
        let terms_of = |d: &Domain,
                        b: &DomainBatch,
                        z: &Tensor,
                        lm: &Tensor,
                        rec: &Tensor,
                        trec: &Tensor|
         -> Result<(Tensor, [f32; 3])> {
            let jrec = masked_mse(rec, &b.x, &b.mask)?;
            let clip = cosine_loss(&d.head.forward(z, lm)?, &b.text)?;
            let trec = masked_mse(trec, &b.x, &b.mask)?;
            let total =
                ((&jrec + (clip.clone() * cfg.lambda_clip)?)? + (trec.clone() * cfg.lambda_trec)?)?;
            let parts = [jrec.to_scalar()?, clip.to_scalar()?, trec.to_scalar()?];
            Ok((total, parts))
        };
        let encoded = |d: &Domain, b: &DomainBatch| -> Result<(Tensor, Tensor, Tensor, Tensor)> {
            let c = d.ae.encode_offsets(&b.offsets)?;
            let (z, lm) = d.ae.encode(&b.x, &c, &b.mask)?;
            let zt = d.text.forward(&b.text, &z, &lm)?;
            Ok((c, z, lm, zt))
        };
        let (hb, ab) = (&batch.human, &batch.animal);
        let (ch, zh, lmh, zth) = encoded(&self.human, hb)?;
        let [rec, trec] = decode_all(
            &self.human.ae,
            [(&zh, &ch, &hb.mask), (&zth, &ch, &hb.mask)],
        )?;
        let (lh, ph) = terms_of(&self.human, hb, &zh, &lmh, &rec, &trec)?;
        // Cross domain: the human latent, translated by the animal D_t under the swapped caption,
        // decoded on the species' offsets, in one pass with the animal's own decodes.
        let a = &self.animal;
        let (ca, za, lma, zta) = encoded(a, ab)?;
        let cs = a.ae.encode_offsets(&batch.species_offsets)?;
        let z_fake = a.text.forward(&batch.swapped_text, &zh, &lmh)?;
        let [rec, trec, fake] = decode_all(
            &a.ae,
            [
                (&za, &ca, &ab.mask),
                (&zta, &ca, &ab.mask),
                (&z_fake, &cs, &hb.mask),
            ],
        )?;
        let (la, pa) = terms_of(a, ab, &za, &lma, &rec, &trec)?;
        [terms.jrec_h, terms.clip_h, terms.trec_h] = ph;
        [terms.jrec_a, terms.clip_a, terms.trec_a] = pa;
        let (z_back, _) = a.ae.encode(&fake, &cs, &batch.human.mask)?;
        let cons = masked_mse(&z_back, &zh, &lmh)?;
        let clip_swap = cosine_loss(&a.head.forward(&zh, &lmh)?, &batch.swapped_text)?;
        let (eh, sh) = ee_positions(&batch.human.x, &batch.human_fk)?;
        let (ea, sa) = ee_positions(&fake, &batch.species_fk)?;
        let vh = ee_velocity(&eh, &sh, &batch.human_fk)?.detach();
        let vh = match cfg.front_paws {
            FrontPaws::Hands => vh,
            FrontPaws::Gait => gait_target(&vh, &eh, batch.human_fk.height)?,
        };
        let va = ee_velocity(&ea, &sa, &batch.species_fk)?;
        let mask = &batch.human.mask;
        let t = mask.dim(1)?;
        let vmask = (mask.narrow(1, 1, t - 1)? * mask.narrow(1, 0, t - 1)?)?;
        let ee = masked_mse(&va, &vh, &vmask)?;
        let ee_pos = if cfg.lambda_ee_pos > 0.0 {
            let dh = ee_displacement(&eh, mask, &batch.human_fk)?.detach();
            let da = ee_displacement(&ea, mask, &batch.species_fk)?;
            masked_mse(&da, &dh, mask)?
        } else {
            Tensor::zeros((), ee.dtype(), ee.device())?
        };
        let ground = if cfg.lambda_ground > 0.0 {
            ground(&eh, &ea, &fake, batch)?
        } else {
            Tensor::zeros((), ee.dtype(), ee.device())?
        };
        let posture = match (&batch.posture, cfg.lambda_posture > 0.0) {
            (Some(target), true) => posture(&fake, mask, target)?,
            _ => Tensor::zeros((), ee.dtype(), ee.device())?,
        };
        terms.posture = posture.to_scalar()?;
        terms.ee_pos = ee_pos.to_scalar()?;
        terms.ground = ground.to_scalar()?;
        terms.cons = cons.to_scalar()?;
        terms.clip_swap = clip_swap.to_scalar()?;
        terms.ee = ee.to_scalar()?;
        let weighted = [
            (cons, cfg.lambda_cons),
            (clip_swap, cfg.lambda_clip_swap),
            (ee, cfg.lambda_ee),
            (ee_pos, cfg.lambda_ee_pos),
            (ground, cfg.lambda_ground),
            (posture, cfg.lambda_posture),
        ];
        let mut cross = Tensor::zeros((), fake.dtype(), fake.device())?;
        for (term, weight) in weighted {
            cross = (cross + (term * weight)?)?;
        }
        let total = if cfg.animal_only {
            la
        } else {
            ((lh + la)? + cross)?
        };
        terms.total = total.to_scalar()?;
        Ok((total, terms))
    }
}

/// `ae.decode` of each `(z, c, mask)` part, in one pass over the parts concatenated along the
/// batch when their latents have the same length (per-call costs are a large share of a decode
/// at training sizes), else one by one.
fn decode_all<const N: usize>(
    ae: &MotionAutoencoder,
    parts: [(&Tensor, &Tensor, &Tensor); N],
) -> Result<[Tensor; N]> {
    let dims = |t: &Tensor| t.dims()[1..].to_vec();
    let same = parts
        .iter()
        .all(|p| dims(p.0) == dims(parts[0].0) && dims(p.2) == dims(parts[0].2));
    if !same {
        let mut out = Vec::with_capacity(N);
        for (z, c, m) in parts {
            out.push(ae.decode(z, c, m)?);
        }
        return Ok(out.try_into().expect("one output per part"));
    }
    let cat = |k: usize| -> Result<Tensor> {
        let ts: Vec<&Tensor> = parts
            .iter()
            .map(|p| match k {
                0 => p.0,
                1 => p.1,
                _ => p.2,
            })
            .collect();
        Tensor::cat(&ts, 0)
    };
    let decoded = ae.decode(&cat(0)?, &cat(1)?, &cat(2)?)?;
    let mut start = 0;
    let mut out = Vec::with_capacity(N);
    for (z, _, _) in parts {
        let n = z.dim(0)?;
        out.push(decoded.narrow(0, start, n)?);
        start += n;
    }
    Ok(out.try_into().expect("one output per part"))
}

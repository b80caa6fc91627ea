//! The training objective's terms beyond reconstruction: masked errors, text similarity, and
//! the end-effector, gait and ground terms that tie a translated animal to its human source.

use candle_core::{Result, Tensor, D};

use super::kinematics;
use super::network::{Batch, Kinematic, PostureTarget};
use super::profile::{scope, Block};

/// Mean squared error over valid frames: `a`, `b` `(batch, frames, …)`, `mask` `(batch, frames)`.
pub fn masked_mse(a: &Tensor, b: &Tensor, mask: &Tensor) -> Result<Tensor> {
    let _block = scope(Block::Losses);
    let dims = a.dims();
    let per_frame: usize = dims[2..].iter().product();
    let sq = (a - b)?
        .sqr()?
        .reshape((dims[0], dims[1], per_frame))?
        .sum(D::Minus1)?;
    let total = (sq * mask)?.sum_all()?;
    let count = (mask.sum_all()? * per_frame as f64)?.clamp(1.0, f64::MAX)?;
    total / count
}

/// `1 − cos` averaged over the batch: `(batch, 384)` each.
pub fn cosine_loss(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    let _block = scope(Block::Losses);
    let dot = (a * b)?.sum(D::Minus1)?;
    let na = (a.sqr()?.sum(D::Minus1)? + 1e-8)?.sqrt()?;
    let nb = (b.sqr()?.sum(D::Minus1)? + 1e-8)?.sqrt()?;
    (1.0 - (dot / (na * nb)?)?)?.mean_all()
}

/// End-effector positions `(batch, frames, E, 3)` of normalised features `x` (heights real, the
/// root horizontally at the origin), and the root's horizontal steps `(batch, frames − 1, 1, 3)`.
pub fn ee_positions(x: &Tensor, k: &Kinematic) -> Result<(Tensor, Tensor)> {
    let _block = scope(Block::Kinematics);
    let (b, t, s, f) = x.dims4()?;
    let denorm = x.broadcast_mul(&k.std)?.broadcast_add(&k.mean)?;
    let pos = kinematics::positions(&denorm.reshape((b * t, s, f))?, &k.parents, &k.offsets)?;
    let e = k.end_effectors.dim(0)?;
    let ee = pos
        .index_select(&k.end_effectors, 1)?
        .reshape((b, t, e, 3))?;
    // The root's horizontal step of each frame, from the root slot (its height is already in
    // the positions).
    let root = denorm
        .narrow(2, s - 1, 1)?
        .narrow(3, 0, 3)?
        .narrow(1, 0, t - 1)?;
    let keep = Tensor::from_vec(vec![1f32, 0.0, 1.0], (1, 1, 1, 3), x.device())?;
    Ok((ee, root.broadcast_mul(&keep)?))
}

/// End-effector velocities per frame, divided by body height: `(batch, frames − 1, E, 3)`.
pub fn ee_velocity(ee: &Tensor, step: &Tensor, k: &Kinematic) -> Result<Tensor> {
    let _block = scope(Block::Losses);
    let t = ee.dim(1)?;
    let local = (ee.narrow(1, 1, t - 1)? - ee.narrow(1, 0, t - 1)?)?;
    local.broadcast_add(step)? / k.height
}

/// End-effector positions relative to the root, minus their mean over the valid frames of
/// `mask` `(batch, frames)`, divided by body height: `(batch, frames, E, 3)`. A raised paw or a
/// lowered head shows here even when it holds still (its velocity is zero).
pub fn ee_displacement(ee: &Tensor, mask: &Tensor, k: &Kinematic) -> Result<Tensor> {
    let _block = scope(Block::Losses);
    let m = mask.unsqueeze(2)?.unsqueeze(3)?;
    let count = m.sum_keepdim(1)?.clamp(1.0, f64::MAX)?;
    let mean = ee
        .broadcast_mul(&m)?
        .sum_keepdim(1)?
        .broadcast_div(&count)?;
    ee.broadcast_sub(&mean)? / k.height
}

/// The posture prior: the mean over the valid frames (`mask` `(batch, frames)`) of the
/// translated walks among normalised features `x` `(batch, frames, slots, 6)` (the windows
/// `target.walking` marks), minus the animal data's mean walking pose `target.pose`, squared
/// and averaged over slots and channels; 0 when the batch holds no walk. A batch of translated
/// dogs that all walk with a leg held out or the head up pays for the shared offset, while one
/// clip's own stride, averaged with the rest, costs little; other actions (a raised paw, a bow)
/// are left to the other terms.
pub fn posture(x: &Tensor, mask: &Tensor, target: &PostureTarget) -> Result<Tensor> {
    let _block = scope(Block::Losses);
    let (b, t, _, _) = x.dims4()?;
    let m = mask.broadcast_mul(&target.walking.reshape((b, 1))?)?;
    let count = m.sum_all()?.to_scalar::<f32>()?;
    if count < 1.0 {
        return Tensor::zeros((), x.dtype(), x.device());
    }
    let m = m.reshape((b, t, 1, 1))?;
    let mean = (x.broadcast_mul(&m)?.sum(0)?.sum(0)? / count as f64)?;
    (mean - &target.pose)?.sqr()?.mean_all()
}

/// Soft minimum (temperature 0.05 body heights) over end effectors `first` and `first + 1` of
/// their heights above rest clearance ÷ body height: `ee` `(batch, frames, E, 3)` →
/// `(batch, frames)`. Gradient reaches both, most of it the lower.
fn lowest_pair(ee: &Tensor, first: usize, k: &Kinematic) -> Result<Tensor> {
    let _block = scope(Block::Losses);
    const TAU: f64 = 0.05;
    let (b, t, e, _) = ee.dims4()?;
    let h = ee
        .narrow(3, 1, 1)?
        .reshape((b, t, e))?
        .broadcast_sub(&k.clearance)?
        .narrow(2, first, 2)?;
    let h = (h / k.height)?;
    let low = h.min_keepdim(2)?.detach();
    let soft = (h.broadcast_sub(&low)? / -TAU)?
        .exp()?
        .sum_keepdim(2)?
        .log()?;
    (low - (soft * TAU)?)?.reshape((b, t))
}

/// The root's height over its rest height, per frame: normalised features `x` `(batch,
/// frames, J+1, 6)` → `(batch, frames)` (1 standing tall, lower crouching or lying).
fn root_rise(x: &Tensor, k: &Kinematic) -> Result<Tensor> {
    let (b, t, s, _) = x.dims4()?;
    let y = x
        .narrow(2, s - 1, 1)?
        .narrow(3, 1, 1)?
        .broadcast_mul(&k.std.narrow(0, s - 1, 1)?.narrow(1, 1, 1)?)?
        .broadcast_add(&k.mean.narrow(0, s - 1, 1)?.narrow(1, 1, 1)?)?;
    y.reshape((b, t))? / k.root_height
}

/// The ground term: both of the animal's pairs of paws against the human's feet (heights over
/// rest clearance ÷ body height), and the animal's root rise against the human's, `(batch,
/// frames)` masked mean of squared differences. The paws alone can be met by lying flat; the
/// rise keeps a standing human's animal standing.
pub fn ground(eh: &Tensor, ea: &Tensor, fake: &Tensor, batch: &Batch) -> Result<Tensor> {
    let feet = lowest_pair(eh, 0, &batch.human_fk)?.detach();
    let rise_h = root_rise(&batch.human.x, &batch.human_fk)?.detach();
    let hind = lowest_pair(ea, 0, &batch.species_fk)?;
    let front = lowest_pair(ea, 3, &batch.species_fk)?;
    let rise_a = root_rise(fake, &batch.species_fk)?;
    let got = Tensor::stack(&[hind, front, rise_a], 2)?;
    let target = Tensor::stack(&[&feet, &feet, &rise_h], 2)?;
    masked_mse(&got, &target, &batch.human.mask)
}

/// Height (÷ body height) at which a human hand counts as raised, and the span over which the
/// front paws' target moves from the gait to the hand.
const HAND_RAISED: (f64, f64) = (0.6, 0.15);

/// The front paws' velocity target under [`super::FrontPaws::Gait`]: human end-effector
/// velocities `vh` `(batch, frames − 1, E, 3)` (÷ body height, [`Kinematic::end_effectors`]
/// order) with each hand's row replaced, while that hand hangs below [`HAND_RAISED`], by the
/// velocity of the foot on the other side: a walking human's hands swing but never stand, so
/// front paws that follow them glide; following the opposite foot they step in diagonal pairs
/// with the hind paws, as a trotting quadruped's do. A raised hand (a wave, a reach) keeps its
/// own velocity. `eh` `(batch, frames, E, 3)` are the human's end-effector positions, metres, and
/// `height` its standing height, metres.
pub fn gait_target(vh: &Tensor, eh: &Tensor, height: f64) -> Result<Tensor> {
    let _block = scope(Block::Losses);
    let t = eh.dim(1)?;
    // Per frame and hand, 0 hanging … 1 raised.
    let (low, span) = HAND_RAISED;
    let hands = (eh.narrow(1, 1, t - 1)?.narrow(2, 3, 2)?.narrow(3, 1, 1)? / height)?;
    let raised = ((hands - low)? / span)?.clamp(0.0, 1.0)?.detach();
    // Right hand ↔ left foot, left hand ↔ right foot.
    let feet = Tensor::cat(&[vh.narrow(2, 1, 1)?, vh.narrow(2, 0, 1)?], 2)?;
    let own = vh.narrow(2, 3, 2)?;
    let front = (feet.broadcast_mul(&raised.affine(-1.0, 1.0)?)? + own.broadcast_mul(&raised)?)?;
    Tensor::cat(&[vh.narrow(2, 0, 3)?, front], 2)
}

#[cfg(test)]
mod tests {
    use candle_core::Device;

    use super::*;

    #[test]
    fn hanging_hands_take_the_opposite_foot_and_raised_ones_keep_their_own() {
        // One window of 3 frames, 5 end effectors: the right hand (3) hangs at 0.4 h, the left
        // (4) is raised at 0.9 h. Velocities: effector k moves k + 1 along x.
        let h = 1.7;
        let mut pos = vec![0f32; 3 * 5 * 3];
        for f in 0..3 {
            pos[(f * 5 + 3) * 3 + 1] = (0.4 * h) as f32;
            pos[(f * 5 + 4) * 3 + 1] = (0.9 * h) as f32;
        }
        let eh = Tensor::from_vec(pos, (1, 3, 5, 3), &Device::Cpu).unwrap();
        let vel: Vec<f32> = (0..2 * 5)
            .flat_map(|i| [(i % 5 + 1) as f32, 0.0, 0.0])
            .collect();
        let vh = Tensor::from_vec(vel, (1, 2, 5, 3), &Device::Cpu).unwrap();
        let got = gait_target(&vh, &eh, h).unwrap();
        let x: Vec<f32> = got
            .narrow(3, 0, 1)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        // Feet and head unchanged; the right hand follows the left foot (1 → 2), the raised
        // left hand keeps its own (5).
        assert_eq!(x, vec![1.0, 2.0, 3.0, 2.0, 5.0, 1.0, 2.0, 3.0, 2.0, 5.0]);
    }

    #[test]
    fn the_posture_prior_scores_the_walks_shared_offset_and_nothing_else() {
        // Three clips of 2 frames, 2 slots × 1 channel; the second clip's last frame is padding,
        // the third clip does not walk.
        let dev = Device::Cpu;
        let x = |v: [f32; 12]| Tensor::from_vec(v.to_vec(), (3, 2, 2, 1), &dev).unwrap();
        let mask = Tensor::from_vec(vec![1f32, 1.0, 1.0, 0.0, 1.0, 1.0], (3, 2), &dev).unwrap();
        let target = |walking: [f32; 3], pose: [f32; 2]| PostureTarget {
            walking: Tensor::from_vec(walking.to_vec(), 3, &dev).unwrap(),
            pose: Tensor::from_vec(pose.to_vec(), (2, 1), &dev).unwrap(),
        };
        let walks = target([1.0, 1.0, 0.0], [0.0, 0.5]);
        let score = |t: &Tensor, g: &PostureTarget| {
            posture(t, &mask, g).unwrap().to_scalar::<f32>().unwrap()
        };
        // The walks hold slot 0 at +1 and slot 1 at the pose: (1² + 0²) / 2. The padded frame's
        // 100 and the third clip's 7 count for nothing.
        let held = x([
            1.0, 0.5, 1.0, 0.5, 1.0, 0.5, 100.0, 100.0, 7.0, 7.0, 7.0, 7.0,
        ]);
        assert!((score(&held, &walks) - 0.5).abs() < 1e-6);
        // One walk up where the other is down, around the pose: nothing to pay.
        let spread = x([
            1.0, -1.5, 1.0, -1.5, -2.0, 4.5, 9.0, 9.0, 7.0, 7.0, 7.0, 7.0,
        ]);
        assert!(score(&spread, &walks).abs() < 1e-6);
        // No walk in the batch: nothing at all.
        assert_eq!(score(&held, &target([0.0; 3], [0.0, 0.5])), 0.0);
        // The gradient reaches the features.
        let v = candle_core::Var::from_tensor(&held).unwrap();
        let grads = posture(v.as_tensor(), &mask, &walks)
            .unwrap()
            .backward()
            .unwrap();
        assert!(grads.get(v.as_tensor()).is_some());
    }
}

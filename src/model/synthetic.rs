//! Synthetic network inputs for tests and benchmarks: seeded noise tensors, a built-in
//! skeleton's kinematics, and batches of random motion, so the integration tests and
//! `cargo bench --bench model` build the same inputs from one place.

use candle_core::{DType, Result, Tensor};

use crate::motion::skeleton::PRIMAL_SLOTS;
use crate::motion::skeleton_file;

use super::network::{DomainBatch, Kinematic};

/// A tensor of `shape` with values uniform in [−1, 1) from a linear congruential generator
/// seeded with `seed` (the same seed, the same values).
pub fn noise(shape: &[usize], seed: u64) -> Result<Tensor> {
    let n: usize = shape.iter().product();
    let mut s = seed;
    let v: Vec<f32> = (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 33) as f64 / (1u64 << 31) as f64 * 2.0 - 1.0) as f32
        })
        .collect();
    Tensor::from_vec(v, shape, &super::device())
}

/// The kinematics of built-in skeleton `name` (identity feature statistics, height 1), its
/// joint count and its primal joints.
pub fn kinematic(name: &str) -> crate::error::Result<(Kinematic, usize, [usize; PRIMAL_SLOTS])> {
    let s = skeleton_file::builtin(name)?.skeleton;
    let j = s.len();
    let roles = s
        .roles()
        .ok_or_else(|| crate::error::Error::Argument(format!("skeleton '{name}' has no roles")))?;
    let offsets: Vec<f32> = s
        .joints()
        .iter()
        .flat_map(|x| x.offset.as_vec3().to_array())
        .collect();
    let ee: Vec<u32> = roles.end_effectors.iter().map(|e| e.0 as u32).collect();
    let dev = super::device();
    let ce = crate::error::ce;
    let k = Kinematic {
        parents: s.joints().iter().map(|x| x.parent.map(|p| p.0)).collect(),
        offsets: Tensor::from_vec(offsets, (j, 3), &dev).map_err(ce)?,
        end_effectors: Tensor::from_vec(ee, 5, &dev).map_err(ce)?,
        clearance: Tensor::zeros(5, DType::F32, &dev).map_err(ce)?,
        height: 1.0,
        root_height: 1.0,
        mean: Tensor::zeros((j + 1, 6), DType::F32, &dev).map_err(ce)?,
        std: Tensor::ones((j + 1, 6), DType::F32, &dev).map_err(ce)?,
    };
    Ok((k, j, roles.primal.map(|p| p.0)))
}

/// A batch of `b` random windows of `t` frames on a `j`-joint skeleton, the last `padded`
/// frames of the first window masked out, its noise seeded from `seed`.
pub fn domain_batch(j: usize, b: usize, t: usize, padded: usize, seed: u64) -> Result<DomainBatch> {
    let mut mask = vec![1f32; b * t];
    mask[t - padded.min(t)..t].iter_mut().for_each(|m| *m = 0.0);
    Ok(DomainBatch {
        x: noise(&[b, t, j + 1, 6], seed)?,
        mask: Tensor::from_vec(mask, (b, t), &super::device())?,
        offsets: noise(&[b, j + 1, 3], seed + 1)?,
        text: noise(&[b, 384], seed + 2)?,
    })
}

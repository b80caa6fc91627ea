//! Differentiable forward kinematics on tensors, for the end-effector velocity loss.
//!
//! Motion features are `(n, J+1, 6)` (denormalised: 6D local rotations, then the root slot
//! `(vx, y, vz)`, see [`crate::data::features`]); offsets `(J, 3)` metres. 6D → matrix by Gram–Schmidt on the two columns.
//! One fused op ([`super::fused::forward_kinematics`]) unless [`super::layers::composed`] asks
//! for this module's reference built from candle ops.

use candle_core::{Result, Tensor, D};

use super::kernels::kinematics::Chain;

/// Unit vectors along the last dimension.
fn normalise(v: &Tensor) -> Result<Tensor> {
    v.broadcast_div(&(v.sqr()?.sum_keepdim(D::Minus1)? + 1e-8)?.sqrt()?)
}

/// Cross product along the last dimension (size 3).
fn cross(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    let c = |t: &Tensor, i: usize| t.narrow(D::Minus1, i, 1);
    let (a0, a1, a2) = (c(a, 0)?, c(a, 1)?, c(a, 2)?);
    let (b0, b1, b2) = (c(b, 0)?, c(b, 1)?, c(b, 2)?);
    Tensor::cat(
        &[
            ((&a1 * &b2)? - (&a2 * &b1)?)?,
            ((&a2 * &b0)? - (&a0 * &b2)?)?,
            ((&a0 * &b1)? - (&a1 * &b0)?)?,
        ],
        D::Minus1,
    )
}

/// Rotation matrices `(…, 3, 3)` of 6D vectors `(…, 6)`: columns x, y, z.
pub fn sixd_to_matrix(v: &Tensor) -> Result<Tensor> {
    let x = normalise(&v.narrow(D::Minus1, 0, 3)?)?;
    let z = normalise(&cross(&x, &v.narrow(D::Minus1, 3, 3)?)?)?;
    let y = cross(&z, &x)?;
    Tensor::stack(&[&x, &y, &z], D::Minus1)
}

/// Joint positions `(n, J, 3)` of features `(n, J+1, 6)` on a skeleton with `parents` (parents
/// first) and `offsets` `(J, 3)`, each frame's root at `(0, y, 0)`.
pub fn positions(features: &Tensor, parents: &[Option<usize>], offsets: &Tensor) -> Result<Tensor> {
    if !super::layers::is_composed() {
        let chain = Chain {
            parents: parents.to_vec(),
            offsets: offsets.flatten_all()?.to_vec1()?,
        };
        return super::fused::forward_kinematics(features, chain);
    }
    let (n, slots, _) = features.dims3()?;
    let j = slots - 1;
    let rot = sixd_to_matrix(&features.narrow(1, 0, j)?)?; // (n, J, 3, 3)
    let height = features
        .narrow(1, j, 1)?
        .narrow(2, 1, 1)?
        .reshape((n, 1, 1))?;
    let zero = height.zeros_like()?;
    let root = Tensor::cat(&[&zero, &height, &zero], 1)?;
    let mut world: Vec<Tensor> = Vec::with_capacity(j);
    let mut pos: Vec<Tensor> = Vec::with_capacity(j);
    for (i, parent) in parents.iter().enumerate() {
        let local = rot.narrow(1, i, 1)?.squeeze(1)?;
        match parent {
            None => {
                world.push(local);
                pos.push(root.clone());
            }
            Some(p) => {
                let off = offsets
                    .narrow(0, i, 1)?
                    .reshape((1, 3, 1))?
                    .broadcast_as((n, 3, 1))?;
                pos.push((&pos[*p] + world[*p].matmul(&off.contiguous()?)?)?);
                world.push(world[*p].matmul(&local)?);
            }
        }
    }
    Tensor::stack(&pos, 1)?.squeeze(3)
}

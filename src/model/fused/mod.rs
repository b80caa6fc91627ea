//! candle ops with hand-written backward passes, over the kernels of [`super::kernels`]: a dense
//! layer, forward kinematics, and a whole transformer stack (sinusoidal positions, pre-norm blocks,
//! final norm) as one node of the autograd graph.
//!
//! - [`dense`]: a dense layer; [`spread`]: per-frame rows plus per-sequence rows, the input layers
//!   of the autoencoder without concatenating the offset features onto every frame.
//! - [`transformer`]: a whole stack. Its forward pass keeps its activations in the op and its
//!   backward pass uses them, so candle sees one node (and accumulates one gradient) per stack
//!   instead of about 60 per block.
//! - [`forward_kinematics`]: all frames' joint chains in one pass.
//! - [`inference`]: a scope in which they keep nothing for a backward pass.
//!
//! The model's layers choose these ops unless [`super::layers::composed`] asks for the reference
//! built from candle's primitive ops, which the tests compare them with.

use std::cell::Cell;
use std::time::Instant;

use candle_core::{bail, CpuStorage, CustomOp1, CustomOp3, Layout, Result, Shape, Storage, Tensor};

use super::kernels::dense;
use super::kernels::kinematics::{self, Chain};
use super::profile::{self, Block};

mod spread;
mod stack;

pub use spread::spread;
pub use stack::{transformer, StackShape};

thread_local! {
    static INFERENCE: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` with the fused ops in inference mode on this thread: they keep no activations for a
/// backward pass, and a transformer stack over many short sequences runs them through all its
/// blocks a few at a time ([`super::kernels::stack`]). A backward pass through an op made here
/// still works: it recomputes the activations.
pub fn inference<R>(f: impl FnOnce() -> R) -> R {
    super::with_flag(&INFERENCE, f)
}

/// Whether [`inference`] is in force on this thread.
pub(crate) fn is_inference() -> bool {
    INFERENCE.with(|c| c.get())
}

/// The contiguous `f32` data of a CPU storage.
pub(crate) fn slice<'a>(s: &'a CpuStorage, l: &Layout) -> Result<&'a [f32]> {
    let data = s.as_slice::<f32>()?;
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&data[a..b]),
        None => bail!("fused op: the input is not contiguous"),
    }
}

/// Runs `f` on the contiguous `f32` data of `t` (made contiguous first).
pub(crate) fn with_data<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
    let t = t.contiguous()?;
    let (st, l) = t.storage_and_layout();
    match &*st {
        Storage::Cpu(c) => Ok(f(slice(c, l)?)),
        _ => bail!("fused op: only the CPU is supported"),
    }
}

pub(crate) fn tensor(data: Vec<f32>, like: &Tensor) -> Result<Tensor> {
    Tensor::from_vec(data, like.shape(), like.device())
}

/// `y = x·wᵀ + b` over the last dimension of `x` `(…, in)`: `w` `(out, in)`, `b` `(out)` →
/// `(…, out)`.
pub fn dense(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
    x.contiguous()?.apply_op3(w, b, DenseOp(profile::current()))
}

struct DenseOp(Block);

impl CustomOp3 for DenseOp {
    fn name(&self) -> &'static str {
        "dense"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (x, w, b) = (slice(s1, l1)?, slice(s2, l2)?, slice(s3, l3)?);
        let (o, i) = (b.len(), w.len() / b.len().max(1));
        if l1.dims().last() != Some(&i) || w.len() != o * i {
            bail!(
                "dense: input {:?} does not fit weight {:?}",
                l1.dims(),
                l2.dims()
            );
        }
        let mut y = vec![0f32; x.len() / i * o];
        dense::forward(x, w, b, &mut y);
        let mut dims = l1.dims().to_vec();
        *dims.last_mut().expect("rank ≥ 1") = o;
        Ok((CpuStorage::F32(y), Shape::from(dims)))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let start = Instant::now();
        let o = b.elem_count();
        let (dw, db) = with_data(grad, |g| {
            with_data(x, |xs| {
                let (mut dw, mut db) = (vec![0f32; w.elem_count()], vec![0f32; o]);
                dense::backward_params(xs, g, &mut dw, &mut db);
                (dw, db)
            })
        })??;
        let dx = if x.track_op() {
            let dx = with_data(grad, |g| {
                with_data(w, |ws| {
                    let mut dx = vec![0f32; x.elem_count()];
                    dense::backward_input(g, ws, o, &mut dx);
                    dx
                })
            })??;
            Some(tensor(dx, x)?)
        } else {
            None
        };
        profile::backward(self.0, start);
        Ok((dx, Some(tensor(dw, w)?), Some(tensor(db, b)?)))
    }
}

/// Joint positions `(n, J, 3)` of features `(n, J+1, 6)` on `chain` (see
/// [`kinematics::positions`]).
pub fn forward_kinematics(features: &Tensor, chain: Chain) -> Result<Tensor> {
    features
        .contiguous()?
        .apply_op1(FkOp(chain, profile::current()))
}

struct FkOp(Chain, Block);

impl CustomOp1 for FkOp {
    fn name(&self) -> &'static str {
        "forward-kinematics"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let j = self.0.parents.len();
        let dims = l.dims();
        if dims.len() != 3 || dims[1] != j + 1 || dims[2] != 6 {
            bail!("forward kinematics: features {dims:?} do not fit {j} joints");
        }
        let mut out = vec![0f32; dims[0] * j * 3];
        kinematics::positions(slice(s, l)?, &self.0, &mut out);
        Ok((CpuStorage::F32(out), Shape::from((dims[0], j, 3))))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let start = Instant::now();
        let df = with_data(arg, |f| {
            with_data(grad, |g| {
                let mut df = vec![0f32; f.len()];
                kinematics::positions_backward(f, &self.0, g, &mut df);
                df
            })
        })??;
        profile::backward(self.1, start);
        Ok(Some(tensor(df, arg)?))
    }
}

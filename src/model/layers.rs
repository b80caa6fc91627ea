//! Transformer building blocks.
//!
//! Two paths compute the same function. The default runs each [`Transformer`] stack and each
//! [`Linear`] as one op with a hand-written backward pass ([`super::fused`]). The reference,
//! chosen inside [`composed`], builds layer norm, attention and GELU from candle's primitive ops
//! (candle-nn's fused `LayerNorm` and `softmax_last_dim` pass no gradient, see
//! `../shared/notes/machine.md` §3); tests compare the two, values and gradients.

use std::cell::Cell;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use candle_core::{DType, Device, Module, Result, Tensor, D};
use candle_nn::VarBuilder;

use super::fused::{self, StackShape};
use super::kernels::attention::Mask;

thread_local! {
    static COMPOSED: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` with every layer built on this thread taking the reference path of primitive
/// candle ops instead of the fused ops (for tests and benchmarks that compare the two).
pub fn composed<R>(f: impl FnOnce() -> R) -> R {
    super::with_flag(&COMPOSED, f)
}

/// Whether [`composed`] is in force on this thread.
pub(crate) fn is_composed() -> bool {
    COMPOSED.with(|c| c.get())
}

/// A dense layer `y = x·wᵀ + b` over the last dimension (weights named `weight` `(out, in)` and
/// `bias` `(out)`, as candle-nn's).
#[derive(Clone, Debug)]
pub struct Linear(candle_nn::Linear);

/// A [`Linear`] from `inputs` to `outputs` features under `vb`.
pub fn linear(inputs: usize, outputs: usize, vb: VarBuilder) -> Result<Linear> {
    candle_nn::linear(inputs, outputs, vb).map(Linear)
}

impl Linear {
    /// `(…, in)` → `(…, out)`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        match self.0.bias() {
            Some(b) if !is_composed() => fused::dense(x, self.0.weight(), b),
            _ => self.0.forward(x),
        }
    }

    /// The layer on `[spread(frames) | per_sequence]`, where the second part is the same for
    /// every frame: `frames` `(b, L, K, f)`, `per_sequence` `(b, S, c)` (the layer's inputs are
    /// `f + c`) → `(b, L·pool, S, out)`. Slot `s` of output frame `t` reads slot `map[s]` of
    /// frame `t / pool` (zeros where `None`). The fused path never builds the `(b, L·pool, S, f
    /// + c)` input.
    pub fn forward_spread(
        &self,
        frames: &Tensor,
        per_sequence: &Tensor,
        map: &[Option<usize>],
        pool: usize,
    ) -> Result<Tensor> {
        let (b, l, k, f) = frames.dims4()?;
        let (_, s, c) = per_sequence.dims3()?;
        let w = self.0.weight();
        match self.0.bias() {
            Some(bias) if !is_composed() => {
                let wx = w.narrow(1, 0, f)?.contiguous()?;
                let wc = w.narrow(1, f, c)?.contiguous()?;
                let none = bias.zeros_like()?;
                let fx = fused::dense(frames, &wx, &none)?;
                let u = fused::dense(per_sequence, &wc, bias)?;
                fused::spread(&fx, &u, map, pool)
            }
            _ => {
                let t = l * pool;
                let up = frames
                    .unsqueeze(2)?
                    .broadcast_as((b, l, pool, k, f))?
                    .reshape((b, t, k, f))?;
                let zero = Tensor::zeros((b, t, 1, f), DType::F32, frames.device())?;
                let index: Vec<u32> = map.iter().map(|m| m.unwrap_or(k) as u32).collect();
                let index = Tensor::from_vec(index, s, frames.device())?;
                let filled = Tensor::cat(&[&up, &zero], 2)?.index_select(&index, 2)?;
                let c4 = per_sequence.unsqueeze(1)?.broadcast_as((b, t, s, c))?;
                self.0
                    .forward(&Tensor::cat(&[&filled, &c4], 3)?.contiguous()?)
            }
        }
    }

    /// The weight `(out, in)` and the bias `(out)`.
    fn params(&self) -> Vec<Tensor> {
        let mut v = vec![self.0.weight().clone()];
        v.extend(self.0.bias().cloned());
        v
    }
}

/// Which keys each token of a sequence may attend to.
#[derive(Clone, Copy, Debug, Default)]
pub struct AttentionMask<'a> {
    /// Key validity `(batch, tokens)`, 1 valid and 0 padding; `None`: all valid.
    pub keys: Option<&'a Tensor>,
    /// Token i sees tokens `0..=i` only.
    pub causal: bool,
}

impl<'a> AttentionMask<'a> {
    /// Every token sees every token.
    pub const ALL: AttentionMask<'static> = AttentionMask {
        keys: None,
        causal: false,
    };

    /// Key padding of `keys` `(batch, tokens)`.
    pub fn padding(keys: &'a Tensor) -> AttentionMask<'a> {
        AttentionMask {
            keys: Some(keys),
            causal: false,
        }
    }

    /// The additive bias of the composed path, broadcastable to `(batch, heads, n, n)`.
    fn bias(&self, n: usize, device: &Device) -> Result<Option<Tensor>> {
        let pad = self.keys.map(padding_bias).transpose()?;
        Ok(match (self.causal, pad) {
            (false, pad) => pad,
            (true, None) => Some(causal_bias(n, device)?),
            (true, Some(pad)) => Some(causal_bias(n, device)?.broadcast_add(&pad)?),
        })
    }

    /// The mask of the fused kernels.
    fn kernel(&self) -> Result<Mask> {
        Ok(Mask {
            keys: self
                .keys
                .map(|k| k.to_dtype(DType::F32)?.flatten_all()?.to_vec1())
                .transpose()?,
            causal: self.causal,
        })
    }
}

/// Layer normalisation over the last dimension, from primitive ops.
#[derive(Clone, Debug)]
pub struct LayerNorm {
    weight: Tensor,
    bias: Tensor,
}

impl LayerNorm {
    /// A layer norm over `dim` features.
    pub fn new(dim: usize, vb: VarBuilder) -> Result<LayerNorm> {
        Ok(LayerNorm {
            weight: vb.get_with_hints(dim, "weight", candle_nn::Init::Const(1.0))?,
            bias: vb.get_with_hints(dim, "bias", candle_nn::Init::Const(0.0))?,
        })
    }

    /// The weight and the bias.
    fn params(&self) -> Vec<Tensor> {
        vec![self.weight.clone(), self.bias.clone()]
    }

    /// `(…, dim)` → `(…, dim)`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mean = x.mean_keepdim(D::Minus1)?;
        let centred = x.broadcast_sub(&mean)?;
        let var = centred.sqr()?.mean_keepdim(D::Minus1)?;
        let normed = centred.broadcast_div(&(var + 1e-5)?.sqrt()?)?;
        normed
            .broadcast_mul(&self.weight)?
            .broadcast_add(&self.bias)
    }
}

/// Multi-head self-attention with an additive mask.
#[derive(Clone, Debug)]
pub struct Attention {
    qkv: Linear,
    out: Linear,
    heads: usize,
}

impl Attention {
    /// Attention over `dim` features with `heads` heads (`dim` divisible by `heads`).
    pub fn new(dim: usize, heads: usize, vb: VarBuilder) -> Result<Attention> {
        Ok(Attention {
            qkv: linear(dim, 3 * dim, vb.pp("qkv"))?,
            out: linear(dim, dim, vb.pp("out"))?,
            heads,
        })
    }

    fn params(&self) -> Vec<Tensor> {
        [self.qkv.params(), self.out.params()].concat()
    }

    /// `x`: `(batch, tokens, dim)`; `bias`: additive, broadcastable to `(batch, heads, tokens,
    /// tokens)` (0 where attention is allowed, a large negative number where not).
    pub fn forward(&self, x: &Tensor, bias: Option<&Tensor>) -> Result<Tensor> {
        let (b, n, dim) = x.dims3()?;
        let dh = dim / self.heads;
        let qkv = self
            .qkv
            .forward(x)?
            .reshape((b, n, 3, self.heads, dh))?
            .permute((2, 0, 3, 1, 4))?;
        let q = qkv.get(0)?.contiguous()?;
        let k = qkv.get(1)?.contiguous()?;
        let v = qkv.get(2)?.contiguous()?;
        let mut scores = (q.matmul(&k.t()?)? / (dh as f64).sqrt())?;
        if let Some(bias) = bias {
            scores = scores.broadcast_add(bias)?;
        }
        let weights = candle_nn::ops::softmax(&scores, D::Minus1)?;
        let mixed = weights.matmul(&v)?.transpose(1, 2)?.reshape((b, n, dim))?;
        self.out.forward(&mixed)
    }

    /// Causal attention of one new token `x` `(batch, 1, dim)` over itself and the earlier
    /// tokens whose keys and values are in `cache` (`(batch, heads, tokens, dim / heads)` each,
    /// extended here): the last row of [`Attention::forward`] with a causal bias, without
    /// recomputing the earlier tokens.
    pub fn step(&self, x: &Tensor, cache: &mut Option<(Tensor, Tensor)>) -> Result<Tensor> {
        let (b, _, dim) = x.dims3()?;
        let dh = dim / self.heads;
        let qkv = self
            .qkv
            .forward(x)?
            .reshape((b, 1, 3, self.heads, dh))?
            .permute((2, 0, 3, 1, 4))?;
        let q = qkv.get(0)?.contiguous()?;
        let (k, v) = (qkv.get(1)?.contiguous()?, qkv.get(2)?.contiguous()?);
        let (k, v) = match cache.take() {
            Some((pk, pv)) => (Tensor::cat(&[&pk, &k], 2)?, Tensor::cat(&[&pv, &v], 2)?),
            None => (k, v),
        };
        let scores = (q.matmul(&k.t()?)? / (dh as f64).sqrt())?;
        let weights = candle_nn::ops::softmax(&scores, D::Minus1)?;
        let mixed = weights.matmul(&v)?.transpose(1, 2)?.reshape((b, 1, dim))?;
        *cache = Some((k, v));
        self.out.forward(&mixed)
    }
}

/// A pre-norm transformer layer: attention and a GELU feed-forward, each with a residual.
#[derive(Clone, Debug)]
pub struct Block {
    norm1: LayerNorm,
    attn: Attention,
    norm2: LayerNorm,
    ff1: Linear,
    ff2: Linear,
}

impl Block {
    /// A layer of width `dim`, `heads` heads and feed-forward width `4 × dim`.
    pub fn new(dim: usize, heads: usize, vb: VarBuilder) -> Result<Block> {
        Ok(Block {
            norm1: LayerNorm::new(dim, vb.pp("norm1"))?,
            attn: Attention::new(dim, heads, vb.pp("attn"))?,
            norm2: LayerNorm::new(dim, vb.pp("norm2"))?,
            ff1: linear(dim, 4 * dim, vb.pp("ff1"))?,
            ff2: linear(4 * dim, dim, vb.pp("ff2"))?,
        })
    }

    /// Parameters in the order of [`StackShape::param_lengths`].
    fn params(&self) -> Vec<Tensor> {
        [
            self.norm1.params(),
            self.attn.params(),
            self.norm2.params(),
            self.ff1.params(),
            self.ff2.params(),
        ]
        .concat()
    }

    /// `(batch, tokens, dim)` → same.
    pub fn forward(&self, x: &Tensor, bias: Option<&Tensor>) -> Result<Tensor> {
        let x = (x + self.attn.forward(&self.norm1.forward(x)?, bias)?)?;
        self.feed_forward(x)
    }

    fn feed_forward(&self, x: Tensor) -> Result<Tensor> {
        let h = self
            .ff2
            .forward(&self.ff1.forward(&self.norm2.forward(&x)?)?.gelu_erf()?)?;
        x + h
    }

    /// One new token `(batch, 1, dim)` under a causal mask, with the attention cache of this
    /// layer (see [`Attention::step`]).
    pub fn step(&self, x: &Tensor, cache: &mut Option<(Tensor, Tensor)>) -> Result<Tensor> {
        let x = (x + self.attn.step(&self.norm1.forward(x)?, cache)?)?;
        self.feed_forward(x)
    }
}

/// A stack of [`Block`]s with a final layer norm, sinusoidal positions added to its input.
#[derive(Clone, Debug)]
pub struct Transformer {
    blocks: Vec<Block>,
    norm: LayerNorm,
    shape: StackShape,
}

impl Transformer {
    /// `layers` blocks of width `dim`.
    pub fn new(dim: usize, heads: usize, layers: usize, vb: VarBuilder) -> Result<Transformer> {
        let blocks = (0..layers)
            .map(|i| Block::new(dim, heads, vb.pp(format!("block{i}"))))
            .collect::<Result<_>>()?;
        Ok(Transformer {
            blocks,
            norm: LayerNorm::new(dim, vb.pp("norm"))?,
            shape: StackShape { dim, heads, layers },
        })
    }

    /// `(batch, tokens, dim)` plus [`positions`] → same, attention restricted by `mask`.
    pub fn forward(&self, x: &Tensor, mask: &AttentionMask) -> Result<Tensor> {
        let (_, n, d) = x.dims3()?;
        if is_composed() {
            let x = x.broadcast_add(&positions(n, d, x.device())?)?;
            return self.forward_biased(&x, mask.bias(n, x.device())?.as_ref());
        }
        let mut params: Vec<Tensor> = self.blocks.iter().flat_map(Block::params).collect();
        params.extend(self.norm.params());
        let flat = params
            .iter()
            .map(|p| p.flatten_all())
            .collect::<Result<Vec<_>>>()?;
        let flat = Tensor::cat(&flat, 0)?;
        fused::transformer(x, &flat, self.shape, position_table(n, d), mask.kernel()?)
    }

    /// The composed stack on `x` with positions already added and an additive `bias`
    /// broadcastable to `(batch, heads, tokens, tokens)`.
    fn forward_biased(&self, x: &Tensor, bias: Option<&Tensor>) -> Result<Tensor> {
        let mut x = x.clone();
        for b in &self.blocks {
            x = b.forward(&x, bias)?;
        }
        self.norm.forward(&x)
    }
}

impl Transformer {
    /// One new token `(batch, 1, dim)` of a causal sequence: equal to the last row of
    /// [`Transformer::forward`] with a causal bias over all tokens so far. `caches` holds one
    /// entry per layer (start with `vec![None; layers]`).
    pub fn step(&self, x: &Tensor, caches: &mut [Option<(Tensor, Tensor)>]) -> Result<Tensor> {
        let mut x = x.clone();
        for (b, cache) in self.blocks.iter().zip(caches.iter_mut()) {
            x = b.step(&x, cache)?;
        }
        self.norm.forward(&x)
    }

    /// Number of layers.
    pub fn layers(&self) -> usize {
        self.blocks.len()
    }
}

/// Sinusoidal positions `(tokens × dim)`: sin on even features, cos on odd; built once per size.
fn position_table(tokens: usize, dim: usize) -> Arc<Vec<f32>> {
    type Tables = Mutex<HashMap<(usize, usize), Arc<Vec<f32>>>>;
    static TABLES: OnceLock<Tables> = OnceLock::new();
    let mut tables = TABLES
        .get_or_init(Default::default)
        .lock()
        .expect("position tables");
    let table = tables.entry((tokens, dim)).or_insert_with(|| {
        let mut data = vec![0f32; tokens * dim];
        for p in 0..tokens {
            for i in 0..dim {
                let rate = 1.0 / 10000f64.powf((2 * (i / 2)) as f64 / dim as f64);
                let a = p as f64 * rate;
                data[p * dim + i] = if i % 2 == 0 { a.sin() } else { a.cos() } as f32;
            }
        }
        Arc::new(data)
    });
    table.clone()
}

/// Sinusoidal positions `(tokens, dim)`: sin on even features, cos on odd.
pub fn positions(tokens: usize, dim: usize, device: &Device) -> Result<Tensor> {
    Tensor::from_vec(position_table(tokens, dim).to_vec(), (tokens, dim), device)
}

/// Additive key-padding bias `(batch, 1, 1, tokens)` from a `(batch, tokens)` mask of 1/0.
pub fn padding_bias(mask: &Tensor) -> Result<Tensor> {
    let (b, n) = mask.dims2()?;
    ((mask.to_dtype(DType::F32)? - 1.0)? * 1e9)?.reshape((b, 1, 1, n))
}

/// Additive causal bias `(tokens, tokens)`: token i sees tokens 0..=i.
pub fn causal_bias(tokens: usize, device: &Device) -> Result<Tensor> {
    let data: Vec<f32> = (0..tokens * tokens)
        .map(|k| if k % tokens > k / tokens { -1e9 } else { 0.0 })
        .collect();
    Tensor::from_vec(data, (tokens, tokens), device)
}

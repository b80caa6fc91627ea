//! Transformer building blocks written from ops that backpropagate.
//!
//! candle-nn's fused `LayerNorm` and `softmax_last_dim` pass no gradient (see
//! `../shared/notes/machine.md` §3), so layer norm and attention are built here from primitive ops;
//! `tests` asserts every parameter receives a gradient.

use candle_core::{DType, Device, Module, Result, Tensor, D};
use candle_nn::{linear, Linear, VarBuilder};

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

/// A stack of [`Block`]s with a final layer norm.
#[derive(Clone, Debug)]
pub struct Transformer {
    blocks: Vec<Block>,
    norm: LayerNorm,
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
        })
    }

    /// `(batch, tokens, dim)` → same; `bias` as in [`Attention::forward`].
    pub fn forward(&self, x: &Tensor, bias: Option<&Tensor>) -> Result<Tensor> {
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

/// Sinusoidal positions `(tokens, dim)`: sin on even features, cos on odd.
pub fn positions(tokens: usize, dim: usize, device: &Device) -> Result<Tensor> {
    let mut data = vec![0f32; tokens * dim];
    for p in 0..tokens {
        for i in 0..dim {
            let rate = 1.0 / 10000f64.powf((2 * (i / 2)) as f64 / dim as f64);
            let a = p as f64 * rate;
            data[p * dim + i] = if i % 2 == 0 { a.sin() } else { a.cos() } as f32;
        }
    }
    Tensor::from_vec(data, (tokens, dim), device)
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

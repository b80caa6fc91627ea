//! Where a training step's time goes, block by block (`cargo bench --bench model`).
//!
//! Off unless [`enable`] is called. When on, [`scope`] guards around each block of the network
//! add the block's forward wall time; the fused ops ([`super::fused`]) remember the block they
//! were built in and add their backward time to it. What a backward pass spends outside the
//! fused ops (candle's own nodes and its gradient accumulation) is the difference between its
//! wall time and the sum of the blocks: the bench reports it as autograd glue.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// A block of the network, as the bench reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Block {
    /// Offset encoding, the joint input layer and the per-frame joint transformer.
    JointEncoder,
    /// The temporal transformer of the encoder with its input and output layers.
    TemporalEncoder,
    /// Masked frame pooling, primal-joint selection and the latent layer.
    Pooling,
    /// The whole motion decoder.
    Decoder,
    /// The text decoder D_t.
    TextDecoder,
    /// The latent head E_t.
    LatentHead,
    /// Forward kinematics of the end-effector loss.
    Kinematics,
    /// Loss terms.
    Losses,
    /// Anything outside a scope.
    Other,
}

impl Block {
    /// Every block, in report order.
    pub const ALL: [Block; 9] = [
        Block::JointEncoder,
        Block::TemporalEncoder,
        Block::Pooling,
        Block::Decoder,
        Block::TextDecoder,
        Block::LatentHead,
        Block::Kinematics,
        Block::Losses,
        Block::Other,
    ];

    /// The report's name of the block.
    pub fn name(self) -> &'static str {
        match self {
            Block::JointEncoder => "joint encoder",
            Block::TemporalEncoder => "temporal encoder",
            Block::Pooling => "pooling",
            Block::Decoder => "decoder",
            Block::TextDecoder => "D_t",
            Block::LatentHead => "latent head",
            Block::Kinematics => "FK",
            Block::Losses => "losses",
            Block::Other => "other",
        }
    }
}

/// Seconds per block: forward, backward.
pub type Times = Vec<(Block, f64, f64)>;

static ENABLED: AtomicBool = AtomicBool::new(false);
static TIMES: Mutex<Vec<(Block, f64, f64)>> = Mutex::new(Vec::new());

thread_local! {
    static CURRENT: Cell<Block> = const { Cell::new(Block::Other) };
}

/// Starts (or stops) collecting times, process-wide.
pub fn enable(on: bool) {
    ENABLED.store(on, Ordering::Relaxed);
}

fn add(block: Block, forward: f64, backward: f64) {
    let mut t = TIMES.lock().expect("profile times");
    match t.iter_mut().find(|e| e.0 == block) {
        Some(e) => {
            e.1 += forward;
            e.2 += backward;
        }
        None => t.push((block, forward, backward)),
    }
}

/// The times collected since the last call, and a fresh start.
pub fn take() -> Times {
    std::mem::take(&mut *TIMES.lock().expect("profile times"))
}

/// The block the calling thread is in.
pub fn current() -> Block {
    CURRENT.with(|c| c.get())
}

/// Adds `seconds` of backward time to `block` (when enabled).
pub fn backward(block: Block, since: Instant) {
    if ENABLED.load(Ordering::Relaxed) {
        add(block, 0.0, since.elapsed().as_secs_f64());
    }
}

/// Marks the calling thread as in `block` until the guard drops, and adds the wall time to the
/// block's forward time (when enabled).
pub fn scope(block: Block) -> Scope {
    Scope {
        block,
        outer: CURRENT.with(|c| c.replace(block)),
        start: Instant::now(),
    }
}

/// See [`scope`].
pub struct Scope {
    block: Block,
    outer: Block,
    start: Instant,
}

impl Drop for Scope {
    fn drop(&mut self) {
        CURRENT.with(|c| c.set(self.outer));
        if ENABLED.load(Ordering::Relaxed) {
            add(self.block, self.start.elapsed().as_secs_f64(), 0.0);
        }
    }
}

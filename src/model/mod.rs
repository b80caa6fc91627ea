//! The OmniMotionGPT network in candle (paper §3.1–3.2): two joint-aware motion autoencoders
//! (human, animal), latent heads E_t into the text space, text decoders D_t, and the losses.
//!
//! - [`layers`]: dense layers, layer norm, attention and transformer blocks.
//! - [`fused`]: a transformer stack and a dense layer as single candle ops with hand-written
//!   backward passes, over the slice [`kernels`].
//! - [`autoencoder`]: the motion autoencoder with primal-joint pooling.
//! - [`text_decoder`]: D_t, teacher-forced and autoregressive.
//! - [`kinematics`]: differentiable FK for the end-effector loss.
//! - [`network`]: the whole model and its training losses (Eq. 1–6).
//! - [`features`]: clips to normalised network features and back.
//! - [`weights`]: building the network, seeded initialisation, loading a checkpoint's weights.
//! - [`profile`]: time per block of a training step, for the bench.
//! - [`library`]: the motion libraries a checkpoint ships (E_h / E_a latents with captions).
//! - [`synthetic`]: seeded random inputs for tests and benchmarks.

pub mod autoencoder;
pub mod features;
pub mod fused;
pub mod kernels;
pub mod kinematics;
pub mod layers;
pub mod library;
pub mod losses;
pub mod network;
pub mod profile;
pub mod synthetic;
pub mod text_decoder;
pub mod weights;

use std::cell::Cell;
use std::thread::LocalKey;

use serde::{Deserialize, Serialize};

/// Runs `f` with the thread-local `flag` set, and puts back what it was.
fn with_flag<R>(flag: &'static LocalKey<Cell<bool>>, f: impl FnOnce() -> R) -> R {
    let before = flag.with(|c| c.replace(true));
    let out = f();
    flag.with(|c| c.set(before));
    out
}

/// Runs `f` on a thread of rayon's pool, so the kernels' parallel loops inside start on a worker
/// instead of each being handed over from an outside thread and waited for: with one thread
/// every such hand-off is a wake-up, 11 % of a training step (`cargo bench --bench model`, 8 × 96
/// at `RAYON_NUM_THREADS=1`: 1013 / 956 → 887 / 854 ms). Thread-local switches
/// ([`layers::composed`], [`fused::inference`]) set outside do not reach `f`: set them inside.
pub fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}

/// The device networks are built on: the CPU (the fused kernels run on host memory). The one
/// place it is chosen; everything else takes it from the network it feeds
/// ([`network::Network::device`], the evaluator's) or from the tensors it is given.
pub fn device() -> candle_core::Device {
    candle_core::Device::Cpu
}

/// The latent head E_t's form. Config files spell it `"linear"` or `"mlp"`; anything else is an
/// error naming the file and line (a typo used to train the linear head silently).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeadKind {
    /// One linear map (the paper's choice).
    Linear,
    /// Linear → GELU → linear (ablation B).
    Mlp,
}

/// What the front paws of a translated animal follow in L_ee.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrontPaws {
    /// The human's hands (the paper's pairing of end effectors).
    #[default]
    Hands,
    /// The human foot on the other side while a hand hangs, the hand while it is raised.
    Gait,
}

/// Widths and depths of the network, and the loss weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Width of the joint tokens (paper: 16).
    pub joint_dim: usize,
    /// Width of the temporal transformer (paper: 256).
    pub temporal_dim: usize,
    /// Width of a primal slot of the latent, f_z (paper: 16).
    pub latent_dim: usize,
    /// Layers of each autoencoder transformer (paper: 2).
    pub layers: usize,
    /// Heads of the joint transformers.
    pub joint_heads: usize,
    /// Heads of the temporal transformers.
    pub temporal_heads: usize,
    /// Width of D_t (paper: 256).
    pub decoder_dim: usize,
    /// Heads of D_t.
    pub decoder_heads: usize,
    /// Layers of D_t (paper: 4).
    pub decoder_layers: usize,
    /// Longest clip in frames (paper: 196).
    pub max_frames: usize,
    /// Latent head E_t: `"linear"` (the paper's choice) or `"mlp"` (ablation B).
    pub latent_head: HeadKind,
    /// λ1: text similarity of each autoencoder's latent.
    pub lambda_clip: f64,
    /// λ2: reconstruction through D_t.
    pub lambda_trec: f64,
    /// λ3: latent consistency of the translated animal.
    pub lambda_cons: f64,
    /// λ4: text similarity of the human latent to the subject-swapped caption.
    pub lambda_clip_swap: f64,
    /// λ5: end-effector velocities, human vs translated animal, normalised by body height.
    pub lambda_ee: f64,
    /// λ5′: end-effector displacements from their mean pose (root-relative, ÷ body height),
    /// human vs translated animal (0 = off, as in the paper).
    #[serde(default)]
    pub lambda_ee_pos: f64,
    /// λ6: ground contact. Per frame, the soft minimum of the translated animal's front paws'
    /// heights and that of its hind paws (each above its rest clearance, ÷ body height) follow
    /// the human's lowest foot, and its root's height over rest follows the human's: a planted
    /// human keeps the animal standing on a front and a hind paw, a jumping one lifts both, a
    /// crouching one lowers it (0 = off, as in the paper).
    #[serde(default)]
    pub lambda_ground: f64,
    /// λ7: the posture prior ([`losses::posture`]): the translated walks' mean pose over a
    /// batch held at the animal data's mean walking pose (0 = off, as in the paper).
    #[serde(default)]
    pub lambda_posture: f64,
    /// What the translated animal's front paws follow in the end-effector velocity term:
    /// `"hands"` (the human's hands, the paper's pairing) or `"gait"` (the opposite foot while
    /// a hand hangs, the hand while it is raised; see [`losses::gait_target`]).
    #[serde(default)]
    pub front_paws: FrontPaws,
    /// Train the animal autoencoder, head and D_t only: no human data, no transfer (the
    /// "animal-only" baseline of the evaluation).
    #[serde(default)]
    pub animal_only: bool,
}

impl ModelConfig {
    /// The paper's widths (§5, Implementation details) and loss weights (1, 1, 0.1, 1, 100).
    pub fn paper() -> ModelConfig {
        ModelConfig {
            joint_dim: 16,
            temporal_dim: 256,
            latent_dim: 16,
            layers: 2,
            joint_heads: 4,
            temporal_heads: 8,
            decoder_dim: 256,
            decoder_heads: 8,
            decoder_layers: 4,
            max_frames: 196,
            latent_head: HeadKind::Linear,
            lambda_clip: 1.0,
            lambda_trec: 1.0,
            lambda_cons: 0.1,
            lambda_clip_swap: 1.0,
            lambda_ee: 100.0,
            lambda_ee_pos: 0.0,
            lambda_ground: 0.0,
            lambda_posture: 0.0,
            front_paws: FrontPaws::Hands,
            animal_only: false,
        }
    }

    /// Sized to train the shipped checkpoint on a 2-core CPU.
    pub fn default_cpu() -> ModelConfig {
        ModelConfig {
            layers: 1,
            temporal_dim: 96,
            temporal_heads: 4,
            decoder_dim: 96,
            decoder_heads: 4,
            decoder_layers: 2,
            ..ModelConfig::paper()
        }
    }

    /// Tiny, for smoke tests.
    pub fn smoke() -> ModelConfig {
        ModelConfig {
            joint_dim: 8,
            temporal_dim: 32,
            latent_dim: 8,
            layers: 1,
            joint_heads: 2,
            temporal_heads: 2,
            decoder_dim: 32,
            decoder_heads: 2,
            decoder_layers: 1,
            ..ModelConfig::paper()
        }
    }
}

//! The network on synthetic inputs: every parameter gets a gradient, padding does not change valid
//! frames, D_t is causal, and the tensor FK agrees with the library FK.

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use glam::{DQuat, DVec3};

use omg::data::features;
use omg::model::autoencoder::MotionAutoencoder;
use omg::model::kinematics;
use omg::model::network::{Batch, DomainBatch, Kinematic, Network};
use omg::model::synthetic;
use omg::model::text_decoder::TextDecoder;
use omg::model::ModelConfig;
use omg::motion::{fk, skeleton_file, Clip};

fn randn(shape: &[usize], seed: u64) -> Tensor {
    synthetic::noise(shape, seed).unwrap()
}

fn kinematic(name: &str) -> (Kinematic, usize, [usize; 7]) {
    synthetic::kinematic(name).unwrap()
}

fn domain(j: usize, b: usize, t: usize, seed: u64) -> DomainBatch {
    synthetic::domain_batch(j, b, t, 3, seed).unwrap()
}

/// The smoke-sized network (human-bandai and dog-mann) with its variables, and a random batch of
/// two windows a domain.
fn smoke_network() -> (VarMap, Network, Batch) {
    network(&ModelConfig::smoke())
}

/// The network of `cfg` (human-bandai and dog-mann) with its variables, and a random batch of
/// two windows a domain.
fn network(cfg: &ModelConfig) -> (VarMap, Network, Batch) {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    let (_, hj, hp) = kinematic("human-bandai");
    let (_, aj, ap) = kinematic("dog-mann");
    let net = Network::new(cfg, (hj, hp), (aj, ap), vb).unwrap();
    (varmap, net, random_batch(0))
}

/// A random batch of two windows a domain for that network, its values drawn from `seed`.
fn random_batch(seed: u64) -> Batch {
    let (hk, hj, _) = kinematic("human-bandai");
    let (ak, aj, _) = kinematic("dog-mann");
    Batch {
        human: domain(hj, 2, 16, seed + 1),
        animal: domain(aj, 2, 12, seed + 5),
        swapped_text: randn(&[2, 384], seed + 9),
        species_offsets: randn(&[2, aj + 1, 3], seed + 11),
        human_fk: hk,
        species_fk: ak,
        posture: None,
    }
}

#[test]
fn every_parameter_receives_a_gradient() {
    let (varmap, net, batch) = smoke_network();
    let (total, terms) = net.losses(&batch).unwrap();
    assert!(
        terms.total.is_finite() && terms.ee > 0.0 && terms.cons > 0.0,
        "{terms:?}"
    );
    let grads = total.backward().unwrap();
    let vars: Vec<(String, Var)> = varmap
        .data()
        .lock()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    assert!(vars.len() > 100);
    let mut missing = Vec::new();
    for (name, var) in &vars {
        let ok = grads
            .get(var)
            .map(|g| {
                g.abs()
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .to_scalar::<f32>()
                    .unwrap()
                    > 0.0
            })
            .unwrap_or(false);
        if !ok {
            missing.push(name.clone());
        }
    }
    missing.sort();
    assert!(missing.is_empty(), "no gradient for {missing:?}");
}

/// Losses and every parameter's gradient of `net` on `batch`, by variable name.
fn losses_and_gradients(
    varmap: &VarMap,
    net: &Network,
    batch: &Batch,
) -> (omg::model::network::Terms, Vec<(String, Vec<f32>)>) {
    let (total, terms) = net.losses(batch).unwrap();
    let grads = total.backward().unwrap();
    let g = omg::model::weights::sorted_vars(varmap)
        .into_iter()
        .map(|(name, var)| {
            let g = grads.get(&var).expect("gradient");
            (name, g.flatten_all().unwrap().to_vec1::<f32>().unwrap())
        })
        .collect();
    (terms, g)
}

#[test]
fn fused_layers_give_the_losses_and_gradients_of_the_composed_ones() {
    for cfg in [ModelConfig::smoke(), ModelConfig::default_cpu()] {
        let (varmap, net, batch) = network(&cfg);
        omg::model::weights::init_vars(&varmap, 17).unwrap();
        let (fast, gf) = losses_and_gradients(&varmap, &net, &batch);
        let (slow, gs) =
            omg::model::layers::composed(|| losses_and_gradients(&varmap, &net, &batch));
        let (a, b) = (
            serde_json::to_value(&fast).unwrap(),
            serde_json::to_value(&slow).unwrap(),
        );
        for (k, v) in a.as_object().unwrap() {
            let (x, y) = (v.as_f64().unwrap(), b[k].as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-4 * y.abs().max(1e-6),
                "{k}: fused {x}, composed {y}"
            );
        }
        for ((name, f), (_, s)) in gf.iter().zip(&gs) {
            let norm = s.iter().map(|v| v * v).sum::<f32>().sqrt();
            let diff = f
                .iter()
                .zip(s)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f32>()
                .sqrt();
            assert!(
                diff <= 1e-3 * norm + 1e-9,
                "{name}: gradient differs by {diff} (norm {norm})"
            );
        }
    }
}

/// The training step's buffers are kept from one step for the next with their old contents
/// (`kernels::pool`): a step run again, on those buffers, must give the same losses and
/// gradients bit for bit, so no kernel reads what an earlier step left behind.
#[test]
fn a_step_run_again_on_kept_buffers_gives_the_same_gradients_bit_for_bit() {
    let (varmap, net, batch) = network(&ModelConfig::default_cpu());
    omg::model::weights::init_vars(&varmap, 23).unwrap();
    let (first, g1) = losses_and_gradients(&varmap, &net, &batch);
    // A batch of other values in between leaves them in the kept buffers.
    let other = random_batch(100);
    let (between, _) = losses_and_gradients(&varmap, &net, &other);
    assert_ne!(between.total, first.total, "the batch in between differs");
    let (again, g2) = losses_and_gradients(&varmap, &net, &batch);
    assert_eq!(
        serde_json::to_value(&first).unwrap(),
        serde_json::to_value(&again).unwrap()
    );
    for ((name, a), (_, b)) in g1.iter().zip(&g2) {
        assert!(
            a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{name}: the gradient changed"
        );
    }
}

#[test]
fn the_loss_falls_when_one_batch_is_fitted_again_and_again() {
    let (varmap, net, batch) = smoke_network();
    let vars = omg::model::weights::sorted_vars(&varmap);
    let mut adam = omg::train::adam::Adam::new(
        vars,
        omg::train::adam::AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        },
    )
    .unwrap();
    let mut totals = Vec::new();
    for _ in 0..25 {
        let (total, terms) = net.losses(&batch).unwrap();
        totals.push(terms.total);
        adam.step(&total.backward().unwrap()).unwrap();
    }
    let (first, last) = (totals[0], *totals.last().unwrap());
    assert!(last < 0.7 * first, "loss {first} → {last}: {totals:?}");
}

#[test]
fn padding_does_not_change_valid_frames() {
    let cfg = ModelConfig::smoke();
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    let (_, j, p) = kinematic("dog-mann");
    let ae = MotionAutoencoder::new(j, p, &cfg, vb.pp("ae")).unwrap();
    let x = randn(&[1, 42, j + 1, 6], 3);
    let off = randn(&[1, j + 1, 3], 4);
    let c = ae.encode_offsets(&off).unwrap();
    let run = |t: usize| {
        let pad = Tensor::zeros((1, t - 42, j + 1, 6), DType::F32, &Device::Cpu).unwrap();
        let xp = Tensor::cat(&[&x, &(pad + 7.0).unwrap()], 1).unwrap();
        let mut m = vec![0f32; t];
        m[..42].iter_mut().for_each(|v| *v = 1.0);
        let mask = Tensor::from_vec(m, (1, t), &Device::Cpu).unwrap();
        let (z, lm) = ae.encode(&xp, &c, &mask).unwrap();
        let y = ae.decode(&z, &c, &mask).unwrap();
        (
            z.narrow(1, 0, 11).unwrap(),
            lm.narrow(1, 0, 11).unwrap(),
            y.narrow(1, 0, 42).unwrap(),
        )
    };
    let (z1, m1, y1) = run(44);
    let (z2, m2, y2) = run(96);
    let diff = |a: &Tensor, b: &Tensor| {
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    };
    assert!(
        diff(&z1, &z2) < 1e-5,
        "latent differs by {}",
        diff(&z1, &z2)
    );
    assert_eq!(diff(&m1, &m2), 0.0);
    assert!(
        diff(&y1, &y2) < 1e-4,
        "decoded motion differs by {}",
        diff(&y1, &y2)
    );
}

#[test]
fn text_decoder_is_causal_and_rolls_out() {
    let cfg = ModelConfig::smoke();
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    let dt = TextDecoder::new(&cfg, 384, vb).unwrap();
    let text = randn(&[1, 384], 1);
    let z = randn(&[1, 8, 7, cfg.latent_dim], 2);
    let mask = Tensor::ones((1, 8), DType::F32, &Device::Cpu).unwrap();
    let a = dt.forward(&text, &z, &mask).unwrap();
    // Change latent frames 5.. : outputs 0..=5 (which see frames < 5 and the text) stay.
    let z2 = Tensor::cat(
        &[
            &z.narrow(1, 0, 5).unwrap(),
            &randn(&[1, 3, 7, cfg.latent_dim], 9),
        ],
        1,
    )
    .unwrap();
    let b = dt.forward(&text, &z2, &mask).unwrap();
    let d = (a.narrow(1, 0, 6).unwrap() - b.narrow(1, 0, 6).unwrap())
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap();
    assert!(d.to_scalar::<f32>().unwrap() < 1e-6);
    let changed = (a.narrow(1, 6, 2).unwrap() - b.narrow(1, 6, 2).unwrap())
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap();
    assert!(changed.to_scalar::<f32>().unwrap() > 1e-4);
    let cached = dt.rollout(&text, 12).unwrap();
    assert_eq!(cached.dims(), &[1, 12, 7, cfg.latent_dim]);
    let full = dt.rollout_uncached(&text, 12).unwrap();
    let d = (cached - full).unwrap().abs().unwrap().max_all().unwrap();
    let d = d.to_scalar::<f32>().unwrap();
    assert!(
        d < 1e-4,
        "cached rollout differs from the full recompute by {d}"
    );
}

#[test]
fn tensor_fk_matches_library_fk() {
    let s = skeleton_file::builtin("dog-mann").unwrap().skeleton;
    let n = s.len();
    let rots: Vec<DQuat> = (0..2 * n)
        .map(|i| {
            DQuat::from_euler(
                glam::EulerRot::ZXY,
                0.3 * (i as f64).sin(),
                0.2 * (i as f64).cos(),
                0.1 * i as f64,
            )
        })
        .collect();
    let clip = Clip::new(
        20.0,
        n,
        vec![DVec3::new(0.1, 0.5, -0.2), DVec3::new(0.2, 0.4, 0.0)],
        rots,
    )
    .unwrap();
    let mut feats = Vec::new();
    for f in 0..2 {
        for slot in features::pack_frame(&clip, f) {
            feats.extend(slot.map(|v| v as f32));
        }
    }
    let (k, _, _) = kinematic("dog-mann");
    let x = Tensor::from_vec(feats, (2, n + 1, 6), &Device::Cpu).unwrap();
    let got = kinematics::positions(&x, &k.parents, &k.offsets)
        .unwrap()
        .to_vec3::<f32>()
        .unwrap();
    let want = fk::positions(&s, &clip);
    for f in 0..2 {
        for j in 0..n {
            let r = clip.root_translation()[f];
            let w = want[f * n + j] - DVec3::new(r.x, 0.0, r.z);
            let g = &got[f][j];
            let d = ((g[0] as f64 - w.x).powi(2)
                + (g[1] as f64 - w.y).powi(2)
                + (g[2] as f64 - w.z).powi(2))
            .sqrt();
            assert!(d < 1e-5, "frame {f} joint {j}: {d}");
        }
    }
}

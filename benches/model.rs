//! Training step time of the `default` and `paper` networks on synthetic batches (the dog and
//! Bandai skeletons, windows of the preset's crop length): the fused layers against the composed
//! reference of candle primitives in the same run, the split of a fused step into forward,
//! backward and Adam, and the time per block of the network. Then the inference time of
//! encoding, D_t and decoding one 196-frame clip, both ways, in inference mode and keeping the
//! activations, and by block.
//!
//! Run: `cargo bench --bench model [-- default|paper] [8|32|16] [fused]` (a preset, a batch size;
//! `fused`: skip the reference, to profile); `RAYON_NUM_THREADS=1` for one core. The
//! `paper` preset's batch of 256 does not fit this machine's time; it is measured at batch 16.

use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};

use omg::model::fused::inference;
use omg::model::layers::composed;
use omg::model::network::{Batch, Network};
use omg::model::on_pool;
use omg::model::profile::{self, Block};
use omg::model::synthetic;
use omg::model::weights::sorted_vars;
use omg::train::adam::{Adam, AdamConfig};
use omg::train::config::TrainConfig;

fn randn(shape: &[usize], seed: u64) -> Tensor {
    synthetic::noise(shape, seed).expect("tensor")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median forward, backward and Adam seconds of `n` steps after one warm-up.
fn steps(net: &Network, batch: &Batch, adam: &mut Adam, n: usize) -> [f64; 3] {
    let mut t = [Vec::new(), Vec::new(), Vec::new()];
    for i in 0..=n {
        if i == 1 {
            profile::take();
        }
        let t0 = Instant::now();
        let (total, _) = net.losses(batch).expect("losses");
        let t1 = Instant::now();
        let grads = total.backward().expect("backward");
        let t2 = Instant::now();
        adam.step(&grads).expect("adam");
        if i > 0 {
            t[0].push((t1 - t0).as_secs_f64());
            t[1].push((t2 - t1).as_secs_f64());
            t[2].push(t2.elapsed().as_secs_f64());
        }
    }
    t.map(median)
}

fn main() {
    let mut only: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let reference = !only.iter().any(|o| o == "fused");
    only.retain(|o| o != "fused");
    let sizes: Vec<usize> = only.iter().filter_map(|o| o.parse().ok()).collect();
    only.retain(|o| o.parse::<usize>().is_err());
    println!("threads: {}", rayon::current_num_threads());
    let (hk, hj, hp) = synthetic::kinematic("human-bandai").expect("skeleton");
    let (ak, aj, ap) = synthetic::kinematic("dog-mann").expect("skeleton");
    for (preset, batches, n) in [("default", vec![8, 32], 5), ("paper", vec![16], 2)] {
        if !only.is_empty() && !only.iter().any(|o| o == preset) {
            continue;
        }
        let cfg = TrainConfig::preset(preset).expect("preset");
        let t = cfg.crop_frames.div_ceil(4) * 4;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let net = Network::new(&cfg.model, (hj, hp), (aj, ap), vb).expect("network");
        let params: usize = varmap.all_vars().iter().map(|v| v.elem_count()).sum();
        let adam_cfg = AdamConfig {
            lr: 1e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        };
        let mut adam = Adam::new(sorted_vars(&varmap), adam_cfg).expect("adam");
        for b in batches {
            if !sizes.is_empty() && !sizes.contains(&b) {
                continue;
            }
            let batch = Batch {
                human: synthetic::domain_batch(hj, b, t, 0, 1).expect("batch"),
                animal: synthetic::domain_batch(aj, b, t, 0, 1).expect("batch"),
                swapped_text: randn(&[b, 384], 4),
                species_offsets: randn(&[b, aj + 1, 3], 5),
                human_fk: hk.clone(),
                species_fk: ak.clone(),
                posture: None,
            };
            profile::enable(true);
            let [f, bw, a] = on_pool(|| steps(&net, &batch, &mut adam, n));
            profile::enable(false);
            let blocks = profile::take();
            let fast = f + bw + a;
            let versus = match reference {
                true => {
                    let [cf, cb, ca] =
                        on_pool(|| composed(|| steps(&net, &batch, &mut adam, n.div_ceil(2))));
                    let slow = cf + cb + ca;
                    format!(
                        "composed reference {:.0} ms/step (forward {:.0}, backward {:.0}): {:.2}× faster",
                        slow * 1e3,
                        cf * 1e3,
                        cb * 1e3,
                        slow / fast
                    )
                }
                false => "composed reference not run".into(),
            };
            println!(
                "{preset} ({params} params), batch {b} × {t} frames: {:.2} steps/s, {:.1} windows/s; \
                 {:.0} ms/step = forward {:.0} + backward {:.0} + Adam {:.0}; {versus}",
                1.0 / fast,
                2.0 * b as f64 / fast,
                fast * 1e3,
                f * 1e3,
                bw * 1e3,
                a * 1e3,
            );
            // Per step: the profile summed n steps.
            let per = |s: f64| s / n as f64 * 1e3;
            let (mut sf, mut sb) = (0.0, 0.0);
            println!(
                "  {:<18} {:>10} {:>11} {:>7}",
                "block", "forward ms", "backward ms", "share"
            );
            for block in Block::ALL {
                if let Some(&(_, bf, bb)) = blocks.iter().find(|e| e.0 == block) {
                    let (bf, bb) = (per(bf), per(bb));
                    (sf, sb) = (sf + bf, sb + bb);
                    let share = (bf + bb) / (fast * 1e3) * 100.0;
                    println!("  {:<18} {bf:>10.1} {bb:>11.1} {share:>6.1}%", block.name());
                }
            }
            let glue_f = (f * 1e3 - sf).max(0.0);
            let glue_b = (bw * 1e3 - sb).max(0.0);
            let share = (glue_f + glue_b) / (fast * 1e3) * 100.0;
            println!(
                "  {:<18} {glue_f:>10.1} {glue_b:>11.1} {share:>6.1}%",
                "autograd glue"
            );
            println!(
                "  {:<18} {:>10} {:>11.1} {:>6.1}%",
                "optimizer",
                "",
                a * 1e3,
                a / fast * 100.0
            );
        }
        // Inference: encode a human clip, translate with the animal D_t, decode on the dog.
        let x = randn(&[1, 196, hj + 1, 6], 7);
        let mask = Tensor::ones((1, 196), DType::F32, &Device::Cpu).expect("t");
        let text = randn(&[1, 384], 10);
        let infer = || {
            let ch = net.human.ae.encode_offsets(&randn(&[1, hj + 1, 3], 8));
            let ca = net.animal.ae.encode_offsets(&randn(&[1, aj + 1, 3], 9));
            let (z, lm) = net
                .human
                .ae
                .encode(&x, &ch.expect("c"), &mask)
                .expect("encode");
            let za = net.animal.text.forward(&text, &z, &lm).expect("dt");
            net.animal
                .ae
                .decode(&za, &ca.expect("c"), &mask)
                .expect("decode");
        };
        let time = |f: &dyn Fn()| {
            f();
            median(
                (0..7)
                    .map(|_| {
                        let s = Instant::now();
                        f();
                        s.elapsed().as_secs_f64()
                    })
                    .collect(),
            )
        };
        let fast = inference(|| time(&infer));
        let kept = time(&infer);
        let versus = match reference {
            true => {
                let slow = composed(|| inference(|| time(&infer)));
                format!(
                    "composed reference {:.1} ms: {:.2}× faster",
                    slow * 1e3,
                    slow / fast
                )
            }
            false => "composed reference not run".into(),
        };
        println!(
            "{preset} inference, one 196-frame clip: {:.1} ms (keeping activations for a \
             backward pass: {:.1} ms); {versus}",
            fast * 1e3,
            kept * 1e3
        );
        // Where an inference goes: the profile of 7 more runs.
        profile::take();
        profile::enable(true);
        inference(|| (0..7).for_each(|_| infer()));
        profile::enable(false);
        for (block, f, _) in profile::take() {
            let ms = f / 7.0 * 1e3;
            println!(
                "  {:<18} {ms:>10.1} {:>6.1}%",
                block.name(),
                ms / (fast * 1e3) * 100.0
            );
        }
    }
}

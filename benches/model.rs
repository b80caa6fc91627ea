//! Training steps/s of the `default` and `paper` networks on synthetic batches (the dog and Bandai
//! skeletons, windows of the preset's crop length), and the inference time of encode + D_t +
//! decode for one 196-frame clip. Run: `cargo bench --bench model`; `RAYON_NUM_THREADS=1` for one
//! core. The `paper` preset's batch of 256 does not fit this machine's time; it is measured at
//! batch 16, stated in the output.

use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};

use omg::model::network::{Batch, DomainBatch, Kinematic, Network};
use omg::model::synthetic;
use omg::train::config::TrainConfig;

fn randn(shape: &[usize], seed: u64) -> Tensor {
    synthetic::noise(shape, seed).expect("tensor")
}

fn kin(name: &str) -> (Kinematic, usize, [usize; 7]) {
    synthetic::kinematic(name).expect("built-in skeleton")
}

fn domain(j: usize, b: usize, t: usize) -> DomainBatch {
    synthetic::domain_batch(j, b, t, 0, 1).expect("batch")
}

fn main() {
    println!("threads: {}", rayon::current_num_threads());
    for (preset, batch) in [("default", None), ("paper", Some(16))] {
        let cfg = TrainConfig::preset(preset).expect("preset");
        let b = batch.unwrap_or(cfg.batch);
        let t = cfg.crop_frames.div_ceil(4) * 4;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let (hk, hj, hp) = kin("human-bandai");
        let (ak, aj, ap) = kin("dog-mann");
        let net = Network::new(&cfg.model, (hj, hp), (aj, ap), vb).expect("network");
        let params: usize = varmap.all_vars().iter().map(|v| v.elem_count()).sum();
        let batch = Batch {
            human: domain(hj, b, t),
            animal: domain(aj, b, t),
            swapped_text: randn(&[b, 384], 4),
            species_offsets: randn(&[b, aj + 1, 3], 5),
            human_fk: hk,
            species_fk: ak,
        };
        let step = || {
            let (total, _) = net.losses(&batch).expect("losses");
            total.backward().expect("backward");
        };
        step();
        let n = 3;
        let start = Instant::now();
        for _ in 0..n {
            step();
        }
        let s = start.elapsed().as_secs_f64() / n as f64;
        println!(
            "{preset:<8} {params:>9} params, batch {b:>3} × {t} frames: {:.2} steps/s ({:.0} ms/step, {:.1} windows/s)",
            1.0 / s,
            s * 1e3,
            2.0 * b as f64 / s
        );
        // Inference: encode a human clip, translate with the animal D_t, decode on the dog.
        let (_, _, _) = kin("dog-mann");
        let x = randn(&[1, 196, hj + 1, 6], 7);
        let mask = Tensor::ones((1, 196), DType::F32, &Device::Cpu).expect("t");
        let ch = net
            .human
            .ae
            .encode_offsets(&randn(&[1, hj + 1, 3], 8))
            .expect("c");
        let ca = net
            .animal
            .ae
            .encode_offsets(&randn(&[1, aj + 1, 3], 9))
            .expect("c");
        let text = randn(&[1, 384], 10);
        let infer = || {
            let (z, lm) = net.human.ae.encode(&x, &ch, &mask).expect("encode");
            let za = net.animal.text.forward(&text, &z, &lm).expect("dt");
            net.animal.ae.decode(&za, &ca, &mask).expect("decode");
        };
        infer();
        let start = Instant::now();
        for _ in 0..5 {
            infer();
        }
        println!(
            "{preset:<8} inference, one 196-frame clip: {:.1} ms",
            start.elapsed().as_secs_f64() / 5.0 * 1e3
        );
    }
}

//! Checkpoints: raw weights, EMA weights (`model.safetensors`, what generation loads), optimizer
//! moments, the sampling state, the config, the dataset's skeletons and statistics, the JSONL log
//! and an SVG loss plot. Every file is written atomically.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use candle_core::Tensor;
use serde::{Deserialize, Serialize};

use crate::data::store::Dataset;
use crate::error::{ce, Error, Result};
use crate::io::atomic::write_atomic;
use crate::model::network::Terms;
use crate::motion::skeleton_file;
use crate::rng::Rng;

use super::adam::Adam;
use super::config::TrainConfig;
use super::LogLine;

#[derive(Serialize, Deserialize)]
struct State {
    step: usize,
    rng: Rng,
    config: TrainConfig,
}

/// What a resumed run continues from.
pub struct Resumed {
    /// The batch sampler's state.
    pub rng: Rng,
    /// The log so far.
    pub log: Vec<LogLine>,
}

fn save_tensors(map: &HashMap<String, Tensor>, path: &Path) -> Result<()> {
    let mut pairs: Vec<(&String, &Tensor)> = map.iter().collect();
    pairs.sort_by(|a, b| a.0.cmp(b.0));
    let bytes = safetensors::serialize(pairs, None)
        .map_err(|e| Error::invalid(path, format!("cannot serialise the tensors: {e}")))?;
    write_atomic(path, &bytes)
}

fn load_tensors(path: &Path) -> Result<HashMap<String, Tensor>> {
    candle_core::safetensors::load(path, &crate::model::device())
        .map_err(|e| Error::invalid(path, e.to_string()))
}

/// Writes the checkpoint of the current state into `dir`.
pub fn save(
    dir: &Path,
    cfg: &TrainConfig,
    dataset: &Dataset,
    adam: &Adam,
    ema: &HashMap<String, Tensor>,
    rng: &Rng,
    log: &[LogLine],
) -> Result<()> {
    std::fs::create_dir_all(dir.join("skeletons")).map_err(|e| Error::io(dir, e))?;
    let weights: HashMap<String, Tensor> = adam
        .vars()
        .iter()
        .map(|(n, v)| (n.clone(), v.as_tensor().clone()))
        .collect();
    save_tensors(&weights, &dir.join("weights.safetensors"))?;
    save_tensors(ema, &dir.join("model.safetensors"))?;
    save_tensors(&adam.state(), &dir.join("optimizer.safetensors"))?;
    let mut stats = HashMap::new();
    let dev = crate::model::device();
    for (name, d) in dataset.domains.iter() {
        let n = d.mean.len();
        let flat = |v: &[[f32; 6]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        stats.insert(
            format!("{name}.mean"),
            Tensor::from_vec(flat(&d.mean), (n, 6), &dev).map_err(ce)?,
        );
        stats.insert(
            format!("{name}.std"),
            Tensor::from_vec(flat(&d.std), (n, 6), &dev).map_err(ce)?,
        );
        let toml = skeleton_file::to_toml(&d.skeleton);
        write_atomic(
            &dir.join("skeletons").join(format!("{name}.toml")),
            toml.as_bytes(),
        )?;
    }
    save_tensors(&stats, &dir.join("stats.safetensors"))?;
    let state = State {
        step: adam.step,
        rng: rng.clone(),
        config: cfg.clone(),
    };
    write_atomic(
        &dir.join("state.json"),
        &serde_json::to_vec_pretty(&state).expect("state"),
    )?;
    write_atomic(
        &dir.join("config.json"),
        &serde_json::to_vec_pretty(cfg).expect("config"),
    )?;
    let mut jsonl = String::new();
    for l in log {
        jsonl.push_str(&serde_json::to_string(l).expect("log line"));
        jsonl.push('\n');
    }
    write_atomic(&dir.join("log.jsonl"), jsonl.as_bytes())?;
    write_atomic(&dir.join("loss.svg"), plot(log).as_bytes())
}

/// Sets the optimizer's variables to the exported weights (`model.safetensors`) of the checkpoint
/// in `dir`, for a fine-tune ([`super::Start::Init`]); every variable must be there with its
/// shape.
pub fn init(dir: &Path, adam: &Adam) -> Result<()> {
    let path = dir.join("model.safetensors");
    let weights = load_tensors(&path)?;
    for (name, var) in adam.vars() {
        let w = weights
            .get(name)
            .ok_or_else(|| Error::invalid(&path, format!("has no weight '{name}'")))?;
        if w.dims() != var.dims() {
            return Err(Error::invalid(
                &path,
                format!(
                    "weight '{name}' has shape {:?} where this config's network has {:?}",
                    w.dims(),
                    var.dims()
                ),
            ));
        }
        var.set(w).map_err(ce)?;
    }
    Ok(())
}

/// Restores a checkpoint into the optimizer's variables, its moments and the EMA.
pub fn load(
    dir: &Path,
    cfg: &TrainConfig,
    adam: &mut Adam,
    ema: &mut HashMap<String, Tensor>,
) -> Result<Resumed> {
    let state_path = dir.join("state.json");
    let text = std::fs::read_to_string(&state_path).map_err(|e| Error::io(&state_path, e))?;
    let state: State = serde_json::from_str(&text)
        .map_err(|e| Error::parse(&state_path, e.line(), e.to_string()))?;
    let mut saved = state.config.clone();
    saved.steps = cfg.steps;
    if &saved != cfg {
        return Err(Error::invalid(
            &state_path,
            "the checkpoint was trained with another config (only steps may change on --resume)",
        ));
    }
    let weights = load_tensors(&dir.join("weights.safetensors"))?;
    for (name, var) in adam.vars() {
        let w = weights
            .get(name)
            .ok_or_else(|| Error::invalid(dir, format!("checkpoint lacks weight '{name}'")))?;
        var.set(w).map_err(ce)?;
    }
    adam.load_state(
        &load_tensors(&dir.join("optimizer.safetensors"))?,
        state.step,
    )
    .map_err(ce)?;
    *ema = load_tensors(&dir.join("model.safetensors"))?;
    let log_path = dir.join("log.jsonl");
    let log_text = std::fs::read_to_string(&log_path).unwrap_or_default();
    let log = log_text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(serde_json::from_str)
        .collect::<std::result::Result<Vec<LogLine>, _>>()
        .map_err(|e| Error::invalid(&log_path, e.to_string()))?;
    Ok(Resumed {
        rng: state.rng,
        log,
    })
}

/// An SVG plot of every loss term against the step (log scale).
pub fn plot(log: &[LogLine]) -> String {
    const W: f64 = 720.0;
    const H: f64 = 360.0;
    let keys = Terms::default().named().map(|(k, _)| k);
    let colours: [&str; Terms::COUNT] = [
        "#000", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
        "#7f7f7f", "#17becf", "#bcbd22", "#aec7e8", "#98df8a",
    ];
    let mut svg = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
    let values = |k: &str| -> Vec<(f64, f64)> {
        log.iter()
            .filter_map(|l| {
                let (_, v) = l.terms.named().into_iter().find(|(name, _)| *name == k)?;
                Some((l.step as f64, v as f64))
            })
            .filter(|(_, v)| *v > 0.0)
            .collect()
    };
    let all: Vec<(f64, f64)> = keys.iter().flat_map(|k| values(k)).collect();
    if all.is_empty() {
        svg.push_str("</svg>\n");
        return svg;
    }
    let max_step = all.iter().map(|p| p.0).fold(1.0, f64::max);
    let (lo, hi) = all.iter().fold((f64::MAX, f64::MIN), |(a, b), p| {
        (a.min(p.1.log10()), b.max(p.1.log10()))
    });
    let (lo, hi) = (lo.floor(), hi.ceil().max(lo.floor() + 1.0));
    let x = |s: f64| 60.0 + s / max_step * (W - 180.0);
    let y = |v: f64| 20.0 + (hi - v.log10()) / (hi - lo) * (H - 50.0);
    for e in (lo as i32)..=(hi as i32) {
        let yy = y(10f64.powi(e));
        let _ = writeln!(svg, "<line x1=\"60\" x2=\"{}\" y1=\"{yy:.1}\" y2=\"{yy:.1}\" stroke=\"#ddd\"/><text x=\"5\" y=\"{:.1}\">1e{e}</text>", W - 120.0, yy + 4.0);
    }
    let _ = writeln!(
        svg,
        "<text x=\"60\" y=\"{}\">step (max {max_step})</text>",
        H - 8.0
    );
    for (i, k) in keys.iter().enumerate() {
        let pts: Vec<String> = values(k)
            .iter()
            .map(|(s, v)| format!("{:.1},{:.1}", x(*s), y(*v)))
            .collect();
        if pts.is_empty() {
            continue;
        }
        let _ = writeln!(
            svg,
            "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\" points=\"{}\"/>",
            colours[i],
            pts.join(" ")
        );
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"{}\" fill=\"{}\">{k}</text>",
            W - 110.0,
            30 + 16 * i,
            colours[i]
        );
    }
    svg.push_str("</svg>\n");
    svg
}

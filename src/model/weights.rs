//! Building the network on a variable map and filling it: seeded initialisation for training,
//! a checkpoint's weights for inference.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};

use crate::error::{ce, Error, Result};
use crate::motion::Skeleton;
use crate::rng::Rng;

use super::network::Network;
use super::ModelConfig;
use crate::motion::skeleton::PRIMAL_SLOTS;

/// The network of `cfg` for `human` and `animal` skeletons on a fresh variable map, initialised
/// from `seed`: weight matrices uniform in ±1/√fan_in, biases zero, norm scales one.
pub fn build_network(
    cfg: &ModelConfig,
    seed: u64,
    human: &Skeleton,
    animal: &Skeleton,
) -> Result<(VarMap, Network)> {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &super::device());
    let shape = |s: &Skeleton| -> Result<(usize, [usize; PRIMAL_SLOTS])> {
        let roles = s.roles().ok_or_else(|| Error::Skeleton {
            skeleton: s.name().to_string(),
            message: "training needs primal joints".into(),
        })?;
        Ok((s.len(), roles.primal.map(|j| j.0)))
    };
    let net = Network::new(cfg, shape(human)?, shape(animal)?, vb).map_err(ce)?;
    init_vars(&varmap, seed)?;
    Ok((varmap, net))
}

/// Seeded initialisation of every variable of `varmap`: weight matrices uniform in ±1/√fan_in,
/// biases zero, other vectors (norm scales) one.
pub fn init_vars(varmap: &VarMap, seed: u64) -> Result<()> {
    let mut rng = Rng(seed);
    for (name, var) in sorted_vars(varmap) {
        let dims = var.dims().to_vec();
        let n: usize = dims.iter().product();
        let values: Vec<f32> = if name.ends_with("bias") {
            vec![0.0; n]
        } else if dims.len() == 1 {
            vec![1.0; n]
        } else {
            let bound = 1.0 / (dims[dims.len() - 1] as f64).sqrt();
            (0..n)
                .map(|_| (rng.unit() * 2.0 - 1.0) * bound)
                .map(|v| v as f32)
                .collect()
        };
        var.set(&Tensor::from_vec(values, dims, var.device()).map_err(ce)?)
            .map_err(ce)?;
    }
    Ok(())
}

/// Sets every variable of `varmap` from `weights` (a checkpoint's `model.safetensors`, read
/// from `origin`).
pub fn set_weights(
    varmap: &VarMap,
    weights: &HashMap<String, Tensor>,
    origin: &Path,
) -> Result<()> {
    for (name, var) in sorted_vars(varmap) {
        let w = weights.get(&name).ok_or_else(|| {
            Error::invalid(
                origin,
                format!("no tensor '{name}' (a checkpoint of another config?)"),
            )
        })?;
        var.set(w)
            .map_err(|e| Error::invalid(origin, format!("tensor '{name}' does not fit: {e}")))?;
    }
    Ok(())
}

/// Variables by name, sorted.
pub fn sorted_vars(varmap: &VarMap) -> Vec<(String, Var)> {
    let data = varmap.data().lock().expect("var map lock");
    let mut v: Vec<(String, Var)> = data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

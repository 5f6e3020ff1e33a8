//! Weights as bytes: what crosses processes and lands in checkpoint files, for every network of
//! the crate.

use std::collections::HashMap;
use std::io::Cursor;

use tch::{Device, Kind, Tensor, nn};

use crate::error::QNetError;

/// The variables of `vs` in tch's VarStore stream format (a libtorch archive of named tensors).
pub(crate) fn to_bytes(vs: &nn::VarStore) -> Result<Vec<u8>, QNetError> {
    let mut bytes = Vec::new();
    vs.save_to_stream(&mut bytes)?;
    Ok(bytes)
}

/// Replaces the variables of `vs` with [`to_bytes`] output. All or nothing: bytes that do not
/// parse, or hold a tensor too many, too few, or of another name, shape or kind, leave `vs`
/// unchanged and are an error.
pub(crate) fn load_bytes(vs: &nn::VarStore, bytes: &[u8]) -> Result<(), QNetError> {
    let loaded =
        Tensor::load_multi_from_stream_with_device(Cursor::new(bytes.to_vec()), Device::Cpu)?;
    let mut by_name = HashMap::with_capacity(loaded.len());
    for (name, tensor) in loaded {
        if by_name.insert(name.clone(), tensor).is_some() {
            return Err(QNetError::Weights(format!("tensor {name} appears twice")));
        }
    }
    let variables = vs.variables();
    if let Some(extra) = by_name.keys().find(|n| !variables.contains_key(*n)) {
        return Err(QNetError::Weights(format!("unexpected tensor {extra}")));
    }
    let mut pairs = Vec::with_capacity(variables.len());
    for (name, var) in variables {
        let Some(src) = by_name.remove(&name) else {
            return Err(QNetError::Weights(format!("missing tensor {name}")));
        };
        let (want, got) = (var.size(), src.size());
        if want != got {
            return Err(QNetError::Weights(format!(
                "{name} has shape {got:?}, expected {want:?}"
            )));
        }
        let kind = src.f_kind()?;
        if kind != Kind::Float {
            return Err(QNetError::Weights(format!(
                "{name} is {kind:?}, expected Float"
            )));
        }
        pairs.push((var, src));
    }
    tch::no_grad(|| {
        for (mut var, src) in pairs {
            var.f_copy_(&src)?;
        }
        Ok(())
    })
}

//! A network's tensors as PyTorch's `state_dict` holds them: parameters, and BatchNorm's
//! `running_mean`, `running_var` and `num_batches_tracked` buffers.

use ndarray::Array1;

use super::params::{qualified, Params};
use super::serialize::{Loaded, SerializeError, TensorData};
use super::{BatchNorm1d, Real};

/// Every tensor, named as PyTorch names it.
pub fn state_dict<T: Real>(params: &Params<T>, batch_norms: &[&BatchNorm1d<T>]) -> Vec<TensorData> {
    let mut out: Vec<TensorData> = params
        .specs()
        .iter()
        .map(|s| TensorData::new(s.name.clone(), &s.shape, &s.logical(params.values())))
        .collect();
    for bn in batch_norms {
        let n = bn.features();
        out.push(TensorData::new(
            qualified(&bn.name, "running_mean"),
            &[n],
            bn.running_mean.as_slice().expect("contiguous"),
        ));
        out.push(TensorData::new(
            qualified(&bn.name, "running_var"),
            &[n],
            bn.running_var.as_slice().expect("contiguous"),
        ));
        out.push(TensorData::scalar_i64(
            qualified(&bn.name, "num_batches_tracked"),
            bn.num_batches_tracked as i64,
        ));
    }
    out
}

/// How strictly a file must match the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Match {
    /// Every tensor of the file (under the prefix) must belong to the network, as PyTorch's
    /// `load_state_dict(strict=True)`; `num_batches_tracked` may be absent.
    Strict,
    /// Tensors of the file the network does not have are ignored.
    Subset,
}

/// Loads every parameter and buffer from `file` (names under `prefix`), checking each one's
/// presence, dtype and shape first: on any error nothing is changed.
pub fn load_state_dict<T: Real>(
    params: &mut Params<T>,
    batch_norms: &mut [&mut BatchNorm1d<T>],
    file: &Loaded,
    prefix: &str,
    matching: Match,
) -> Result<(), SerializeError> {
    let mut values = params.values().to_vec();
    let mut expected: Vec<String> = Vec::new();
    for spec in params.specs() {
        let name = format!("{prefix}{}", spec.name);
        let data = file.tensor::<T>(&name, &spec.shape)?;
        spec.store(&mut values, &data);
        expected.push(name);
    }
    let mut stats = Vec::with_capacity(batch_norms.len());
    for bn in batch_norms.iter() {
        let n = bn.features();
        let mean = format!("{prefix}{}", qualified(&bn.name, "running_mean"));
        let var = format!("{prefix}{}", qualified(&bn.name, "running_var"));
        let count = format!("{prefix}{}", qualified(&bn.name, "num_batches_tracked"));
        let running_mean = file.tensor::<T>(&mean, &[n])?;
        let running_var = file.tensor::<T>(&var, &[n])?;
        if let Some((i, _)) = running_var
            .iter()
            .enumerate()
            .find(|(_, v)| v.is_nan() || v.as_f64() < 0.0)
        {
            return Err(file.invalid(format!(
                "tensor '{var}' has a negative or NaN variance at {i}"
            )));
        }
        let tracked = file.optional_i64(&count)?;
        if tracked.is_some_and(|t| t < 0) {
            return Err(file.invalid(format!("tensor '{count}' is negative")));
        }
        expected.extend([mean, var, count]);
        stats.push((running_mean, running_var, tracked));
    }
    if matching == Match::Strict {
        if let Some(extra) = file
            .names()
            .into_iter()
            .find(|n| n.starts_with(prefix) && !expected.contains(n))
        {
            return Err(file.invalid(format!("tensor '{extra}' does not belong to this network")));
        }
    }
    if let Some((i, _)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        let name = params
            .specs()
            .iter()
            .find(|s| s.range().contains(&i))
            .map_or("?", |s| s.name.as_str());
        return Err(file.invalid(format!("tensor '{prefix}{name}' holds a non-finite value")));
    }
    params.values_mut().copy_from_slice(&values);
    for (bn, (mean, var, tracked)) in batch_norms.iter_mut().zip(stats) {
        bn.running_mean = Array1::from(mean);
        bn.running_var = Array1::from(var);
        if let Some(t) = tracked {
            bn.num_batches_tracked = t as u64;
        }
    }
    Ok(())
}

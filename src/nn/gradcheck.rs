//! Central finite differences in f64, for checking hand-written backward passes.
//!
//! The five-point central stencil (error O(h^4)) rather than the two-point one: the study's
//! small initial weights (U(+-1.5e-3) in front of a batch-norm) make the loss curve on the
//! scale of the weights themselves, where the two-point stencil's O(h^2) error shows.

use ndarray::Array2;

use super::params::TensorSpec;
use crate::rng::Pcg64;
use rand::Rng;

pub const STEP: f64 = 4e-6;

/// d loss / d x_i by central differences, for every i (or only `indices` when given).
pub fn numeric(
    x: &[f64],
    indices: Option<&[usize]>,
    mut loss: impl FnMut(&[f64]) -> f64,
) -> Vec<(usize, f64)> {
    let mut probe = x.to_vec();
    let all: Vec<usize>;
    let indices = match indices {
        Some(i) => i,
        None => {
            all = (0..x.len()).collect();
            &all
        }
    };
    indices
        .iter()
        .map(|&i| {
            let keep = probe[i];
            let mut at = |offset: f64| {
                probe[i] = keep + offset;
                loss(&probe)
            };
            let (p2, p1, m1, m2) = (at(2.0 * STEP), at(STEP), at(-STEP), at(-2.0 * STEP));
            probe[i] = keep;
            (i, (-p2 + 8.0 * p1 - 8.0 * m1 + m2) / (12.0 * STEP))
        })
        .collect()
}

/// Largest |a - n| / max(|a|, |n|, floor) over the checked coordinates. The floor (1e-4 of
/// the largest gradient magnitude) keeps coordinates whose true gradient is ~0 from turning
/// round-off into huge relative errors.
pub fn max_relative_error(analytic: &[f64], numeric: &[(usize, f64)]) -> f64 {
    let scale = numeric
        .iter()
        .map(|(_, n)| n.abs())
        .fold(0.0f64, f64::max)
        .max(1e-12);
    numeric
        .iter()
        .map(|&(i, n)| {
            let a = analytic[i];
            (a - n).abs() / a.abs().max(n.abs()).max(1e-4 * scale)
        })
        .fold(0.0, f64::max)
}

pub fn random_matrix(rows: usize, cols: usize, rng: &mut Pcg64) -> Array2<f64> {
    Array2::from_shape_fn((rows, cols), |_| rng.random_range(-1.0..1.0))
}

/// Indices spread over a long parameter vector: `count` draws over the tensors' elements
/// (`specs`, in order, the gaps between tensors left out), as buffer indices.
pub fn sample_indices(specs: &[TensorSpec], count: usize, rng: &mut Pcg64) -> Vec<usize> {
    let len: usize = specs.iter().map(TensorSpec::len).sum();
    let at = |mut q: usize| {
        for spec in specs {
            if q < spec.len() {
                return spec.offset + q;
            }
            q -= spec.len();
        }
        unreachable!("an element index below the elements' count")
    };
    if len <= count {
        return (0..len).map(at).collect();
    }
    let mut idx: Vec<usize> = (0..count).map(|_| at(rng.random_range(0..len))).collect();
    idx.sort_unstable();
    idx.dedup();
    idx
}

//! Initialisers, every draw from an explicit seeded generator.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::params::{Params, Slot1, Slot2};
use super::Real;
use crate::rng::Pcg64;

/// Uniform in [low, high) for every element of a slice, in order.
pub fn uniform<T: Real>(values: &mut [T], low: f64, high: f64, rng: &mut Pcg64) {
    for v in values {
        *v = T::of(rng.random_range(low..high));
    }
}

/// Uniform draws into each of `params`' tensors in turn, none into the gaps between them
/// (each tensor starts a cache line): what the tests spread over a whole network.
#[cfg(test)]
pub fn uniform_tensors<T: Real>(params: &mut Params<T>, low: f64, high: f64, rng: &mut Pcg64) {
    let ranges: Vec<_> = params.specs().iter().map(|s| s.range()).collect();
    for range in ranges {
        uniform(&mut params.values_mut()[range], low, high, rng);
    }
}

pub fn constant<T: Real>(values: &mut [T], value: f64) {
    values.fill(T::of(value));
}

/// Normal with mean 0 and the given standard deviation.
pub fn normal<T: Real>(values: &mut [T], std: f64, rng: &mut Pcg64) {
    let dist = Normal::new(0.0, std).expect("a finite, non-negative standard deviation");
    for v in values {
        *v = T::of(dist.sample(rng));
    }
}

/// PyTorch's `nn.Linear` default: weight and bias U(-1/sqrt(fan_in), 1/sqrt(fan_in))
/// (kaiming_uniform with a = sqrt(5) comes to that bound for the weight).
pub fn torch_linear_default<T: Real>(
    params: &mut Params<T>,
    weight: Slot2,
    bias: Slot1,
    rng: &mut Pcg64,
) {
    let bound = 1.0 / (weight.cols as f64).sqrt();
    let values = params.values_mut();
    uniform_in_order(weight, values, -bound, bound, rng);
    uniform(
        &mut values[bias.offset..bias.offset + bias.len],
        -bound,
        bound,
        rng,
    );
}

/// Xavier (Glorot) normal: std = sqrt(2 / (fan_in + fan_out)).
pub fn xavier_normal<T: Real>(params: &mut Params<T>, weight: Slot2, rng: &mut Pcg64) {
    let std = (2.0 / (weight.rows + weight.cols) as f64).sqrt();
    let dist = Normal::new(0.0, std).expect("a finite, non-negative standard deviation");
    for v in weight.view_mut(params.values_mut()).iter_mut() {
        *v = T::of(dist.sample(rng));
    }
}

/// Uniform draws into a matrix in PyTorch's element order (row-major `[out, in]`), whatever
/// its storage: the same seed gives the same weights either way.
fn uniform_in_order<T: Real>(slot: Slot2, values: &mut [T], low: f64, high: f64, rng: &mut Pcg64) {
    for v in slot.view_mut(values).iter_mut() {
        *v = T::of(rng.random_range(low..high));
    }
}

pub fn slot2_uniform<T: Real>(
    params: &mut Params<T>,
    slot: Slot2,
    low: f64,
    high: f64,
    rng: &mut Pcg64,
) {
    uniform_in_order(slot, params.values_mut(), low, high, rng);
}

pub fn slot1_constant<T: Real>(params: &mut Params<T>, slot: Slot1, value: f64) {
    let values = params.values_mut();
    constant(&mut values[slot.offset..slot.offset + slot.len], value);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torch_default_bounds_and_xavier_spread() {
        let mut p = Params::<f64>::new();
        let w = p.add_matrix("w", 300, 400);
        let b = p.add_vector("b", 300);
        let mut rng = Pcg64::for_purpose(1, 2);
        torch_linear_default(&mut p, w, b, &mut rng);
        let bound = 1.0 / 20.0;
        assert!(p.values().iter().all(|v| v.abs() <= bound));
        let max = p.values().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(max > 0.99 * bound);

        xavier_normal(&mut p, w, &mut rng);
        let ws = &p.values()[..300 * 400];
        let var = ws.iter().map(|v| v * v).sum::<f64>() / ws.len() as f64;
        let expect = 2.0 / 700.0;
        assert!(
            (var / expect - 1.0).abs() < 0.02,
            "variance {var} vs {expect}"
        );
    }

    #[test]
    fn same_seed_same_weights() {
        let make = || {
            let mut p = Params::<f32>::new();
            let w = p.add_matrix("w", 4, 5);
            let b = p.add_vector("b", 4);
            torch_linear_default(&mut p, w, b, &mut Pcg64::for_purpose(9, 9));
            p
        };
        assert_eq!(make(), make());
    }
}

//! What a product's speed is judged against: the multiply-adds asked for on a thread, and
//! the core's own multiply-add peak, measured (a shared host's clock moves from minute to
//! minute, so a data sheet's figure would not be the one the products ran at).

use std::cell::Cell;
use std::time::Instant;

use crate::nn::kernel::Kernel;

thread_local! {
    /// The multiply-adds of every product this thread has asked for.
    static MULTIPLY_ADDS: Cell<u64> = const { Cell::new(0) };
}

/// Adds one product's multiply-adds (m k n) to this thread's count.
pub(super) fn count(work: usize) {
    MULTIPLY_ADDS.with(|n| n.set(n.get() + work as u64));
}

/// The multiply-adds (m k n a product) of every product asked for on this thread so far,
/// those split over helper threads included: `walker bench learner` divides an update's
/// by its time, beside [`multiply_add_peak`].
pub fn multiply_adds() -> u64 {
    MULTIPLY_ADDS.with(|n| n.get())
}

/// Independent sums in the peak's loop: more than the multiply-add units times their
/// latency (2 x 4 cycles on the AVX2 and AVX-512 cores measured), so that none waits.
const CHAINS: usize = 12;
/// Loop trips per timed block (12 x 8 x 200,000 multiply-adds with AVX2, about 0.4 ms at
/// the 2-core EPYC's peak).
const BLOCK: usize = 200_000;
/// How long [`multiply_add_peak`] runs its blocks.
pub const PEAK_SECONDS: f64 = 0.2;

/// The most multiply-adds a second that one thread reaches with `kernel`'s vectors, from
/// registers only (no loads, stores or products around them): the fastest of the blocks
/// run within `seconds` (at least one). What no product on one thread can pass. (The
/// fastest block: a slowdown that comes and goes within milliseconds does not show in it.)
/// The multiply-add is fused, the operation every kernel's products make: a vector FMA on
/// AVX2 and AVX-512, `f32::mul_add` on the portable kernel (a call to libm's `fmaf` where the
/// build has no FMA, as on x86-64's baseline).
pub fn multiply_add_peak(kernel: Kernel, seconds: f64) -> f64 {
    kernel.dispatch(Peak { seconds })
}

struct Peak {
    seconds: f64,
}

impl pulp::WithSimd for Peak {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> f64 {
        let lanes = std::mem::size_of::<S::f32s>() / std::mem::size_of::<f32>();
        // x = 0.999 x + 1e-3 converges to 1 and stays finite (no subnormal, no overflow).
        let scale = simd.splat_f32s(0.999);
        let shift = simd.splat_f32s(1e-3);
        let mut sums: [S::f32s; CHAINS] = std::array::from_fn(|i| simd.splat_f32s(i as f32));
        let start = Instant::now();
        let mut best = 0.0f64;
        loop {
            let block = Instant::now();
            for _ in 0..BLOCK {
                for s in sums.iter_mut() {
                    *s = simd.mul_add_f32s(*s, scale, shift);
                }
            }
            // Through memory once a block, so that the sums are computed at all.
            sums = std::hint::black_box(sums);
            let rate = (BLOCK * CHAINS * lanes) as f64 / block.elapsed().as_secs_f64();
            best = best.max(rate);
            if start.elapsed().as_secs_f64() >= self.seconds {
                return best;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::kernel::active;
    use ndarray::{Array1, Array2};

    #[test]
    fn every_entry_counts_its_product_once_split_or_transposed() {
        let a = Array2::<f32>::ones((30, 7));
        let b = Array2::<f32>::ones((7, 20));
        let bias = Array1::<f32>::zeros(20);
        let mut c = Array2::<f32>::zeros((30, 20));
        let before = multiply_adds();
        super::super::gemm(1.0, a.view(), b.view(), 0.0, c.view_mut());
        assert_eq!(multiply_adds() - before, 30 * 7 * 20);
        super::super::gemm_bias(a.view(), b.view(), bias.view(), c.view_mut());
        super::super::gemm_bias_relu(a.view(), b.view(), bias.view(), c.view_mut());
        assert_eq!(multiply_adds() - before, 3 * 30 * 7 * 20);
        // A column-major C runs as the transposed problem: still one product's work.
        let mut ct = Array2::<f32>::zeros((20, 30));
        super::super::gemm(1.0, a.view(), b.view(), 0.0, ct.view_mut().reversed_axes());
        assert_eq!(multiply_adds() - before, 4 * 30 * 7 * 20);
        // Split over two threads: counted where it was asked for, once.
        let big_a = Array2::<f32>::ones((256, 256));
        let mut big_c = Array2::<f32>::zeros((256, 256));
        let splits = super::super::products_split();
        let start = multiply_adds();
        let _pool = crate::nn::threads::pool_for(2).unwrap();
        crate::nn::threads::with_helpers_awake(|| {
            super::super::gemm(1.0, big_a.view(), big_a.view(), 0.0, big_c.view_mut())
        });
        assert!(
            super::super::products_split() > splits,
            "the product was split"
        );
        assert_eq!(multiply_adds() - start, 256 * 256 * 256);
    }

    #[test]
    fn the_peak_is_a_finite_rate() {
        let peak = multiply_add_peak(active(), 0.0);
        assert!(peak.is_finite() && peak > 0.0, "{peak}");
    }
}

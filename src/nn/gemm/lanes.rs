//! One vector register of f32 lanes and the operations that the named-vector tiles
//! (`named_tiles.rs`) use on it, for each instruction set that has such tiles: AVX2's 8
//! lanes, AVX-512's 16, and (in the tests) 16 lanes emulated one float at a time, so that
//! the tile code at AVX-512's width and height runs and is checked on any CPU.
//!
//! Each operation is one IEEE operation per lane: a multiply-add rounded once, an add, a
//! multiply, and x86's `max` (`a > b ? a : b`, so `max(x, 0)` is the ReLU layer's own rule
//! for NaN and both zeros). The tile code therefore computes the same bits whichever of
//! them it runs on.

use pulp::bytemuck::Pod;

/// An instruction set's f32 vectors.
pub(super) trait Lanes: Copy {
    /// One register.
    type V: Copy + Pod;
    /// Its lanes.
    const WIDTH: usize;
    /// Runs `op` compiled with this instruction set enabled.
    fn vectorize<Op: pulp::WithSimd>(self, op: Op) -> Op::Output;
    fn zero(self) -> Self::V;
    fn splat(self, x: f32) -> Self::V;
    /// The first [`Self::WIDTH`] values of `v`.
    fn load(self, v: &[f32]) -> Self::V;
    /// `a * b + c`, rounded once.
    fn mul_add(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a > b ? a : b`, lane by lane.
    fn max(self, a: Self::V, b: Self::V) -> Self::V;
}

#[cfg(target_arch = "x86_64")]
pub(super) use x86::load8;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::{__m256, __m512};

    use pulp::bytemuck::cast;
    use pulp::x86::{V3, V4};

    use super::Lanes;

    /// Eight floats from the start of `v`.
    #[inline(always)]
    pub(in super::super) fn load8(v: &[f32]) -> __m256 {
        let v: [f32; 8] = v[..8].try_into().expect("8 values");
        cast(v)
    }

    impl Lanes for V3 {
        type V = __m256;
        const WIDTH: usize = 8;

        #[inline(always)]
        fn vectorize<Op: pulp::WithSimd>(self, op: Op) -> Op::Output {
            pulp::Simd::vectorize(self, op)
        }
        #[inline(always)]
        fn zero(self) -> __m256 {
            self.avx._mm256_setzero_ps()
        }
        #[inline(always)]
        fn splat(self, x: f32) -> __m256 {
            self.avx._mm256_set1_ps(x)
        }
        #[inline(always)]
        fn load(self, v: &[f32]) -> __m256 {
            load8(v)
        }
        #[inline(always)]
        fn mul_add(self, a: __m256, b: __m256, c: __m256) -> __m256 {
            self.fma._mm256_fmadd_ps(a, b, c)
        }
        #[inline(always)]
        fn add(self, a: __m256, b: __m256) -> __m256 {
            self.avx._mm256_add_ps(a, b)
        }
        #[inline(always)]
        fn mul(self, a: __m256, b: __m256) -> __m256 {
            self.avx._mm256_mul_ps(a, b)
        }
        #[inline(always)]
        fn max(self, a: __m256, b: __m256) -> __m256 {
            self.avx._mm256_max_ps(a, b)
        }
    }

    impl Lanes for V4 {
        type V = __m512;
        const WIDTH: usize = 16;

        #[inline(always)]
        fn vectorize<Op: pulp::WithSimd>(self, op: Op) -> Op::Output {
            pulp::Simd::vectorize(self, op)
        }
        #[inline(always)]
        fn zero(self) -> __m512 {
            self.avx512f._mm512_setzero_ps()
        }
        #[inline(always)]
        fn splat(self, x: f32) -> __m512 {
            self.avx512f._mm512_set1_ps(x)
        }
        #[inline(always)]
        fn load(self, v: &[f32]) -> __m512 {
            let v: [f32; 16] = v[..16].try_into().expect("16 values");
            cast(v)
        }
        #[inline(always)]
        fn mul_add(self, a: __m512, b: __m512, c: __m512) -> __m512 {
            self.avx512f._mm512_fmadd_ps(a, b, c)
        }
        #[inline(always)]
        fn add(self, a: __m512, b: __m512) -> __m512 {
            self.avx512f._mm512_add_ps(a, b)
        }
        #[inline(always)]
        fn mul(self, a: __m512, b: __m512) -> __m512 {
            self.avx512f._mm512_mul_ps(a, b)
        }
        #[inline(always)]
        fn max(self, a: __m512, b: __m512) -> __m512 {
            self.avx512f._mm512_max_ps(a, b)
        }
    }
}

/// AVX-512's width emulated a float at a time (each operation the same IEEE operation),
/// for the tests: the named-vector tiles at AVX-512's 10 x 32 run on a CPU without it.
#[cfg(test)]
#[derive(Clone, Copy)]
pub(super) struct Emulated16;

#[cfg(test)]
impl Lanes for Emulated16 {
    type V = [f32; 16];
    const WIDTH: usize = 16;

    fn vectorize<Op: pulp::WithSimd>(self, op: Op) -> Op::Output {
        op.with_simd(pulp::Scalar::new())
    }
    fn zero(self) -> [f32; 16] {
        [0.0; 16]
    }
    fn splat(self, x: f32) -> [f32; 16] {
        [x; 16]
    }
    fn load(self, v: &[f32]) -> [f32; 16] {
        v[..16].try_into().expect("16 values")
    }
    fn mul_add(self, a: [f32; 16], b: [f32; 16], c: [f32; 16]) -> [f32; 16] {
        std::array::from_fn(|l| a[l].mul_add(b[l], c[l]))
    }
    fn add(self, a: [f32; 16], b: [f32; 16]) -> [f32; 16] {
        std::array::from_fn(|l| a[l] + b[l])
    }
    fn mul(self, a: [f32; 16], b: [f32; 16]) -> [f32; 16] {
        std::array::from_fn(|l| a[l] * b[l])
    }
    fn max(self, a: [f32; 16], b: [f32; 16]) -> [f32; 16] {
        std::array::from_fn(|l| if a[l] > b[l] { a[l] } else { b[l] })
    }
}

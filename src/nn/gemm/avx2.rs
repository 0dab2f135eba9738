//! AVX2's f32 rank-1 path (`tiles.rs`'s `rank1`: a k of at most 4, or fewer rows than a
//! tile) with the vectors named, its sums in registers; AVX-512's kernel runs it too (every
//! AVX-512 CPU has AVX2). The tiles' named vectors are `named_tiles.rs`'s, the dot-product
//! path's `avx2_dot.rs`'s.

use std::arch::x86_64::__m256;

use ndarray::{ArrayView1, ArrayView2};
use pulp::bytemuck::cast;
use pulp::x86::V3;

use super::lanes::load8 as load;
use super::tiles::RANK1_COLUMNS;
use super::vector_epilogue::{store_through, Store};
use super::Epilogue;

/// `tiles.rs`'s `rank1` for C's first `n - n % 8` columns (returned), the sums over all of k
/// held in registers and stored once through the epilogue (before, a row's sums lived in a
/// buffer that every step of k loaded and stored: 256x4x256 took 39 us, now 9-11; 4x256x256
/// 23, now 9). The same multiply-adds from zero in the same order, and
/// [`super::tiles::finish`]'s epilogue operations, so the same bits.
pub(super) fn rank1(
    v3: V3,
    a: ArrayView2<f32>,
    b: &[f32],
    epilogue: Epilogue<'_, f32>,
    c: &mut [f32],
) -> usize {
    #[cfg(test)]
    super::named_tiles::NAMED_VECTOR_PRODUCTS.with(|n| n.set(n.get() + 1));
    // Called from code compiled for AVX2 (or AVX-512) but not inlined into it: vectorize
    // again so that what follows is compiled with AVX2 and FMA enabled too.
    pulp::Simd::vectorize(
        v3,
        Rank1 {
            v3,
            a,
            b,
            epilogue,
            c,
        },
    )
}

struct Rank1<'v, 'b, 'e, 'c> {
    v3: V3,
    a: ArrayView2<'v, f32>,
    b: &'b [f32],
    epilogue: Epilogue<'e, f32>,
    c: &'c mut [f32],
}

const WIDE: usize = RANK1_COLUMNS / 8;

impl pulp::WithSimd for Rank1<'_, '_, '_, '_> {
    type Output = usize;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> usize {
        let Rank1 {
            v3,
            a,
            b,
            epilogue,
            c,
        } = self;
        let (m, k) = a.dim();
        if m == 0 || k == 0 {
            return 0;
        }
        let n = b.len() / k;
        store_through(v3, epilogue, Rows { v3, a, b, n, c })
    }
}

/// All of a product's rows, each vector of columns stored as the epilogue's operation gives it.
struct Rows<'v, 'b, 'c> {
    v3: V3,
    a: ArrayView2<'v, f32>,
    b: &'b [f32],
    n: usize,
    c: &'c mut [f32],
}

impl Store<V3> for Rows<'_, '_, '_> {
    type Output = usize;

    #[inline(always)]
    fn with(
        self,
        column: impl Fn(usize) -> __m256,
        op: impl Fn(usize, __m256, __m256, __m256) -> __m256,
    ) -> usize {
        let Rows { v3, a, b, n, c } = self;
        rank1_rows(v3, a, b, n, c, |i, j, sum, old| op(i, column(j), sum, old))
    }
}

/// Every row's first `n - n % 8` columns (returned), each 8 of them stored as
/// `f(i, j, sum, old)`. A short k (a rank-1 update) takes one row at a time, 64 columns;
/// a product of 2 to 5 rows (fewer than a tile: a weight gradient of a layer 1 or 4 wide)
/// takes all of its rows together, so that B is read once, with as many columns as keep
/// eight to twelve sums going; 6 to 9 rows (under AVX-512's 10-row tiles) go one at a time.
#[inline(always)]
fn rank1_rows(
    v3: V3,
    a: ArrayView2<f32>,
    b: &[f32],
    n: usize,
    c: &mut [f32],
    f: impl Fn(usize, usize, __m256, __m256) -> __m256,
) -> usize {
    match a.nrows() {
        2 => rank1_blocks::<2, 4>(v3, a, b, n, c, &f),
        3 => rank1_blocks::<3, 4>(v3, a, b, n, c, &f),
        4 => rank1_blocks::<4, 2>(v3, a, b, n, c, &f),
        5 => rank1_blocks::<5, 2>(v3, a, b, n, c, &f),
        _ => rank1_blocks::<1, WIDE>(v3, a, b, n, c, &f),
    }
}

/// [`rank1_rows`] R rows at a time (A's rows a multiple of R), V vectors of columns, then
/// one vector at a time.
#[inline(always)]
fn rank1_blocks<const R: usize, const V: usize>(
    v3: V3,
    a: ArrayView2<f32>,
    b: &[f32],
    n: usize,
    c: &mut [f32],
    f: &impl Fn(usize, usize, __m256, __m256) -> __m256,
) -> usize {
    debug_assert_eq!(a.nrows() % R, 0, "whole blocks of rows");
    let wide = n - n % (8 * V);
    let vectors = n - n % 8;
    for i0 in (0..a.nrows()).step_by(R) {
        let x: [ArrayView1<f32>; R] = std::array::from_fn(|r| a.row(i0 + r));
        let rows = &mut c[i0 * n..(i0 + R) * n];
        for j0 in (0..wide).step_by(8 * V) {
            let sums = rank1_sums::<R, V>(v3, &x, b, n, j0);
            rank1_store(&sums, rows, n, i0, j0, f);
        }
        for j0 in (wide..vectors).step_by(8) {
            let sums = rank1_sums::<R, 1>(v3, &x, b, n, j0);
            rank1_store(&sums, rows, n, i0, j0, f);
        }
    }
    vectors
}

/// `sums[r][v] = sum_p x[r][p] B[p, j0 + 8 v..][..8]` over p in order from zero.
#[inline(always)]
fn rank1_sums<const R: usize, const V: usize>(
    v3: V3,
    x: &[ArrayView1<f32>; R],
    b: &[f32],
    n: usize,
    j0: usize,
) -> [[__m256; V]; R] {
    let (avx, fma) = (v3.avx, v3.fma);
    let mut sums = [[avx._mm256_setzero_ps(); V]; R];
    for p in 0..x[0].len() {
        let w = &b[p * n + j0..p * n + j0 + 8 * V];
        let w: [__m256; V] = std::array::from_fn(|v| load(&w[8 * v..]));
        for (sums, x) in sums.iter_mut().zip(x) {
            let x = avx._mm256_set1_ps(x[p]);
            for (sum, &w) in sums.iter_mut().zip(&w) {
                *sum = fma._mm256_fmadd_ps(x, w, *sum);
            }
        }
    }
    sums
}

/// Rows `i0..i0 + R` (`rows`, `n` apart), columns `j0..j0 + 8 V`, as
/// `f(i, j, sums[r][v], old)`.
#[inline(always)]
fn rank1_store<const R: usize, const V: usize>(
    sums: &[[__m256; V]; R],
    rows: &mut [f32],
    n: usize,
    i0: usize,
    j0: usize,
    f: &impl Fn(usize, usize, __m256, __m256) -> __m256,
) {
    for (r, sums) in sums.iter().enumerate() {
        for (v, &sum) in sums.iter().enumerate() {
            let j = j0 + 8 * v;
            let out: &mut [f32; 8] = (&mut rows[r * n + j..r * n + j + 8])
                .try_into()
                .expect("8 values");
            *out = cast(f(i0 + r, j, sum, cast(*out)));
        }
    }
}

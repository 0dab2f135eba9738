//! AVX2's f32 tiles (6 rows by 16 columns) with the vectors named: twelve accumulators, two
//! B vectors and one broadcast of A in the sixteen registers, and each full tile stored
//! through its epilogue straight from the registers.
//!
//! The generic tiles (`tiles.rs`) do the same multiply-adds, but LLVM spills their sums to
//! the stack after every tile and copies each row back out of it through the epilogue:
//! about 37 ns a tile on the 2-core EPYC, 7% of a 256x256x256 product and a third of a first
//! layer's 256x28x256 one (measured: 380 against 352 us, 64 against 41 us). Each
//! output is still one accumulator's sum over k in order, fused multiply-adds from zero, and
//! the epilogues are [`super::tiles::finish`]'s operations one for one (ReLU as `max(x, 0)`
//! with x first, which is `x > 0 ? x : 0` for NaN and both zeros), so the bits are those of
//! every other kernel.
//!
//! The rank-1 path (a k of at most 4, or fewer rows than a tile) is here too, its sums in
//! named vectors for the same reason; `avx2_dot.rs` is the dot-product path's.

use std::arch::x86_64::__m256;

use ndarray::{ArrayView1, ArrayView2};
use pulp::bytemuck::cast;
use pulp::x86::V3;

use super::tiles::{pack_panel, packed_panel, panel_rows, store_row, Panels, RANK1_COLUMNS};
// The tile's rows and columns, as the generic tiles have them for AVX2.
use super::{Epilogue, AVX2_MR as MR, AVX2_NR as NR};

#[cfg(test)]
thread_local! {
    /// How many products this thread ran with named vectors (here and in `avx2_dot.rs`): the
    /// tests check that they reach them.
    pub(super) static PRODUCTS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Every tile of `C = A B` (through `epilogue`) for row-major, gapless C (`c`, `m` rows of
/// `bt.nrows()`): A's panels of [`MR`] rows read in place or packed; B (`bt`, its transpose)
/// packed one column panel at a time into `pb`.
pub(super) fn tiles(
    v3: V3,
    panels: Panels<'_, f32>,
    pb: &mut [f32],
    bt: &ArrayView2<f32>,
    m: usize,
    epilogue: Epilogue<'_, f32>,
    c: &mut [f32],
) {
    #[cfg(test)]
    PRODUCTS.with(|n| n.set(n.get() + 1));
    // Called from code compiled for AVX2 but not inlined into it: vectorize again so that
    // what follows is compiled with AVX2 and FMA enabled too.
    pulp::Simd::vectorize(
        v3,
        Tiles {
            v3,
            panels,
            pb,
            bt,
            m,
            epilogue,
            c,
        },
    );
}

struct Tiles<'a, 'p, 'b, 'v, 'e, 'c> {
    v3: V3,
    panels: Panels<'a, f32>,
    pb: &'p mut [f32],
    bt: &'b ArrayView2<'v, f32>,
    m: usize,
    epilogue: Epilogue<'e, f32>,
    c: &'c mut [f32],
}

type Sums = [[__m256; 2]; MR];

/// Eight floats from the start of `v`.
#[inline(always)]
pub(super) fn load(v: &[f32]) -> __m256 {
    let v: [f32; 8] = v[..8].try_into().expect("8 values");
    cast(v)
}

impl pulp::WithSimd for Tiles<'_, '_, '_, '_, '_, '_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Tiles {
            v3,
            panels,
            pb,
            bt,
            m,
            epilogue,
            c,
        } = self;
        let (n, k) = bt.dim();
        let m_panels = m.div_ceil(MR);
        for j0 in (0..n).step_by(NR) {
            let nr = NR.min(n - j0);
            pack_panel::<f32, NR>(bt, j0, &mut pb[..NR * k]);
            let bp = &pb[..NR * k];
            for ip in 0..m_panels {
                let i0 = ip * MR;
                let sums = match panels {
                    Panels::Rows(a) => rows_in_place(v3, &panel_rows::<f32, MR>(a, i0, m, k), bp),
                    Panels::Packed(pa) => packed(v3, packed_panel::<f32, MR>(pa, ip, k), bp),
                };
                let mr = MR.min(m - i0);
                if mr == MR && nr == NR {
                    store_full(v3, epilogue, &sums, &mut c[i0 * n..], n, i0, j0);
                } else {
                    let sums: [[f32; NR]; MR] = cast(sums);
                    for (i, row) in sums.iter().enumerate().take(mr) {
                        let start = (i0 + i) * n + j0;
                        store_row::<f32, NR>(epilogue, &mut c[start..start + nr], row, i0 + i, j0);
                    }
                }
            }
        }
    }
}

/// `sums[i] = sum_p rows[i][p] * bp[p]` over p in order from zero.
#[inline(always)]
fn rows_in_place(v3: V3, rows: &[&[f32]; MR], bp: &[f32]) -> Sums {
    let (avx, fma) = (v3.avx, v3.fma);
    // Each row cut to the panel's k, so that indexing it by p needs no check in the loop.
    let k = bp.len() / NR;
    let rows: [&[f32]; MR] = std::array::from_fn(|i| &rows[i][..k]);
    let mut sums = [[avx._mm256_setzero_ps(); 2]; MR];
    for (p, b) in bp.chunks_exact(NR).enumerate() {
        let (b0, b1) = (load(b), load(&b[8..]));
        for i in 0..MR {
            let x = avx._mm256_set1_ps(rows[i][p]);
            sums[i][0] = fma._mm256_fmadd_ps(x, b0, sums[i][0]);
            sums[i][1] = fma._mm256_fmadd_ps(x, b1, sums[i][1]);
        }
    }
    sums
}

/// [`rows_in_place`] on a packed panel: `ap[p * MR + i]` is row i's p-th value.
#[inline(always)]
fn packed(v3: V3, ap: &[f32], bp: &[f32]) -> Sums {
    let (avx, fma) = (v3.avx, v3.fma);
    let mut sums = [[avx._mm256_setzero_ps(); 2]; MR];
    for (x, b) in ap.chunks_exact(MR).zip(bp.chunks_exact(NR)) {
        let (b0, b1) = (load(b), load(&b[8..]));
        for i in 0..MR {
            let x = avx._mm256_set1_ps(x[i]);
            sums[i][0] = fma._mm256_fmadd_ps(x, b0, sums[i][0]);
            sums[i][1] = fma._mm256_fmadd_ps(x, b1, sums[i][1]);
        }
    }
    sums
}

/// One full tile into rows `i0..i0 + MR`, columns `j0..j0 + NR` of C (`c` from row i0, rows
/// `n` apart), with [`super::tiles::finish`]'s operations.
#[inline(always)]
fn store_full(
    v3: V3,
    epilogue: Epilogue<'_, f32>,
    sums: &Sums,
    c: &mut [f32],
    n: usize,
    i0: usize,
    j0: usize,
) {
    let (avx, fma) = (v3.avx, v3.fma);
    let zero = avx._mm256_setzero_ps();
    let relu = |x: __m256| avx._mm256_max_ps(x, zero);
    match epilogue {
        Epilogue::Scale { alpha, beta } if beta == 0.0 && alpha == 1.0 => {
            put(sums, c, n, j0, |_, _, v, _| v);
        }
        Epilogue::Scale { alpha, beta: 0.0 } => {
            let alpha = avx._mm256_set1_ps(alpha);
            put(sums, c, n, j0, |_, _, v, _| avx._mm256_mul_ps(alpha, v));
        }
        Epilogue::Scale { alpha, beta } => {
            let (alpha, beta) = (avx._mm256_set1_ps(alpha), avx._mm256_set1_ps(beta));
            put(sums, c, n, j0, |_, _, v, old| {
                fma._mm256_fmadd_ps(alpha, v, avx._mm256_mul_ps(beta, old))
            });
        }
        Epilogue::BiasCols(bias) => {
            let bias = [load(&bias[j0..]), load(&bias[j0 + 8..])];
            put(sums, c, n, j0, |_, h, v, _| avx._mm256_add_ps(v, bias[h]));
        }
        Epilogue::BiasReluCols(bias) => {
            let bias = [load(&bias[j0..]), load(&bias[j0 + 8..])];
            put(sums, c, n, j0, |_, h, v, _| {
                relu(avx._mm256_add_ps(v, bias[h]))
            });
        }
        Epilogue::BiasRows(bias) => {
            let bias = &bias[i0..i0 + MR];
            put(sums, c, n, j0, |i, _, v, _| {
                avx._mm256_add_ps(v, avx._mm256_set1_ps(bias[i]))
            });
        }
        Epilogue::BiasReluRows(bias) => {
            let bias = &bias[i0..i0 + MR];
            put(sums, c, n, j0, |i, _, v, _| {
                relu(avx._mm256_add_ps(v, avx._mm256_set1_ps(bias[i])))
            });
        }
    }
}

/// `C[i, j0 + 8 h..][..8] = f(i, h, sums[i][h], the old values there)` for the tile's rows.
#[inline(always)]
fn put(
    sums: &Sums,
    c: &mut [f32],
    n: usize,
    j0: usize,
    f: impl Fn(usize, usize, __m256, __m256) -> __m256,
) {
    for (i, sums) in sums.iter().enumerate() {
        let out: &mut [f32; NR] = (&mut c[i * n + j0..i * n + j0 + NR])
            .try_into()
            .expect("NR values");
        let old: [__m256; 2] = cast(*out);
        let row = [f(i, 0, sums[0], old[0]), f(i, 1, sums[1], old[1])];
        *out = cast(row);
    }
}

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
    PRODUCTS.with(|n| n.set(n.get() + 1));
    // Called from code compiled for AVX2 but not inlined into it (see `tiles`).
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
        let (avx, fma) = (v3.avx, v3.fma);
        let zero = avx._mm256_setzero_ps();
        // The epilogue matched once for the product, each case its own loop.
        match epilogue {
            Epilogue::Scale { alpha, beta: 0.0 } => {
                let alpha = avx._mm256_set1_ps(alpha);
                rank1_rows(v3, a, b, n, c, |_, _, sum, _| avx._mm256_mul_ps(alpha, sum))
            }
            Epilogue::Scale { alpha, beta } => {
                let (alpha, beta) = (avx._mm256_set1_ps(alpha), avx._mm256_set1_ps(beta));
                rank1_rows(v3, a, b, n, c, |_, _, sum, old| {
                    fma._mm256_fmadd_ps(alpha, sum, avx._mm256_mul_ps(beta, old))
                })
            }
            Epilogue::BiasCols(bias) => rank1_rows(v3, a, b, n, c, |_, j, sum, _| {
                avx._mm256_add_ps(sum, load(&bias[j..]))
            }),
            Epilogue::BiasReluCols(bias) => rank1_rows(v3, a, b, n, c, |_, j, sum, _| {
                avx._mm256_max_ps(avx._mm256_add_ps(sum, load(&bias[j..])), zero)
            }),
            Epilogue::BiasRows(bias) => rank1_rows(v3, a, b, n, c, |i, _, sum, _| {
                avx._mm256_add_ps(sum, avx._mm256_set1_ps(bias[i]))
            }),
            Epilogue::BiasReluRows(bias) => rank1_rows(v3, a, b, n, c, |i, _, sum, _| {
                avx._mm256_max_ps(avx._mm256_add_ps(sum, avx._mm256_set1_ps(bias[i])), zero)
            }),
        }
    }
}

/// Every row's first `n - n % 8` columns (returned), each 8 of them stored as
/// `f(i, j, sum, old)`. A short k (a rank-1 update) takes one row at a time, 64 columns;
/// a product of fewer rows than a tile (a weight gradient of a layer 1 or 4 wide) takes all
/// of its rows together, so that B is read once, with as many columns as keep eight to
/// twelve sums going.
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

//! AVX2's f32 dot-product path (`dot.rs`'s sums) with several sums side by side.
//!
//! Each dot product is one vector of eight partial sums, and a multiply-add on it waits for
//! the one before: one sum at a time ran at a seventh of the FMA pipes' rate (a critic's
//! 256x256x1 output layer 10.2 us alone, where the pipes need 1.4; 4.5 now). Here eight sums advance
//! together, rows by columns (8 x 1, 4 x 2, 2 x 4; 2 x 3 leaves two registers idle), and
//! their trees are added with vector shuffles. Every sum is still its own eight lanes over k
//! in order from zero, the k % 8 tail into the first lanes, added in `dot.rs`'s tree, so the
//! bits are those of every other kernel (NaN payloads apart, which no kernel pins: `hadd`
//! adds a pair as l1 + l0, and of two NaNs an addition keeps its first operand's).

use std::arch::x86_64::__m256;

use ndarray::ArrayViewMut2;
use pulp::bytemuck::cast;
use pulp::x86::V3;

use super::dot::LANES;
use super::lanes::load8 as load;
use super::tiles::finish;
use super::Epilogue;

/// `C[i, j] = A[i, :] . Bt[j, :]` through `epilogue`, for row-major `a` (C's rows) and `bt`
/// (C's columns, at most four), both `k` wide.
pub(super) fn dot(
    v3: V3,
    a: &[f32],
    bt: &[f32],
    k: usize,
    epilogue: Epilogue<'_, f32>,
    c: &mut ArrayViewMut2<'_, f32>,
) {
    #[cfg(test)]
    super::named_tiles::NAMED_VECTOR_PRODUCTS.with(|n| n.set(n.get() + 1));
    // Called from code compiled for AVX2 but not inlined into it: vectorize again so that
    // what follows is compiled with AVX2 and FMA enabled too.
    pulp::Simd::vectorize(
        v3,
        Dot {
            v3,
            a,
            bt,
            k,
            epilogue,
            c,
        },
    );
}

struct Dot<'a, 'b, 'e, 'c, 'v> {
    v3: V3,
    a: &'a [f32],
    bt: &'b [f32],
    k: usize,
    epilogue: Epilogue<'e, f32>,
    c: &'c mut ArrayViewMut2<'v, f32>,
}

impl pulp::WithSimd for Dot<'_, '_, '_, '_, '_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Dot {
            v3,
            a,
            bt,
            k,
            epilogue,
            c,
        } = self;
        match c.ncols() {
            0 => {}
            1 => rows::<8, 1>(v3, a, bt, k, epilogue, c),
            2 => rows::<4, 2>(v3, a, bt, k, epilogue, c),
            3 => rows::<2, 3>(v3, a, bt, k, epilogue, c),
            4 => rows::<2, 4>(v3, a, bt, k, epilogue, c),
            n => unreachable!("the dot path takes at most four columns, not {n}"),
        }
    }
}

/// C's rows `R` at a time (the last few one at a time), its `N` columns each.
#[inline(always)]
fn rows<const R: usize, const N: usize>(
    v3: V3,
    a: &[f32],
    bt: &[f32],
    k: usize,
    epilogue: Epilogue<'_, f32>,
    c: &mut ArrayViewMut2<'_, f32>,
) {
    let m = c.nrows();
    let cols: [&[f32]; N] = std::array::from_fn(|j| &bt[j * k..(j + 1) * k]);
    let row = |i: usize| &a[i * k..(i + 1) * k];
    let mut store = |i0: usize, sums: &[f32]| {
        for (s, &v) in sums.iter().enumerate() {
            let (i, j) = (i0 + s / N, s % N);
            let slot = &mut c[(i, j)];
            *slot = finish(epilogue, v, *slot, i, j);
        }
    };
    let blocked = m - m % R;
    for i0 in (0..blocked).step_by(R) {
        let lanes = block::<R, N>(v3, std::array::from_fn(|r| row(i0 + r)), cols);
        if R * N == 8 {
            store(i0, &trees_of_eight(v3, &lanes));
        } else {
            store(i0, &trees(&lanes)[..R * N]);
        }
    }
    for i in blocked..m {
        store(i, &trees(&block::<1, N>(v3, [row(i)], cols))[..N]);
    }
}

/// The eight partial sums of each row-by-column dot product, `[r][j]`.
#[inline(always)]
fn block<const R: usize, const N: usize>(
    v3: V3,
    rows: [&[f32]; R],
    cols: [&[f32]; N],
) -> [[__m256; N]; R] {
    let (avx, fma) = (v3.avx, v3.fma);
    let k = cols[0].len();
    let full = k - k % LANES;
    // Cut to k, so that the loop needs no check per row.
    let rows: [&[f32]; R] = std::array::from_fn(|r| &rows[r][..k]);
    let mut sums = [[avx._mm256_setzero_ps(); N]; R];
    let mut step = |x: [__m256; R], w: [__m256; N]| {
        for r in 0..R {
            for j in 0..N {
                sums[r][j] = fma._mm256_fmadd_ps(x[r], w[j], sums[r][j]);
            }
        }
    };
    for p in (0..full).step_by(LANES) {
        step(
            std::array::from_fn(|r| load(&rows[r][p..])),
            std::array::from_fn(|j| load(&cols[j][p..])),
        );
    }
    if full < k {
        // The tail into the first lanes. The others add A's -0 times B's +0: s + (-0) is s
        // for every s (both zeros, the infinities and NaN included), so they stay as they
        // were. (With +0 padding a lane at -0, which tiny products of opposite signs leave,
        // would turn +0.)
        let tail = |v: &[f32], pad: f32| {
            let mut padded = [pad; LANES];
            padded[..k - full].copy_from_slice(&v[full..k]);
            cast::<[f32; LANES], __m256>(padded)
        };
        step(
            std::array::from_fn(|r| tail(rows[r], -0.0)),
            std::array::from_fn(|j| tail(cols[j], 0.0)),
        );
    }
    sums
}

/// `dot.rs`'s tree of each sum, one at a time, row by row (at most eight sums).
#[inline(always)]
fn trees<const R: usize, const N: usize>(lanes: &[[__m256; N]; R]) -> [f32; 8] {
    const { assert!(R * N <= 8, "at most eight sums a block") };
    let mut out = [0.0; 8];
    for (r, row) in lanes.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            let l: [f32; LANES] = cast(v);
            out[r * N + j] = ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7]));
        }
    }
    out
}

/// The same trees for eight sums at once: `hadd` adds neighbouring lanes (`l0 + l1`,
/// `l2 + l3` in each half), a second `hadd` adds those pairs, and the halves' results are
/// added last, which is the tree's order, each addition the same (addition commutes bit
/// for bit, NaN payloads apart).
#[inline(always)]
fn trees_of_eight<const R: usize, const N: usize>(v3: V3, lanes: &[[__m256; N]; R]) -> [f32; 8] {
    // (Compiled for every block, called for those of eight sums.)
    debug_assert_eq!(R * N, 8, "eight sums");
    let avx = v3.avx;
    let s: [__m256; 8] = std::array::from_fn(|s| lanes[s / N][s % N]);
    let pairs = [
        avx._mm256_hadd_ps(s[0], s[1]),
        avx._mm256_hadd_ps(s[2], s[3]),
        avx._mm256_hadd_ps(s[4], s[5]),
        avx._mm256_hadd_ps(s[6], s[7]),
    ];
    // Lanes 0..4: sums 0..4's (l0 + l1) + (l2 + l3); lanes 4..8: their (l4 + l5) + (l6 + l7).
    let low = avx._mm256_hadd_ps(pairs[0], pairs[1]);
    // The same for sums 4..8.
    let high = avx._mm256_hadd_ps(pairs[2], pairs[3]);
    let firsts = avx._mm256_permute2f128_ps::<0x20>(low, high);
    let seconds = avx._mm256_permute2f128_ps::<0x31>(low, high);
    cast(avx._mm256_add_ps(firsts, seconds))
}

//! The register-tiled path: A's panels (read in place or packed), B packed one column panel
//! at a time, the microkernels, and how each tile's sums are stored through the epilogue.

use ndarray::{s, ArrayView2, ArrayViewMut2};

use super::{Epilogue, EpilogueArg, GemmScalar};
use crate::nn::buffer::LineVec;
use crate::nn::kernel::Kernel;

#[inline(always)]
pub(super) fn finish<T: GemmScalar>(
    epilogue: Epilogue<'_, T>,
    v: T,
    old: T,
    i: usize,
    j: usize,
) -> T {
    match epilogue {
        Epilogue::Scale { alpha, beta } => {
            if beta == T::zero() {
                alpha * v
            } else {
                alpha.mul_add(v, beta * old)
            }
        }
        Epilogue::BiasCols(bias) => v + bias[j],
        Epilogue::BiasRows(bias) => v + bias[i],
        Epilogue::BiasReluCols(bias) => relu(v + bias[j]),
        Epilogue::BiasReluRows(bias) => relu(v + bias[i]),
    }
}

/// The ReLU layer's own rule (`x > 0 ? x : 0`), so that fusing changes no bit.
#[inline(always)]
fn relu<T: GemmScalar>(x: T) -> T {
    if x > T::zero() {
        x
    } else {
        T::zero()
    }
}

/// Writes one row of a tile; `N` is the full tile width so that full tiles get fixed-size loops.
#[inline(always)]
pub(super) fn store_row<T: GemmScalar, const N: usize>(
    epilogue: Epilogue<'_, T>,
    out: &mut [T],
    acc: &[T; N],
    i: usize,
    j0: usize,
) {
    match epilogue {
        Epilogue::Scale { alpha, beta } if beta == T::zero() && alpha == T::one() => {
            if out.len() == N {
                out.copy_from_slice(acc);
            } else {
                out.copy_from_slice(&acc[..out.len()]);
            }
        }
        // Each row is computed in a local array, then copied: written through `out`
        // directly, the loop compiled to single-float adds, maxes and stores (16 of each a
        // row), behind a run-time check that `out` does not overlap the sums.
        Epilogue::BiasCols(bias) if out.len() == N => {
            let bias: [T; N] = bias[j0..j0 + N].try_into().expect("N entries");
            let row: [T; N] = std::array::from_fn(|j| acc[j] + bias[j]);
            out.copy_from_slice(&row);
        }
        Epilogue::BiasReluCols(bias) if out.len() == N => {
            let bias: [T; N] = bias[j0..j0 + N].try_into().expect("N entries");
            let row: [T; N] = std::array::from_fn(|j| relu(acc[j] + bias[j]));
            out.copy_from_slice(&row);
        }
        _ => store_slice(epilogue, out, acc, i, j0),
    }
}

#[inline(always)]
pub(super) fn gemm_packed<T: GemmScalar, const MR: usize, const NR: usize>(
    kernel: Kernel,
    a: ArrayView2<T>,
    b: ArrayView2<T>,
    epilogue: Epilogue<'_, T>,
    mut c: ArrayViewMut2<T>,
    pa: &mut LineVec<T>,
    pb: &mut LineVec<T>,
) {
    let (m, k) = a.dim();
    let n = b.ncols();
    if m == 0 || n == 0 {
        return;
    }
    let dense = c.strides() == [n as isize, 1];
    if (k <= RANK1_MAX || m < MR) && dense && b.as_slice().is_some() {
        rank1::<T>(kernel, a, b, epilogue, c);
        return;
    }
    let m_panels = m.div_ceil(MR);
    pb.grow(NR * k, T::zero());
    // A row-major A (a layer's input or its output gradient) is read in place, MR row
    // slices a tile, when the tile has at most IN_PLACE_MR rows and k is at least
    // IN_PLACE_K; otherwise (a transposed view such as a weight gradient's input, a short k,
    // a taller tile) A is packed k-major first. The tiles do the same multiply-adds in the
    // same order either way. (Packing row-major A meant transposing it, a tenth of SAC's
    // update on a 2-core EPYC.)
    let in_place = if MR <= IN_PLACE_MR && k >= IN_PLACE_K {
        a.to_slice()
    } else {
        None
    };
    let panels = if let Some(rows) = in_place {
        Panels::Rows(rows)
    } else {
        pa.grow(m_panels * MR * k, T::zero());
        pack::<T, MR>(&a, &mut pa[..m_panels * MR * k]);
        Panels::Packed(&pa[..m_panels * MR * k])
    };
    let bt = b.t();
    // B is packed one column panel at a time, just before its tiles run. (Blocking along k
    // as well was measured slower for these sizes, k <= 600; a panel from a transposed view
    // is transposed 8 x 8 by vector shuffles where the CPU has them, `transpose.rs`.) How C
    // is written is decided once, not per tile: with k as small as a first layer's 24, a
    // tile's bookkeeping costs as much as its arithmetic.
    if dense {
        // Row-major C without gaps (a prefix of a RowBuf, a weight gradient): one slice.
        let data = c.as_slice_memory_order_mut().expect("dense C");
        let e = EpilogueArg(epilogue);
        if T::explicit_tiles::<MR, NR>(kernel, panels, pb, &bt, m, e, data) {
            return;
        }
        tiles::<T, MR, NR>(
            panels,
            pb,
            &bt,
            m,
            #[inline(always)]
            |i0, j0, mr, nr, acc| {
                for (i, row) in acc.iter().enumerate().take(mr) {
                    let start = (i0 + i) * n + j0;
                    store_row::<T, NR>(epilogue, &mut data[start..start + nr], row, i0 + i, j0);
                }
            },
        );
    } else if c.strides()[1] == 1 {
        // Contiguous rows with gaps between them (the columns of a split product).
        tiles::<T, MR, NR>(
            panels,
            pb,
            &bt,
            m,
            #[inline(always)]
            |i0, j0, mr, nr, acc| {
                for (i, row) in acc.iter().enumerate().take(mr) {
                    let mut out = c.slice_mut(s![i0 + i, j0..j0 + nr]);
                    let out = out.as_slice_mut().expect("a contiguous row");
                    store_row::<T, NR>(epilogue, out, row, i0 + i, j0);
                }
            },
        );
    } else {
        tiles::<T, MR, NR>(
            panels,
            pb,
            &bt,
            m,
            #[inline(always)]
            |i0, j0, mr, nr, acc| {
                for (i, row) in acc.iter().enumerate().take(mr) {
                    for (j, &v) in row.iter().enumerate().take(nr) {
                        let slot = &mut c[(i0 + i, j0 + j)];
                        *slot = finish(epilogue, v, *slot, i0 + i, j0 + j);
                    }
                }
            },
        );
    }
}

/// The tallest tile that reads A in place: one row pointer per row beside the loop's own
/// registers. Measured on f32's AVX2 tile (5 rows, then 6: both faster than packing; six
/// row pointers, the panel's and the loop's still fit the 16 general registers); the 4-row tiles
/// (f64's AVX2, the portable kernel) follow it unmeasured. AVX-512's 10 rows would hold ten
/// pointers in the 16 general registers, not measured, so its tiles still read packed panels.
const IN_PLACE_MR: usize = 6;
/// The shortest k read in place: below it (a first layer's 24 or 28 inputs) a tile's few
/// multiply-adds do not pay for finding its rows, and packing A was measured faster.
const IN_PLACE_K: usize = 64;

/// A's panels of MR rows, as the tiles read them. (`pub` only so that
/// [`GemmScalar::explicit_tiles`] can take it; the module is private.)
#[derive(Clone, Copy)]
pub enum Panels<'a, T> {
    /// A itself, row-major: a panel is MR of its rows (the last panel repeats A's last row
    /// where A runs out; those sums are never stored).
    Rows(&'a [T]),
    /// Packed by [`pack`]: k-major panels, zero-padded.
    Packed(&'a [T]),
}

/// The MR rows of A (row-major, `m` x `k`) in the panel that starts at row `i0`, A's last row
/// standing in for those past its end.
#[inline(always)]
pub(super) fn panel_rows<T, const MR: usize>(a: &[T], i0: usize, m: usize, k: usize) -> [&[T]; MR] {
    std::array::from_fn(|i| {
        let start = (i0 + i).min(m - 1) * k;
        &a[start..start + k]
    })
}

/// Panel `ip` of A packed by [`pack`] (MR rows, k-major).
#[inline(always)]
pub(super) fn packed_panel<T, const MR: usize>(pa: &[T], ip: usize, k: usize) -> &[T] {
    &pa[ip * MR * k..(ip + 1) * MR * k]
}

/// Every tile of a product: B (`bt`, its transpose) packed one column panel at a time into
/// `pb`, each tile's sums handed to `store` (its first row and column, its rows and columns,
/// the accumulators).
#[inline(always)]
fn tiles<T: GemmScalar, const MR: usize, const NR: usize>(
    panels: Panels<'_, T>,
    pb: &mut [T],
    bt: &ArrayView2<T>,
    m: usize,
    mut store: impl FnMut(usize, usize, usize, usize, &[[T; NR]; MR]),
) {
    let (n, k) = bt.dim();
    let m_panels = m.div_ceil(MR);
    for j0 in (0..n).step_by(NR) {
        let nr = NR.min(n - j0);
        pack_panel::<T, NR>(bt, j0, &mut pb[..NR * k]);
        let bp = &pb[..NR * k];
        for ip in 0..m_panels {
            let i0 = ip * MR;
            let mut acc = [[T::zero(); NR]; MR];
            match panels {
                Panels::Rows(a) => {
                    let rows = panel_rows::<T, MR>(a, i0, m, k);
                    microkernel_rows::<T, MR, NR>(&rows, bp, &mut acc);
                }
                Panels::Packed(pa) => {
                    microkernel::<T, MR, NR>(packed_panel::<T, MR>(pa, ip, k), bp, &mut acc);
                }
            }
            store(i0, j0, MR.min(m - i0), nr, &acc);
        }
    }
}

/// Products this short in k, or this thin in m, are sums of rank-1 updates.
pub(super) const RANK1_MAX: usize = 4;

/// Columns of a row of C that one step of [`rank1`] sums over all of k before storing them
/// (AVX2's named-vector path keeps them in eight registers: enough independent sums to
/// keep both FMA pipes busy when k is long and a single row is summed).
pub(super) const RANK1_COLUMNS: usize = 64;

/// `C[i, :] = sum_p A[i, p] B[p, :]` accumulated over p in order from zero, exactly as the
/// packed kernel accumulates, so both give the same bits; for row-major B and dense C. Each
/// row is done [`RANK1_COLUMNS`] columns at a time, their sums kept over all of k and stored
/// once through the epilogue (summed in a buffer as long as the row instead, a 256x4x256
/// product took 39 us, twice a 256x8x256 one's 20 through the tiles: its sums were loaded
/// and stored at every p).
/// Where the type and kernel have it, [`GemmScalar::explicit_rank1`] does the columns that
/// fill whole vectors, with the vectors named.
#[inline(always)]
fn rank1<T: GemmScalar>(
    kernel: Kernel,
    a: ArrayView2<T>,
    b: ArrayView2<T>,
    epilogue: Epilogue<'_, T>,
    mut c: ArrayViewMut2<T>,
) {
    let (m, n) = (a.nrows(), b.ncols());
    let b = b.as_slice().expect("row-major B");
    let out = c.as_slice_memory_order_mut().expect("dense C");
    let done = T::explicit_rank1(kernel, a, b, EpilogueArg(epilogue), out);
    for i in 0..m {
        let x = a.row(i);
        for j0 in (done..n).step_by(RANK1_COLUMNS) {
            let width = RANK1_COLUMNS.min(n - j0);
            let mut acc = [T::zero(); RANK1_COLUMNS];
            for (p, &x) in x.iter().enumerate() {
                let w = &b[p * n + j0..p * n + j0 + width];
                if let Ok(w) = <&[T; RANK1_COLUMNS]>::try_from(w) {
                    // Fixed length: one vectorized loop.
                    for (s, &w) in acc.iter_mut().zip(w) {
                        *s = x.mul_add(w, *s);
                    }
                } else {
                    for (s, &w) in acc.iter_mut().zip(w) {
                        *s = x.mul_add(w, *s);
                    }
                }
            }
            let start = i * n + j0;
            store_slice(epilogue, &mut out[start..start + width], &acc, i, j0);
        }
    }
}

/// Writes `acc` into `out` (row `i` of C from column `j0`) through the epilogue, matched once
/// for the whole slice so that each case is one loop the compiler vectorizes; every element
/// gets the same operations as [`finish`] gives it.
#[inline(always)]
fn store_slice<T: GemmScalar>(
    epilogue: Epilogue<'_, T>,
    out: &mut [T],
    acc: &[T],
    i: usize,
    j0: usize,
) {
    let n = out.len();
    let acc = &acc[..n];
    match epilogue {
        Epilogue::Scale { alpha, beta } if beta == T::zero() && alpha == T::one() => {
            out.copy_from_slice(acc);
        }
        Epilogue::Scale { alpha, beta } if beta == T::zero() => {
            for (o, &v) in out.iter_mut().zip(acc) {
                *o = alpha * v;
            }
        }
        Epilogue::Scale { alpha, beta } => {
            for (o, &v) in out.iter_mut().zip(acc) {
                *o = alpha.mul_add(v, beta * *o);
            }
        }
        Epilogue::BiasCols(bias) => {
            for ((o, &v), &b) in out.iter_mut().zip(acc).zip(&bias[j0..j0 + n]) {
                *o = v + b;
            }
        }
        Epilogue::BiasReluCols(bias) => {
            for ((o, &v), &b) in out.iter_mut().zip(acc).zip(&bias[j0..j0 + n]) {
                *o = relu(v + b);
            }
        }
        Epilogue::BiasRows(bias) => {
            for (o, &v) in out.iter_mut().zip(acc) {
                *o = v + bias[i];
            }
        }
        Epilogue::BiasReluRows(bias) => {
            for (o, &v) in out.iter_mut().zip(acc) {
                *o = relu(v + bias[i]);
            }
        }
    }
}

/// Packs the rows of `x` (r x k) into panels of R rows, k-major inside a panel, zero-padded:
/// `out[panel][p * R + i] = x[panel * R + i, p]`. B is packed as the rows of its transpose.
#[inline(always)]
fn pack<T: GemmScalar, const R: usize>(x: &ArrayView2<T>, out: &mut [T]) {
    let k = x.ncols();
    for (ip, panel) in out
        .chunks_exact_mut(R * k)
        .take(x.nrows().div_ceil(R))
        .enumerate()
    {
        pack_panel::<T, R>(x, ip * R, panel);
    }
}

const PACK_BLOCK: usize = 64;

/// Rows `i0..i0 + R` of `x` (fewer at the end, zero-padded) into one panel. Fast paths for
/// views whose rows or whose columns are contiguous (blocks of row- or column-major data).
#[inline(always)]
pub(super) fn pack_panel<T: GemmScalar, const R: usize>(
    x: &ArrayView2<T>,
    i0: usize,
    panel: &mut [T],
) {
    let (rows, k) = x.dim();
    let live = R.min(rows - i0);
    if live < R {
        for slot in panel.chunks_exact_mut(R) {
            slot[live..].fill(T::zero());
        }
    }
    let [row_stride, col_stride] = [x.strides()[0], x.strides()[1]];
    if (col_stride == 1 || k == 1) && live == R {
        let whole: [&[T]; R] =
            std::array::from_fn(|i| x.row(i0 + i).to_slice().expect("contiguous row"));
        if T::rows_into_panel(&whole, panel) {
            // R whole rows transposed by vector shuffles.
            return;
        }
    }
    if col_stride == 1 || k == 1 {
        // A transpose: done in blocks of k so that the part of the panel being filled stays
        // in L1 while all R rows write into it.
        for p0 in (0..k).step_by(PACK_BLOCK) {
            let pe = (p0 + PACK_BLOCK).min(k);
            for i in 0..live {
                let row = x.row(i0 + i);
                let src = &row.as_slice().expect("contiguous row")[p0..pe];
                for (p, &v) in (p0..pe).zip(src) {
                    panel[p * R + i] = v;
                }
            }
        }
    } else if let Some(columns) = x.t().to_slice() {
        // Column-major without gaps (a row-major matrix seen transposed): its columns are
        // consecutive runs, read straight from the slice (no view per column).
        for (dst, column) in panel.chunks_exact_mut(R).zip(columns.chunks_exact(rows)) {
            let src = &column[i0..i0 + live];
            if live == R {
                // Fixed-length copies compile to vector moves, not memcpy calls.
                let src: &[T; R] = src.try_into().expect("R values");
                dst.copy_from_slice(src);
            } else {
                dst[..live].copy_from_slice(src);
            }
        }
    } else if row_stride == 1 || rows == 1 {
        for (p, dst) in panel.chunks_exact_mut(R).enumerate().take(k) {
            let column = x.column(p);
            let src = &column.as_slice().expect("contiguous column")[i0..i0 + live];
            if live == R {
                // Fixed-length copies compile to vector moves, not memcpy calls.
                let src: &[T; R] = src.try_into().expect("R values");
                dst.copy_from_slice(src);
            } else {
                dst[..live].copy_from_slice(src);
            }
        }
    } else {
        for i in 0..live {
            for p in 0..k {
                panel[p * R + i] = x[(i0 + i, p)];
            }
        }
    }
}

#[inline(always)]
fn microkernel<T: GemmScalar, const MR: usize, const NR: usize>(
    ap: &[T],
    bp: &[T],
    acc: &mut [[T; NR]; MR],
) {
    for (a, b) in ap.chunks_exact(MR).zip(bp.chunks_exact(NR)) {
        for i in 0..MR {
            let ai = a[i];
            for j in 0..NR {
                acc[i][j] = ai.mul_add(b[j], acc[i][j]);
            }
        }
    }
}

/// [`microkernel`] on A's rows in place: `acc[i][j] += rows[i][p] * bp[p][j]` over p in
/// order, the same multiply-adds.
#[inline(always)]
fn microkernel_rows<T: GemmScalar, const MR: usize, const NR: usize>(
    rows: &[&[T]; MR],
    bp: &[T],
    acc: &mut [[T; NR]; MR],
) {
    let k = bp.len() / NR;
    let rows: [&[T]; MR] = std::array::from_fn(|i| &rows[i][..k]);
    // The sums in a local, so that they stay in registers: a row index the compiler cannot
    // prove in bounds would otherwise make it store them through `acc` every step (measured:
    // half the speed; returning them by value instead was as slow).
    let mut sums = *acc;
    for (p, b) in bp.chunks_exact(NR).enumerate() {
        for i in 0..MR {
            let ai = rows[i][p];
            for j in 0..NR {
                sums[i][j] = ai.mul_add(b[j], sums[i][j]);
            }
        }
    }
    *acc = sums;
}

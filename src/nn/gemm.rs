//! Matrix multiply into caller-owned memory: `C = alpha * A B + beta * C`, or `C = A B + bias`
//! with the bias broadcast over rows (a Linear layer's forward pass, optionally its ReLU),
//! split over a learner's threads when it has more than one (`split`).
//!
//! ndarray's `general_mat_mul` (matrixmultiply) allocates its packing buffers on every call;
//! the learners' updates must allocate nothing once warm, so this packs into per-thread
//! buffers that only ever grow (B always; A unless its rows are read in place). The micro-kernel is plain Rust over fixed-size arrays, compiled
//! once per [`Kernel`] (AVX-512, AVX2+FMA, portable) with a register tile sized for it, and
//! chosen at run time (no `unsafe` here). It uses `mul_add` throughout and sums over k in
//! order for every output element (outputs at most 4 wide are dot products of 8 partial sums
//! in a fixed tree instead, chosen by shape alone), so results depend neither on the kernel,
//! nor on blocking, nor on threads.

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};

use ndarray::{s, ArrayView1, ArrayView2, ArrayViewMut2, Axis};
use num_traits::Float;

use super::kernel::{active, Kernel};
use super::threads::available;

/// What happens to the accumulated products on their way into C.
#[derive(Debug, Clone, Copy)]
enum Epilogue<'a, T> {
    /// `C = alpha * AB + beta * C`; `beta == 0` never reads C (NaN in C is fine).
    Scale { alpha: T, beta: T },
    /// `C[i, j] = AB[i, j] + bias[j]`.
    BiasCols(&'a [T]),
    /// `C[i, j] = AB[i, j] + bias[i]` (the bias epilogue of a transposed problem).
    BiasRows(&'a [T]),
    /// `C[i, j] = max(AB[i, j] + bias[j], 0)`: a Linear layer and the ReLU after it.
    BiasReluCols(&'a [T]),
    /// `C[i, j] = max(AB[i, j] + bias[i], 0)`.
    BiasReluRows(&'a [T]),
}

impl<'a, T: Copy> Epilogue<'a, T> {
    /// The epilogues of C's columns `..at` and `at..`.
    fn split_columns(self, at: usize) -> (Epilogue<'a, T>, Epilogue<'a, T>) {
        match self {
            Epilogue::BiasCols(bias) => (
                Epilogue::BiasCols(&bias[..at]),
                Epilogue::BiasCols(&bias[at..]),
            ),
            Epilogue::BiasReluCols(bias) => (
                Epilogue::BiasReluCols(&bias[..at]),
                Epilogue::BiasReluCols(&bias[at..]),
            ),
            rows_or_scale => (rows_or_scale, rows_or_scale),
        }
    }

    /// The epilogues of C's rows `..at` and `at..`.
    fn split_rows(self, at: usize) -> (Epilogue<'a, T>, Epilogue<'a, T>) {
        match self {
            Epilogue::BiasRows(bias) => (
                Epilogue::BiasRows(&bias[..at]),
                Epilogue::BiasRows(&bias[at..]),
            ),
            Epilogue::BiasReluRows(bias) => (
                Epilogue::BiasReluRows(&bias[..at]),
                Epilogue::BiasReluRows(&bias[at..]),
            ),
            columns_or_scale => (columns_or_scale, columns_or_scale),
        }
    }

    /// The same epilogue for the transposed problem `C^T = B^T A^T`.
    fn transposed(self) -> Epilogue<'a, T> {
        match self {
            Epilogue::BiasCols(bias) => Epilogue::BiasRows(bias),
            Epilogue::BiasRows(bias) => Epilogue::BiasCols(bias),
            Epilogue::BiasReluCols(bias) => Epilogue::BiasReluRows(bias),
            Epilogue::BiasReluRows(bias) => Epilogue::BiasReluCols(bias),
            scale => scale,
        }
    }
}

/// Element types the kernels are compiled for.
pub trait GemmScalar: Float + Copy + Default + Send + Sync + 'static {
    /// One product on this thread, with `kernel`.
    #[doc(hidden)]
    fn run(
        kernel: Kernel,
        a: ArrayView2<Self>,
        b: ArrayView2<Self>,
        epilogue: EpilogueArg<'_, Self>,
        c: ArrayViewMut2<Self>,
    );
    /// The rows (MR) and the columns (NR) of one tile on `kernel`.
    #[doc(hidden)]
    fn tile_height(kernel: Kernel) -> usize;
    #[doc(hidden)]
    fn tile_width(kernel: Kernel) -> usize;
}

/// Opaque carrier of the epilogue through [`GemmScalar::run`].
#[doc(hidden)]
#[derive(Debug, Clone, Copy)]
pub struct EpilogueArg<'a, T>(Epilogue<'a, T>);

thread_local! {
    static PACK_F32: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
    static PACK_F64: RefCell<(Vec<f64>, Vec<f64>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

impl GemmScalar for f32 {
    fn tile_height(kernel: Kernel) -> usize {
        match kernel {
            Kernel::Avx512 => 10,
            Kernel::Avx2 => 5,
            Kernel::Portable => 4,
        }
    }

    fn tile_width(kernel: Kernel) -> usize {
        match kernel {
            Kernel::Avx512 => 32,
            Kernel::Avx2 => 16,
            Kernel::Portable => 8,
        }
    }

    fn run(
        kernel: Kernel,
        a: ArrayView2<f32>,
        b: ArrayView2<f32>,
        epilogue: EpilogueArg<'_, f32>,
        c: ArrayViewMut2<f32>,
    ) {
        PACK_F32.with(|cell| {
            let (pa, pb) = &mut *cell.borrow_mut();
            let e = epilogue.0;
            // Tiles: MR rows by NR columns of accumulators, NR a multiple of the vector
            // width, MR as many rows as the register file holds beside the B panel's vectors
            // (AVX-512: 32 registers, 10 x 2 accumulators; AVX2: 16 registers, 5 x 2;
            // MR 10 and 5 also divide the study's batch of 100 rows).
            match kernel {
                Kernel::Avx512 => oriented::<f32, 10, 32>(kernel, a, b, e, c, pa, pb),
                Kernel::Avx2 => oriented::<f32, 5, 16>(kernel, a, b, e, c, pa, pb),
                Kernel::Portable => oriented::<f32, 4, 8>(kernel, a, b, e, c, pa, pb),
            }
        })
    }
}

impl GemmScalar for f64 {
    fn tile_height(kernel: Kernel) -> usize {
        match kernel {
            Kernel::Avx512 => 10,
            Kernel::Avx2 => 4,
            Kernel::Portable => 4,
        }
    }

    fn tile_width(kernel: Kernel) -> usize {
        match kernel {
            Kernel::Avx512 => 16,
            Kernel::Avx2 => 8,
            Kernel::Portable => 4,
        }
    }

    fn run(
        kernel: Kernel,
        a: ArrayView2<f64>,
        b: ArrayView2<f64>,
        epilogue: EpilogueArg<'_, f64>,
        c: ArrayViewMut2<f64>,
    ) {
        PACK_F64.with(|cell| {
            let (pa, pb) = &mut *cell.borrow_mut();
            let e = epilogue.0;
            match kernel {
                Kernel::Avx512 => oriented::<f64, 10, 16>(kernel, a, b, e, c, pa, pb),
                Kernel::Avx2 => oriented::<f64, 4, 8>(kernel, a, b, e, c, pa, pb),
                Kernel::Portable => oriented::<f64, 4, 4>(kernel, a, b, e, c, pa, pb),
            }
        })
    }
}

fn check_shapes<T>(a: &ArrayView2<T>, b: &ArrayView2<T>, c: &ArrayViewMut2<T>) {
    let (m, k) = a.dim();
    let (k2, n) = b.dim();
    assert_eq!(k, k2, "gemm: A is {m}x{k} but B is {k2}x{n}");
    assert_eq!(
        c.dim(),
        (m, n),
        "gemm: C is {:?}, expected {m}x{n}",
        c.dim()
    );
}

/// `C = alpha * A B + beta * C` for any strides (transposed views included).
///
/// # Panics
/// When the shapes do not agree.
pub fn gemm<T: GemmScalar>(
    alpha: T,
    a: ArrayView2<T>,
    b: ArrayView2<T>,
    beta: T,
    c: ArrayViewMut2<T>,
) {
    check_shapes(&a, &b, &c);
    // A column-major C (the gradient of a weight stored transposed): the transposed
    // problem `C^T = B^T A^T` writes rows. Each element is the same sum in the same order
    // (as long as C^T is not narrow enough for the dot-product path).
    let (m, n) = c.dim();
    if m > DOT_MAX_N && n > 1 && c.strides()[0] == 1 && c.t().is_standard_layout() {
        let (at, bt, ct) = (a.reversed_axes(), b.reversed_axes(), c.reversed_axes());
        let scale = Epilogue::Scale { alpha, beta };
        return split(active(), bt, at, scale, ct, available());
    }
    split(
        active(),
        a,
        b,
        Epilogue::Scale { alpha, beta },
        c,
        available(),
    )
}

/// `C = A B + bias`, the bias added to every row (C's old contents are never read).
///
/// # Panics
/// When the shapes do not agree or the bias is not C's width or not contiguous.
pub fn gemm_bias<T: GemmScalar>(
    a: ArrayView2<T>,
    b: ArrayView2<T>,
    bias: ArrayView1<T>,
    c: ArrayViewMut2<T>,
) {
    let bias = checked_bias(&a, &b, &bias, &c);
    split(active(), a, b, Epilogue::BiasCols(bias), c, available())
}

/// `C = max(A B + bias, 0)`: [`gemm_bias`] with the ReLU applied as each tile is stored.
///
/// # Panics
/// As [`gemm_bias`].
pub fn gemm_bias_relu<T: GemmScalar>(
    a: ArrayView2<T>,
    b: ArrayView2<T>,
    bias: ArrayView1<T>,
    c: ArrayViewMut2<T>,
) {
    let bias = checked_bias(&a, &b, &bias, &c);
    split(active(), a, b, Epilogue::BiasReluCols(bias), c, available())
}

/// The bias of a bias epilogue as a slice, once the shapes are checked.
fn checked_bias<'a, T: GemmScalar>(
    a: &ArrayView2<T>,
    b: &ArrayView2<T>,
    bias: &ArrayView1<'a, T>,
    c: &ArrayViewMut2<T>,
) -> &'a [T] {
    check_shapes(a, b, c);
    assert_eq!(
        bias.len(),
        c.ncols(),
        "gemm: bias has {} entries for {} columns",
        bias.len(),
        c.ncols()
    );
    bias.to_slice().expect("gemm: the bias must be contiguous")
}

/// Products split over threads so far in this process (tests check that a split happened).
static SPLITS: AtomicU64 = AtomicU64::new(0);

pub fn products_split() -> u64 {
    SPLITS.load(Ordering::Relaxed)
}

/// Products smaller than this (multiply-adds) are not worth a second thread: on the
/// 2-core virtual machines measured, splitting the first layers' products (k = 24, 0.6M)
/// made them slower.
const SPLIT_MIN: usize = 1 << 21;

/// Splits a product over `ways` threads: by rows of C and A, or, when B is stored
/// column-major (a layer's forward pass, `x W^T`) so that packing it is a transpose worth
/// sharing, by columns of C and B at a multiple of the tile width. Each output element is
/// still summed by one tile over k in order, so the bits do not depend on the split; a
/// column split never leaves a half narrow enough for the dot-product path, which sums in
/// another order. (Columns when B is row-major were measured slower than one thread.)
fn split<T: GemmScalar>(
    kernel: Kernel,
    a: ArrayView2<'_, T>,
    b: ArrayView2<'_, T>,
    epilogue: Epilogue<'_, T>,
    c: ArrayViewMut2<'_, T>,
    ways: usize,
) {
    let (m, k) = a.dim();
    let n = b.ncols();
    if ways < 2 || m * n * k < SPLIT_MIN {
        return T::run(kernel, a, b, EpilogueArg(epilogue), c);
    }
    SPLITS.fetch_add(1, Ordering::Relaxed);
    let (first, second) = (ways / 2, ways - ways / 2);
    let nr = T::tile_width(kernel);
    let columns = n.div_ceil(nr) / 2 * nr;
    if b.strides()[0] == 1 && columns > DOT_MAX_N && n - columns > DOT_MAX_N {
        let (b_left, b_right) = b.split_at(Axis(1), columns);
        let (c_left, c_right) = c.split_at(Axis(1), columns);
        let (e_left, e_right) = epilogue.split_columns(columns);
        rayon_core::join(
            || split(kernel, a, b_left, e_left, c_left, first),
            || split(kernel, a, b_right, e_right, c_right, second),
        );
        return;
    }
    let mr = T::tile_height(kernel);
    let rows = m.div_ceil(mr) / 2 * mr;
    if rows == 0 || rows >= m {
        return T::run(kernel, a, b, EpilogueArg(epilogue), c);
    }
    let (a_top, a_bottom) = a.split_at(Axis(0), rows);
    let (c_top, c_bottom) = c.split_at(Axis(0), rows);
    let (e_top, e_bottom) = epilogue.split_rows(rows);
    rayon_core::join(
        || split(kernel, a_top, b, e_top, c_top, first),
        || split(kernel, a_bottom, b, e_bottom, c_bottom, second),
    );
}

/// Narrow outputs (a layer of 1 or 4 units) waste most of a column panel; the transposed
/// problem `C^T = B^T A^T` fills the tiles instead. Each element still sums over k in order.
fn oriented<T: GemmScalar, const MR: usize, const NR: usize>(
    kernel: Kernel,
    a: ArrayView2<'_, T>,
    b: ArrayView2<'_, T>,
    epilogue: Epilogue<'_, T>,
    c: ArrayViewMut2<'_, T>,
    pa: &mut Vec<T>,
    pb: &mut Vec<T>,
) {
    let (m, n) = (a.nrows(), b.ncols());
    if n <= DOT_MAX_N && a.as_slice().is_some() && b.t().as_slice().is_some() {
        kernel.dispatch(Dot {
            a,
            bt: b.reversed_axes(),
            epilogue,
            c,
        });
    } else if n < NR && n < m {
        let (at, bt, ct) = (a.reversed_axes(), b.reversed_axes(), c.reversed_axes());
        kernel.dispatch(Gemm::<T, MR, NR> {
            a: bt,
            b: at,
            epilogue: epilogue.transposed(),
            c: ct,
            pa,
            pb,
        });
    } else {
        kernel.dispatch(Gemm::<T, MR, NR> {
            a,
            b,
            epilogue,
            c,
            pa,
            pb,
        });
    }
}

/// Outputs this narrow (a policy's 4 actions, a critic's 1 value) are dot products.
pub const DOT_MAX_N: usize = 4;
/// Partial sums per dot product, one vector of f32.
const LANES: usize = 8;
/// `C[i, j] = A[i, :] . Bt[j, :]` for row-major A and Bt: eight partial sums over k (p = l
/// mod 8, in order, from zero, the k % 8 tail into the first lanes) added in a fixed tree.
/// Used whenever C has at most [`DOT_MAX_N`] columns, so a layer gives the same bits
/// whatever the batch size.
struct Dot<'a, 'b, 'e, 'c, T> {
    a: ArrayView2<'a, T>,
    bt: ArrayView2<'b, T>,
    epilogue: Epilogue<'e, T>,
    c: ArrayViewMut2<'c, T>,
}

#[inline(always)]
fn tree<T: GemmScalar>(l: &[T; LANES]) -> T {
    ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7]))
}

#[inline(always)]
fn dot_one<T: GemmScalar>(row: &[T], col: &[T]) -> T {
    let full = row.len() - row.len() % LANES;
    let mut lanes = [T::zero(); LANES];
    for (x, w) in row[..full]
        .chunks_exact(LANES)
        .zip(col[..full].chunks_exact(LANES))
    {
        for l in 0..LANES {
            lanes[l] = x[l].mul_add(w[l], lanes[l]);
        }
    }
    for (l, (&x, &w)) in row[full..].iter().zip(&col[full..]).enumerate() {
        lanes[l] = x.mul_add(w, lanes[l]);
    }
    tree(&lanes)
}

impl<T: GemmScalar> pulp::WithSimd for Dot<'_, '_, '_, '_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Dot {
            a,
            bt,
            epilogue,
            mut c,
        } = self;
        let a = a.as_slice().expect("row-major A");
        let b = bt.as_slice().expect("row-major B^T");
        let k = bt.ncols();
        let (m, n) = c.dim();
        for i in 0..m {
            let row = &a[i * k..(i + 1) * k];
            for j in 0..n {
                let v = dot_one(row, &b[j * k..(j + 1) * k]);
                let slot = &mut c[(i, j)];
                *slot = finish(epilogue, v, *slot, i, j);
            }
        }
    }
}

/// One product as a `pulp` operation: `with_simd` is always inlined into the function
/// compiled for the detected instruction set, and so is everything below it.
struct Gemm<'a, 'b, 'e, 'c, 'p, T, const MR: usize, const NR: usize> {
    a: ArrayView2<'a, T>,
    b: ArrayView2<'b, T>,
    epilogue: Epilogue<'e, T>,
    c: ArrayViewMut2<'c, T>,
    pa: &'p mut Vec<T>,
    pb: &'p mut Vec<T>,
}

impl<T: GemmScalar, const MR: usize, const NR: usize> pulp::WithSimd
    for Gemm<'_, '_, '_, '_, '_, T, MR, NR>
{
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        gemm_packed::<T, MR, NR>(self.a, self.b, self.epilogue, self.c, self.pa, self.pb);
    }
}

fn grow<T: Default + Clone>(buf: &mut Vec<T>, len: usize) {
    if buf.len() < len {
        buf.resize(len, T::default());
    }
}

#[inline(always)]
fn finish<T: GemmScalar>(epilogue: Epilogue<'_, T>, v: T, old: T, i: usize, j: usize) -> T {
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
fn store_row<T: GemmScalar, const N: usize>(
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
        Epilogue::BiasCols(bias) if out.len() == N => {
            let bias: &[T; N] = bias[j0..j0 + N].try_into().expect("N entries");
            for ((o, &v), &b) in out.iter_mut().zip(acc).zip(bias) {
                *o = v + b;
            }
        }
        Epilogue::BiasReluCols(bias) if out.len() == N => {
            let bias: &[T; N] = bias[j0..j0 + N].try_into().expect("N entries");
            for ((o, &v), &b) in out.iter_mut().zip(acc).zip(bias) {
                *o = relu(v + b);
            }
        }
        _ => store_slice(epilogue, out, acc, i, j0),
    }
}

#[inline(always)]
fn gemm_packed<T: GemmScalar, const MR: usize, const NR: usize>(
    a: ArrayView2<T>,
    b: ArrayView2<T>,
    epilogue: Epilogue<'_, T>,
    mut c: ArrayViewMut2<T>,
    pa: &mut Vec<T>,
    pb: &mut Vec<T>,
) {
    let (m, k) = a.dim();
    let n = b.ncols();
    if m == 0 || n == 0 {
        return;
    }
    let dense = c.strides() == [n as isize, 1];
    if (k <= RANK1_MAX || m < MR) && dense && b.as_slice().is_some() {
        rank1::<T>(a, b, epilogue, c, pb);
        return;
    }
    let m_panels = m.div_ceil(MR);
    grow(pb, NR * k);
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
        grow(pa, m_panels * MR * k);
        pack::<T, MR>(&a, &mut pa[..m_panels * MR * k]);
        Panels::Packed(&pa[..m_panels * MR * k])
    };
    let bt = b.t();
    // B is packed one column panel at a time, just before its tiles run. (Blocking along k
    // as well was measured slower for these sizes, k <= 600; so was transposing in 8 x 8
    // register blocks.) How C is written is decided once, not per tile: with k as small as
    // a first layer's 24, a tile's bookkeeping costs as much as its arithmetic.
    if dense {
        // Row-major C without gaps (a prefix of a RowBuf, a weight gradient): one slice.
        let data = c.as_slice_memory_order_mut().expect("dense C");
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
/// registers. Measured on f32's AVX2 tile (5 rows, faster than packing); the 4-row tiles
/// (f64's AVX2, the portable kernel) follow it unmeasured. AVX-512's 10 rows would hold ten
/// pointers in the 16 general registers, not measured, so its tiles still read packed panels.
const IN_PLACE_MR: usize = 5;
/// The shortest k read in place: below it (a first layer's 24 or 28 inputs) a tile's few
/// multiply-adds do not pay for finding its rows, and packing A was measured faster.
const IN_PLACE_K: usize = 64;

/// A's panels of MR rows, as the tiles read them.
#[derive(Clone, Copy)]
enum Panels<'a, T> {
    /// A itself, row-major: a panel is MR of its rows (the last panel repeats A's last row
    /// where A runs out; those sums are never stored).
    Rows(&'a [T]),
    /// Packed by [`pack`]: k-major panels, zero-padded.
    Packed(&'a [T]),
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
                    let rows: [&[T]; MR] = std::array::from_fn(|i| {
                        let start = (i0 + i).min(m - 1) * k;
                        &a[start..start + k]
                    });
                    microkernel_rows::<T, MR, NR>(&rows, bp, &mut acc);
                }
                Panels::Packed(pa) => {
                    microkernel::<T, MR, NR>(&pa[ip * MR * k..(ip + 1) * MR * k], bp, &mut acc);
                }
            }
            store(i0, j0, MR.min(m - i0), nr, &acc);
        }
    }
}

/// Products this short in k, or this thin in m, are sums of rank-1 updates.
const RANK1_MAX: usize = 4;

/// `C[i, :] = sum_p A[i, p] B[p, :]` accumulated over p in order from zero, exactly as the
/// packed kernel accumulates, so both give the same bits; for row-major B and dense C.
#[inline(always)]
fn rank1<T: GemmScalar>(
    a: ArrayView2<T>,
    b: ArrayView2<T>,
    epilogue: Epilogue<'_, T>,
    mut c: ArrayViewMut2<T>,
    scratch: &mut Vec<T>,
) {
    let (m, k) = a.dim();
    let n = b.ncols();
    let b = b.as_slice().expect("row-major B");
    grow(scratch, n);
    let acc = &mut scratch[..n];
    let out = c.as_slice_memory_order_mut().expect("dense C");
    for i in 0..m {
        acc.fill(T::zero());
        for p in 0..k {
            let x = a[(i, p)];
            for (s, &w) in acc.iter_mut().zip(&b[p * n..(p + 1) * n]) {
                *s = x.mul_add(w, *s);
            }
        }
        store_slice(epilogue, &mut out[i * n..(i + 1) * n], acc, i, 0);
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
fn pack_panel<T: GemmScalar, const R: usize>(x: &ArrayView2<T>, i0: usize, panel: &mut [T]) {
    let (rows, k) = x.dim();
    let live = R.min(rows - i0);
    if live < R {
        for slot in panel.chunks_exact_mut(R) {
            slot[live..].fill(T::zero());
        }
    }
    let [row_stride, col_stride] = [x.strides()[0], x.strides()[1]];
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

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn naive(a: &ArrayView2<f64>, b: &ArrayView2<f64>) -> Array2<f64> {
        let (m, k) = a.dim();
        let n = b.ncols();
        Array2::from_shape_fn((m, n), |(i, j)| (0..k).map(|p| a[(i, p)] * b[(p, j)]).sum())
    }

    fn filled(m: usize, n: usize, seed: u64) -> Array2<f64> {
        let mut x = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
        Array2::from_shape_fn((m, n), |_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % 2001) as f64 / 1000.0 - 1.0
        })
    }

    /// Checks an f32 product against the exact one of the same (f32-rounded) operands, plus
    /// a bias. A sum of k rounded terms errs by about sqrt(k) * eps * sum |a b| (the
    /// worst case is k * eps); `2 sqrt(k) eps sum |a b|` leaves room for that and is still
    /// far below any one term of these operands, so a kernel that drops, repeats or
    /// misplaces a term cannot pass. Returns the largest error in units of that bound.
    fn check_f32(
        what: &str,
        got: &Array2<f32>,
        a: &Array2<f32>,
        b: ArrayView2<f32>,
        bias: Option<&ndarray::Array1<f32>>,
    ) -> f64 {
        let (m, k) = a.dim();
        let n = b.ncols();
        let mut worst = 0.0f64;
        for i in 0..m {
            for j in 0..n {
                let (mut exact, mut magnitude) = (0.0f64, 0.0f64);
                for p in 0..k {
                    let t = a[(i, p)] as f64 * b[(p, j)] as f64;
                    exact += t;
                    magnitude += t.abs();
                }
                if let Some(bias) = bias {
                    exact += bias[j] as f64;
                    magnitude += (bias[j] as f64).abs();
                }
                let bound = 2.0 * (k as f64).sqrt() * f32::EPSILON as f64 * magnitude;
                let err = (got[(i, j)] as f64 - exact).abs();
                assert!(
                    err <= bound,
                    "{what} [{i},{j}]: {} vs exact {exact} (error {err:.3e} > {bound:.3e})",
                    got[(i, j)]
                );
                worst = worst.max(err / bound.max(f64::MIN_POSITIVE));
            }
        }
        worst
    }

    #[test]
    fn matches_naive_on_odd_shapes_and_transposes() {
        for &(m, k, n) in &[
            (1, 1, 1),
            (7, 3, 5),
            (100, 24, 600),
            (13, 100, 17),
            (6, 16, 16),
            (100, 256, 4),
            (33, 1, 65),
            (9, 600, 20),
            (11, 520, 3),
        ] {
            let a = filled(m, k, 1);
            let b = filled(k, n, 2);
            let expect = naive(&a.view(), &b.view());
            let mut c = Array2::from_elem((m, n), f64::NAN);
            gemm(1.0, a.view(), b.view(), 0.0, c.view_mut());
            assert!(
                c.iter()
                    .zip(expect.iter())
                    .all(|(x, y)| (x - y).abs() < 1e-12),
                "{m}x{k}x{n}"
            );
            // Transposed operands, alpha and beta.
            let at = a.t().to_owned();
            let bt = b.t().to_owned();
            let mut c2 = filled(m, n, 3);
            let before = c2.clone();
            gemm(0.5, at.t(), bt.t(), 2.0, c2.view_mut());
            for ((x, y), z) in c2.iter().zip(expect.iter()).zip(before.iter()) {
                assert!((x - (0.5 * y + 2.0 * z)).abs() < 1e-12);
            }
            // The bias epilogue equals the product plus the bias.
            let bias = filled(1, n, 4).row(0).to_owned();
            let mut c3 = Array2::from_elem((m, n), f64::NAN);
            gemm_bias(a.view(), b.view(), bias.view(), c3.view_mut());
            for ((x, y), j) in c3.iter().zip(expect.iter()).zip((0..m * n).map(|q| q % n)) {
                assert!((x - (y + bias[j])).abs() < 1e-12);
            }
            // f32 agrees with f64 to single precision.
            let a32 = a.mapv(|v| v as f32);
            let b32 = b.mapv(|v| v as f32);
            let mut c32 = Array2::<f32>::zeros((m, n));
            gemm(1.0f32, a32.view(), b32.view(), 0.0, c32.view_mut());
            let worst = check_f32(&format!("{m}x{k}x{n}"), &c32, &a32, b32.view(), None);
            eprintln!("{m}x{k}x{n}: f32 error at most {worst:.3} of its bound");
        }
    }

    #[test]
    fn every_path_agrees_and_one_row_equals_its_row_in_a_batch() {
        for &(m, k, n) in &[
            (100, 256, 1),
            (100, 256, 4),
            (1, 24, 256),
            (100, 1, 256),
            (4, 100, 256),
            (100, 28, 256),
            (2, 7, 3),
        ] {
            let x = filled(m, k, 11);
            let w = filled(n, k, 12); // a Linear weight [out, in]
            let bias = filled(1, n, 13).row(0).to_owned();
            let x32 = x.mapv(|v| v as f32);
            let w32 = w.mapv(|v| v as f32);
            let b32 = bias.mapv(|v| v as f32);
            let mut y = Array2::<f32>::zeros((m, n));
            gemm_bias(x32.view(), w32.t(), b32.view(), y.view_mut());
            check_f32(&format!("{m}x{k}x{n} bias"), &y, &x32, w32.t(), Some(&b32));
            // Acting on one observation gives exactly the row the batch gives.
            let mut one = Array2::<f32>::zeros((1, n));
            gemm_bias(
                x32.slice(ndarray::s![m - 1..m, ..]),
                w32.t(),
                b32.view(),
                one.view_mut(),
            );
            assert_eq!(
                one.row(0),
                y.row(m - 1),
                "{m}x{k}x{n}: batch of one differs"
            );
        }
    }

    /// A read in place (row-major, contiguous) and the same A packed (a view with gaps
    /// between its rows) give the same bits, partial last panels and short k included.
    #[test]
    fn a_read_in_place_gives_the_bits_of_a_packed() {
        for &(m, k, n) in &[
            (13, 100, 17),
            (9, 600, 20),
            (101, 256, 256),
            (6, 64, 33),
            (7, 63, 16),
        ] {
            let a = filled(m, k, 31).mapv(|v| v as f32);
            let b = filled(k, n, 32).mapv(|v| v as f32);
            let bias = filled(1, n, 33).row(0).mapv(|v| v as f32);
            let mut wide = Array2::<f32>::zeros((m, k + 3));
            wide.slice_mut(ndarray::s![.., ..k]).assign(&a);
            let gapped = wide.slice(ndarray::s![.., ..k]);
            assert!(gapped.to_slice().is_none(), "the view must force packing");
            let (mut dense, mut packed) = (Array2::zeros((m, n)), Array2::zeros((m, n)));
            gemm_bias_relu(a.view(), b.view(), bias.view(), dense.view_mut());
            gemm_bias_relu(gapped, b.view(), bias.view(), packed.view_mut());
            let bits = |c: &Array2<f32>| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&dense), bits(&packed), "{m}x{k}x{n}");
        }
    }

    #[test]
    #[should_panic(expected = "gemm: A is 2x3 but B is 4x2")]
    fn shape_mismatch_panics_with_the_shapes() {
        let a = Array2::<f32>::zeros((2, 3));
        let b = Array2::<f32>::zeros((4, 2));
        let mut c = Array2::<f32>::zeros((2, 2));
        gemm(1.0, a.view(), b.view(), 0.0, c.view_mut());
    }
}

//! Matrix multiply into caller-owned memory: `C = alpha * A B + beta * C`, or `C = A B + bias`
//! with the bias broadcast over rows (a Linear layer's forward pass, optionally its ReLU),
//! split over a learner's threads when it has more than one (`split`).
//!
//! ndarray's `general_mat_mul` (matrixmultiply) allocates its packing buffers on every call;
//! the learners' updates must allocate nothing once warm, so this packs into per-thread
//! buffers that only ever grow (B always; A unless its rows are read in place). The
//! micro-kernel is plain Rust over fixed-size arrays, compiled once per [`Kernel`] (AVX-512,
//! AVX2+FMA, portable) with a register tile sized for it, and chosen at run time (no `unsafe`
//! here); the f32 tiles of AVX2 and AVX-512 (`named_tiles.rs` over `lanes.rs`) and the
//! rank-1 sums and dot products of both (AVX2's vectors, `avx2.rs`, `avx2_dot.rs`) name
//! their vectors instead (the generic code kept their sums in memory or one chain at a
//! time), with the same operations. It uses `mul_add` throughout and sums over k in order
//! for every output element (outputs at most 4 wide, from contiguous rows of A and columns of
//! B, are dot products of 8 partial sums in a fixed tree instead: `dot_operands`), so results
//! depend neither on the kernel, nor on blocking, nor on threads.

use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

use ndarray::{s, ArrayView1, ArrayView2, ArrayViewMut2, Axis};

use super::kernel::{active, Kernel};
use super::threads::available;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx2_dot;
mod dot;
mod epilogue;
#[cfg(any(target_arch = "x86_64", test))]
mod lanes;
#[cfg(any(target_arch = "x86_64", test))]
mod named_tiles;
mod rate;
mod scalar;
#[cfg(test)]
mod tests;
mod tiles;
mod transpose;
#[cfg(any(target_arch = "x86_64", test))]
mod vector_epilogue;

pub use dot::DOT_MAX_N;
use epilogue::Epilogue;
#[doc(hidden)]
pub use epilogue::EpilogueArg;
pub use rate::{multiply_add_peak, multiply_adds, PEAK_SECONDS};
pub use scalar::GemmScalar;

/// The order of a product's sums over k, decided once on the whole product's operands (see
/// [`SumOrder::of`]) before it is split over threads or cut into tiles.
#[doc(hidden)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SumOrder {
    /// Dot products, 8 partial sums in a fixed tree: outputs at most [`DOT_MAX_N`] wide whose
    /// rows of A and columns of B are contiguous (`dot.rs`).
    Dot,
    /// In order over k, fused multiply-adds from zero: every other product, and a few columns
    /// of one that sums so ([`gemm_columns`]).
    InOrder,
}

impl SumOrder {
    /// The order of the product of `a` and `b`.
    fn of<T>(a: &ArrayView2<T>, b: &ArrayView2<T>) -> SumOrder {
        let contiguous = a.is_standard_layout() && b.t().is_standard_layout();
        if b.ncols() <= DOT_MAX_N && contiguous {
            SumOrder::Dot
        } else {
            SumOrder::InOrder
        }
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

/// Checks a product's shapes and counts its multiply-adds for [`multiply_adds`].
fn admit<T>(a: &ArrayView2<T>, b: &ArrayView2<T>, c: &ArrayViewMut2<T>) {
    check_shapes(a, b, c);
    rate::count(a.nrows() * a.ncols() * b.ncols());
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
    admit(&a, &b, &c);
    // A column-major C (the gradient of a weight stored transposed): the transposed
    // problem `C^T = B^T A^T` writes rows. Each element is the same sum in the same order
    // (as long as C^T is not narrow enough for the dot-product path).
    let (m, n) = c.dim();
    if m > DOT_MAX_N && n > 1 && c.strides()[0] == 1 && c.t().is_standard_layout() {
        let (at, bt, ct) = (a.reversed_axes(), b.reversed_axes(), c.reversed_axes());
        let (scale, order) = (Epilogue::Scale { alpha, beta }, SumOrder::of(&bt, &at));
        return split(active(), bt, at, scale, order, ct, available());
    }
    let (scale, order) = (Epilogue::Scale { alpha, beta }, SumOrder::of(&a, &b));
    split(active(), a, b, scale, order, c, available())
}

/// Columns `columns` of `alpha * A B`, into `C = alpha * A B[:, columns] + beta * C`: each
/// element the bits [`gemm`] gives it in the whole product into a row-major C. (A critic's
/// actor step wants the input gradient of its 4 action inputs of 28.)
///
/// A product at most [`DOT_MAX_N`] wide (from contiguous rows of A and columns of B) is a
/// dot product, summed in another order than a wider one's tiles; so the order is the whole
/// product's (`SumOrder::of` on all of B): the columns of a product that sums in order are
/// summed in order, however few they are, and those of a dot product take the dot path.
///
/// # Panics
/// When the shapes do not agree or `columns` is not within B's.
pub fn gemm_columns<T: GemmScalar>(
    alpha: T,
    a: ArrayView2<T>,
    b: ArrayView2<T>,
    columns: Range<usize>,
    beta: T,
    c: ArrayViewMut2<T>,
) {
    assert!(
        columns.start <= columns.end && columns.end <= b.ncols(),
        "gemm: columns {columns:?} of B's {}",
        b.ncols()
    );
    let order = SumOrder::of(&a, &b);
    let b = b.slice_move(s![.., columns]);
    admit(&a, &b, &c);
    let scale = Epilogue::Scale { alpha, beta };
    split(active(), a, b, scale, order, c, available())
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
    let (epilogue, order) = (Epilogue::BiasCols(bias), SumOrder::of(&a, &b));
    split(active(), a, b, epilogue, order, c, available())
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
    let (epilogue, order) = (Epilogue::BiasReluCols(bias), SumOrder::of(&a, &b));
    split(active(), a, b, epilogue, order, c, available())
}

/// The bias of a bias epilogue as a slice, once the shapes are checked (and the product
/// counted).
fn checked_bias<'a, T: GemmScalar>(
    a: &ArrayView2<T>,
    b: &ArrayView2<T>,
    bias: &ArrayView1<'a, T>,
    c: &ArrayViewMut2<T>,
) -> &'a [T] {
    admit(a, b, c);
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
/// still summed by one tile over k in `order`, decided on the whole product, so the bits do
/// not depend on the split; a column split leaves no half narrower than a dot product's,
/// which would waste a tile's columns. (Columns when B is row-major were measured slower
/// than one thread.)
fn split<T: GemmScalar>(
    kernel: Kernel,
    a: ArrayView2<'_, T>,
    b: ArrayView2<'_, T>,
    epilogue: Epilogue<'_, T>,
    order: SumOrder,
    c: ArrayViewMut2<'_, T>,
    ways: usize,
) {
    let (m, k) = a.dim();
    let n = b.ncols();
    if ways < 2 || m * n * k < SPLIT_MIN {
        return T::run(kernel, a, b, EpilogueArg(epilogue), order, c);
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
            || split(kernel, a, b_left, e_left, order, c_left, first),
            || split(kernel, a, b_right, e_right, order, c_right, second),
        );
        return;
    }
    let mr = T::tile_height(kernel);
    let rows = m.div_ceil(mr) / 2 * mr;
    if rows == 0 || rows >= m {
        return T::run(kernel, a, b, EpilogueArg(epilogue), order, c);
    }
    let (a_top, a_bottom) = a.split_at(Axis(0), rows);
    let (c_top, c_bottom) = c.split_at(Axis(0), rows);
    let (e_top, e_bottom) = epilogue.split_rows(rows);
    rayon_core::join(
        || split(kernel, a_top, b, e_top, order, c_top, first),
        || split(kernel, a_bottom, b, e_bottom, order, c_bottom, second),
    );
}

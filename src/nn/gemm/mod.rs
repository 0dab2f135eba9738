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
//! time), with the same operations. It uses `mul_add` throughout and
//! sums over k in order for every output element (outputs at most 4 wide are dot products of 8 partial sums
//! in a fixed tree instead, chosen by shape alone), so results depend neither on the kernel,
//! nor on blocking, nor on threads.

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};

use ndarray::{ArrayView1, ArrayView2, ArrayViewMut2, Axis};
use num_traits::Float;

use super::buffer::LineVec;
use super::kernel::{active, Kernel};
use super::threads::available;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx2_dot;
mod dot;
#[cfg(any(target_arch = "x86_64", test))]
mod lanes;
#[cfg(any(target_arch = "x86_64", test))]
mod named_tiles;
mod rate;
#[cfg(test)]
mod tests;
mod tiles;
mod transpose;

use dot::Dot;
pub use dot::DOT_MAX_N;
pub use rate::{multiply_add_peak, multiply_adds, PEAK_SECONDS};
use tiles::gemm_packed;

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
    /// `panel[p * R + i] = rows[i][p]` by vector shuffles where this type and CPU have
    /// them; false (nothing written) where not.
    #[doc(hidden)]
    fn rows_into_panel<const R: usize>(rows: &[&[Self]; R], panel: &mut [Self]) -> bool {
        let _ = (rows, panel);
        false
    }
    /// Every MR x NR tile of a product into gapless row-major C (`m` rows) with the vectors
    /// named, where this type and `kernel` have such tiles: A's panels in place or packed,
    /// B packed panel by panel into `pb`. False (nothing done) where not.
    #[doc(hidden)]
    fn explicit_tiles<const MR: usize, const NR: usize>(
        kernel: Kernel,
        panels: tiles::Panels<'_, Self>,
        pb: &mut [Self],
        bt: &ArrayView2<Self>,
        m: usize,
        epilogue: EpilogueArg<'_, Self>,
        c: &mut [Self],
    ) -> bool {
        let _ = (kernel, panels, pb, bt, m, epilogue, c);
        false
    }
    /// The leading columns of a short-k or thin product (`tiles.rs`'s `rank1`: row-major `b`,
    /// dense row-major `c`) with the vectors named, where this type and `kernel` have them;
    /// how many columns it did in every row (0: none).
    #[doc(hidden)]
    fn explicit_rank1(
        kernel: Kernel,
        a: ArrayView2<Self>,
        b: &[Self],
        epilogue: EpilogueArg<'_, Self>,
        c: &mut [Self],
    ) -> usize {
        let _ = (kernel, a, b, epilogue, c);
        0
    }
    /// The dot-product path (`dot.rs`) with the vectors named, where this type and `kernel`
    /// have it: row-major `a` (C's rows) and `bt` (C's columns), both `k` wide. False
    /// (nothing done) where not.
    #[doc(hidden)]
    fn explicit_dot(
        kernel: Kernel,
        a: &[Self],
        bt: &[Self],
        k: usize,
        epilogue: EpilogueArg<'_, Self>,
        c: &mut ArrayViewMut2<Self>,
    ) -> bool {
        let _ = (kernel, a, bt, k, epilogue, c);
        false
    }
}

/// Opaque carrier of the epilogue through [`GemmScalar::run`].
#[doc(hidden)]
#[derive(Debug, Clone, Copy)]
pub struct EpilogueArg<'a, T>(Epilogue<'a, T>);

thread_local! {
    // On a cache line, so that each panel's rows (16 floats of AVX2's B, 32 of AVX-512's) are
    // whole lines.
    static PACK_F32: RefCell<(LineVec<f32>, LineVec<f32>)> = const { RefCell::new((LineVec::new(), LineVec::new())) };
    static PACK_F64: RefCell<(LineVec<f64>, LineVec<f64>)> = const { RefCell::new((LineVec::new(), LineVec::new())) };
}

/// AVX2's and AVX-512's f32 tiles, rows by columns (see [`GemmScalar::run`] for f32): the
/// generic tiles and `named_tiles.rs`'s both take them from here.
const AVX2_MR: usize = 6;
const AVX2_NR: usize = 16;
const AVX512_MR: usize = 10;
const AVX512_NR: usize = 32;

/// AVX2's instructions where `kernel` is the AVX2 or the AVX-512 one (which run only where
/// the CPU has them, `Kernel::dispatch`; every AVX-512 CPU has AVX2): the rank-1 and dot
/// paths with named vectors take them.
#[cfg(target_arch = "x86_64")]
fn avx2_of(kernel: Kernel) -> Option<pulp::x86::V3> {
    matches!(kernel, Kernel::Avx2 | Kernel::Avx512)
        .then(|| pulp::x86::V3::try_new().expect("AVX2 or AVX-512 kernel on a CPU without AVX2"))
}

#[cfg(test)]
thread_local! {
    /// Set by [`tests::with_emulated_avx512_tiles`]: this thread's f32 products take
    /// AVX-512's 10 x 32 tiles with named vectors, emulated (`lanes::Emulated16`).
    static EMULATED_AVX512_TILES: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    /// How many products this thread ran through them.
    static EMULATED_TILE_PRODUCTS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

impl GemmScalar for f32 {
    fn tile_height(kernel: Kernel) -> usize {
        match kernel {
            Kernel::Avx512 => AVX512_MR,
            Kernel::Avx2 => AVX2_MR,
            Kernel::Portable => 4,
        }
    }

    fn tile_width(kernel: Kernel) -> usize {
        match kernel {
            Kernel::Avx512 => AVX512_NR,
            Kernel::Avx2 => AVX2_NR,
            Kernel::Portable => 8,
        }
    }

    fn rows_into_panel<const R: usize>(rows: &[&[f32]; R], panel: &mut [f32]) -> bool {
        transpose::rows_into_panel_f32(rows, panel)
    }

    fn explicit_tiles<const MR: usize, const NR: usize>(
        kernel: Kernel,
        panels: tiles::Panels<'_, f32>,
        pb: &mut [f32],
        bt: &ArrayView2<f32>,
        m: usize,
        epilogue: EpilogueArg<'_, f32>,
        c: &mut [f32],
    ) -> bool {
        let e = epilogue.0;
        #[cfg(test)]
        if EMULATED_AVX512_TILES.with(std::cell::Cell::get) && (MR, NR) == (AVX512_MR, AVX512_NR) {
            EMULATED_TILE_PRODUCTS.with(|n| n.set(n.get() + 1));
            let emulated = lanes::Emulated16;
            named_tiles::tiles::<_, AVX512_MR, AVX512_NR>(emulated, panels, pb, bt, m, e, c);
            return true;
        }
        // The shapes are checked at run time and named as constants in the calls, so that
        // each named-vector tile is compiled only at its own shape.
        #[cfg(target_arch = "x86_64")]
        match kernel {
            Kernel::Avx2 if (MR, NR) == (AVX2_MR, AVX2_NR) => {
                let v3 = pulp::x86::V3::try_new().expect("AVX2 kernel on a CPU without it");
                named_tiles::tiles::<_, AVX2_MR, AVX2_NR>(v3, panels, pb, bt, m, e, c);
                return true;
            }
            Kernel::Avx512 if (MR, NR) == (AVX512_MR, AVX512_NR) => {
                let v4 = pulp::x86::V4::try_new().expect("AVX-512 kernel on a CPU without it");
                named_tiles::tiles::<_, AVX512_MR, AVX512_NR>(v4, panels, pb, bt, m, e, c);
                return true;
            }
            _ => {}
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (kernel, panels, pb, bt, m, e, c);
        false
    }

    fn explicit_rank1(
        kernel: Kernel,
        a: ArrayView2<f32>,
        b: &[f32],
        epilogue: EpilogueArg<'_, f32>,
        c: &mut [f32],
    ) -> usize {
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = avx2_of(kernel) {
            return avx2::rank1(v3, a, b, epilogue.0, c);
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (kernel, a, b, epilogue, c);
        0
    }

    fn explicit_dot(
        kernel: Kernel,
        a: &[f32],
        bt: &[f32],
        k: usize,
        epilogue: EpilogueArg<'_, f32>,
        c: &mut ArrayViewMut2<f32>,
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = avx2_of(kernel) {
            avx2_dot::dot(v3, a, bt, k, epilogue.0, c);
            return true;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (kernel, a, bt, k, epilogue, c);
        false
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
            // (AVX-512: 32 registers, 10 x 2 accumulators; AVX2: 16 registers, 6 x 2 beside
            // two B vectors and one broadcast of A). AVX2's 6 rows were measured against 5
            // on the Zen 3 EPYC: SAC's update (batch 256) 2.7% faster, TD3's (batch 100,
            // which 5 divides) unchanged; the tile's shape changes no sum.
            #[cfg(test)]
            if EMULATED_AVX512_TILES.with(std::cell::Cell::get) {
                return oriented::<f32, AVX512_MR, AVX512_NR>(kernel, a, b, e, c, pa, pb);
            }
            match kernel {
                Kernel::Avx512 => oriented::<f32, AVX512_MR, AVX512_NR>(kernel, a, b, e, c, pa, pb),
                Kernel::Avx2 => oriented::<f32, AVX2_MR, AVX2_NR>(kernel, a, b, e, c, pa, pb),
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
    pa: &mut LineVec<T>,
    pb: &mut LineVec<T>,
) {
    let (m, n) = (a.nrows(), b.ncols());
    if let (true, Some(rows), Some(cols)) = (n <= DOT_MAX_N, a.as_slice(), b.t().as_slice()) {
        let mut c = c;
        if T::explicit_dot(kernel, rows, cols, b.nrows(), EpilogueArg(epilogue), &mut c) {
            return;
        }
        kernel.dispatch(Dot {
            a,
            bt: b.reversed_axes(),
            epilogue,
            c,
        });
    } else if n < NR && n < m {
        let (at, bt, ct) = (a.reversed_axes(), b.reversed_axes(), c.reversed_axes());
        kernel.dispatch(Gemm::<T, MR, NR> {
            kernel,
            a: bt,
            b: at,
            epilogue: epilogue.transposed(),
            c: ct,
            pa,
            pb,
        });
    } else {
        kernel.dispatch(Gemm::<T, MR, NR> {
            kernel,
            a,
            b,
            epilogue,
            c,
            pa,
            pb,
        });
    }
}

/// One product as a `pulp` operation: `with_simd` is always inlined into the function
/// compiled for the detected instruction set, and so is everything below it.
struct Gemm<'a, 'b, 'e, 'c, 'p, T, const MR: usize, const NR: usize> {
    kernel: Kernel,
    a: ArrayView2<'a, T>,
    b: ArrayView2<'b, T>,
    epilogue: Epilogue<'e, T>,
    c: ArrayViewMut2<'c, T>,
    pa: &'p mut LineVec<T>,
    pb: &'p mut LineVec<T>,
}

impl<T: GemmScalar, const MR: usize, const NR: usize> pulp::WithSimd
    for Gemm<'_, '_, '_, '_, '_, T, MR, NR>
{
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        gemm_packed::<T, MR, NR>(
            self.kernel,
            self.a,
            self.b,
            self.epilogue,
            self.c,
            self.pa,
            self.pb,
        );
    }
}

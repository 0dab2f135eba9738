//! The element types the kernels are compiled for (f32 and f64): each type's tile shapes per
//! kernel, its per-thread packing buffers, and the paths with named vectors that f32 has on
//! x86-64 (AVX2's and AVX-512's tiles, rank-1 sums and dot products).

use std::cell::RefCell;

use ndarray::{ArrayView2, ArrayViewMut2};
use num_traits::Float;

use super::dot::Dot;
use super::epilogue::Epilogue;
use super::epilogue::EpilogueArg;
#[cfg(test)]
use super::lanes;
#[cfg(any(target_arch = "x86_64", test))]
use super::named_tiles;
use super::tiles::gemm_packed;
#[cfg(target_arch = "x86_64")]
use super::{avx2, avx2_dot};
use super::{tiles, transpose, SumOrder};
use crate::nn::buffer::LineVec;
use crate::nn::kernel::Kernel;

/// Element types the kernels are compiled for.
pub trait GemmScalar: Float + Copy + Default + Send + Sync + 'static {
    /// One product on this thread, with `kernel`, its sums in `order`.
    #[doc(hidden)]
    fn run(
        kernel: Kernel,
        a: ArrayView2<Self>,
        b: ArrayView2<Self>,
        epilogue: EpilogueArg<'_, Self>,
        order: SumOrder,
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
pub(super) const AVX512_MR: usize = 10;
pub(super) const AVX512_NR: usize = 32;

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
    pub(super) static EMULATED_AVX512_TILES: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    /// How many products this thread ran through them.
    pub(super) static EMULATED_TILE_PRODUCTS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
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
                let v3 = avx2_of(kernel).expect("the AVX2 kernel");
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
        order: SumOrder,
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
                return oriented::<f32, AVX512_MR, AVX512_NR>(kernel, a, b, e, order, c, pa, pb);
            }
            match kernel {
                Kernel::Avx512 => {
                    oriented::<f32, AVX512_MR, AVX512_NR>(kernel, a, b, e, order, c, pa, pb)
                }
                Kernel::Avx2 => {
                    oriented::<f32, AVX2_MR, AVX2_NR>(kernel, a, b, e, order, c, pa, pb)
                }
                Kernel::Portable => oriented::<f32, 4, 8>(kernel, a, b, e, order, c, pa, pb),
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
        order: SumOrder,
        c: ArrayViewMut2<f64>,
    ) {
        PACK_F64.with(|cell| {
            let (pa, pb) = &mut *cell.borrow_mut();
            let e = epilogue.0;
            match kernel {
                Kernel::Avx512 => oriented::<f64, 10, 16>(kernel, a, b, e, order, c, pa, pb),
                Kernel::Avx2 => oriented::<f64, 4, 8>(kernel, a, b, e, order, c, pa, pb),
                Kernel::Portable => oriented::<f64, 4, 4>(kernel, a, b, e, order, c, pa, pb),
            }
        })
    }
}

/// A product on this thread in its order: the dot path, or the tiles. Narrow outputs (a
/// layer of 1 or 4 units) waste most of a column panel; the transposed problem
/// `C^T = B^T A^T` fills the tiles instead. Each element still sums over k in order.
#[allow(clippy::too_many_arguments)]
pub(super) fn oriented<T: GemmScalar, const MR: usize, const NR: usize>(
    kernel: Kernel,
    a: ArrayView2<'_, T>,
    b: ArrayView2<'_, T>,
    epilogue: Epilogue<'_, T>,
    order: SumOrder,
    c: ArrayViewMut2<'_, T>,
    pa: &mut LineVec<T>,
    pb: &mut LineVec<T>,
) {
    let (m, n) = (a.nrows(), b.ncols());
    if order == SumOrder::Dot {
        // A part of a product (rows of A) is contiguous where the whole was.
        let rows = a.to_slice().expect("a dot product's A rows contiguous");
        let cols = b
            .t()
            .to_slice()
            .expect("a dot product's B columns contiguous");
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

//! The f32 tiles with the vectors named: MR rows by two vectors of columns (AVX2: 6 x 16,
//! twelve accumulators beside two B vectors and one broadcast of A in the sixteen registers;
//! AVX-512: 10 x 32, twenty of the thirty-two), each full tile stored through its epilogue
//! straight from the registers. One piece of code for every width (`lanes.rs`).
//!
//! The generic tiles (`tiles.rs`) do the same multiply-adds, but LLVM spills their sums to
//! the stack after every tile and copies each row back out of it through the epilogue:
//! about 37 ns a tile on the 2-core EPYC, 7% of a 256x256x256 product and a third of a first
//! layer's 256x28x256 one (measured with AVX2: 380 against 352 us, 64 against 41 us). Each
//! output is still one accumulator's sum over k in order, fused multiply-adds from zero, and
//! the epilogues are [`super::tiles::finish`]'s operations one for one (ReLU as `max(x, 0)`
//! with x first, which is `x > 0 ? x : 0` for NaN and both zeros), so the bits are those of
//! every other kernel.

use ndarray::ArrayView2;
use pulp::bytemuck::cast;

use super::lanes::Lanes;
use super::tiles::{pack_panel, packed_panel, panel_rows, store_row, Panels};
use super::vector_epilogue::{store_through, Store};
use super::Epilogue;

#[cfg(test)]
thread_local! {
    /// How many products this thread ran with named vectors (tiles here, rank-1 sums in
    /// `avx2.rs`, dot products in `avx2_dot.rs`): the tests check that they reach them.
    pub(super) static NAMED_VECTOR_PRODUCTS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Every tile of `C = A B` (through `epilogue`) for row-major, gapless C (`c`, `m` rows of
/// `bt.nrows()`): A's panels of `MR` rows read in place (AVX2's, `tiles.rs`'s `IN_PLACE_MR`)
/// or packed; B (`bt`, its transpose)
/// packed one column panel of `NR` (two of `lanes`' vectors) at a time into `pb`.
pub(super) fn tiles<L: Lanes, const MR: usize, const NR: usize>(
    lanes: L,
    panels: Panels<'_, f32>,
    pb: &mut [f32],
    bt: &ArrayView2<f32>,
    m: usize,
    epilogue: Epilogue<'_, f32>,
    c: &mut [f32],
) {
    const { assert!(NR == 2 * L::WIDTH, "a tile is two vectors wide") };
    #[cfg(test)]
    NAMED_VECTOR_PRODUCTS.with(|n| n.set(n.get() + 1));
    // Called from code compiled for the instruction set but not inlined into it: vectorize
    // again so that what follows is compiled with it enabled too.
    lanes.vectorize(Tiles::<L, MR, NR> {
        lanes,
        panels,
        pb,
        bt,
        m,
        epilogue,
        c,
    });
}

struct Tiles<'a, 'p, 'b, 'v, 'e, 'c, L, const MR: usize, const NR: usize> {
    lanes: L,
    panels: Panels<'a, f32>,
    pb: &'p mut [f32],
    bt: &'b ArrayView2<'v, f32>,
    m: usize,
    epilogue: Epilogue<'e, f32>,
    c: &'c mut [f32],
}

impl<L: Lanes, const MR: usize, const NR: usize> pulp::WithSimd
    for Tiles<'_, '_, '_, '_, '_, '_, L, MR, NR>
{
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Tiles {
            lanes,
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
                    Panels::Rows(a) => {
                        rows_in_place::<L, MR, NR>(lanes, &panel_rows::<f32, MR>(a, i0, m, k), bp)
                    }
                    Panels::Packed(pa) => {
                        packed::<L, MR, NR>(lanes, packed_panel::<f32, MR>(pa, ip, k), bp)
                    }
                };
                let mr = MR.min(m - i0);
                if mr == MR && nr == NR {
                    store_full::<L, MR, NR>(lanes, epilogue, &sums, &mut c[i0 * n..], n, i0, j0);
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
fn rows_in_place<L: Lanes, const MR: usize, const NR: usize>(
    lanes: L,
    rows: &[&[f32]; MR],
    bp: &[f32],
) -> [[L::V; 2]; MR] {
    // Each row cut to the panel's k, so that indexing it by p needs no check in the loop.
    let k = bp.len() / NR;
    let rows: [&[f32]; MR] = std::array::from_fn(|i| &rows[i][..k]);
    let mut sums = [[lanes.zero(); 2]; MR];
    for (p, b) in bp.chunks_exact(NR).enumerate() {
        let (b0, b1) = (lanes.load(b), lanes.load(&b[L::WIDTH..]));
        for i in 0..MR {
            let x = lanes.splat(rows[i][p]);
            sums[i][0] = lanes.mul_add(x, b0, sums[i][0]);
            sums[i][1] = lanes.mul_add(x, b1, sums[i][1]);
        }
    }
    sums
}

/// [`rows_in_place`] on a packed panel: `ap[p * MR + i]` is row i's p-th value.
#[inline(always)]
fn packed<L: Lanes, const MR: usize, const NR: usize>(
    lanes: L,
    ap: &[f32],
    bp: &[f32],
) -> [[L::V; 2]; MR] {
    let mut sums = [[lanes.zero(); 2]; MR];
    for (x, b) in ap.chunks_exact(MR).zip(bp.chunks_exact(NR)) {
        let (b0, b1) = (lanes.load(b), lanes.load(&b[L::WIDTH..]));
        for i in 0..MR {
            let x = lanes.splat(x[i]);
            sums[i][0] = lanes.mul_add(x, b0, sums[i][0]);
            sums[i][1] = lanes.mul_add(x, b1, sums[i][1]);
        }
    }
    sums
}

/// One full tile into rows `i0..i0 + MR`, columns `j0..j0 + NR` of C (`c` from row i0, rows
/// `n` apart), through the epilogue's vector operation.
#[inline(always)]
fn store_full<L: Lanes, const MR: usize, const NR: usize>(
    lanes: L,
    epilogue: Epilogue<'_, f32>,
    sums: &[[L::V; 2]; MR],
    c: &mut [f32],
    n: usize,
    i0: usize,
    j0: usize,
) {
    store_through(lanes, epilogue, Put::<L, MR, NR> { sums, c, n, i0, j0 });
}

/// A full tile's rows, each of its two vectors stored as the epilogue's operation gives it.
struct Put<'s, 'c, L: Lanes, const MR: usize, const NR: usize> {
    sums: &'s [[L::V; 2]; MR],
    c: &'c mut [f32],
    n: usize,
    i0: usize,
    j0: usize,
}

impl<L: Lanes, const MR: usize, const NR: usize> Store<L> for Put<'_, '_, L, MR, NR> {
    type Output = ();

    #[inline(always)]
    fn with(self, column: impl Fn(usize) -> L::V, op: impl Fn(usize, L::V, L::V, L::V) -> L::V) {
        let Put { sums, c, n, i0, j0 } = self;
        let columns = [column(j0), column(j0 + L::WIDTH)];
        for (i, sums) in sums.iter().enumerate() {
            let out: &mut [f32; NR] = (&mut c[i * n + j0..i * n + j0 + NR])
                .try_into()
                .expect("NR values");
            let old: [L::V; 2] = cast(*out);
            let row = [
                op(i0 + i, columns[0], sums[0], old[0]),
                op(i0 + i, columns[1], sums[1], old[1]),
            ];
            *out = cast(row);
        }
    }
}

//! The dot-product path: outputs at most [`DOT_MAX_N`] wide, summed in a fixed tree.

use ndarray::{ArrayView2, ArrayViewMut2};

use super::tiles::finish;
use super::{Epilogue, GemmScalar};

/// Outputs this narrow (a policy's 4 actions, a critic's 1 value) are dot products.
pub const DOT_MAX_N: usize = 4;
/// Partial sums per dot product, one vector of f32.
pub(super) const LANES: usize = 8;
/// `C[i, j] = A[i, :] . Bt[j, :]` for row-major A and Bt: eight partial sums over k (p = l
/// mod 8, in order, from zero, the k % 8 tail into the first lanes) added in a fixed tree.
/// Used whenever C has at most [`DOT_MAX_N`] columns and A's rows and B's columns are
/// contiguous (`SumOrder::of`), so a layer gives the same bits whatever the batch size.
pub(super) struct Dot<'a, 'b, 'e, 'c, T> {
    pub(super) a: ArrayView2<'a, T>,
    pub(super) bt: ArrayView2<'b, T>,
    pub(super) epilogue: Epilogue<'e, T>,
    pub(super) c: ArrayViewMut2<'c, T>,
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

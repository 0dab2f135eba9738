//! The epilogues as vector operations, for every path with named vectors (the tiles of
//! `named_tiles.rs`, the rank-1 sums of `avx2.rs`): a vector of one row's sums, and what C
//! held under it, to what C gets. The operations are [`super::tiles::finish`]'s one for one
//! (the ReLU as `max(x, 0)` with x first, which is `x > 0 ? x : 0` for NaN and both zeros),
//! so every path stores the same bits.

use super::epilogue::Epilogue;
use super::lanes::Lanes;

/// A path's stores, given the epilogue as two operations: `column(j)`, what the epilogue
/// reads of C's `L::WIDTH` columns from j (their bias, where it is by column), and `op(i,
/// column, sum, old)`, what row i of C gets there, `sum` their sums and `old` what C held.
/// A tile reads each column once for all its rows.
pub(super) trait Store<L: Lanes> {
    type Output;
    fn with(
        self,
        column: impl Fn(usize) -> L::V,
        op: impl Fn(usize, L::V, L::V, L::V) -> L::V,
    ) -> Self::Output;
}

/// Runs `store` with `epilogue`'s operations, matched once, so that each case's stores are
/// compiled apart (a match per vector would cost as much as a first layer's multiply-adds).
#[inline(always)]
pub(super) fn store_through<L: Lanes, S: Store<L>>(
    lanes: L,
    epilogue: Epilogue<'_, f32>,
    store: S,
) -> S::Output {
    let zero = lanes.zero();
    let relu = move |x: L::V| lanes.max(x, zero);
    let none = move |_| zero;
    match epilogue {
        Epilogue::Scale { alpha, beta } if beta == 0.0 && alpha == 1.0 => {
            store.with(none, |_, _, v, _| v)
        }
        Epilogue::Scale { alpha, beta: 0.0 } => {
            let alpha = lanes.splat(alpha);
            store.with(none, move |_, _, v, _| lanes.mul(alpha, v))
        }
        Epilogue::Scale { alpha, beta } => {
            let (alpha, beta) = (lanes.splat(alpha), lanes.splat(beta));
            store.with(none, move |_, _, v, old| {
                lanes.mul_add(alpha, v, lanes.mul(beta, old))
            })
        }
        Epilogue::BiasCols(bias) => {
            store.with(|j| lanes.load(&bias[j..]), |_, b, v, _| lanes.add(v, b))
        }
        Epilogue::BiasReluCols(bias) => store.with(
            |j| lanes.load(&bias[j..]),
            |_, b, v, _| relu(lanes.add(v, b)),
        ),
        Epilogue::BiasRows(bias) => {
            store.with(none, |i, _, v, _| lanes.add(v, lanes.splat(bias[i])))
        }
        Epilogue::BiasReluRows(bias) => {
            store.with(none, |i, _, v, _| relu(lanes.add(v, lanes.splat(bias[i]))))
        }
    }
}

//! What a product does with its sums on their way into C (scaled, or a bias added, or a
//! bias and the ReLU after it), and how that follows a product split or transposed.

/// What happens to the accumulated products on their way into C.
#[derive(Debug, Clone, Copy)]
pub(super) enum Epilogue<'a, T> {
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
    pub(super) fn split_columns(self, at: usize) -> (Epilogue<'a, T>, Epilogue<'a, T>) {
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
    pub(super) fn split_rows(self, at: usize) -> (Epilogue<'a, T>, Epilogue<'a, T>) {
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
    pub(super) fn transposed(self) -> Epilogue<'a, T> {
        match self {
            Epilogue::BiasCols(bias) => Epilogue::BiasRows(bias),
            Epilogue::BiasRows(bias) => Epilogue::BiasCols(bias),
            Epilogue::BiasReluCols(bias) => Epilogue::BiasReluRows(bias),
            Epilogue::BiasReluRows(bias) => Epilogue::BiasReluCols(bias),
            scale => scale,
        }
    }
}

/// Opaque carrier of the epilogue through [`GemmScalar::run`].
#[doc(hidden)]
#[derive(Debug, Clone, Copy)]
pub struct EpilogueArg<'a, T>(pub(super) Epilogue<'a, T>);

use super::scalar::{AVX512_MR, AVX512_NR, EMULATED_AVX512_TILES, EMULATED_TILE_PRODUCTS};
use super::*;
use ndarray::Array2;

/// Runs `f` with this thread's f32 products on AVX-512's 10 x 32 tiles with named vectors,
/// each vector emulated a float at a time (`lanes::Emulated16`): the tile code AVX-512 runs,
/// checked on a CPU without it. Under `avx512_emulation_kernel()` the rest of each product
/// (rank-1 sums, dot products, packing) is AVX-512's too. This thread only: a product split
/// over threads would run its other part on the helper's own tiles (the tests run one).
pub(super) fn with_emulated_avx512_tiles<R>(f: impl FnOnce() -> R) -> R {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            EMULATED_AVX512_TILES.with(|e| e.set(self.0));
        }
    }
    let _restore = Restore(EMULATED_AVX512_TILES.with(|e| e.replace(true)));
    f()
}

/// The kernel the emulated AVX-512 tiles run beside: AVX2's where the CPU has it (AVX-512's
/// kernel takes AVX2's named rank-1 and dot paths), else the portable one.
fn avx512_emulation_kernel() -> crate::nn::kernel::Kernel {
    use crate::nn::kernel::Kernel;
    if Kernel::Avx2.is_supported() {
        Kernel::Avx2
    } else {
        Kernel::Portable
    }
}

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
        // Transposed operands (A^T and B^T stored row-major, seen through `.t()`: `to_owned`
        // would keep the view's memory order), alpha and beta.
        let at = a.t().as_standard_layout().into_owned();
        let bt = b.t().as_standard_layout().into_owned();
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

/// Every kernel gives the portable kernel's bits, whichever tile code runs (the f32 tiles
/// with named vectors among them, which the AVX2 run must reach, and AVX-512's, emulated on
/// any CPU and run for real where it has AVX-512): full and partial tiles,
/// fewer rows than a tile, A and B row-major and transposed views (A read in place and
/// packed), every epilogue into row- and column-major C, and a NaN that the ReLU must turn
/// into 0.
#[test]
fn every_kernel_gives_the_portable_kernels_bits() {
    use crate::nn::kernel::{with_kernel, Kernel};
    let bits = |c: &Array2<f32>| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    for &(m, k, n) in &[
        (6, 16, 16),
        (13, 100, 17),
        (7, 63, 16),
        (1, 100, 40),
        (4, 70, 33),
        (100, 28, 256),
        (101, 256, 48),
        (37, 70, 600),
        (100, 24, 8),
        (100, 24, 14),
        (50, 70, 14),
        // A last row panel of each height (13, 50, 15, 100, 101: 1 to 5 rows after the full
        // panels), in place (k >= 64) and packed.
        (15, 70, 20),
        (15, 20, 20),
        // Rank-1 sums (k <= 4, or fewer rows than a tile, each row count its own block):
        // whole column steps, single vectors and a tail.
        (20, 1, 300),
        (9, 4, 77),
        (1, 256, 136),
        (2, 70, 100),
        (2, 70, 40),
        (3, 40, 76),
        (5, 3, 8),
        // The dot path (at most 4 columns): blocks of rows and the rows after them.
        (100, 256, 1),
        (11, 13, 4),
        (7, 9, 3),
        (5, 17, 2),
    ] {
        let mut a = filled(m, k, 41).mapv(|v| v as f32);
        a[(m / 2, k / 2)] = f32::NAN;
        let b = filled(k, n, 42).mapv(|v| v as f32);
        let bias = filled(1, n, 43).row(0).mapv(|v| v as f32 * 8.0);
        let old = filled(m, n, 44).mapv(|v| v as f32);
        // A^T and B^T stored row-major, so that `at.t()` and `bt.t()` are column-major views
        // (`to_owned` would keep the transposed view's memory order).
        let (at, bt) = (
            a.t().as_standard_layout().into_owned(),
            b.t().as_standard_layout().into_owned(),
        );
        let run = |kernel: Kernel| {
            with_kernel(kernel, || {
                let mut out = Vec::new();
                for (a, b) in [
                    (a.view(), b.view()),
                    (at.t(), b.view()),
                    (a.view(), bt.t()),
                    (at.t(), bt.t()),
                ] {
                    // 0.3 is inexact, so alpha C + beta old fused and unfused differ.
                    for (alpha, beta) in [(1.0, 0.0), (0.3, 0.0), (0.3, 2.0)] {
                        let mut c = old.clone();
                        gemm(alpha, a, b, beta, c.view_mut());
                        out.push(bits(&c));
                    }
                    let mut c = Array2::from_elem((m, n), f32::NAN);
                    gemm_bias(a, b, bias.view(), c.view_mut());
                    out.push(bits(&c));
                    gemm_bias_relu(a, b, bias.view(), c.view_mut());
                    out.push(bits(&c));
                    // A column-major C: where n < 16 and n < m, C^T = B^T A^T is solved
                    // instead, into dense C^T with the bias by row (n = 14: two row panels, so
                    // a bias read from the wrong panel shows); otherwise C is written strided.
                    let mut ct = old.t().as_standard_layout().into_owned();
                    gemm(0.3, a, b, 2.0, ct.view_mut().reversed_axes());
                    out.push(bits(&ct));
                    gemm_bias(a, b, bias.view(), ct.view_mut().reversed_axes());
                    out.push(bits(&ct));
                    gemm_bias_relu(a, b, bias.view(), ct.view_mut().reversed_axes());
                    out.push(bits(&ct));
                }
                out
            })
        };
        let portable = run(Kernel::Portable);
        let before = EMULATED_TILE_PRODUCTS.with(|p| p.get());
        let emulated = with_emulated_avx512_tiles(|| run(avx512_emulation_kernel()));
        let after = EMULATED_TILE_PRODUCTS.with(|p| p.get());
        // Products too short or thin for the tiles take the rank-1 or dot path instead (a
        // product narrower than a tile and than it is tall is solved transposed).
        let rows = if n < AVX512_NR && n < m { n } else { m };
        if k > tiles::RANK1_MAX && rows >= AVX512_MR && n > DOT_MAX_N {
            assert!(
                after > before,
                "{m}x{k}x{n}: no product reached the emulated tiles"
            );
        }
        for (case, (x, y)) in emulated.iter().zip(&portable).enumerate() {
            assert!(
                x == y,
                "{m}x{k}x{n}, case {case}: AVX-512's named-vector tiles (emulated) differ from portable"
            );
        }
        for kernel in Kernel::supported() {
            #[cfg(target_arch = "x86_64")]
            let before = super::named_tiles::NAMED_VECTOR_PRODUCTS.with(|p| p.get());
            let got = run(kernel);
            #[cfg(target_arch = "x86_64")]
            if matches!(kernel, Kernel::Avx2 | Kernel::Avx512) {
                let after = super::named_tiles::NAMED_VECTOR_PRODUCTS.with(|p| p.get());
                assert!(
                    after > before,
                    "{m}x{k}x{n}: no product reached {kernel}'s named vectors"
                );
            }
            for (case, (x, y)) in got.iter().zip(&portable).enumerate() {
                assert!(
                    x == y,
                    "{m}x{k}x{n}, case {case}: {kernel} differs from portable"
                );
            }
        }
    }
}

/// The dot path's sums as its documentation writes them, one element at a time: eight
/// partial sums over k (p mod 8) from zero, the k % 8 tail into the first lanes, added in
/// the fixed tree. The path computes several rows and columns side by side; every element
/// must still be exactly this, whatever the block it fell in (rows past the last full block
/// included).
#[test]
fn the_dot_path_gives_each_element_its_written_out_sum() {
    fn written_out(row: &[f32], col: &[f32]) -> f32 {
        let k = row.len();
        let full = k - k % 8;
        let mut lanes = [0.0f32; 8];
        for p in 0..full {
            lanes[p % 8] = row[p].mul_add(col[p], lanes[p % 8]);
        }
        for p in full..k {
            lanes[p - full] = row[p].mul_add(col[p], lanes[p - full]);
        }
        ((lanes[0] + lanes[1]) + (lanes[2] + lanes[3]))
            + ((lanes[4] + lanes[5]) + (lanes[6] + lanes[7]))
    }
    for kernel in Kernel::supported() {
        for n in 1..=DOT_MAX_N {
            for &k in &[1, 7, 8, 24, 259] {
                for m in [1, 2, 3, 9, 17] {
                    let a = filled(m, k, 21 + k as u64).mapv(|v| v as f32);
                    let w = filled(n, k, 22 + n as u64).mapv(|v| v as f32);
                    let bias = filled(1, n, 23).row(0).mapv(|v| v as f32);
                    let mut c = Array2::<f32>::zeros((m, n));
                    crate::nn::kernel::with_kernel(kernel, || {
                        gemm_bias(a.view(), w.t(), bias.view(), c.view_mut())
                    });
                    for i in 0..m {
                        for j in 0..n {
                            let want = written_out(
                                a.row(i).as_slice().unwrap(),
                                w.row(j).as_slice().unwrap(),
                            ) + bias[j];
                            assert_eq!(
                                c[(i, j)].to_bits(),
                                want.to_bits(),
                                "{kernel:?} {m}x{k}x{n} [{i},{j}]"
                            );
                        }
                    }
                }
            }
        }
    }
}

/// Products too small for a float, of opposite signs, leave every partial sum at -0, and a
/// k % 8 tail must leave the lanes it does not reach so: the sum is -0, not +0.
#[test]
fn the_dot_path_keeps_a_sum_of_negative_underflows_at_minus_zero() {
    for kernel in Kernel::supported() {
        for k in [8, 9, 17] {
            for n in 1..=DOT_MAX_N {
                let a = Array2::<f32>::from_elem((9, k), 1e-25);
                let w = Array2::<f32>::from_elem((n, k), -1e-25);
                let mut c = Array2::<f32>::from_elem((9, n), 1.0);
                crate::nn::kernel::with_kernel(kernel, || {
                    gemm(1.0, a.view(), w.t(), 0.0, c.view_mut())
                });
                for v in c.iter() {
                    assert_eq!(
                        v.to_bits(),
                        (-0.0f32).to_bits(),
                        "{kernel:?} k={k} n={n}: {v}"
                    );
                }
            }
        }
    }
}

/// `gemm_columns` gives each column the bits of the whole product's column, on every kernel
/// and AVX-512's emulated tiles: a few columns of a product that sums in order are summed in
/// order too (where they would be a dot product alone), at as many rows as a dot product has
/// columns or more and fewer, short and long k, with A and B either way round or B strided,
/// scaled and added to C; the columns of a narrow product keep its dot path; an empty range
/// writes nothing. Each kind of case must tell the orders apart: a wide product's narrow
/// columns computed alone, and a narrow product computed in order (through a strided copy of
/// B), differ from the whole product's somewhere.
#[test]
fn a_products_columns_alone_have_the_whole_products_bits() {
    use crate::nn::kernel::{with_kernel, Kernel};
    let bits = |c: ArrayView2<f32>| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let (mut wide_told_apart, mut narrow_told_apart) = (false, false);
    for &(m, k, n) in &[
        (100, 256, 28),
        (100, 70, 40),
        (3, 256, 28),
        (1, 70, 28),
        (40, 9, 6),
        (30, 3, 28),
        (17, 24, 4),
        (9, 300, 3),
    ] {
        let a = filled(m, k, 51).mapv(|v| v as f32);
        let b = filled(k, n, 52).mapv(|v| v as f32);
        let old = filled(m, n, 53).mapv(|v| v as f32);
        let at = a.t().as_standard_layout().into_owned();
        let bt = b.t().as_standard_layout().into_owned();
        // B inside a wider array: neither its rows nor its columns are contiguous.
        let mut wider = Array2::<f32>::zeros((k, n + 3));
        wider.slice_mut(s![.., ..n]).assign(&b);
        let strided = wider.slice(s![.., ..n]);
        let spans = [0..1, n - 3..n, 1..3, 0..n, n / 2..n, 2..2];
        let run = |kernel: Kernel| {
            with_kernel(kernel, || {
                let mut told_apart = 0;
                for (a, b) in [
                    (a.view(), b.view()),
                    (at.t(), b.view()),
                    (a.view(), bt.t()),
                    (a.view(), strided),
                ] {
                    for (alpha, beta) in [(1.0, 0.0), (0.3, 2.0)] {
                        let mut whole = old.clone();
                        gemm(alpha, a, b, beta, whole.view_mut());
                        for columns in spans.iter().cloned() {
                            let mut got = old.slice(s![.., columns.clone()]).to_owned();
                            gemm_columns(alpha, a, b, columns.clone(), beta, got.view_mut());
                            let want = whole.slice(s![.., columns.clone()]);
                            assert_eq!(
                                bits(got.view()),
                                bits(want),
                                "{kernel} {m}x{k}x{n}, columns {columns:?}"
                            );
                            let mut alone = old.slice(s![.., columns.clone()]).to_owned();
                            gemm(alpha, a, b.slice(s![.., columns]), beta, alone.view_mut());
                            told_apart += usize::from(bits(alone.view()) != bits(want));
                        }
                    }
                }
                if n <= DOT_MAX_N {
                    // The whole narrow product as a dot product (B's columns contiguous),
                    // and in order (B strided).
                    let (mut dot, mut in_order) = (old.clone(), old.clone());
                    gemm(1.0, a.view(), bt.t(), 0.0, dot.view_mut());
                    gemm(1.0, a.view(), strided, 0.0, in_order.view_mut());
                    told_apart += usize::from(bits(dot.view()) != bits(in_order.view()));
                }
                told_apart
            })
        };
        let mut told_apart = 0;
        for kernel in Kernel::supported() {
            told_apart += run(kernel);
        }
        told_apart += with_emulated_avx512_tiles(|| run(avx512_emulation_kernel()));
        if n > DOT_MAX_N {
            wide_told_apart |= told_apart > 0;
        } else {
            narrow_told_apart |= told_apart > 0;
        }
    }
    assert!(
        wide_told_apart && narrow_told_apart,
        "no case tells the orders apart"
    );
}

/// The same split over two threads (a product big enough to split, by rows): each part
/// keeps the order of the whole product.
#[test]
fn a_products_columns_split_over_threads_have_the_whole_products_bits() {
    let bits = |c: ArrayView2<f32>| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let (m, k, n) = (2100, 256, 28);
    let a = filled(m, k, 61).mapv(|v| v as f32);
    // B column-major (a layer's W^T): its 4 columns alone would be a dot product.
    let w = filled(n, k, 62).mapv(|v| v as f32);
    let mut whole = Array2::<f32>::zeros((m, n));
    gemm(1.0, a.view(), w.t(), 0.0, whole.view_mut());
    let mut got = Array2::<f32>::zeros((m, 4));
    let splits = products_split();
    let _pool = crate::nn::threads::pool_for(2).unwrap();
    crate::nn::threads::with_helpers_awake(|| {
        gemm_columns(1.0, a.view(), w.t(), 24..28, 0.0, got.view_mut())
    });
    assert!(products_split() > splits, "the product was split");
    assert_eq!(bits(got.view()), bits(whole.slice(s![.., 24..28])));
}

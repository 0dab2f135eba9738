//! Packing whole rows transposed with AVX's shuffles, 8 x 8 floats at a time: the panels of
//! B when B is a weight seen transposed (a layer's input gradient `dy W` with W stored
//! `[in, out]`). Written element by element, the transpose took about 20 us of a 400 us
//! 256x256x256 product on a 2-core EPYC; gathering each panel slot from its rows was slower
//! still. Only values move: the bits of every product are unchanged.

/// `panel[p * R + i] = rows[i][p]` for every p below `k`, R at least 8 and f32, with AVX2
/// when the CPU has it and the thread's kernel is not the portable one (which keeps to the
/// baseline instruction set). Returns false, having written nothing, otherwise.
pub(super) fn rows_into_panel_f32<const R: usize>(rows: &[&[f32]; R], panel: &mut [f32]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if R >= 8 && crate::nn::kernel::active() != crate::nn::kernel::Kernel::Portable {
        if let Some(v3) = pulp::x86::V3::try_new() {
            pulp::Simd::vectorize(v3, Transpose { v3, rows, panel });
            return true;
        }
    }
    let _ = (rows, panel);
    false
}

#[cfg(target_arch = "x86_64")]
struct Transpose<'r, 's, 'p, const R: usize> {
    v3: pulp::x86::V3,
    rows: &'r [&'s [f32]; R],
    panel: &'p mut [f32],
}

#[cfg(target_arch = "x86_64")]
impl<const R: usize> pulp::WithSimd for Transpose<'_, '_, '_, R> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        use pulp::bytemuck::cast;
        use std::arch::x86_64::__m256;
        let Transpose { v3, rows, panel } = self;
        let avx = v3.avx;
        let k = rows.first().map_or(0, |r| r.len());
        let full = k - k % 8;
        // Blocks of 8 rows; when 8 does not divide R (AVX-512's 10-row A panels) the last
        // block overlaps the one before and writes some values twice, the same ones.
        for p0 in (0..full).step_by(8) {
            for h in (0..R.div_ceil(8)).map(|b| (8 * b).min(R.saturating_sub(8))) {
                let r: [__m256; 8] = std::array::from_fn(|i| {
                    let v: [f32; 8] = rows[h + i][p0..p0 + 8].try_into().expect("8 values");
                    cast(v)
                });
                // Pairs of rows interleaved, then quadruples, then the 128-bit halves
                // exchanged: column q of the block ends in vector q.
                let t = [
                    avx._mm256_unpacklo_ps(r[0], r[1]),
                    avx._mm256_unpackhi_ps(r[0], r[1]),
                    avx._mm256_unpacklo_ps(r[2], r[3]),
                    avx._mm256_unpackhi_ps(r[2], r[3]),
                    avx._mm256_unpacklo_ps(r[4], r[5]),
                    avx._mm256_unpackhi_ps(r[4], r[5]),
                    avx._mm256_unpacklo_ps(r[6], r[7]),
                    avx._mm256_unpackhi_ps(r[6], r[7]),
                ];
                let s = [
                    avx._mm256_shuffle_ps::<0x44>(t[0], t[2]),
                    avx._mm256_shuffle_ps::<0xEE>(t[0], t[2]),
                    avx._mm256_shuffle_ps::<0x44>(t[1], t[3]),
                    avx._mm256_shuffle_ps::<0xEE>(t[1], t[3]),
                    avx._mm256_shuffle_ps::<0x44>(t[4], t[6]),
                    avx._mm256_shuffle_ps::<0xEE>(t[4], t[6]),
                    avx._mm256_shuffle_ps::<0x44>(t[5], t[7]),
                    avx._mm256_shuffle_ps::<0xEE>(t[5], t[7]),
                ];
                let columns = [
                    avx._mm256_permute2f128_ps::<0x20>(s[0], s[4]),
                    avx._mm256_permute2f128_ps::<0x20>(s[1], s[5]),
                    avx._mm256_permute2f128_ps::<0x20>(s[2], s[6]),
                    avx._mm256_permute2f128_ps::<0x20>(s[3], s[7]),
                    avx._mm256_permute2f128_ps::<0x31>(s[0], s[4]),
                    avx._mm256_permute2f128_ps::<0x31>(s[1], s[5]),
                    avx._mm256_permute2f128_ps::<0x31>(s[2], s[6]),
                    avx._mm256_permute2f128_ps::<0x31>(s[3], s[7]),
                ];
                for (q, column) in columns.into_iter().enumerate() {
                    let start = (p0 + q) * R + h;
                    let column: [f32; 8] = cast(column);
                    panel[start..start + 8].copy_from_slice(&column);
                }
            }
        }
        for p in full..k {
            for (i, row) in rows.iter().enumerate() {
                panel[p * R + i] = row[p];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every value lands where the element-by-element transpose puts it, for k with and
    /// without a tail and for panels of 8, 10 (blocks that overlap), 16 and 32 rows; the
    /// portable kernel declines.
    #[test]
    fn rows_land_where_the_plain_transpose_puts_them() {
        fn check<const R: usize>(k: usize) {
            let data: Vec<Vec<f32>> = (0..R)
                .map(|i| (0..k).map(|p| (i * 1000 + p) as f32).collect())
                .collect();
            let rows: [&[f32]; R] = std::array::from_fn(|i| &data[i][..]);
            let mut panel = vec![f32::NAN; R * k];
            if !rows_into_panel_f32(&rows, &mut panel) {
                // Only a CPU without AVX2, or the portable kernel, declines (the callers then
                // pack element by element).
                #[cfg(target_arch = "x86_64")]
                assert!(
                    pulp::x86::V3::try_new().is_none()
                        || crate::nn::kernel::active() == crate::nn::kernel::Kernel::Portable,
                    "declined with AVX2"
                );
                return;
            }
            for p in 0..k {
                for i in 0..R {
                    assert_eq!(panel[p * R + i], data[i][p], "R {R}, k {k}: row {i}, p {p}");
                }
            }
        }
        for k in [1, 7, 8, 24, 28, 256, 259] {
            check::<8>(k);
            check::<10>(k);
            check::<16>(k);
            check::<32>(k);
        }
        let rows: [&[f32]; 8] = [&[1.0]; 8];
        let declined = crate::nn::kernel::with_kernel(crate::nn::kernel::Kernel::Portable, || {
            !rows_into_panel_f32(&rows, &mut [0.0; 8])
        });
        assert!(declined, "the portable kernel packs element by element");
    }
}

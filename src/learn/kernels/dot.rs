//! The weight gradient's products, `dw[c][r] += Σ_p dy[c][p] · col[r][p]`: rows of the
//! output gradient against rows of an im2col matrix, both contiguous along the pixels `p`.
//!
//! A general matrix product handles this shape badly: its output (8–16 channels × a few
//! hundred rows) is small and its inner dimension long, so `gemm` spends most of its time
//! packing. On CPUs with AVX-512 a register-blocked kernel computes 4 channels × 4 rows of
//! dot products at once instead (BENCHMARKS.md, "Training speed beside PyTorch"); elsewhere
//! the products go through `gemm`. Each sum runs in a fixed order, so results do not depend on
//! threads.

/// One chunk's products, `dw[c · ldw + r] += Σ_p dy[c · ld + p] · col[r · cols + p]` for
/// `c < co`, `r < rows`, `p < cols`: where the three buffers are and how they are laid out.
///
/// Whoever builds one promises that `dy` holds `co` rows of `cols` values at stride `ld`,
/// `col` holds `rows × cols` values, and `dw` holds `co` rows of `rows` values at stride
/// `ldw`, not overlapping the others.
#[derive(Clone, Copy)]
pub(super) struct Products {
    /// The output gradient's first value of the chunk.
    pub dy: *const f32,
    /// Values from one channel's row of `dy` to the next.
    pub ld: usize,
    /// Output channels.
    pub co: usize,
    /// The im2col matrix, rows of `cols` values.
    pub col: *const f32,
    /// Rows of `col` (weights per channel that this chunk reaches).
    pub rows: usize,
    /// Pixels per row of `dy` and `col`.
    pub cols: usize,
    /// The weight gradient's first value for this chunk's taps.
    pub dw: *mut f32,
    /// Values from one channel's row of `dw` to the next.
    pub ldw: usize,
}

/// Adds the products `p` describes to its `dw`.
///
/// # Safety
/// The buffers are as [`Products`] says.
pub(super) unsafe fn accumulate(p: Products) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512; the buffers are as the caller promised.
        unsafe { avx512::accumulate(p) };
        return;
    }
    // SAFETY: as the caller promised.
    unsafe { with_gemm(p) }
}

/// [`accumulate`] through `gemm`: dst `[co, rows]` at row stride `ldw`, lhs `dy` `[co, cols]`
/// at row stride `ld`, rhs colᵀ `[cols, rows]` (col's rows as its columns).
///
/// # Safety
/// As for [`accumulate`].
unsafe fn with_gemm(p: Products) {
    // SAFETY: the strides describe the caller's buffers.
    unsafe {
        gemm::gemm(
            p.co,
            p.rows,
            p.cols,
            p.dw,
            1,
            p.ldw as isize,
            true,
            p.dy,
            1,
            p.ld as isize,
            p.col,
            p.cols as isize,
            1,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

    /// Lanes of a register.
    const LANES: usize = 16;

    /// See [`super::accumulate`]; needs AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn accumulate(p: super::Products) {
        let super::Products {
            dy,
            ld,
            co,
            col,
            rows,
            cols,
            dw,
            ldw,
        } = p;
        let mut c = 0;
        while c < co {
            let take = if co - c >= 4 { 4 } else { 1 };
            let mut r = 0;
            while r < rows {
                let tall = rows - r >= 4;
                // SAFETY: channels c..c + take and rows r..r + 4 (or 1) are inside the
                // buffers the caller described.
                unsafe {
                    let (d, x, o) = (dy.add(c * ld), col.add(r * cols), dw.add(c * ldw + r));
                    match (take, tall) {
                        (4, true) => block::<4, 4>(d, ld, x, cols, o, ldw),
                        (4, false) => block::<4, 1>(d, ld, x, cols, o, ldw),
                        (_, true) => block::<1, 4>(d, ld, x, cols, o, ldw),
                        (_, false) => block::<1, 1>(d, ld, x, cols, o, ldw),
                    }
                }
                r += if tall { 4 } else { 1 };
            }
            c += take;
        }
    }

    /// `C` channels × `R` rows of dot products over `cols` pixels, 16 at a time (the last
    /// partial group masked), added to `dw`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn block<const C: usize, const R: usize>(
        dy: *const f32,
        ld: usize,
        col: *const f32,
        cols: usize,
        dw: *mut f32,
        ldw: usize,
    ) {
        let mut acc = [[_mm512_setzero_ps(); R]; C];
        let mut p = 0;
        while p < cols {
            let n = (cols - p).min(LANES);
            let mask: __mmask16 = ((1u32 << n) - 1) as u16;
            // SAFETY: lanes past `n` are masked off, so every read is inside the rows.
            unsafe {
                let mut x = [_mm512_setzero_ps(); R];
                for (r, x) in x.iter_mut().enumerate() {
                    *x = _mm512_maskz_loadu_ps(mask, col.add(r * cols + p));
                }
                for (c, acc) in acc.iter_mut().enumerate() {
                    let d = _mm512_maskz_loadu_ps(mask, dy.add(c * ld + p));
                    for (a, &x) in acc.iter_mut().zip(&x) {
                        *a = _mm512_fmadd_ps(d, x, *a);
                    }
                }
            }
            p += n;
        }
        for (c, acc) in acc.iter().enumerate() {
            for (r, &a) in acc.iter().enumerate() {
                // SAFETY: channel c, row r is inside `dw`.
                unsafe { *dw.add(c * ldw + r) += _mm512_reduce_add_ps(a) };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both paths (AVX-512 where this CPU has it, and `gemm`) against sums in f64, on sizes
    /// that leave partial register blocks and a masked tail, with row strides wider than the
    /// rows.
    #[test]
    fn both_paths_equal_a_brute_force_sum() {
        for (co, rows, cols) in [(5, 7, 37), (8, 27, 1200), (1, 1, 1), (16, 9, 300)] {
            let (ld, ldw) = (cols + 3, rows + 2);
            let value = |i: usize| ((i * 7919 + 13) % 101) as f32 / 50.0 - 1.0;
            let dy: Vec<f32> = (0..co * ld).map(value).collect();
            let col: Vec<f32> = (0..rows * cols).map(|i| value(i + 5)).collect();
            let start: Vec<f32> = (0..co * ldw).map(|i| value(i + 11)).collect();
            let mut expected = start.clone();
            for c in 0..co {
                for r in 0..rows {
                    let sum: f64 = (0..cols)
                        .map(|p| dy[c * ld + p] as f64 * col[r * cols + p] as f64)
                        .sum();
                    expected[c * ldw + r] = (start[c * ldw + r] as f64 + sum) as f32;
                }
            }
            let run = |simd: bool| {
                let mut dw = start.clone();
                let p = Products {
                    dy: dy.as_ptr(),
                    ld,
                    co,
                    col: col.as_ptr(),
                    rows,
                    cols,
                    dw: dw.as_mut_ptr(),
                    ldw,
                };
                // SAFETY: the buffers have the sizes and strides `p` gives.
                unsafe {
                    match simd {
                        #[cfg(target_arch = "x86_64")]
                        true => avx512::accumulate(p),
                        _ => with_gemm(p),
                    }
                }
                dw
            };
            let mut paths = vec![("gemm", run(false))];
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx512f") {
                paths.push(("avx512", run(true)));
            }
            for (name, dw) in paths {
                for (i, (a, b)) in dw.iter().zip(&expected).enumerate() {
                    assert!(
                        (a - b).abs() <= 1e-4 * b.abs().max(1.0),
                        "{name}, {co}×{rows}×{cols}: dw[{i}] = {a}, expected {b}"
                    );
                }
            }
        }
    }
}

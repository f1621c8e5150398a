//! Products of a few rows by a matrix packed once: `c[m, n] (+)= a[m, k] b[k, n]` with `m` the
//! batch (16 in training) and `b` a weight matrix that stays the same for many products: a
//! recurrent matrix over the time steps of a training step (`train::bptt`), or a layer of the
//! inference engine over a rollout (`predict::engine`, batches of 4 and more).
//!
//! The `gemm` crate repacks `b` on every call and runs such a skinny product on one thread; with
//! 300 recurrent products per layer and step that repacking was a quarter of the training time
//! (perf, `docs/performance.md`). Here `b` is packed once into panels of 16 columns, `[k, 16]`
//! each, and the product is a register tile that streams a panel group once per few rows, the
//! panel groups split over rayon's threads. Every output element is summed by one thread in one
//! order, so results do not depend on the thread count. Two tiles, picked by the CPU:
//! - **AVX-512**: 8 rows by 3 panels, 24 accumulators of 16 lanes.
//! - **AVX2 with FMA**: 6 rows by 1 panel, 12 accumulators of 8 lanes (the classic 6 x 16 tile
//!   of BLIS's Haswell kernel), for CPUs such as AMD's Zen.
//!
//! On other CPUs, or with `DAELSTM_NO_PANELS` set (for comparisons), [`Panels::new`] returns
//! `None` and callers keep their other path (`gemm`, the engine's row tile).

use rayon::prelude::*;

/// Columns per panel: one AVX-512 vector of f32.
const PANEL: usize = 16;

/// Rows of `a` and panels of `b` an AVX-512 tile reads at once.
const TILE_ROWS: usize = 8;
const TILE_PANELS: usize = 3;

/// Rows of `a` an AVX2 tile reads at once, against one panel.
const AVX2_ROWS: usize = 6;

/// Multiply-adds below which a product runs on the calling thread.
const PARALLEL_WORK: usize = 1 << 18;

/// A `[k, n]` matrix as `ceil(n / 16)` panels of `[k, 16]`, row-major inside each, the last
/// panel's missing columns zero.
#[derive(Clone, Debug)]
pub(crate) struct Panels {
    k: usize,
    n: usize,
    isa: Isa,
    /// Panel `p`'s row `kk` is `data[p * k + kk]`.
    data: Vec<Row>,
}

/// One row of a panel, aligned to a cache line so that no vector load straddles two.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Row([f32; PANEL]);

impl Panels {
    /// Packs `b`: row-major `[k, n]`, or `[n, k]` if `transposed` (then the product is by its
    /// transpose). `None` when this CPU has neither AVX-512 nor AVX2 with FMA.
    pub(crate) fn new(b: &[f32], k: usize, n: usize, transposed: bool) -> Option<Panels> {
        let isa = Isa::detect()?;
        assert!(b.len() >= k * n);
        let panels = n.div_ceil(PANEL);
        let mut data = vec![Row([0.0; PANEL]); panels * k];
        for (p, panel) in data.chunks_exact_mut(k.max(1)).enumerate() {
            for (kk, row) in panel.iter_mut().enumerate() {
                for (j, v) in row.0.iter_mut().enumerate() {
                    let col = p * PANEL + j;
                    if col < n {
                        *v = if transposed {
                            b[col * k + kk]
                        } else {
                            b[kk * n + col]
                        };
                    }
                }
            }
        }
        Some(Panels { k, n, isa, data })
    }

    /// `c = a b` (or `c += a b` when `accumulate`) for row-major `a` `[m, k]` and `c` `[m, n]`.
    pub(crate) fn mul(&self, m: usize, a: &[f32], c: &mut [f32], accumulate: bool) {
        let (k, n) = (self.k, self.n);
        assert!(a.len() >= m * k && c.len() >= m * n);
        let panels = n.div_ceil(PANEL);
        let (tile_rows, tile_panels) = match self.isa {
            Isa::Avx512 => (TILE_ROWS, TILE_PANELS),
            Isa::Avx2 => (AVX2_ROWS, 1),
        };
        let groups = panels.div_ceil(tile_panels);
        let out = Out(c.as_mut_ptr());
        let run = |g: usize| {
            let first = g * tile_panels;
            let count = tile_panels.min(panels - first);
            for r in (0..m).step_by(tile_rows) {
                let rows = tile_rows.min(m - r);
                let b = &self.data[first * k..(first + count) * k];
                let a = a[r * k..].as_ptr();
                let cols = n - first * PANEL;
                // SAFETY: `self.isa` was detected when `self` was made (`new`). Group `g`
                // writes only columns `first * 16..` of its own panels (cut at `n`), of rows
                // `r..r + rows` inside `c` (asserted above), so parallel groups never touch the
                // same element; the panel reads stay inside `data` and the row reads inside `a`.
                unsafe {
                    let c = out.at(r * n + first * PANEL);
                    match self.isa {
                        Isa::Avx512 => x86::tile(b, k, count, a, rows, c, n, cols, accumulate),
                        Isa::Avx2 => x86::tile_avx2(b, k, a, rows, c, n, cols, accumulate),
                    }
                };
            }
        };
        if m * n * k < PARALLEL_WORK || rayon::current_num_threads() == 1 {
            (0..groups).for_each(run);
        } else {
            (0..groups).into_par_iter().for_each(run);
        }
    }
}

/// The output pointer, shared by the threads that write disjoint columns of it.
#[derive(Clone, Copy)]
struct Out(*mut f32);
// SAFETY: see `Panels::mul`: every thread writes its own columns.
unsafe impl Send for Out {}
unsafe impl Sync for Out {}

impl Out {
    /// The pointer `offset` elements on (a method, so that closures capture the `Out`, not its
    /// raw pointer).
    ///
    /// # Safety
    /// As `pointer::add`.
    unsafe fn at(self, offset: usize) -> *mut f32 {
        // SAFETY: the caller's.
        unsafe { self.0.add(offset) }
    }
}

/// The register tile this CPU runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Isa {
    Avx512,
    Avx2,
}

impl Isa {
    fn detect() -> Option<Isa> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::env::var_os("DAELSTM_NO_PANELS").is_some() {
                None
            } else if is_x86_feature_detected!("avx512f") {
                Some(Isa::Avx512)
            } else if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                Some(Isa::Avx2)
            } else {
                None
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        None
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{AVX2_ROWS, PANEL, Row, TILE_PANELS, TILE_ROWS};
    use std::arch::x86_64::*;

    /// `rows` (<= 8) rows of `a` (row stride `k`) times `count` (<= 3) panels of `b`, into `c`
    /// (row stride `ldc`), whose first `cols` columns from `c` exist.
    ///
    /// # Safety
    /// The CPU has AVX-512F; `a` has `rows` readable rows of `k`; `c` has `rows` rows of `ldc`
    /// elements from which `min(cols, 16 count)` are writable.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn tile(
        b: &[Row],
        k: usize,
        count: usize,
        a: *const f32,
        rows: usize,
        c: *mut f32,
        ldc: usize,
        cols: usize,
        accumulate: bool,
    ) {
        // SAFETY: forwarded to the specialisation, which has the same contract.
        unsafe {
            match count {
                TILE_PANELS => rows_of::<TILE_PANELS>(b, k, a, rows, c, ldc, cols, accumulate),
                2 => rows_of::<2>(b, k, a, rows, c, ldc, cols, accumulate),
                _ => rows_of::<1>(b, k, a, rows, c, ldc, cols, accumulate),
            }
        }
    }

    /// [`tile`] for `P` panels, with the row count made a constant.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn rows_of<const P: usize>(
        b: &[Row],
        k: usize,
        a: *const f32,
        rows: usize,
        c: *mut f32,
        ldc: usize,
        cols: usize,
        accumulate: bool,
    ) {
        const _: () = assert!(TILE_ROWS == 8);
        // SAFETY: forwarded, same contract.
        unsafe {
            match rows {
                8 => tile_of::<8, P>(b, k, a, c, ldc, cols, accumulate),
                7 => tile_of::<7, P>(b, k, a, c, ldc, cols, accumulate),
                6 => tile_of::<6, P>(b, k, a, c, ldc, cols, accumulate),
                5 => tile_of::<5, P>(b, k, a, c, ldc, cols, accumulate),
                4 => tile_of::<4, P>(b, k, a, c, ldc, cols, accumulate),
                3 => tile_of::<3, P>(b, k, a, c, ldc, cols, accumulate),
                2 => tile_of::<2, P>(b, k, a, c, ldc, cols, accumulate),
                _ => tile_of::<1, P>(b, k, a, c, ldc, cols, accumulate),
            }
        }
    }

    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn tile_of<const R: usize, const P: usize>(
        b: &[Row],
        k: usize,
        a: *const f32,
        c: *mut f32,
        ldc: usize,
        cols: usize,
        accumulate: bool,
    ) {
        debug_assert!(b.len() >= P * k);
        let mut acc = [[_mm512_setzero_ps(); P]; R];
        let b = b.as_ptr();
        for kk in 0..k {
            let mut bv = [_mm512_setzero_ps(); P];
            for (p, v) in bv.iter_mut().enumerate() {
                // SAFETY: panel `p`, row `kk` is inside `b` (`P * k` rows), 64-byte aligned.
                *v = unsafe { _mm512_load_ps(b.add(p * k + kk).cast()) };
            }
            for (r, acc) in acc.iter_mut().enumerate() {
                // SAFETY: row `r` of `a` has `k` values.
                let av = _mm512_set1_ps(unsafe { *a.add(r * k + kk) });
                for p in 0..P {
                    acc[p] = _mm512_fmadd_ps(av, bv[p], acc[p]);
                }
            }
        }
        for (r, acc) in acc.iter().enumerate() {
            for (p, v) in acc.iter().enumerate() {
                let left = cols.saturating_sub(p * PANEL);
                if left == 0 {
                    break;
                }
                let mask: __mmask16 = if left >= PANEL {
                    !0
                } else {
                    (1u16 << left) - 1
                };
                // SAFETY: the masked lanes are the existing columns of row `r` of `c`.
                unsafe {
                    let out = c.add(r * ldc + p * PANEL);
                    let v = if accumulate {
                        _mm512_add_ps(*v, _mm512_maskz_loadu_ps(mask, out))
                    } else {
                        *v
                    };
                    _mm512_mask_storeu_ps(out, mask, v);
                }
            }
        }
    }

    /// `rows` (<= 6) rows of `a` (row stride `k`) times one panel of `b`, into `c` (row stride
    /// `ldc`), whose first `cols` columns from `c` exist.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `a` has `rows` readable rows of `k`; `c` has `rows` rows of
    /// `ldc` elements from which `min(cols, 16)` are writable.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn tile_avx2(
        b: &[Row],
        k: usize,
        a: *const f32,
        rows: usize,
        c: *mut f32,
        ldc: usize,
        cols: usize,
        accumulate: bool,
    ) {
        const _: () = assert!(AVX2_ROWS == 6);
        // SAFETY: forwarded to the specialisation, which has the same contract.
        unsafe {
            match rows {
                6 => avx2_of::<6>(b, k, a, c, ldc, cols, accumulate),
                5 => avx2_of::<5>(b, k, a, c, ldc, cols, accumulate),
                4 => avx2_of::<4>(b, k, a, c, ldc, cols, accumulate),
                3 => avx2_of::<3>(b, k, a, c, ldc, cols, accumulate),
                2 => avx2_of::<2>(b, k, a, c, ldc, cols, accumulate),
                _ => avx2_of::<1>(b, k, a, c, ldc, cols, accumulate),
            }
        }
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn avx2_of<const R: usize>(
        b: &[Row],
        k: usize,
        a: *const f32,
        c: *mut f32,
        ldc: usize,
        cols: usize,
        accumulate: bool,
    ) {
        debug_assert!(b.len() >= k);
        let mut acc = [[_mm256_setzero_ps(); 2]; R];
        let b = b.as_ptr();
        for kk in 0..k {
            // SAFETY: row `kk` of the panel is inside `b` (`k` rows), 64-byte aligned: both
            // halves are 32-byte aligned.
            let (lo, hi) = unsafe {
                let row: *const f32 = b.add(kk).cast();
                (_mm256_load_ps(row), _mm256_load_ps(row.add(8)))
            };
            for (r, acc) in acc.iter_mut().enumerate() {
                // SAFETY: row `r` of `a` has `k` values.
                let av = _mm256_set1_ps(unsafe { *a.add(r * k + kk) });
                acc[0] = _mm256_fmadd_ps(av, lo, acc[0]);
                acc[1] = _mm256_fmadd_ps(av, hi, acc[1]);
            }
        }
        let cols = cols.min(PANEL);
        for (r, acc) in acc.iter().enumerate() {
            let mut v = [0.0f32; PANEL];
            // SAFETY: `v` holds 16 values; row `r` of `c` has `cols` of them from `c`.
            unsafe {
                _mm256_storeu_ps(v.as_mut_ptr(), acc[0]);
                _mm256_storeu_ps(v.as_mut_ptr().add(8), acc[1]);
                let out = std::slice::from_raw_parts_mut(c.add(r * ldc), cols);
                for (o, v) in out.iter_mut().zip(v) {
                    *o = if accumulate { *o + v } else { v };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], t: bool) -> Vec<f32> {
        let mut c = vec![0.0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0f64;
                for kk in 0..k {
                    let bv = if t { b[j * k + kk] } else { b[kk * n + j] };
                    s += a[i * k + kk] as f64 * bv as f64;
                }
                c[i * n + j] = s as f32;
            }
        }
        c
    }

    #[test]
    fn products_equal_the_plain_sum() {
        let Some(p) = Panels::new(&[0.0], 1, 1, false) else {
            eprintln!("neither AVX-512 nor AVX2 here: the panel kernel is not used");
            return;
        };
        eprintln!("panel tile: {:?}", p.isa);
        let value = |i: usize| ((i * 7919 % 1013) as f32 / 1013.0) - 0.5;
        // Shapes around every edge: rows below, at and past a tile, columns past a panel group
        // and not a whole panel, and a product large enough to be split over threads.
        for (m, k, n) in [
            (1, 1, 1),
            (3, 5, 17),
            (8, 33, 48),
            (9, 64, 50),
            (16, 100, 130),
            (16, 512, 2048),
            (17, 250, 1000),
        ] {
            let a: Vec<f32> = (0..m * k).map(value).collect();
            let b: Vec<f32> = (0..k * n).map(|i| value(i + 11)).collect();
            for t in [false, true] {
                let panels = Panels::new(&b, k, n, t).expect("as above");
                let want = reference(m, k, n, &a, &b, t);
                let mut c = vec![f32::NAN; m * n];
                panels.mul(m, &a, &mut c, false);
                let mut acc = vec![1.0; m * n];
                panels.mul(m, &a, &mut acc, true);
                for i in 0..m * n {
                    let tol = 1e-5 * (k as f32).sqrt();
                    assert!((c[i] - want[i]).abs() < tol, "{m}x{k}x{n} t={t} [{i}]");
                    assert!((acc[i] - 1.0 - want[i]).abs() < tol, "{m}x{k}x{n} t={t} +=");
                }
            }
        }
    }
}

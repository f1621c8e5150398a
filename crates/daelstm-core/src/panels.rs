//! Products of a few rows by a matrix packed once: `c[m, n] (+)= a[m, k] b[k, n]` with `m` the
//! batch (16 in training) and `b` a weight matrix that stays the same for many products: a
//! recurrent matrix over the time steps of a training step (`model::bptt`), or a layer of the
//! inference engine over a rollout (`predict::engine`, batches of 4 and more).
//!
//! The `gemm` crate repacks `b` on every call and runs such a skinny product on one thread; with
//! 300 recurrent products per layer and step that repacking was a quarter of the training time
//! (perf, `docs/performance.md`). Here `b` is packed once into panels of 16 columns, `[k, 16]`
//! each, and the product is an AVX-512 register tile (8 rows by 3 panels, 24 accumulators) that
//! streams a panel group once per 8 rows, the panel groups split over rayon's threads. Every output
//! element is summed by one thread in one order, so results do not depend on the thread count.
//!
//! On CPUs without AVX-512, or with `DAELSTM_NO_PANELS` set (for comparisons), [`Panels::new`]
//! returns `None` and callers keep their other path (`gemm`, the engine's row tile).

use rayon::prelude::*;

/// Columns per panel: one AVX-512 vector of f32.
const PANEL: usize = 16;

/// Rows of `a` a tile reads at once.
const TILE_ROWS: usize = 8;

/// Panels a tile reads at once.
const TILE_PANELS: usize = 3;

/// Multiply-adds below which a product runs on the calling thread.
const PARALLEL_WORK: usize = 1 << 18;

/// A `[k, n]` matrix as `ceil(n / 16)` panels of `[k, 16]`, row-major inside each, the last
/// panel's missing columns zero.
#[derive(Clone, Debug)]
pub(crate) struct Panels {
    k: usize,
    n: usize,
    /// Panel `p`'s row `kk` is `data[p * k + kk]`.
    data: Vec<Row>,
}

/// One row of a panel, aligned to a cache line so that no vector load straddles two.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Row([f32; PANEL]);

impl Panels {
    /// Packs `b`: row-major `[k, n]`, or `[n, k]` if `transposed` (then the product is by its
    /// transpose). `None` when this CPU has no AVX-512.
    pub(crate) fn new(b: &[f32], k: usize, n: usize, transposed: bool) -> Option<Panels> {
        if !avx512() {
            return None;
        }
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
        Some(Panels { k, n, data })
    }

    /// `c = a b` (or `c += a b` when `accumulate`) for row-major `a` `[m, k]` and `c` `[m, n]`.
    pub(crate) fn mul(&self, m: usize, a: &[f32], c: &mut [f32], accumulate: bool) {
        let (k, n) = (self.k, self.n);
        assert!(a.len() >= m * k && c.len() >= m * n);
        let panels = n.div_ceil(PANEL);
        let groups = panels.div_ceil(TILE_PANELS);
        let out = Out(c.as_mut_ptr());
        let run = |g: usize| {
            let first = g * TILE_PANELS;
            let count = TILE_PANELS.min(panels - first);
            for r in (0..m).step_by(TILE_ROWS) {
                let rows = TILE_ROWS.min(m - r);
                // SAFETY: `avx512()` held when `self` was made (`new`). Group `g` writes only
                // columns `first * 16..` of its own panels (masked at `n`), of rows `r..r + rows`
                // inside `c` (asserted above), so parallel groups never touch the same element;
                // the panel reads stay inside `data` and the row reads inside `a`.
                unsafe {
                    x86::tile(
                        &self.data[first * k..(first + count) * k],
                        k,
                        count,
                        a[r * k..].as_ptr(),
                        rows,
                        out.at(r * n + first * PANEL),
                        n,
                        n - first * PANEL,
                        accumulate,
                    )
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

fn avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::env::var_os("DAELSTM_NO_PANELS").is_none() && is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{PANEL, Row, TILE_PANELS, TILE_ROWS};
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
        let Some(_) = Panels::new(&[0.0], 1, 1, false) else {
            eprintln!("no AVX-512 here: the panel kernel is not used, nothing to test");
            return;
        };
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
                let panels = Panels::new(&b, k, n, t).expect("AVX-512");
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

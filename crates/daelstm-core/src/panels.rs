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
//! [`Panels::new_bf16`] packs `b` as bfloat16 pairs for CPUs with AVX512-BF16 (the inference
//! engine's `--precision bf16`): `vdpbf16ps` multiplies 16 pairs of bf16 rows of `a` and `b` and
//! adds both products to 16 f32 sums, so a panel row of two `k` steps is one 64-byte load and the
//! bytes streamed per product halve; `a` is rounded to bf16 too (in blocks, on the stack).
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
    data: Packed,
}

#[derive(Clone, Debug)]
enum Packed {
    /// Panel `p`'s row `kk` is `F32[p * k + kk]`.
    F32(Vec<Row>),
    /// Panel `p`'s rows `2q` and `2q + 1` are `Bf16[p * ceil(k / 2) + q]`: column `j`'s two
    /// values in lane `j`, row `2q` in the low half (the order `vdpbf16ps` pairs them in).
    Bf16(Vec<Pairs>),
}

/// One row of a panel, aligned to a cache line so that no vector load straddles two.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Row([f32; PANEL]);

/// Two rows of a bf16 panel, interleaved, aligned like [`Row`].
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Pairs([u32; PANEL]);

impl Panels {
    /// Packs `b`: row-major `[k, n]`, or `[n, k]` if `transposed` (then the product is by its
    /// transpose). `None` when this CPU has no AVX-512.
    pub(crate) fn new(b: &[f32], k: usize, n: usize, transposed: bool) -> Option<Panels> {
        if !avx512() {
            return None;
        }
        let at = element(b, k, n, transposed);
        let mut data = vec![Row([0.0; PANEL]); n.div_ceil(PANEL) * k];
        for (p, panel) in data.chunks_exact_mut(k.max(1)).enumerate() {
            for (kk, row) in panel.iter_mut().enumerate() {
                for (j, v) in row.0.iter_mut().enumerate() {
                    *v = at(kk, p * PANEL + j);
                }
            }
        }
        let data = Packed::F32(data);
        Some(Panels { k, n, data })
    }

    /// Packs `b` like [`Self::new`] as bfloat16, for products with `a` rounded to bf16 too.
    /// `b`'s values must be bf16 values already (widened to f32: their low 16 bits zero), which
    /// this keeps exactly; the engine rounds its weights once, its own way. `None` when this CPU
    /// has no AVX512-BF16.
    pub(crate) fn new_bf16(b: &[f32], k: usize, n: usize, transposed: bool) -> Option<Panels> {
        if !avx512() || !avx512_bf16() {
            return None;
        }
        let at = element(b, k, n, transposed);
        let bits = |kk: usize, col: usize| {
            let v = if kk < k { at(kk, col).to_bits() } else { 0 };
            debug_assert_eq!(v & 0xffff, 0, "not a bf16 value");
            v >> 16
        };
        let pairs = k.div_ceil(2);
        let mut data = vec![Pairs([0; PANEL]); n.div_ceil(PANEL) * pairs];
        for (p, panel) in data.chunks_exact_mut(pairs.max(1)).enumerate() {
            for (q, row) in panel.iter_mut().enumerate() {
                for (j, v) in row.0.iter_mut().enumerate() {
                    let col = p * PANEL + j;
                    *v = bits(2 * q, col) | bits(2 * q + 1, col) << 16;
                }
            }
        }
        let data = Packed::Bf16(data);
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
                // For bf16 panels `new_bf16` checked AVX512-BF16 as well, and the pair rows of
                // the group are `first * ceil(k / 2)..`.
                unsafe {
                    let (a, c, cols) = (
                        a[r * k..].as_ptr(),
                        out.at(r * n + first * PANEL),
                        n - first * PANEL,
                    );
                    let to = Tile {
                        k,
                        rows,
                        ldc: n,
                        cols,
                        accumulate,
                    };
                    match &self.data {
                        Packed::F32(data) => {
                            x86::tile(&data[first * k..(first + count) * k], count, a, c, to)
                        }
                        Packed::Bf16(data) => {
                            let pairs = k.div_ceil(2);
                            let data = &data[first * pairs..(first + count) * pairs];
                            x86::tile_bf16(data, count, a, c, to)
                        }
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

/// `b[kk][col]` of row-major `b` `[k, n]` (or `[n, k]` if `transposed`), 0 past column `n`.
fn element(b: &[f32], k: usize, n: usize, transposed: bool) -> impl Fn(usize, usize) -> f32 {
    assert!(b.len() >= k * n);
    move |kk, col| match (col < n, transposed) {
        (false, _) => 0.0,
        (true, true) => b[col * k + kk],
        (true, false) => b[kk * n + col],
    }
}

/// The shape of one tile's product: `rows` (<= 8) rows of `a` (row stride `k`) into `c` (row
/// stride `ldc`), whose first `cols` columns from the tile's exist.
#[derive(Clone, Copy)]
struct Tile {
    k: usize,
    rows: usize,
    ldc: usize,
    cols: usize,
    accumulate: bool,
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

fn avx512_bf16() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx512bf16")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{PANEL, Pairs, Row, TILE_PANELS, TILE_ROWS, Tile};
    use std::arch::x86_64::*;

    /// Calls `$kernel::<R, P>` with `to.rows` and `$count` (<= 3) made constants.
    macro_rules! specialised {
        ($kernel:ident, $count:expr, $to:expr, $($arg:expr),*) => {{
            const _: () = assert!(TILE_ROWS == 8 && TILE_PANELS == 3);
            macro_rules! rows {
                ($p:literal) => {
                    match $to.rows {
                        8 => $kernel::<8, $p>($($arg),*),
                        7 => $kernel::<7, $p>($($arg),*),
                        6 => $kernel::<6, $p>($($arg),*),
                        5 => $kernel::<5, $p>($($arg),*),
                        4 => $kernel::<4, $p>($($arg),*),
                        3 => $kernel::<3, $p>($($arg),*),
                        2 => $kernel::<2, $p>($($arg),*),
                        _ => $kernel::<1, $p>($($arg),*),
                    }
                };
            }
            match $count {
                3 => rows!(3),
                2 => rows!(2),
                _ => rows!(1),
            }
        }};
    }

    /// `to.rows` rows of `a` times `count` (<= 3) panels of `b`, into `c`.
    ///
    /// # Safety
    /// The CPU has AVX-512F; `b` holds `count` panels of `to.k` rows; `a` has `to.rows` readable
    /// rows of `to.k`; `c` has `to.rows` rows of `to.ldc` elements from which
    /// `min(to.cols, 16 count)` are writable.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn tile(b: &[Row], count: usize, a: *const f32, c: *mut f32, to: Tile) {
        // SAFETY: forwarded to the specialisation, which has the same contract.
        unsafe { specialised!(tile_of, count, to, b, a, c, to) }
    }

    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn tile_of<const R: usize, const P: usize>(
        b: &[Row],
        a: *const f32,
        c: *mut f32,
        to: Tile,
    ) {
        let k = to.k;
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
        // SAFETY: the caller's contract on `c`.
        unsafe { store(&acc, c, to) }
    }

    /// Pairs of `a` values rounded to bf16 per block: 8 rows of this many fit in 16 KiB of stack.
    const BLOCK: usize = 512;

    /// [`tile`] for bf16 panels (`b` holds `count` panels of `ceil(to.k / 2)` pair rows).
    ///
    /// # Safety
    /// As [`tile`], and the CPU has AVX512-BF16.
    #[target_feature(enable = "avx512f,avx512bf16")]
    pub(super) unsafe fn tile_bf16(
        b: &[Pairs],
        count: usize,
        a: *const f32,
        c: *mut f32,
        to: Tile,
    ) {
        // SAFETY: forwarded to the specialisation, which has the same contract.
        unsafe { specialised!(tile_bf16_of, count, to, b, a, c, to) }
    }

    #[target_feature(enable = "avx512f,avx512bf16")]
    #[inline]
    unsafe fn tile_bf16_of<const R: usize, const P: usize>(
        b: &[Pairs],
        a: *const f32,
        c: *mut f32,
        to: Tile,
    ) {
        let (k, pairs) = (to.k, to.k.div_ceil(2));
        debug_assert!(b.len() >= P * pairs);
        let mut acc = [[_mm512_setzero_ps(); P]; R];
        // Not zeroed (16 KiB a call): entries are read only after the conversion wrote them.
        let mut rounded = [std::mem::MaybeUninit::<[u32; BLOCK]>::uninit(); R];
        let b = b.as_ptr();
        for start in (0..pairs).step_by(BLOCK) {
            let len = BLOCK.min(pairs - start);
            for (r, out) in rounded.iter_mut().enumerate() {
                // 32 values of row `r` at a time, masked at `k` (the missing half of a last pair
                // is 0); the rounded pairs land in order, the lower value in the low half.
                for i in (0..len).step_by(PANEL) {
                    let first = 2 * (start + i);
                    let left = k.saturating_sub(first);
                    let mask = |n: usize| if n >= 16 { !0 } else { (1u16 << n) - 1 };
                    // SAFETY: `first < k`, and the masked lanes are values `first..k` of row
                    // `r`, inside `a` (the high half's address may lie past `a`, hence
                    // `wrapping_add`: masked-off lanes are not read); `i + 16 <= BLOCK` as BLOCK
                    // is a multiple of 16, so the store stays in `out`.
                    unsafe {
                        let row = a.add(r * k + first);
                        let low = _mm512_maskz_loadu_ps(mask(left), row);
                        let high = _mm512_maskz_loadu_ps(
                            mask(left.saturating_sub(16)),
                            row.wrapping_add(16),
                        );
                        let bf = _mm512_cvtne2ps_pbh(high, low);
                        _mm512_storeu_si512(
                            out.as_mut_ptr().cast::<u32>().add(i).cast(),
                            std::mem::transmute::<__m512bh, __m512i>(bf),
                        );
                    }
                }
            }
            // (A bit pattern of 32 bf16 values is one: the transmutes only retype vectors.)
            let bf16 = |v: __m512i| unsafe { std::mem::transmute::<__m512i, __m512bh>(v) };
            for q in start..start + len {
                let mut bv = [bf16(_mm512_setzero_si512()); P];
                for (p, v) in bv.iter_mut().enumerate() {
                    // SAFETY: panel `p`, pair row `q` is inside `b`, 64-byte aligned.
                    *v = bf16(unsafe { _mm512_load_si512(b.add(p * pairs + q).cast()) });
                }
                for (r, acc) in acc.iter_mut().enumerate() {
                    // SAFETY: pair `q - start < len` of this block was written above.
                    let pair = unsafe { *rounded[r].as_ptr().cast::<u32>().add(q - start) };
                    let av = bf16(_mm512_set1_epi32(pair as i32));
                    for p in 0..P {
                        acc[p] = _mm512_dpbf16_ps(acc[p], av, bv[p]);
                    }
                }
            }
        }
        // SAFETY: the caller's contract on `c`.
        unsafe { store(&acc, c, to) }
    }

    /// Writes (or adds, if `to.accumulate`) a tile's sums into `c`, masked at `to.cols`.
    ///
    /// # Safety
    /// As [`tile`]'s on `c`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn store<const R: usize, const P: usize>(acc: &[[__m512; P]; R], c: *mut f32, to: Tile) {
        for (r, acc) in acc.iter().enumerate() {
            for (p, v) in acc.iter().enumerate() {
                let left = to.cols.saturating_sub(p * PANEL);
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
                    let out = c.add(r * to.ldc + p * PANEL);
                    let v = if to.accumulate {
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

    /// The shapes the tests multiply: around every edge (rows below, at and past a tile,
    /// columns past a panel group and not a whole panel, odd `k`), one large enough to be split
    /// over threads, and one past a bf16 block of `a` (1024 values).
    const SHAPES: [(usize, usize, usize); 8] = [
        (1, 1, 1),
        (3, 5, 17),
        (8, 33, 48),
        (9, 64, 50),
        (16, 100, 130),
        (16, 512, 2048),
        (17, 250, 1000),
        (5, 1100, 40),
    ];

    fn value(i: usize) -> f32 {
        ((i * 7919 % 1013) as f32 / 1013.0) - 0.5
    }

    /// `v` rounded to the nearest bf16 (ties to even), widened back.
    fn bf16(v: f32) -> f32 {
        let bits = v.to_bits();
        f32::from_bits((bits + 0x7fff + ((bits >> 16) & 1)) & 0xffff_0000)
    }

    /// bf16 panels give the plain sum of the bf16-rounded `a` and `b`: only the f32 sums' order
    /// differs, so the bound is f32's, far below what one wrong rounding or pairing costs (a row
    /// value of `a` rounded the wrong way is off by up to 2^-9 of it).
    #[test]
    fn bf16_products_equal_the_plain_sum_of_rounded_values() {
        if Panels::new_bf16(&[0.0], 1, 1, false).is_none() {
            eprintln!("no AVX512-BF16 here: bf16 panels are not used, nothing to test");
            return;
        }
        for (m, k, n) in SHAPES {
            let a: Vec<f32> = (0..m * k).map(value).collect();
            let b: Vec<f32> = (0..k * n).map(|i| bf16(value(i + 11))).collect();
            let rounded: Vec<f32> = a.iter().map(|&v| bf16(v)).collect();
            for t in [false, true] {
                let panels = Panels::new_bf16(&b, k, n, t).expect("AVX512-BF16");
                let want = reference(m, k, n, &rounded, &b, t);
                let unrounded = reference(m, k, n, &a, &b, t);
                let mut c = vec![f32::NAN; m * n];
                panels.mul(m, &a, &mut c, false);
                let mut acc = vec![1.0; m * n];
                panels.mul(m, &a, &mut acc, true);
                let tol = 1e-5 * (k as f32).sqrt();
                for i in 0..m * n {
                    assert!((c[i] - want[i]).abs() < tol, "{m}x{k}x{n} t={t} [{i}]");
                    assert!((acc[i] - 1.0 - want[i]).abs() < tol, "{m}x{k}x{n} t={t} +=");
                }
                // And `a` was rounded: the product differs from that of the f32 `a`.
                if k > 8 {
                    assert!((0..m * n).any(|i| (c[i] - unrounded[i]).abs() > tol));
                }
            }
        }
    }

    #[test]
    fn products_equal_the_plain_sum() {
        let Some(_) = Panels::new(&[0.0], 1, 1, false) else {
            eprintln!("no AVX-512 here: the panel kernel is not used, nothing to test");
            return;
        };
        for (m, k, n) in SHAPES {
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

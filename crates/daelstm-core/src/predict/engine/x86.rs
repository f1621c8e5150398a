//! The x86-64 kernels: the AVX2 + FMA tile and loads, and AVX-512F int8 rows, in intrinsics.
//!
//! The AVX2 + FMA tile, written with `std::arch` intrinsics: the compiler's auto-vectorisation of
//! the portable tile inside a `#[target_feature]` function was measured to fall back to 128-bit or
//! scalar code depending on how it was inlined.

use super::LANES;
use super::kernel::Tiles;
use super::weights::{Bf16, Weight};
use std::arch::x86_64::*;

/// Proof that the CPU has AVX2 and FMA: made only by [`Avx2Fma::detect`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Avx2Fma(());

impl Avx2Fma {
    pub(super) fn detect() -> Option<Avx2Fma> {
        (is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")).then_some(Avx2Fma(()))
    }
}

impl Tiles for Avx2Fma {
    #[inline(always)]
    fn tile<W: Weight, const R: usize, const C: usize>(
        self,
        w: [&[[W; LANES]]; R],
        x: [&[[f32; LANES]]; C],
    ) -> [[f32; C]; R] {
        // SAFETY: calling a `#[target_feature]` function needs the CPU to have its features;
        // an `Avx2Fma` (private field) exists only where `detect` found AVX2 and FMA.
        unsafe { tile(w, x) }
    }
}

/// Proof that the CPU has AVX-512F: made only by [`Avx512::detect`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Avx512(());

impl Avx512 {
    pub(super) fn detect() -> Option<Avx512> {
        is_x86_feature_detected!("avx512f").then_some(Avx512(()))
    }

    /// `out[r] = bias[r] + scales[r] * (w[r] · x)` for int8 rows `w` (`[rows, stride]`) and
    /// one input `x` (`[stride]`). At batch 1 int8 is bound by widening the bytes, not by
    /// reading them (docs/performance.md), so this runs 16 lanes an instruction where the
    /// AVX2 tile runs 8, eight rows at once.
    pub(super) fn affine_i8_single(
        self,
        w: &[i8],
        scales: &[f32],
        bias: &[f32],
        x: &[f32],
        stride: usize,
        out: &mut [f32],
    ) {
        let rows = bias.len();
        assert!(stride.is_multiple_of(LANES) && x.len() == stride);
        assert!(w.len() == rows * stride && scales.len() == rows && out.len() == rows);
        let mut write = |r: usize, dots: &[f32]| {
            for (i, d) in dots.iter().enumerate() {
                out[r + i] = bias[r + i] + scales[r + i] * d;
            }
        };
        let mut r = 0;
        // SAFETY (both calls): an `Avx512` exists only where `detect` found AVX-512F; the
        // slices hold the rows of `stride` bytes the dot products read, and `x` `stride`.
        while r + 8 <= rows {
            write(r, &unsafe { dots_i8::<8>(&w[r * stride..], x, stride) });
            r += 8;
        }
        for r in r..rows {
            write(r, &unsafe { dots_i8::<1>(&w[r * stride..], x, stride) });
        }
    }
}

/// The dot products of `R` int8 rows of `stride` bytes (`w`, at least `R * stride`) with `x`
/// (at least `stride`), 16 lanes at a time and the last 8 (`stride` is a multiple of 8)
/// masked.
///
/// # Safety
/// The CPU must have AVX-512F, and `w` and `x` be as long as above.
#[target_feature(enable = "avx512f")]
unsafe fn dots_i8<const R: usize>(w: &[i8], x: &[f32], stride: usize) -> [f32; R] {
    debug_assert!(w.len() >= R * stride && x.len() >= stride);
    let (w, x) = (w.as_ptr(), x.as_ptr());
    let mut acc = [_mm512_setzero_ps(); R];
    let mut k = 0;
    // SAFETY (every load): `k + 16 <= stride`, or `k + 8 == stride` for the tail, so each
    // reads within row `i` of `w` and within `x`.
    while k + 16 <= stride {
        let xk = unsafe { _mm512_loadu_ps(x.add(k)) };
        for (i, acc) in acc.iter_mut().enumerate() {
            let bytes = unsafe { _mm_loadu_si128(w.add(i * stride + k).cast()) };
            let wk = _mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(bytes));
            *acc = _mm512_fmadd_ps(wk, xk, *acc);
        }
        k += 16;
    }
    if k < stride {
        let xk = unsafe { _mm512_maskz_loadu_ps(0x00ff, x.add(k)) };
        for (i, acc) in acc.iter_mut().enumerate() {
            // Eight bytes, the upper eight lanes zero.
            let bytes = unsafe { _mm_loadl_epi64(w.add(i * stride + k).cast()) };
            let wk = _mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(bytes));
            *acc = _mm512_fmadd_ps(wk, xk, *acc);
        }
    }
    acc.map(|a| _mm512_reduce_add_ps(a))
}

/// Eight lanes, loaded without a raw pointer (the compiler fuses the lanes into one load).
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) fn load(a: &[f32; LANES]) -> __m256 {
    _mm256_setr_ps(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7])
}

/// Eight bfloat16s widened to f32: zero-extended to 32 bits and shifted into the upper half.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) fn load_bf16(a: &[Bf16; LANES]) -> __m256 {
    // SAFETY: `Bf16` is a `repr(transparent)` u16, so `a` is 16 readable bytes, and the
    // unaligned load has no alignment requirement.
    let halves = unsafe { _mm_loadu_si128(a.as_ptr().cast()) };
    _mm256_castsi256_ps(_mm256_slli_epi32::<16>(_mm256_cvtepu16_epi32(halves)))
}

/// Eight int8s widened to f32 (sign-extended to 32 bits, then converted: exact).
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) fn load_i8(a: &[i8; LANES]) -> __m256 {
    // SAFETY: `a` is 8 readable bytes, and the unaligned 64-bit load reads exactly those.
    let bytes = unsafe { _mm_loadl_epi64(a.as_ptr().cast()) };
    _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(bytes))
}

/// The sum of the eight lanes.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn sum(v: __m256) -> f32 {
    let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps::<1>(s, s)))
}

#[target_feature(enable = "avx2,fma")]
fn tile<W: Weight, const R: usize, const C: usize>(
    w: [&[[W; LANES]]; R],
    x: [&[[f32; LANES]]; C],
) -> [[f32; C]; R] {
    let n = w[0].len();
    let mut acc = [[_mm256_setzero_ps(); C]; R];
    for k in 0..n {
        let mut xk = [_mm256_setzero_ps(); C];
        for c in 0..C {
            xk[c] = load(&x[c][k]);
        }
        for i in 0..R {
            // SAFETY: this function runs only where the CPU has AVX2 and FMA (its features).
            let wk = unsafe { W::load_avx2(&w[i][k]) };
            for c in 0..C {
                acc[i][c] = _mm256_fmadd_ps(wk, xk[c], acc[i][c]);
            }
        }
    }
    let mut out = [[0.0; C]; R];
    for i in 0..R {
        for c in 0..C {
            out[i][c] = sum(acc[i][c]);
        }
    }
    out
}

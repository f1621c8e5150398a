//! The kernel: which compilation of the tiles runs, the portable tile and the loops around it.

use super::weights::{Rows, Weight};
#[cfg(target_arch = "x86_64")]
use super::x86;
use super::{LANES, TILE_ROWS};

/// Weight rows the tile reads at once for a single sequence: with one input there are only `R`
/// accumulators, and eight independent multiply-add chains hide the instruction's latency where
/// four leave it waiting (still within AVX2's 16 registers).
const SINGLE_ROWS: usize = 8;

/// Sequences of the batch a kernel tile reads at once.
const TILE_BATCH: usize = 2;

/// Which compilation of the kernel tiles runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kernel {
    /// Plain Rust for the target's baseline instructions (SSE2 on x86-64).
    Portable,
    /// x86-64 with AVX2 and FMA, detected at run time: 8-wide fused multiply-adds.
    #[cfg(target_arch = "x86_64")]
    Avx2Fma(x86::Avx2Fma),
}

impl Kernel {
    /// The best kernel this CPU runs, unless the environment variable `DAELSTM_ENGINE_KERNEL` is
    /// `portable` (for comparisons).
    pub(super) fn detect() -> Kernel {
        if std::env::var_os("DAELSTM_ENGINE_KERNEL").is_some_and(|k| k == "portable") {
            return Kernel::Portable;
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(token) = x86::Avx2Fma::detect() {
            return Kernel::Avx2Fma(token);
        }
        Kernel::Portable
    }
}

/// `out[r * batch + b] = bias[r] + w[r] · x[b]` for the rows of `w` (`[rows, stride]`) and the
/// inputs `x` (`[batch, stride]`), both zero-padded to `stride`, a multiple of [`LANES`].
pub(super) fn affine(
    kernel: Kernel,
    w: Rows<'_>,
    bias: &[f32],
    x: &[f32],
    stride: usize,
    batch: usize,
    out: &mut [f32],
) {
    match w {
        Rows::F32(w) => affine_of(kernel, w, None, bias, x, stride, batch, out),
        Rows::Bf16(w) => affine_of(kernel, w, None, bias, x, stride, batch, out),
        #[cfg(target_arch = "x86_64")]
        Rows::Int8(w, scales) if batch == 1 && matches!(kernel, Kernel::Avx2Fma(_)) => {
            match x86::Avx512::detect() {
                Some(token) => token.affine_i8_single(w, scales, bias, &x[..stride], stride, out),
                None => affine_of(kernel, w, Some(scales), bias, x, stride, batch, out),
            }
        }
        Rows::Int8(w, scales) => affine_of(kernel, w, Some(scales), bias, x, stride, batch, out),
    }
}

/// [`affine`] for weights stored as `W`, each row's dot products multiplied by its `scales` where
/// there are some.
#[allow(clippy::too_many_arguments)]
fn affine_of<W: Weight>(
    kernel: Kernel,
    w: &[W],
    scales: Option<&[f32]>,
    bias: &[f32],
    x: &[f32],
    stride: usize,
    batch: usize,
    out: &mut [f32],
) {
    match kernel {
        Kernel::Portable => affine_with(Portable, w, scales, bias, x, stride, batch, out),
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2Fma(token) => affine_with(token, w, scales, bias, x, stride, batch, out),
    }
}

/// A compilation of the kernel tile: `R x C` dot products of `R` weight rows (stored as `W`) with
/// `C` inputs, all of the same whole number of lanes.
pub(super) trait Tiles: Copy {
    fn tile<W: Weight, const R: usize, const C: usize>(
        self,
        w: [&[[W; LANES]]; R],
        x: [&[[f32; LANES]]; C],
    ) -> [[f32; C]; R];
}

/// Plain Rust, for any target: eight independent accumulators per dot product, so that the
/// compiler may vectorise without reordering a sum.
#[derive(Clone, Copy)]
struct Portable;

impl Tiles for Portable {
    #[inline(always)]
    fn tile<W: Weight, const R: usize, const C: usize>(
        self,
        w: [&[[W; LANES]]; R],
        x: [&[[f32; LANES]]; C],
    ) -> [[f32; C]; R] {
        let n = w[0].len();
        let mut acc = [[[0.0f32; LANES]; C]; R];
        for k in 0..n {
            for i in 0..R {
                let wk = w[i][k].map(W::widen);
                for c in 0..C {
                    let xk = &x[c][k];
                    for l in 0..LANES {
                        acc[i][c][l] += wk[l] * xk[l];
                    }
                }
            }
        }
        acc.map(|row| {
            row.map(|a| ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7])))
        })
    }
}

/// [`affine`]'s loops around the tiles of `tiles`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn affine_with<T: Tiles, W: Weight>(
    tiles: T,
    w: &[W],
    scales: Option<&[f32]>,
    bias: &[f32],
    x: &[f32],
    stride: usize,
    batch: usize,
    out: &mut [f32],
) {
    let rows = bias.len();
    assert!(stride.is_multiple_of(LANES) && w.len() == rows * stride && x.len() >= batch * stride);
    assert_eq!(out.len(), rows * batch);
    let mut r = 0;
    while batch == 1 && r + SINGLE_ROWS <= rows {
        row_tile::<T, W, SINGLE_ROWS>(
            tiles,
            &w[r * stride..(r + SINGLE_ROWS) * stride],
            scales.map(|s| &s[r..r + SINGLE_ROWS]),
            &bias[r..r + SINGLE_ROWS],
            x,
            stride,
            batch,
            &mut out[r..r + SINGLE_ROWS],
        );
        r += SINGLE_ROWS;
    }
    while r + TILE_ROWS <= rows {
        row_tile::<T, W, TILE_ROWS>(
            tiles,
            &w[r * stride..(r + TILE_ROWS) * stride],
            scales.map(|s| &s[r..r + TILE_ROWS]),
            &bias[r..r + TILE_ROWS],
            x,
            stride,
            batch,
            &mut out[r * batch..(r + TILE_ROWS) * batch],
        );
        r += TILE_ROWS;
    }
    for r in r..rows {
        row_tile::<T, W, 1>(
            tiles,
            &w[r * stride..(r + 1) * stride],
            scales.map(|s| &s[r..r + 1]),
            &bias[r..r + 1],
            x,
            stride,
            batch,
            &mut out[r * batch..(r + 1) * batch],
        );
    }
}

/// `R` consecutive weight rows (with their `scales`, if any) against every input row.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn row_tile<T: Tiles, W: Weight, const R: usize>(
    tiles: T,
    w: &[W],
    scales: Option<&[f32]>,
    bias: &[f32],
    x: &[f32],
    stride: usize,
    batch: usize,
    out: &mut [f32],
) {
    let rows: [&[[W; LANES]]; R] = std::array::from_fn(|i| lanes(&w[i * stride..][..stride]));
    let input = |b: usize| lanes(&x[b * stride..][..stride]);
    let value = |i: usize, dot: f32| match scales {
        Some(s) => bias[i] + s[i] * dot,
        None => bias[i] + dot,
    };
    let mut b = 0;
    while b + TILE_BATCH <= batch {
        let dots = tiles.tile::<W, R, TILE_BATCH>(rows, std::array::from_fn(|c| input(b + c)));
        for (i, d) in dots.iter().enumerate() {
            for (c, &v) in d.iter().enumerate() {
                out[i * batch + b + c] = value(i, v);
            }
        }
        b += TILE_BATCH;
    }
    for b in b..batch {
        let dots = tiles.tile::<W, R, 1>(rows, [input(b)]);
        for (i, d) in dots.iter().enumerate() {
            out[i * batch + b] = value(i, d[0]);
        }
    }
}

/// A slice of whole lanes as lane arrays.
#[inline(always)]
fn lanes<T>(v: &[T]) -> &[[T; LANES]] {
    v.as_chunks::<LANES>().0
}

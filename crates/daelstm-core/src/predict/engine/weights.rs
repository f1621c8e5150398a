//! Weight storage and precision: the element types of the matrices and how they are widened.

use super::LANES;
#[cfg(target_arch = "x86_64")]
use super::x86;
use crate::error::{Error, Result};
use crate::panels::Panels;

/// The element type the engine stores its weight matrices in (biases, state and activations are
/// always f32). Parsed from and written as `f32` and `bf16`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Precision {
    /// 32-bit floats: the trained weights exactly.
    #[default]
    F32,
    /// bfloat16, each weight rounded to 8 significant bits (relative error at most 2^-8): half the
    /// bytes read per step, so up to twice the frames per second where a step is bound by memory
    /// bandwidth (batch 1).
    Bf16,
    /// 8-bit integers, one scale per weight row (symmetric: `w = scale * q`, `q` in -127..=127,
    /// `scale` the row's largest `|w|` over 127): a quarter of f32's bytes per step. Each weight
    /// is off by at most half its row's scale, an error relative to the row's largest weight
    /// rather than to the weight itself, so larger than bf16's.
    Int8,
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::Bf16 => "bf16",
            Precision::Int8 => "int8",
        })
    }
}

impl std::str::FromStr for Precision {
    type Err = Error;

    fn from_str(s: &str) -> Result<Precision> {
        match s {
            "f32" => Ok(Precision::F32),
            "bf16" => Ok(Precision::Bf16),
            "int8" => Ok(Precision::Int8),
            _ => Err(Error::invalid(
                "precision",
                format!("{s:?}: expected f32, bf16 or int8"),
            )),
        }
    }
}

/// A bfloat16: the upper half of an f32's bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(transparent)]
pub(super) struct Bf16(pub(super) u16);

impl Bf16 {
    /// `v` rounded to the nearest bfloat16, ties to even (NaN stays a NaN).
    pub(super) fn from_f32(v: f32) -> Bf16 {
        let bits = v.to_bits();
        if v.is_nan() {
            // Truncating could clear every mantissa bit (an infinity): keep it a quiet NaN.
            return Bf16((bits >> 16) as u16 | 0x40);
        }
        // Adding just under half the dropped part's unit (plus one when the kept part is odd)
        // carries into the kept bits exactly when rounding up is nearest (or the tie's even
        // choice); a carry out of the mantissa bumps the exponent, which is also right (up to
        // infinity). Cannot overflow: the largest finite f32 pattern is 0xff7f_ffff.
        let round = 0x7fff + ((bits >> 16) & 1);
        Bf16((bits.wrapping_add(round) >> 16) as u16)
    }
}

/// An element of the weight matrices: stored as `Self`, widened to f32 by the kernels as they
/// read it.
pub(super) trait Weight: Copy + Send + Sync {
    /// The weight as an f32 (exact).
    fn widen(self) -> f32;

    /// Eight weights widened into the lanes of an AVX register.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA (call it only where an [`x86::Avx2Fma`] exists).
    #[cfg(target_arch = "x86_64")]
    unsafe fn load_avx2(w: &[Self; LANES]) -> std::arch::x86_64::__m256;
}

impl Weight for f32 {
    #[inline(always)]
    fn widen(self) -> f32 {
        self
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn load_avx2(w: &[f32; LANES]) -> std::arch::x86_64::__m256 {
        x86::load(w)
    }
}

impl Weight for Bf16 {
    #[inline(always)]
    fn widen(self) -> f32 {
        f32::from_bits(u32::from(self.0) << 16)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn load_avx2(w: &[Bf16; LANES]) -> std::arch::x86_64::__m256 {
        x86::load_bf16(w)
    }
}

impl Weight for i8 {
    #[inline(always)]
    fn widen(self) -> f32 {
        f32::from(self)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn load_avx2(w: &[i8; LANES]) -> std::arch::x86_64::__m256 {
        x86::load_i8(w)
    }
}

/// A weight matrix's values, in the engine's precision.
#[derive(Clone, Debug)]
pub(super) enum Weights {
    F32(Vec<f32>),
    Bf16(Vec<Bf16>),
    /// `[rows, stride]` integers and one scale per row ([`Precision::Int8`]).
    Int8(Vec<i8>, Vec<f32>),
}

/// Rows of a [`Weights`] matrix (int8: with their scales).
#[derive(Clone, Copy)]
pub(super) enum Rows<'a> {
    F32(&'a [f32]),
    Bf16(&'a [Bf16]),
    Int8(&'a [i8], &'a [f32]),
}

/// Rows of `stride` weights quantised to int8 with one scale each (see [`Precision::Int8`]).
pub(super) fn quantise(w: &[f32], stride: usize) -> (Vec<i8>, Vec<f32>) {
    let scales: Vec<f32> = w
        .chunks_exact(stride)
        .map(|row| row.iter().fold(0.0f32, |m, v| m.max(v.abs())) / 127.0)
        .collect();
    let q = w
        .chunks_exact(stride)
        .zip(&scales)
        .flat_map(|(row, &scale)| {
            // An all-zero row (a residual read-out before training) stays zero.
            row.iter().map(move |&v| {
                if scale > 0.0 {
                    (v / scale).round().clamp(-127.0, 127.0) as i8
                } else {
                    0
                }
            })
        })
        .collect();
    (q, scales)
}

impl Weights {
    /// The same matrix (rows of `stride` values) stored in `precision`: rounded to bf16 or
    /// quantised to int8 from the values it holds now (a rounded matrix converts as its rounded
    /// values; back to f32 they are kept, widened).
    pub(super) fn convert(&mut self, precision: Precision, stride: usize) {
        let current = match self {
            Weights::F32(_) => Precision::F32,
            Weights::Bf16(_) => Precision::Bf16,
            Weights::Int8(..) => Precision::Int8,
        };
        if current == precision {
            return;
        }
        let w = self.to_f32();
        *self = match precision {
            Precision::F32 => Weights::F32(w),
            Precision::Bf16 => Weights::Bf16(w.into_iter().map(Bf16::from_f32).collect()),
            Precision::Int8 => {
                let (q, scales) = quantise(&w, stride);
                Weights::Int8(q, scales)
            }
        };
    }

    /// The matrix as f32 (bf16 widened, int8 scaled back).
    fn to_f32(&self) -> Vec<f32> {
        match self {
            Weights::F32(w) => w.clone(),
            Weights::Bf16(w) => w.iter().map(|v| v.widen()).collect(),
            Weights::Int8(q, scales) => {
                let stride = q.len() / scales.len().max(1);
                q.chunks_exact(stride.max(1))
                    .zip(scales)
                    .flat_map(|(row, &scale)| row.iter().map(move |&v| f32::from(v) * scale))
                    .collect()
            }
        }
    }

    /// Packed into column panels as the transposed matrix, `[stride, rows]` (`None` without
    /// AVX-512).
    pub(super) fn panels(&self, rows: usize, stride: usize) -> Option<Panels> {
        Panels::new(&self.to_f32(), stride, rows, true)
    }

    /// Bytes of storage.
    pub(super) fn bytes(&self) -> usize {
        match self {
            Weights::F32(w) => size_of_val(w.as_slice()),
            Weights::Bf16(w) => size_of_val(w.as_slice()),
            Weights::Int8(q, scales) => size_of_val(q.as_slice()) + size_of_val(scales.as_slice()),
        }
    }

    /// Rows `rows` of the matrix, `stride` values each.
    pub(super) fn rows(&self, rows: std::ops::Range<usize>, stride: usize) -> Rows<'_> {
        let range = rows.start * stride..rows.end * stride;
        match self {
            Weights::F32(w) => Rows::F32(&w[range]),
            Weights::Bf16(w) => Rows::Bf16(&w[range]),
            Weights::Int8(q, scales) => Rows::Int8(&q[range], &scales[rows]),
        }
    }
}

//! The LSTM's activations in plain f32 without libm calls, branch-free so that the hand-written
//! training step's loops over whole gate slices ([`crate::train::bptt`]) vectorise. The inference
//! engine keeps libm's: its cell update gathers one unit's four gates at a time, which does not
//! vectorise, and a batch-16 rollout measured no faster with these.

/// `exp(x)` to about 2 ulp for `x` in `[-87, 88]` (clamped outside), branch-free so that loops
/// of it vectorise.
#[inline(always)]
pub(crate) fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // Round to nearest by the 1.5 * 2^23 trick (no libm call).
    const MAGIC: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let n = (x * LOG2E + MAGIC) - MAGIC;
    let r = x - n * LN2_HI - n * LN2_LO;
    // Cephes expf polynomial.
    let p = 1.987_569_1e-4_f32;
    let p = p * r + 1.398_199_9e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 1.666_666_5e-1;
    let p = p * r + 0.5;
    let e = p * r * r + r + 1.0;
    e * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

#[inline(always)]
pub(crate) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

#[inline(always)]
pub(crate) fn tanh(x: f32) -> f32 {
    // 1 - 2 / (e^2x + 1): within about 1e-7 of the true value everywhere.
    1.0 - 2.0 / (exp(2.0 * x) + 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_activations_are_accurate() {
        let mut worst = (0.0f32, 0.0f32, 0.0f32);
        for k in -20_000..=20_000 {
            let x = k as f32 * 1e-3;
            let e = ((exp(x) as f64 - (x as f64).exp()) / (x as f64).exp()).abs() as f32;
            let s = (sigmoid(x) as f64 - 1.0 / (1.0 + (-x as f64).exp())).abs() as f32;
            let t = (tanh(x) as f64 - (x as f64).tanh()).abs() as f32;
            worst = (worst.0.max(e), worst.1.max(s), worst.2.max(t));
        }
        eprintln!(
            "exp rel {:e}, sigmoid abs {:e}, tanh abs {:e}",
            worst.0, worst.1, worst.2
        );
        assert!(
            worst.0 < 1e-6 && worst.1 < 1e-6 && worst.2 < 1e-6,
            "{worst:?}"
        );
        assert_eq!(tanh(100.0), 1.0);
        assert_eq!(tanh(-100.0), -1.0);
        assert!(sigmoid(-100.0) >= 0.0 && sigmoid(100.0) == 1.0);
    }
}

//! The products behind the hand-written step: the `gemm` wrapper and helpers on row-major values.

/// `c = a * b` (or `c += a * b` when `accumulate`) for row-major `a` `[m, k]` (`a_t`: `a` is stored
/// as `[k, m]`) and `b` `[k, n]` (`b_t`: stored as `[n, k]`), `c` `[m, n]`.
#[allow(clippy::too_many_arguments)]
pub(super) fn matmul(
    m: usize,
    n: usize,
    k: usize,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    c: &mut [f32],
    accumulate: bool,
) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            c[..m * n].fill(0.0);
        }
        return;
    }
    // gemm's strides: (column stride, row stride) of each operand.
    let (a_cs, a_rs) = if a_t { (m, 1) } else { (1, k) };
    let (b_cs, b_rs) = if b_t { (k, 1) } else { (1, n) };
    let threads = rayon::current_num_threads();
    let parallelism = if threads > 1 && m * n * k >= 1 << 18 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: the asserts above keep every index the strides produce inside the slices.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.as_ptr(),
            a_cs as isize,
            a_rs as isize,
            b.as_ptr(),
            b_cs as isize,
            b_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// The sums of the columns of `m` `[rows, n]`: a bias gradient from its output gradients.
pub(super) fn column_sums(m: &[f32], n: usize) -> Vec<f32> {
    let mut sums = vec![0.0; n];
    for row in m.chunks_exact(n) {
        sums.iter_mut().zip(row).for_each(|(s, v)| *s += v);
    }
    sums
}

/// `[a, b, c]` row-major values to `[b, a, c]`.
pub(super) fn swap01(v: &[f32], a: usize, b: usize, c: usize) -> Vec<f32> {
    let mut out = vec![0.0; v.len()];
    for i in 0..a {
        for j in 0..b {
            out[(j * a + i) * c..][..c].copy_from_slice(&v[(i * b + j) * c..][..c]);
        }
    }
    out
}

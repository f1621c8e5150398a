//! The machine's read bandwidth, the ceiling of a batch-1 rollout (which reads every weight once
//! per frame): a pass over a buffer as large as the paper-size DAE-LSTM's weights (154.5 MB; on a
//! CPU with a large L3 cache they stay there between frames), and over 1 GiB, past any cache, on
//! one thread and on all of them. Run with `cargo bench --bench memory`; criterion reports bytes
//! per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;

/// XOR of every word: integer XOR is associative, so the loop vectorises fully and is bound by
/// the loads alone.
fn fold(words: &[u64]) -> u64 {
    words.iter().fold(0, |a, &w| a ^ w)
}

fn memory(c: &mut Criterion) {
    let threads = rayon::current_num_threads();
    for (name, bytes) in [
        ("154.5 MB (paper weights)", 154_500_000),
        ("1 GiB", 1 << 30),
    ] {
        let words: Vec<u64> = (0..bytes / 8).map(|i| i as u64).collect();
        let mut group = c.benchmark_group(format!("memory read {name}"));
        group.sample_size(10);
        group.throughput(Throughput::Bytes(bytes as u64));
        group.bench_function("1 thread", |b| {
            b.iter(|| fold(std::hint::black_box(&words)))
        });
        group.bench_function(format!("{threads} threads"), |b| {
            b.iter(|| {
                std::hint::black_box(&words)
                    .par_chunks(words.len().div_ceil(threads))
                    .map(fold)
                    .reduce(|| 0, |a, b| a ^ b)
            })
        });
        group.finish();
    }
}

criterion_group!(benches, memory);
criterion_main!(benches);

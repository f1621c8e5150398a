//! Data-path benchmarks: parsing BVH, forward kinematics, and the Euler conversion of the metric.
//! Run with `cargo bench --bench data`.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use daelstm_core::convert::{RotationFormat, convert_rotations};
use daelstm_core::fk::positions;
use daelstm_core::io::bvh::parse_bvh;
use daelstm_metrics::euler::to_euler;

const CLIP: &[u8] = include_bytes!("../tests/fixtures/cmu/131_01.bvh");

fn data(c: &mut Criterion) {
    let path = Path::new("131_01.bvh");
    c.bench_function("parse_bvh cmu 131_01 (994 frames, 96 channels)", |b| {
        b.iter(|| parse_bvh(std::hint::black_box(CLIP), path).unwrap())
    });
    let m = parse_bvh(CLIP, path).unwrap();
    c.bench_function("fk positions cmu 131_01 (994 frames, 31 joints)", |b| {
        b.iter(|| positions(std::hint::black_box(&m)))
    });
    let expmap = convert_rotations(&m, RotationFormat::ExpMap).unwrap();
    c.bench_function("martinez euler cmu 131_01 (994 frames)", |b| {
        b.iter(|| to_euler(&expmap.skeleton, std::hint::black_box(expmap.frames.view())))
    });
}

criterion_group!(benches, data);
criterion_main!(benches);

//! Criterion benchmark of kd-tree construction and nearest-neighbour queries.

use criterion::{Criterion, criterion_group, criterion_main};
use photofuse::neighbors::NeighborIndex;
use photofuse::synthetic::Rng;
use std::hint::black_box;

fn bench_neighbors(c: &mut Criterion) {
    let mut rng = Rng::new(3);
    let points: Vec<[f64; 3]> = (0..1_000_000).map(|_| [rng.uniform(), rng.uniform(), rng.uniform()]).collect();
    let queries: Vec<[f64; 3]> = (0..10_000).map(|_| [rng.uniform(), rng.uniform(), rng.uniform()]).collect();
    let mut group = c.benchmark_group("neighbors");
    group.sample_size(10);
    group.bench_function("build_1m", |b| b.iter(|| NeighborIndex::build(black_box(&points)).unwrap()));
    let index = NeighborIndex::build(&points).unwrap();
    group.bench_function("nearest_10k_queries_in_1m", |b| {
        b.iter(|| queries.iter().map(|q| index.nearest(q).1).sum::<f64>())
    });
    group.finish();
}

criterion_group!(benches, bench_neighbors);
criterion_main!(benches);

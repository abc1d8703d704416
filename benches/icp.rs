//! Criterion benchmark of `register` on a generated scene (coarse search included).

use criterion::{Criterion, criterion_group, criterion_main};
use photofuse::registration::{IcpParams, register};
use photofuse::synthetic::{RegistrationSceneSpec, registration_scene};

fn bench_register(c: &mut Criterion) {
    let scene = registration_scene(&RegistrationSceneSpec {
        seed: 9,
        target_points: 200_000,
        source_points: 20_000,
        ..Default::default()
    });
    let params = IcpParams::default();
    let mut group = c.benchmark_group("register");
    group.sample_size(10);
    group.bench_function("200k_target_20k_source", |b| {
        b.iter(|| register(&scene.source, &scene.target, &params, None).expect("registration"))
    });
    group.finish();
}

criterion_group!(benches, bench_register);
criterion_main!(benches);

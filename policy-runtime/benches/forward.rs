//! One forward pass of the three reference sizes on the host.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use policy_runtime::*;

fn spec(hidden: &[u32]) -> PolicySpec {
    let arch = Arch::new(7, hidden, Activation::Softsign, 1).unwrap();
    // Deterministic pseudo-random weights in [-0.25, 0.25).
    let mut s = 0x2545_f491_u32;
    let weights = (0..arch.weight_count())
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 8) as f32 / (1u32 << 24) as f32 * 0.5 - 0.25
        })
        .collect();
    PolicySpec {
        arch,
        mean: vec![0.1; 7],
        scale: vec![0.5; 7],
        weights,
        metadata: Metadata {
            beta: 0.1,
            rho: 200.0,
            objective: Objective::Time,
            dt: 0.5,
            substeps: 100,
            seed: 0,
            training_steps: 0,
            eval: None,
        },
        name: "bench".into(),
    }
}

fn bench(c: &mut Criterion) {
    let x = [0.3, -0.2, 0.1, 12.0, -8.0, 0.8, 0.6];

    let b64 = AlignedBytes::new(&encode(&spec(&[64, 64])).unwrap());
    let p64 = Policy2::<7, 64, 64, 1>::from_bytes(b64.as_bytes()).unwrap();
    c.bench_function("forward 7-64-64-1", |b| {
        b.iter(|| p64.forward(black_box(&x)))
    });

    let b128 = AlignedBytes::new(&encode(&spec(&[128, 128])).unwrap());
    let p128 = Policy2::<7, 128, 128, 1>::from_bytes(b128.as_bytes()).unwrap();
    c.bench_function("forward 7-128-128-1", |b| {
        b.iter(|| p128.forward(black_box(&x)))
    });

    let b3 = AlignedBytes::new(&encode(&spec(&[128, 128, 128])).unwrap());
    let p3 = Policy3::<7, 128, 128, 128, 1>::from_bytes(b3.as_bytes()).unwrap();
    c.bench_function("forward 7-128-128-128-1", |b| {
        b.iter(|| p3.forward(black_box(&x)))
    });

    // The run-time-sized path the trainer uses, same network.
    let v3 = PolicyView::from_bytes(b3.as_bytes()).unwrap();
    let mut scratch = vec![0.0; v3.arch().scratch_len()];
    let mut out = [0.0];
    c.bench_function("forward_dyn 7-128-128-128-1", |b| {
        b.iter(|| {
            v3.forward(black_box(&x), &mut scratch, &mut out).unwrap();
            out[0]
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);

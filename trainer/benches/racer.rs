//! Gradient samples per second of the Racer update against the machine's
//! single-precision GEMM peak (as matrixmultiply's sgemm reaches it on a large
//! square product, one thread).
//!
//! `cargo bench -p trainer --bench racer` prints, for the default network
//! (7→64→64→64→3) and the reference code's (7→128→128→128→3), batch 256,
//! 1 and 2 threads, the time of one gradient step, the gradient
//! samples per second, the FLOP rate that implies (forward + backward =
//! 3 GEMMs per layer, 2 FLOP per multiply–accumulate) and its ratio to the
//! sgemm peak.
use std::time::Instant;
use trainer::algos::racer::{Config, Racer};
use trainer::common::Algorithm;
use trainer::common::Shared;

fn sgemm_peak(n: usize, reps: usize) -> f64 {
    let a = vec![1.0f32; n * n];
    let b = vec![0.5f32; n * n];
    let mut c = vec![0.0f32; n * n];
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        // SAFETY: a, b, c are n×n row-major buffers of exactly n·n elements.
        unsafe {
            matrixmultiply::sgemm(
                n,
                n,
                n,
                1.0,
                a.as_ptr(),
                n as isize,
                1,
                b.as_ptr(),
                n as isize,
                1,
                0.0,
                c.as_mut_ptr(),
                n as isize,
                1,
            );
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    std::hint::black_box(&c);
    2.0 * (n * n * n) as f64 / best
}

fn main() {
    let peak = sgemm_peak(1024, 5);
    println!(
        "sgemm 1024³, 1 thread: {:.1} GFLOP/s (the peak used below)",
        peak / 1e9
    );
    for (hidden, threads) in [(64usize, 1usize), (64, 2), (128, 1), (128, 2)] {
        let cfg = Config {
            shared: Shared {
                threads,
                hidden: vec![hidden; 3],
                ..Shared::default()
            },
            ..Config::default()
        };
        let macs = cfg
            .layer_sizes()
            .windows(2)
            .map(|w| w[0] * w[1])
            .sum::<usize>();
        let batch = cfg.batch_size;
        let mut r = Racer::new(cfg).expect("config");
        while r.norm.is_none() {
            r.run_episode().expect("episode");
        }
        for _ in 0..50 {
            r.grad_step().expect("step");
        }
        let n = 500;
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t = Instant::now();
            for _ in 0..n {
                r.grad_step().expect("step");
            }
            best = best.min(t.elapsed().as_secs_f64() / n as f64);
        }
        let samples = batch as f64 / best;
        let flops = samples * 6.0 * macs as f64;
        println!(
            "7-{hidden}x3-3, threads {threads}: {:.3} ms per gradient step, {:.0} gradient samples/s, {:.1} GFLOP/s = {:.0}% of the 1-thread sgemm peak ({:.0}% of 2 × peak)",
            best * 1e3,
            samples,
            flops / 1e9,
            100.0 * flops / peak,
            50.0 * flops / peak
        );
    }
}

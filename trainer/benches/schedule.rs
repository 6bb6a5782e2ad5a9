//! Training throughput of Racer's two schedules (`lockstep = false / true`)
//! on 1 and 2 threads: environment steps and gradient steps per second of
//! whole training episodes (acting, gradient steps, Retrace refreshes,
//! storing), from one common state after the warm-up and 5,000 training
//! steps, default network (7→64³→3) and task (time, β 0.1, ρ* 200).
//!
//! `cargo bench -p trainer --bench schedule [-- STEPS]` prints the CPU, one
//! line per schedule and thread count with the speedup over the sequential
//! schedule on 1 thread, then the lockstep schedule on 2 threads for several
//! `lockstep_split` values (the learner's share of the batch). Best of 3
//! repeats of STEPS (default 10,000) environment steps each. Run it on an
//! idle machine: the figures are wall-clock.
use std::time::Instant;
use trainer::algos::racer::{Config, Racer};
use trainer::common::Algorithm;
use trainer::common::Shared;

/// Best-of-3 (env steps/s, grad steps/s) of `steps` environment steps from `base`.
fn rate(base: &Racer, lockstep: bool, threads: usize, split: f64, steps: u64) -> (f64, f64) {
    let mut best = (0.0f64, 0.0f64);
    for _ in 0..3 {
        let mut r = base.clone();
        r.cfg.lockstep = lockstep;
        r.cfg.shared.threads = threads;
        r.cfg.lockstep_split = split;
        // One episode to start the pool and size the buffers.
        r.run_episode().expect("episode");
        let (e0, g0) = (r.env_steps, r.grad_steps);
        let t = Instant::now();
        while r.env_steps - e0 < steps {
            r.run_episode().expect("episode");
        }
        let s = t.elapsed().as_secs_f64();
        let env = (r.env_steps - e0) as f64 / s;
        if env > best.0 {
            best = (env, (r.grad_steps - g0) as f64 / s);
        }
    }
    best
}

fn main() {
    let steps: u64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(10_000);
    println!(
        "{} ({} logical CPUs), {steps} environment steps per repeat, best of 3",
        trainer::pool::cpu_model(),
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    let mut base = Racer::new(Config {
        shared: Shared {
            threads: 1,
            validation_starts: 0,
            ..Shared::default()
        },
        ..Config::default()
    })
    .expect("config");
    while base.norm.is_none() {
        base.run_episode().expect("episode");
    }
    let g = base.grad_steps;
    while base.grad_steps < g + 5_000 {
        base.run_episode().expect("episode");
    }
    let split = Config::default().lockstep_split;
    let mut e1 = 0.0;
    for (lockstep, threads) in [(false, 1), (false, 2), (true, 1), (true, 2)] {
        let (env, grad) = rate(&base, lockstep, threads, split, steps);
        if (lockstep, threads) == (false, 1) {
            e1 = env;
        }
        println!(
            "{:10} {threads} thread{}: {env:7.0} env steps/s, {grad:7.0} gradient steps/s, {:.2}x the sequential schedule on 1 thread",
            if lockstep { "lockstep" } else { "sequential" },
            if threads == 1 { " " } else { "s" },
            env / e1
        );
    }
    for split in [0.6, 0.7, 0.75, 0.8, 0.85, 0.9] {
        let (env, _) = rate(&base, true, 2, split, steps);
        println!(
            "lockstep 2 threads, lockstep_split {split:.2}: {env:7.0} env steps/s, {:.2}x",
            env / e1
        );
    }
}

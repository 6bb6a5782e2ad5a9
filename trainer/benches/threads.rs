//! Where splitting a gradient batch over threads pays: Racer's gradient
//! steps per second on 1 and 2 threads (the measurement behind `threads =
//! 0` / `glider train --threads auto`, [`trainer::algos::racer::gradient_rates`])
//! for several network sizes and batch sizes, with the count
//! [`trainer::common::run::pick_threads`] picks from them.
//!
//! `cargo bench -p trainer --bench threads [-- MAX_THREADS]` prints the CPU
//! and one row per (hidden layers, batch). Run it on an idle machine: the
//! figures are wall-clock.
use trainer::algos::racer::{gradient_rates, Config};
use trainer::common::run::pick_threads;
use trainer::common::Shared;

fn main() {
    let max: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    println!(
        "{} ({} CPUs), threads 1..={max}",
        trainer::pool::cpu_model(),
        num_cpus()
    );
    println!("| hidden | batch | gradient steps/s by threads | best / 1 thread | picked |");
    println!("|---|---|---|---|---|");
    let nets: [&[usize]; 5] = [
        &[16, 16],
        &[32, 32],
        &[64, 64],
        &[64, 64, 64],
        &[128, 128, 128],
    ];
    for hidden in nets {
        for batch in [4usize, 16, 64, 256] {
            let cfg = Config {
                shared: Shared {
                    hidden: hidden.to_vec(),
                    ..Shared::default()
                },
                batch_size: batch,
                ..Config::default()
            };
            let rates = gradient_rates(&cfg, max).expect("worker threads");
            let best = rates.iter().copied().fold(0.0f64, f64::max);
            let by: Vec<String> = rates.iter().map(|r| format!("{r:.0}")).collect();
            println!(
                "| {hidden:?} | {batch} | {} | {:.2}× | {} |",
                by.join(" / "),
                best / rates[0],
                pick_threads(&rates)
            );
        }
    }
}

fn num_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

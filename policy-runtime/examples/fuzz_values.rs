//! A structure-aware mutation fuzzer of the policy decoder on stable Rust
//! (cargo-fuzz needs nightly): mutates the fields of valid policies (scales,
//! parameters, metadata, activation and weight magnitudes, architecture,
//! bytes, length), re-encodes them with a correct CRC, decodes, and checks
//! every accepted file against an independent statement of the value
//! checks and by running it on inputs within ±1e6.
//!
//! `cargo run --release -p policy-runtime --example fuzz_values -- [N] [SEED]`
//! (default 10⁶ inputs, seed 1; `scripts/fuzz-policy.sh`). Prints the count,
//! panics, accepted and rejected files (by mutation kind and by error), and
//! the wrongly accepted files by broken rule (and, apart, accepted files
//! with a varint not in its shortest form: they re-encode to other bytes,
//! which is not a value check); exits 1 if there is a panic or a wrongly
//! accepted file. Deterministic for a given N and seed.
#[path = "../fuzz/mutate.rs"]
mod mutate;

use mutate::{bases, broken_rule, mutate, Rng, KINDS};
use policy_runtime::{AlignedBytes, PolicySpec, PolicyView};
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

thread_local! {
    static NONCANONICAL: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n: u64 = args
        .next()
        .map_or(1_000_000, |a| a.parse().expect("N: a count"));
    let seed: u64 = args
        .next()
        .map_or(1, |a| a.parse().expect("SEED: a number"));
    std::panic::set_hook(Box::new(|_| {}));
    let bases = bases();
    let mut rng = Rng(seed);
    let mut oracle_rng = Rng(seed ^ 0xa5a5_a5a5);
    let (mut panics, mut accepted) = (0u64, 0u64);
    let mut by_kind = [[0u64; 2]; KINDS.len()];
    let mut errors: BTreeMap<String, u64> = BTreeMap::new();
    let mut wrong: BTreeMap<&'static str, u64> = BTreeMap::new();
    let start = Instant::now();
    for _ in 0..n {
        let base = &bases[rng.below(bases.len())];
        let (bytes, kind) = mutate(base, &mut rng);
        let r = catch_unwind(AssertUnwindSafe(|| {
            let buf = AlignedBytes::new(&bytes);
            match PolicyView::from_bytes(buf.as_bytes()) {
                Ok(view) => {
                    // An accepted file re-encodes to the same bytes unless a
                    // varint in it is not in its shortest form (postcard
                    // accepts those; canonical varints are issue 16's):
                    // counted apart, not a value check.
                    let again = policy_runtime::encode(&PolicySpec::from_view(&view));
                    if again.as_deref() != Ok(&bytes[..]) {
                        NONCANONICAL.with(|c| c.set(c.get() + 1));
                    }
                    Err(broken_rule(&view, &mut oracle_rng))
                }
                Err(e) => {
                    let name = format!("{e:?}");
                    let name = name.split([' ', '(', '{']).next().unwrap_or("").to_string();
                    Ok(name)
                }
            }
        }));
        match r {
            Err(_) => panics += 1,
            Ok(Ok(err)) => {
                by_kind[kind][1] += 1;
                *errors.entry(err).or_default() += 1;
            }
            Ok(Err(broken)) => {
                accepted += 1;
                by_kind[kind][0] += 1;
                if let Some(rule) = broken {
                    *wrong.entry(rule).or_default() += 1;
                }
            }
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let wrong_total: u64 = wrong.values().sum();
    println!(
        "inputs {n} (seed {seed}) in {secs:.1} s: panics {panics}, accepted {accepted}, \
         rejected {}, wrongly accepted {wrong_total}",
        n - accepted - panics
    );
    println!(
        "  accepted with a non-shortest varint (re-encodes to other bytes; not a value \
         check): {}",
        NONCANONICAL.with(|c| c.get())
    );
    for (k, [a, r]) in KINDS.iter().zip(by_kind) {
        if a + r > 0 {
            println!("  mutation {k:<12} accepted {a:>8}  rejected {r:>8}");
        }
    }
    for (e, c) in &errors {
        println!("  rejected as {e:<20} {c:>8}");
    }
    for (rule, c) in &wrong {
        println!("  WRONGLY ACCEPTED ({rule}): {c}");
    }
    if panics > 0 || wrong_total > 0 {
        std::process::exit(1);
    }
}

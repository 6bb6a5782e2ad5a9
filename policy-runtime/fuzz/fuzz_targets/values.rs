//! The structure-aware mutations of `../mutate.rs` driven by libFuzzer: the
//! input picks the base policy and seeds the mutations; every file the
//! decoder accepts must satisfy the value checks (docs/policy-format.md,
//! "Value checks") and fly finite outputs for inputs within ±1e6.
#![no_main]

#[path = "../mutate.rs"]
mod mutate;

use libfuzzer_sys::fuzz_target;
use policy_runtime::{AlignedBytes, PolicyView};

fuzz_target!(|data: &[u8]| {
    let mut seed = [0u8; 8];
    for (s, d) in seed.iter_mut().zip(data) {
        *s = *d;
    }
    let mut rng = mutate::Rng(u64::from_le_bytes(seed));
    let bases = mutate::bases();
    let base = &bases[rng.below(bases.len())];
    let (bytes, _) = mutate::mutate(base, &mut rng);
    let buf = AlignedBytes::new(&bytes);
    if let Ok(view) = PolicyView::from_bytes(buf.as_bytes()) {
        if let Some(rule) = mutate::broken_rule(&view, &mut rng) {
            panic!("accepted a file that breaks a value check: {rule}");
        }
    }
});

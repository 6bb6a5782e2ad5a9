//! Writes the firmware's default (untrained) test policy:
//! `cargo run -p host-tests --example make-test-policy [OUT]`, by default to
//! `firmware/qemu-cortex-m4/policies/test-7x128x128x128x1.glpf`.

use std::path::PathBuf;

fn main() {
    let out = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(host_tests::default_policy_path);
    let bytes = host_tests::test_policy_bytes();
    if let Err(e) = std::fs::write(&out, &bytes) {
        eprintln!("error: cannot write {}: {e}", out.display());
        std::process::exit(1);
    }
    println!("wrote {} ({} bytes)", out.display(), bytes.len());
}

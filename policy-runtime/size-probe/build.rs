//! Writes a 7→64→64→1 softsign policy with deterministic weights to
//! `$OUT_DIR/policy.glpf` for the probe to embed.
use policy_runtime::*;

fn main() {
    let arch = Arch::new(7, &[64, 64], Activation::Softsign, 1).unwrap();
    let mut s = 0x2545_f491_u32;
    let weights = (0..arch.weight_count())
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 8) as f32 / (1u32 << 24) as f32 * 0.5 - 0.25
        })
        .collect();
    let spec = PolicySpec {
        arch,
        mean: vec![0.0; 7],
        scale: vec![1.0; 7],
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
        name: "size probe 7-64-64-1".into(),
    };
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("policy.glpf");
    std::fs::write(out, encode(&spec).unwrap()).unwrap();
    println!("cargo:rerun-if-changed=build.rs");
}

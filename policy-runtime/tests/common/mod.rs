//! The worked example of docs/policy-format.md and small helpers.
#![allow(dead_code)]

use policy_runtime::*;

/// The network of the worked example: 2 → 2 → 2 → 1, softsign.
pub fn example_spec() -> PolicySpec {
    PolicySpec {
        arch: Arch::new(2, &[2, 2], Activation::Softsign, 1).unwrap(),
        mean: vec![1.0, -1.0],
        scale: vec![0.5, 2.0],
        weights: vec![
            // layer 1: W1 = [[1, 1], [-2, 0.5]], b1 = [0, -2]
            1.0, 1.0, -2.0, 0.5, 0.0, -2.0, //
            // layer 2: W2 = [[2, -2], [1, 1]], b2 = [0, 1]
            2.0, -2.0, 1.0, 1.0, 0.0, 1.0, //
            // output: W3 = [4, -2], b3 = 0.25
            4.0, -2.0, 0.25,
        ],
        metadata: Metadata {
            beta: 0.1,
            rho: 200.0,
            objective: Objective::Time,
            dt: 0.5,
            substeps: 100,
            seed: 7,
            training_steps: 1000,
            eval: Some(Evaluation {
                x_t: 100.0,
                theta_t_deg: 45.0,
                t: 119.0,
                e: 48.75,
            }),
        },
        name: "example".into(),
    }
}

/// The example's bytes as docs/policy-format.md lists them, field by field.
/// They were also produced by an independent encoder written from the
/// document (Python `struct` + `zlib.crc32`).
pub const EXAMPLE_BYTES: [u8; 164] = [
    0x47, 0x4c, 0x50, 0x46, // magic "GLPF"
    0x01, // version 1
    0x02, // inputs 2
    0x02, 0x02, 0x02, // hidden: 2 layers, widths 2, 2
    0x00, // activation softsign
    0x01, // outputs 1
    0x9a, 0x99, 0x99, 0x99, 0x99, 0x99, 0xb9, 0x3f, // beta 0.1 (f64)
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x69, 0x40, // rho 200 (f64)
    0x00, // objective time
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xe0, 0x3f, // dt 0.5 (f64)
    0x64, // substeps 100
    0x07, // seed 7
    0xe8, 0x07, // training_steps 1000
    0x01, // eval: Some
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x59, 0x40, // x_T 100
    0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x46, 0x40, // theta_T 45 deg
    0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, 0x5d, 0x40, // T 119
    0x00, 0x00, 0x00, 0x00, 0x00, 0x60, 0x48, 0x40, // E 48.75
    0x07, b'e', b'x', b'a', b'm', b'p', b'l', b'e', // name "example"
    0x01, 0x00, // pad: 1 zero byte
    0x4c, // params: 76 bytes (19 f32), starting at offset 84
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x80, 0xbf, // mean 1, -1
    0x00, 0x00, 0x00, 0x3f, 0x00, 0x00, 0x00, 0x40, // scale 0.5, 2
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x80, 0x3f, // W1[0] 1, 1
    0x00, 0x00, 0x00, 0xc0, 0x00, 0x00, 0x00, 0x3f, // W1[1] -2, 0.5
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xc0, // b1 0, -2
    0x00, 0x00, 0x00, 0x40, 0x00, 0x00, 0x00, 0xc0, // W2[0] 2, -2
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x80, 0x3f, // W2[1] 1, 1
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f, // b2 0, 1
    0x00, 0x00, 0x80, 0x40, 0x00, 0x00, 0x00, 0xc0, // W3 4, -2
    0x00, 0x00, 0x80, 0x3e, // b3 0.25
    0xaf, 0x74, 0xed, 0x88, // CRC-32 0x88ed74af
];

/// Encodes `spec` into a 4-aligned buffer.
pub fn aligned(spec: &PolicySpec) -> AlignedBytes {
    AlignedBytes::new(&encode(spec).unwrap())
}

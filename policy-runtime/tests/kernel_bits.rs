//! Bit-identity of the production dense kernel with the plain reference
//! double loop of the crate's frozen arithmetic (`mlp` module docs):
//! for each output `j`, `acc = bias[j]; for i in 0..n_in { acc = acc +
//! w[j*n_in + i] * x[i] }`, then the activation.
//!
//! The reference below is a verbatim copy of the straightforward kernel,
//! kept here (and only here) so that any restructuring of the production
//! kernel — several rows at a time, unrolling, unchecked indexing — is
//! checked against it, bit for bit, on many seeded random layers of awkward
//! sizes with denormals, huge and tiny magnitudes and signed zeros.

mod common;

use policy_runtime::*;

/// xorshift64* — tiny, deterministic, good enough to spread test values.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
    fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
    }
    /// A value from a deliberately nasty mix: ordinary, tiny, huge,
    /// denormal, signed zero, small integers (exact cancellations), and
    /// values of random exponent.
    fn nasty(&mut self) -> f32 {
        let sign = if self.next_u64() & 1 == 0 { 1.0 } else { -1.0 };
        match self.below(16) {
            0..=5 => self.unit(),
            6 => sign * 0.0,
            7 => {
                // Denormal (never zero).
                let m = (self.next_u64() as u32 & 0x007f_ffff).max(1);
                sign * f32::from_bits(m)
            }
            8 => self.unit() * 1e-30,
            9 => self.unit() * 1e-38,
            10 => self.unit() * 1e18,
            11 => self.unit() * 3e38,
            12 => sign * (self.below(9) as f32),
            13 => sign * f32::MIN_POSITIVE,
            _ => {
                // Any finite exponent.
                let bits = (self.next_u64() as u32) & 0x7fff_ffff;
                let exp = (bits >> 23) % 255;
                sign * f32::from_bits((exp << 23) | (bits & 0x007f_ffff))
            }
        }
    }
    /// Mostly ordinary values with the nasty ones sprinkled in, so that
    /// most outputs stay finite (and rounding, not overflow, is tested).
    fn mostly_tame(&mut self) -> f32 {
        if self.below(4) == 0 {
            self.nasty()
        } else {
            self.unit()
        }
    }
}

// ---- the reference: verbatim copy of the obvious implementation ----------

fn ref_softsign(x: f32) -> f32 {
    x / (1.0 + libm::fabsf(x))
}

fn ref_act(act: Option<Activation>, x: f32) -> f32 {
    match act {
        None => x,
        Some(Activation::Softsign) => ref_softsign(x),
        Some(Activation::Tanh) => libm::tanhf(x),
        Some(Activation::Relu) => {
            if x > 0.0 {
                x
            } else {
                0.0
            }
        }
    }
}

// Written as the contract reads, deliberately not idiomatic.
#[allow(clippy::assign_op_pattern, clippy::needless_range_loop)]
fn ref_dense(params: &[f32], input: &[f32], output: &mut [f32], act: Option<Activation>) {
    let n_in = input.len();
    let n_out = output.len();
    let w = &params[..n_out * n_in];
    let bias = &params[n_out * n_in..n_out * (n_in + 1)];
    for j in 0..n_out {
        let mut acc = bias[j];
        for i in 0..n_in {
            acc = acc + w[j * n_in + i] * input[i];
        }
        output[j] = ref_act(act, acc);
    }
}

fn ref_forward(arch: &Arch, params: &[f32], input: &[f32]) -> Vec<f32> {
    let n0 = arch.inputs();
    let (mean, rest) = params.split_at(n0);
    let (scale, mut rest) = rest.split_at(n0);
    let mut x: Vec<f32> = (0..n0).map(|i| (input[i] - mean[i]) * scale[i]).collect();
    let layers: Vec<(usize, usize)> = arch.layers().collect();
    for (k, &(n_in, n_out)) in layers.iter().enumerate() {
        let (layer, tail) = rest.split_at(n_out * (n_in + 1));
        rest = tail;
        let act = if k + 1 == layers.len() {
            None
        } else {
            Some(arch.activation())
        };
        let mut y = vec![0.0; n_out];
        ref_dense(layer, &x, &mut y, act);
        x = y;
    }
    assert!(rest.is_empty());
    x
}

// ---- the checks ------------------------------------------------------------

const ACTS: [Option<Activation>; 4] = [
    None,
    Some(Activation::Softsign),
    Some(Activation::Tanh),
    Some(Activation::Relu),
];

fn sizes() -> impl Iterator<Item = usize> {
    (1..=19).chain([31, 128])
}

fn assert_same_bits(what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len());
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(
            g.to_bits(),
            w.to_bits(),
            "{what}: output {k} differs: {g:e} ({:08x}) vs reference {w:e} ({:08x})",
            g.to_bits(),
            w.to_bits()
        );
    }
}

#[test]
fn dense_matches_reference_bit_for_bit() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut checked = 0usize;
    let mut nonfinite = 0usize;
    for n_in in sizes() {
        for n_out in sizes() {
            for round in 0..3 {
                let gen = |rng: &mut Rng| {
                    if round == 0 {
                        rng.nasty()
                    } else {
                        rng.mostly_tame()
                    }
                };
                let params: Vec<f32> = (0..n_out * (n_in + 1)).map(|_| gen(&mut rng)).collect();
                let input: Vec<f32> = (0..n_in).map(|_| gen(&mut rng)).collect();
                for act in ACTS {
                    let mut got = vec![f32::NAN; n_out];
                    let mut want = vec![0.0; n_out];
                    dense(&params, &input, &mut got, act);
                    ref_dense(&params, &input, &mut want, act);
                    assert_same_bits(
                        &format!("dense {n_in}->{n_out} round {round} act {act:?}"),
                        &got,
                        &want,
                    );
                    checked += n_out;
                    nonfinite += want.iter().filter(|v| !v.is_finite()).count();
                }
            }
        }
    }
    // The nasty mix must really reach the special cases.
    assert!(
        nonfinite > 0 && nonfinite < checked / 2,
        "{nonfinite}/{checked}"
    );
}

#[test]
fn dense_order_is_sequential_in_every_row_position() {
    // Pinned-order probe for each row position of a multi-row kernel and
    // for every remainder length: row j holds [1e8, 1, 1, 1, −1e8, 1, ...]
    // shifted so that the cancellation falls at different i; the sequential
    // sum differs from any reassociated one.
    for n_in in 1..=19 {
        for n_out in 1..=9 {
            let mut params = vec![0.0f32; n_out * (n_in + 1)];
            for j in 0..n_out {
                for i in 0..n_in {
                    let k = (i + j) % 5;
                    params[j * n_in + i] = match k {
                        0 => 1e8,
                        4 => -1e8,
                        _ => 1.0,
                    };
                }
                params[n_out * n_in + j] = j as f32 * 0.5;
            }
            let input = vec![1.0f32; n_in];
            let mut got = vec![0.0; n_out];
            let mut want = vec![0.0; n_out];
            dense(&params, &input, &mut got, None);
            ref_dense(&params, &input, &mut want, None);
            assert_same_bits(&format!("order {n_in}->{n_out}"), &got, &want);
        }
    }
}

#[test]
fn forward_dyn_matches_reference_bit_for_bit() {
    let mut rng = Rng(0x0123_4567_89ab_cdef);
    let widths: Vec<u32> = (1..=19).chain([31, 128]).collect();
    for case in 0..400 {
        let inputs = widths[rng.below(widths.len() as u64) as usize];
        let outputs = widths[rng.below(widths.len() as u64) as usize];
        let n_hidden = rng.below(4) as usize;
        let hidden: Vec<u32> = (0..n_hidden)
            .map(|_| widths[rng.below(widths.len() as u64) as usize])
            .collect();
        let act = [Activation::Softsign, Activation::Tanh, Activation::Relu][case % 3];
        let arch = Arch::new(inputs, &hidden, act, outputs).unwrap();
        let params: Vec<f32> = (0..arch.param_count())
            .map(|k| {
                if k < 2 * arch.inputs() {
                    rng.mostly_tame()
                } else if case % 4 == 0 {
                    rng.nasty()
                } else {
                    // Keep the deep activations in range most of the time.
                    rng.mostly_tame() * 0.3
                }
            })
            .collect();
        let input: Vec<f32> = (0..arch.inputs()).map(|_| rng.mostly_tame()).collect();
        let mut scratch = vec![f32::NAN; arch.scratch_len()];
        let mut got = vec![f32::NAN; arch.outputs()];
        forward_dyn(&arch, &params, &input, &mut scratch, &mut got).unwrap();
        let want = ref_forward(&arch, &params, &input);
        assert_same_bits(&format!("forward_dyn case {case} {arch:?}"), &got, &want);
    }
}

fn spec_with(arch: Arch, rng: &mut Rng) -> PolicySpec {
    let n0 = arch.inputs();
    PolicySpec {
        mean: (0..n0).map(|_| rng.unit()).collect(),
        // Positive normal scales (the value checks refuse others).
        scale: (0..n0).map(|_| 0.01 + rng.unit().abs() * 2.0).collect(),
        // Within the value checks of a policy file: subnormals flushed to
        // 0, magnitudes clamped to 1e6 (the kernel's own test above keeps
        // the full nasty range).
        weights: (0..arch.weight_count())
            .map(|_| {
                let w = rng.mostly_tame() * 0.25;
                if w.is_subnormal() {
                    0.0
                } else {
                    w.clamp(-1e6, 1e6)
                }
            })
            .collect(),
        arch,
        metadata: common::example_spec().metadata,
        name: String::new(),
    }
}

#[test]
fn const_generic_policy_matches_reference() {
    let mut rng = Rng(0xdead_beef_cafe_f00d);
    // The flight network and an awkward one.
    let arch = Arch::new(7, &[128, 128, 128], Activation::Softsign, 1).unwrap();
    let spec = spec_with(arch.clone(), &mut rng);
    let buf = common::aligned(&spec);
    let p = Policy3::<7, 128, 128, 128, 1>::from_bytes(buf.as_bytes()).unwrap();
    let params: Vec<f32> = spec
        .mean
        .iter()
        .chain(&spec.scale)
        .chain(&spec.weights)
        .copied()
        .collect();
    for _ in 0..20 {
        let x: [f32; 7] = core::array::from_fn(|_| rng.mostly_tame() * 10.0);
        assert_same_bits(
            "Policy3 7-128-128-128-1",
            &p.forward(&x),
            &ref_forward(&arch, &params, &x),
        );
    }

    let arch = Arch::new(5, &[19, 13], Activation::Tanh, 3).unwrap();
    let spec = spec_with(arch.clone(), &mut rng);
    let buf = common::aligned(&spec);
    let p = Policy2::<5, 19, 13, 3>::from_bytes(buf.as_bytes()).unwrap();
    let params: Vec<f32> = spec
        .mean
        .iter()
        .chain(&spec.scale)
        .chain(&spec.weights)
        .copied()
        .collect();
    for _ in 0..20 {
        let x: [f32; 5] = core::array::from_fn(|_| rng.nasty());
        assert_same_bits(
            "Policy2 5-19-13-3",
            &p.forward(&x),
            &ref_forward(&arch, &params, &x),
        );
    }
}

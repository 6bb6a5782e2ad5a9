//! Structure-aware mutations of policy files, shared by the stable fuzzer
//! (`policy-runtime/examples/fuzz_values.rs`, run by
//! `scripts/fuzz-policy.sh`) and the libFuzzer target
//! `fuzz_targets/values.rs`.
//!
//! A mutation edits the *fields* of a valid policy (a scale, a parameter,
//! a metadata field, the activation, the weights' magnitude) or its bytes,
//! then re-encodes the file with an encoder written from
//! `docs/policy-format.md` (not the crate's, which refuses non-finite
//! values) and recomputes the CRC, so the decoder's value checks — not the
//! checksum — are what stands between the file and a flight.
//!
//! The oracle restates the rules of "Value checks" independently and, for
//! every accepted file, runs the network on inputs within ±10⁶ (the
//! corners of the box and random points) and, for glider policies, the
//! controller on random states: any non-finite output is a wrongly
//! accepted file.
#![allow(dead_code)]

use policy_runtime::{
    crc32, Activation, AlignedBytes, Arch, DynController, Evaluation, Metadata, Objective,
    PolicySpec, PolicyView,
};

/// SplitMix64.
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    /// Uniform in [−1, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }
    /// One of `v`.
    pub fn pick<T: Copy>(&mut self, v: &[T]) -> T {
        v[self.below(v.len())]
    }
}

/// The fields of a policy file, with no invariant (what the mutations edit).
#[derive(Clone, Debug)]
pub struct RawSpec {
    pub inputs: u32,
    pub hidden: Vec<u32>,
    /// 0 softsign, 1 tanh, 2 relu (other values: an invalid tag).
    pub act: u32,
    pub outputs: u32,
    pub metadata: Metadata,
    pub name: String,
    /// mean, scale, weights.
    pub params: Vec<f32>,
}

impl RawSpec {
    pub fn from_spec(s: &PolicySpec) -> Self {
        Self {
            inputs: s.arch.inputs() as u32,
            hidden: s.arch.hidden().to_vec(),
            act: match s.arch.activation() {
                Activation::Softsign => 0,
                Activation::Tanh => 1,
                Activation::Relu => 2,
            },
            outputs: s.arch.outputs() as u32,
            metadata: s.metadata,
            name: s.name.clone(),
            params: s
                .mean
                .iter()
                .chain(&s.scale)
                .chain(&s.weights)
                .copied()
                .collect(),
        }
    }
}

fn varint(mut n: u64, out: &mut Vec<u8>) {
    while n >= 0x80 {
        out.push((n as u8) | 0x80);
        n >>= 7;
    }
    out.push(n as u8);
}

/// Encodes `r` as docs/policy-format.md lays a file out, with a correct
/// CRC, whatever the values.
pub fn encode_raw(r: &RawSpec) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(b"GLPF");
    varint(1, &mut b);
    varint(r.inputs.into(), &mut b);
    varint(r.hidden.len() as u64, &mut b);
    for &h in &r.hidden {
        varint(h.into(), &mut b);
    }
    varint(r.act.into(), &mut b);
    varint(r.outputs.into(), &mut b);
    let m = &r.metadata;
    b.extend_from_slice(&m.beta.to_le_bytes());
    b.extend_from_slice(&m.rho.to_le_bytes());
    varint(
        match m.objective {
            Objective::Time => 0,
            Objective::Energy => 1,
        },
        &mut b,
    );
    b.extend_from_slice(&m.dt.to_le_bytes());
    varint(m.substeps.into(), &mut b);
    varint(m.seed, &mut b);
    varint(m.training_steps, &mut b);
    match &m.eval {
        None => b.push(0),
        Some(e) => {
            b.push(1);
            for v in [e.x_t, e.theta_t_deg, e.t, e.e] {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    varint(r.name.len() as u64, &mut b);
    b.extend_from_slice(r.name.as_bytes());
    let params_bytes = r.params.len() * 4;
    let mut len_bytes = Vec::new();
    varint(params_bytes as u64, &mut len_bytes);
    let unpadded = b.len() + 1 + len_bytes.len();
    let pad = (4 - unpadded % 4) % 4;
    b.push(pad as u8);
    b.extend(std::iter::repeat(0u8).take(pad));
    b.extend_from_slice(&len_bytes);
    for p in &r.params {
        b.extend_from_slice(&p.to_le_bytes());
    }
    let crc = crc32(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    b
}

/// Rewrites the last four bytes with the CRC of the rest.
fn fix_crc(b: &mut [u8]) {
    if b.len() >= 4 {
        let n = b.len() - 4;
        let c = crc32(&b[..n]);
        b[n..].copy_from_slice(&c.to_le_bytes());
    }
}

/// What a mutation did, for the report.
pub const KINDS: [&str; 8] = [
    "scale",
    "param",
    "metadata",
    "relu-growth",
    "bytes",
    "length",
    "arch",
    "none",
];

const SUBNORMAL: f32 = 1.0e-40;

fn special_param(rng: &mut Rng) -> f32 {
    let sign = if rng.next() & 1 == 0 { 1.0 } else { -1.0 };
    match rng.below(12) {
        0 => sign * 1e38,
        1 => sign * f32::MAX,
        2 => sign * 10f32.powi(5 + rng.below(34) as i32),
        3 => sign * f32::from_bits(1 + (rng.next() as u32 & 0x007f_fffe)),
        4 => f32::NAN,
        5 => sign * f32::INFINITY,
        6 => sign * 1.0e6,
        7 => sign * 1.000_001e6,
        8 => 0.0,
        9 => sign * f32::MIN_POSITIVE,
        10 => sign * SUBNORMAL,
        _ => rng.unit() * 10.0,
    }
}

fn mutate_metadata(m: &mut Metadata, rng: &mut Rng) {
    match rng.below(5) {
        0 => {
            m.beta = rng.pick(&[
                0.0,
                -0.1,
                1.0,
                1.000_000_1,
                f64::NAN,
                f64::INFINITY,
                1e-300,
                5e-324,
                0.4,
            ])
        }
        1 => {
            m.rho = rng.pick(&[
                0.0,
                -1.0,
                f64::INFINITY,
                f64::NAN,
                1e-300,
                1e300,
                -0.0,
                50.0,
            ])
        }
        2 => {
            m.dt = rng.pick(&[
                0.0,
                1e-9,
                0.009_99,
                0.01,
                10.0,
                10.0001,
                1e6,
                f64::NAN,
                -0.5,
                f64::INFINITY,
            ])
        }
        3 => m.substeps = rng.pick(&[0, 1, 10, 100, 4999, 5000, 5001, 100_000, 100_001, u32::MAX]),
        _ => {
            let mut e = m.eval.unwrap_or(Evaluation {
                x_t: 100.0,
                theta_t_deg: 45.0,
                t: 120.0,
                e: 10.0,
            });
            let bad = rng.pick(&[
                f64::NAN,
                f64::INFINITY,
                -f64::INFINITY,
                -1.0,
                360.0,
                359.999,
                0.0,
                -0.0,
                1e300,
            ]);
            match rng.below(5) {
                0 => e.x_t = bad,
                1 => e.theta_t_deg = bad,
                2 => e.t = bad,
                3 => e.e = bad,
                _ => {
                    m.eval = None;
                    return;
                }
            }
            m.eval = Some(e);
        }
    }
}

/// One mutated file from `base`, and the kind of its (first) mutation.
pub fn mutate(base: &RawSpec, rng: &mut Rng) -> (Vec<u8>, usize) {
    let mut r = base.clone();
    let n_in = r.inputs as usize;
    let rounds = 1 + rng.below(3);
    let mut first = None;
    let mut byte_edits = Vec::new();
    let mut new_len = None;
    for _ in 0..rounds {
        let kind = rng.below(7);
        first.get_or_insert(kind);
        match kind {
            0 if n_in > 0 => {
                let i = n_in + rng.below(n_in);
                let (neg, pos) = (-rng.unit().abs() - 0.1, rng.unit().abs() + 0.01);
                r.params[i] = rng.pick(&[
                    0.0,
                    -0.0,
                    neg,
                    SUBNORMAL,
                    f32::from_bits(1),
                    f32::MIN_POSITIVE,
                    f32::MIN_POSITIVE / 2.0,
                    1e7,
                    pos,
                ]);
            }
            1 if !r.params.is_empty() => {
                let i = rng.below(r.params.len());
                r.params[i] = special_param(rng);
            }
            2 => mutate_metadata(&mut r.metadata, rng),
            3 => {
                // ReLU and larger weights: the overflow bound's territory.
                r.act = 2;
                let f = 10f32.powi(rng.below(7) as i32);
                let from = 2 * n_in.min(r.params.len() / 2);
                for p in &mut r.params[from..] {
                    *p = (*p * f).clamp(-1e6, 1e6);
                }
            }
            4 => byte_edits.push(()),
            5 => new_len = Some(()),
            _ => {
                // Architecture fields: an invalid activation tag, a zero or
                // changed width (the parameter count then disagrees).
                match rng.below(4) {
                    0 => r.act = 3 + rng.below(200) as u32,
                    1 if !r.hidden.is_empty() => {
                        let i = rng.below(r.hidden.len());
                        let w = r.hidden[i].saturating_add(1);
                        r.hidden[i] = rng.pick(&[0, 1, w, u32::MAX]);
                    }
                    2 => r.outputs = rng.pick(&[0, 2, u32::MAX]),
                    _ => r.hidden.push(rng.pick(&[1, 4, 9])),
                }
            }
        }
    }
    let mut b = encode_raw(&r);
    for _ in byte_edits {
        for _ in 0..1 + rng.below(4) {
            if b.len() > 4 {
                let i = rng.below(b.len() - 4);
                b[i] = if rng.next() & 1 == 0 {
                    b[i] ^ (1 << rng.below(8))
                } else {
                    rng.next() as u8
                };
            }
        }
        fix_crc(&mut b);
    }
    if new_len.is_some() {
        let len = if rng.next() & 1 == 0 {
            4 + rng.below(b.len().max(5) - 4)
        } else {
            b.len() + 1 + rng.below(16)
        };
        b.resize(len, rng.next() as u8);
        fix_crc(&mut b);
    }
    (b, first.unwrap_or(7))
}

/// Which rule an accepted file breaks, if any (the oracle).
pub fn broken_rule(view: &PolicyView<'_>, rng: &mut Rng) -> Option<&'static str> {
    let n_in = view.arch().inputs();
    for (i, &p) in view.params().iter().enumerate() {
        if i >= n_in && i < 2 * n_in && !(p > 0.0 && p.is_normal()) {
            return Some("scale zero/negative/subnormal");
        }
        if !p.is_finite() {
            return Some("non-finite parameter");
        }
        if p != 0.0 && !p.is_normal() {
            return Some("subnormal parameter");
        }
        if p.abs() > 1.0e6 {
            return Some("parameter beyond 1e6");
        }
    }
    let m = view.metadata();
    if !(m.beta > 0.0 && m.beta <= 1.0) {
        return Some("beta");
    }
    if !(m.rho > 0.0 && m.rho.is_finite()) {
        return Some("rho");
    }
    if !(0.01..=10.0).contains(&m.dt) {
        return Some("dt");
    }
    let h = m.dt / f64::from(m.substeps.max(1));
    if m.substeps == 0 || m.substeps > 100_000 || !(1e-4..=0.05).contains(&h) {
        return Some("substeps");
    }
    if let Some(e) = &m.eval {
        if !(e.x_t.is_finite()
            && (0.0..360.0).contains(&e.theta_t_deg)
            && e.t.is_finite()
            && e.t >= 0.0
            && e.e.is_finite()
            && e.e >= 0.0)
        {
            return Some("evaluation record");
        }
    }
    // Finite outputs for inputs within ±1e6: corners and random points.
    let arch = view.arch();
    let mut scratch = vec![0.0; arch.scratch_len()];
    let mut out = vec![0.0; arch.outputs()];
    let mut x = vec![0.0f32; n_in];
    for k in 0..12 {
        for (i, v) in x.iter_mut().enumerate() {
            *v = if k < 4 {
                // Corners (all +, all −, alternating).
                let s = match k {
                    0 => 1.0,
                    1 => -1.0,
                    2 => {
                        if i % 2 == 0 {
                            1.0
                        } else {
                            -1.0
                        }
                    }
                    _ => {
                        if i % 2 == 0 {
                            -1.0
                        } else {
                            1.0
                        }
                    }
                };
                s * 1.0e6
            } else {
                rng.unit() * 10f32.powi(rng.below(7) as i32)
            };
        }
        if view.forward(&x, &mut scratch, &mut out).is_err() || out.iter().any(|y| !y.is_finite()) {
            return Some("non-finite output for an input within ±1e6");
        }
    }
    if n_in == 7 {
        if let Ok(mut ctl) = DynController::new(view.clone()) {
            for _ in 0..4 {
                let mut c = || rng.unit() * 10f32.powi(rng.below(7) as i32);
                let s = glider_core::State {
                    x: c(),
                    y: c(),
                    theta: c(),
                    u: c(),
                    v: c(),
                    w: c(),
                };
                match ctl.torque(&s) {
                    Ok(t) if t.is_finite() => {}
                    _ => return Some("controller: no finite torque for an in-range state"),
                }
            }
        }
    }
    None
}

/// Base policies: small networks of each activation and the worked example.
pub fn bases() -> Vec<RawSpec> {
    let md = Metadata {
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
    };
    let mut rng = Rng(0x5eed);
    let mut out = Vec::new();
    for (inputs, hidden, act) in [
        (7u32, vec![8u32, 8], Activation::Softsign),
        (7, vec![16, 16, 16], Activation::Relu),
        (7, vec![16, 16, 16, 16, 16], Activation::Relu),
        (7, vec![12], Activation::Tanh),
        (2, vec![2, 2], Activation::Softsign),
        (7, vec![32, 32], Activation::Softsign),
    ] {
        let arch = Arch::new(inputs, &hidden, act, 1).unwrap();
        let n = arch.weight_count();
        let spec = PolicySpec {
            mean: (0..inputs).map(|_| rng.unit() * 5.0).collect(),
            scale: (0..inputs).map(|_| 0.05 + rng.unit().abs() * 2.0).collect(),
            weights: (0..n).map(|_| rng.unit() * 0.5).collect(),
            arch,
            metadata: md,
            name: "fuzz".into(),
        };
        // Each base is a valid file.
        let b = AlignedBytes::new(&encode_raw(&RawSpec::from_spec(&spec)));
        PolicyView::from_bytes(b.as_bytes()).expect("base policy decodes");
        out.push(RawSpec::from_spec(&spec));
    }
    out
}

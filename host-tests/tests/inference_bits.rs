//! The runtime's action equals the trainer's evaluation action bit for bit,
//! and the trainer's batched training forward pass stays within a rigorous
//! rounding bound of it.
//!
//! Networks: trainer `Racer`s of several shapes with seeded random weights
//! (and random biases), exported through the trainer's own export path
//! (`trainer::flight::eval::actor_spec` → `encode_spec`); tanh and ReLU networks
//! the runtime supports but the trainer cannot export (its network is
//! softsign only), encoded directly; and every committed policy file
//! (`policies/*.policy`, `firmware/qemu-cortex-m4/policies/*.glpf`).
//!
//! For each network, on the same 10⁵ states (every 2nd or 4th of them for
//! the networks beside the paper's shapes, to keep the test fast) (states along f32 flights with
//! random torques, uniformly random states, and states with extreme
//! components: ±0, denormals, ±1e30, ±f32::MAX/2, ±f32::MAX, ±∞, NaN):
//! * the const-generic `Controller::action`, `forward_dyn` on the features,
//!   and `DynController::action` — what `trainer::flight::eval::fly` calls at each
//!   control interval (eval.rs has no other per-state action function) —
//!   give identical `f32::to_bits`, finite, for every state within the
//!   controller's range (`policy_runtime::STATE_LIMIT`), and both
//!   controllers refuse exactly the states outside it (`StateError`);
//! * along flights flown by `trainer::flight::eval::fly` at f32 itself, every
//!   torque it recorded equals `Controller::torque` of the recorded state
//!   bit for bit;
//! * the trainer's batched training pass (`trainer::common::net::Mlp::forward`,
//!   matrixmultiply's sgemm, reordered sums, possibly FMA) differs from the
//!   runtime's sequential pass by at most twice a per-sample forward error
//!   bound (see [`ErrorBound`]); the largest absolute, relative and ULP
//!   differences are printed.
//!
//! Run with `--nocapture` to see the figures.

#[path = "inference_bits/bound.rs"]
mod bound;

use bound::{Diffs, ErrorBound, TrainNet};
use glider_core::{features, Episode, Objective, Params, State, TaskConfig, N_FEATURES};
use host_tests::{committed_policies, const_controller, same_f32, ulp_distance};
use policy_runtime::{
    check_state, encode, forward_dyn, Activation, AlignedBytes, Arch, DynController, Metadata,
    PolicySpec, PolicyView,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::OnceLock;
use trainer::algos::racer::{Config, Racer, OUT_M};
use trainer::common::evaluate::{actor_spec, encode_spec};
use trainer::common::net::{Mlp, Tape};
use trainer::common::standardize::Standardizer;
use trainer::common::Algorithm;
use trainer::common::Shared;
use trainer::flight::eval::{fly, Precision};

/// States per network: 10⁵ in release (CI), fewer in a debug build.
fn counts() -> (usize, usize, usize) {
    if cfg!(debug_assertions) {
        (2_000, 2_000, 1_000)
    } else {
        (40_000, 40_000, 20_000)
    }
}

/// Mean and 1/std of a plausible standardisation (features u, v, w, x, y,
/// cos θ, sin θ).
const MEAN: [f32; N_FEATURES] = host_tests::TEST_MEAN;
const SCALE: [f32; N_FEATURES] = host_tests::TEST_SCALE;

fn state(a: [f32; 6]) -> State<f32> {
    State {
        x: a[0],
        y: a[1],
        theta: a[2],
        u: a[3],
        v: a[4],
        w: a[5],
    }
}

#[test]
fn extreme_inputs_are_what_they_say() {
    assert_eq!(EXTREMES[2].to_bits(), 1);
    assert_eq!(EXTREMES[4].to_bits(), 0x0040_0000);
}

fn uniform_state(rng: &mut ChaCha8Rng) -> State<f32> {
    state([
        rng.gen_range(-50.0..200.0),
        rng.gen_range(-100.0..10.0),
        rng.gen_range(-10.0..10.0),
        rng.gen_range(-5.0..5.0),
        rng.gen_range(-5.0..5.0),
        rng.gen_range(-10.0..10.0),
    ])
}

const EXTREMES: [f32; 18] = [
    0.0,
    -0.0,
    1e-45, // the smallest denormal, f32::from_bits(1)
    -1e-45,
    5.877_472e-39, // a mid denormal, 2^-127 = f32::from_bits(0x0040_0000)
    -5.877_472e-39,
    1e-30,
    1e30,
    -1e30,
    f32::MAX / 2.0,
    -f32::MAX / 2.0,
    f32::MAX,
    -f32::MAX,
    f32::MIN_POSITIVE,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::NAN,
    1e-38,
];

/// The shared input set: (states, how many of each kind).
struct States {
    all: Vec<State<f32>>,
    traj: usize,
    uniform: usize,
    extreme: usize,
}

fn states() -> &'static States {
    static S: OnceLock<States> = OnceLock::new();
    S.get_or_init(|| {
        let (n_traj, n_uni, n_ext) = counts();
        let mut rng = ChaCha8Rng::seed_from_u64(0x1b17_5eed);
        let mut all = Vec::with_capacity(n_traj + n_uni + n_ext);
        // Along f32 flights with random torques from random starts (every
        // control interval's state, and the landing state).
        let params = Params::<f32>::new(0.1, 200.0).expect("body");
        while all.len() < n_traj {
            let objective = if rng.gen() {
                Objective::Time
            } else {
                Objective::Energy
            };
            let task = TaskConfig::<f32>::new(objective).with_substeps(20);
            let start = State {
                x: rng.gen_range(-10.0..10.0),
                theta: rng.gen_range(-3.2..3.2),
                ..State::default()
            };
            let mut ep = Episode::new(params, task, start).expect("start");
            // Piecewise-random torques: sometimes held, sometimes fresh.
            let mut tau: f32 = rng.gen_range(-1.0..1.0);
            while ep.outcome().is_none() && all.len() < n_traj {
                all.push(*ep.state());
                if rng.gen_bool(0.3) {
                    tau = rng.gen_range(-1.0..1.0);
                }
                ep.step_torque(tau).expect("episode running");
            }
            if all.len() < n_traj {
                all.push(*ep.state());
            }
        }
        for _ in 0..n_uni {
            all.push(uniform_state(&mut rng));
        }
        // Extremes: each component extreme with probability 1/2; the first
        // states put one extreme in one component of the origin state.
        let mut e = 0;
        'outer: for k in 0..6 {
            for &v in &EXTREMES {
                let mut a = [0.0f32; 6];
                a[k] = v;
                all.push(state(a));
                e += 1;
                if e == n_ext {
                    break 'outer;
                }
            }
        }
        while e < n_ext {
            let s = uniform_state(&mut rng);
            let mut a = [s.x, s.y, s.theta, s.u, s.v, s.w];
            for c in &mut a {
                if rng.gen() {
                    *c = EXTREMES[rng.gen_range(0..EXTREMES.len())];
                }
            }
            all.push(state(a));
            e += 1;
        }
        States {
            all,
            traj: n_traj,
            uniform: n_uni,
            extreme: n_ext,
        }
    })
}

/// A trainer network with seeded random weights: `Racer::new` (Glorot
/// weights, output layer ×`output_scale`), then random biases and a
/// slightly perturbed standardisation.
fn random_racer(hidden: &[usize], seed: u64, output_scale: f32) -> Racer {
    let cfg = Config {
        shared: Shared {
            hidden: hidden.to_vec(),
            seed,
            ..Shared::default()
        },
        output_init_scale: output_scale,
        ..Config::default()
    };
    let mut racer = Racer::new(cfg).expect("valid config");
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xb1a5);
    let sizes = racer.net.sizes.clone();
    for l in 0..sizes.len() - 1 {
        let (n_in, n_out) = (sizes[l], sizes[l + 1]);
        let o = racer.net.layer_offset(l) + n_in * n_out;
        for b in &mut racer.net.params[o..o + n_out] {
            *b = rng.gen_range(-0.2..0.2);
        }
    }
    let mut mean = MEAN;
    let mut scale = SCALE;
    for i in 0..N_FEATURES {
        mean[i] += rng.gen_range(-0.1..0.1);
        scale[i] *= rng.gen_range(0.9..1.1);
    }
    racer.norm = Some(Standardizer { mean, scale });
    racer
}

/// A policy of any activation the runtime supports, encoded directly (the
/// trainer only exports softsign networks).
fn random_spec(hidden: &[u32], activation: Activation, seed: u64) -> PolicySpec {
    let arch = Arch::new(7, hidden, activation, 1).expect("arch");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut weights = Vec::with_capacity(arch.weight_count());
    for (n_in, n_out) in arch.layers() {
        let limit = (6.0 / (n_in + n_out) as f32).sqrt();
        for _ in 0..n_in * n_out {
            weights.push(rng.gen_range(-limit..limit));
        }
        for _ in 0..n_out {
            weights.push(rng.gen_range(-0.2..0.2));
        }
    }
    PolicySpec {
        arch,
        mean: MEAN.to_vec(),
        scale: SCALE.to_vec(),
        weights,
        metadata: Metadata {
            beta: 0.1,
            rho: 200.0,
            objective: policy_runtime::Objective::Time,
            dt: 0.5,
            substeps: 100,
            seed,
            training_steps: 0,
            eval: None,
        },
        name: format!("random {activation:?} {hidden:?} seed {seed}"),
    }
}

/// The training pass and its bound are checked on every this-many-th state.
const BOUND_STRIDE: usize = 4;

fn training_vs_runtime(net: &TrainNet, st: &States, runtime: &[f32], stride: usize) -> Diffs {
    const BATCH: usize = 256;
    const U: f64 = 1.0 / 16_777_216.0;
    let ordinary = st.traj + st.uniform;
    let n_out = *net.mlp.sizes.last().expect("sizes");
    let mut tape = Tape::default();
    let mut bound = ErrorBound::new();
    let mut d = Diffs::default();
    let mut x = Vec::with_capacity(BATCH * N_FEATURES);
    let mut z = Vec::with_capacity(BATCH);
    for (c, (chunk, rt)) in st.all.chunks(BATCH).zip(runtime.chunks(BATCH)).enumerate() {
        x.clear();
        z.clear();
        for s in chunk {
            let zs = net.norm.apply(&features(s));
            x.extend_from_slice(&zs);
            z.push(zs);
        }
        net.mlp.forward(&x, chunk.len(), &mut tape);
        let o = tape.output();
        for (i, &a_rt) in rt.iter().enumerate() {
            let k = c * BATCH + i;
            if k % stride != 0 || k % BOUND_STRIDE != 0 {
                continue;
            }
            let a_tr = o[i * n_out + net.row];
            if !(a_rt.is_finite() && a_tr.is_finite() && z[i].iter().all(|v| v.is_finite())) {
                d.skipped += 1;
                continue;
            }
            let (_, b) = bound.eval(net, &z[i]);
            if !b.is_finite() {
                d.skipped += 1;
                continue;
            }
            let abs = f64::from((a_rt - a_tr).abs());
            let ratio = if abs == 0.0 { 0.0 } else { abs / (2.0 * b) };
            d.max_ratio_to_bound = d.max_ratio_to_bound.max(ratio);
            if k >= ordinary {
                d.extreme_checked += 1;
                continue;
            }
            d.compared += 1;
            if a_rt.to_bits() == a_tr.to_bits() {
                d.identical += 1;
            }
            let mag = f64::from(a_rt.abs().max(a_tr.abs()));
            let ulp = ulp_distance(a_rt, a_tr);
            d.max_abs = d.max_abs.max(abs);
            if mag > 0.0 {
                d.max_rel = d.max_rel.max(abs / mag);
            }
            d.max_ulp = d.max_ulp.max(ulp);
            if mag > 1e-3 {
                d.max_ulp_over_1e3 = d.max_ulp_over_1e3.max(ulp);
            }
            d.max_in_u_of_scale = d.max_in_u_of_scale.max(abs / (U * bound.scale));
            d.max_bound_in_u_of_scale = d.max_bound_in_u_of_scale.max(2.0 * b / (U * bound.scale));
        }
    }
    d
}

/// Checks one policy file; returns the number of states compared bit for
/// bit.
fn check_network(
    label: &str,
    bytes: &AlignedBytes,
    train: Option<TrainNet>,
    stride: usize,
) -> usize {
    let bytes = bytes.as_bytes();
    let view = PolicyView::from_bytes(bytes).unwrap_or_else(|e| panic!("{label}: {e}"));
    let arch = view.arch().clone();
    // As `trainer::flight::eval::fly` builds it.
    let mut dyn_ctl = DynController::new(view.clone()).expect("7 inputs");
    let ctl = const_controller(bytes)
        .unwrap_or_else(|| panic!("{label}: shape {:?} not compiled in", arch.hidden()))
        .unwrap_or_else(|e| panic!("{label}: {e}"));
    let mut scratch = vec![0.0f32; arch.scratch_len()];
    let mut out = vec![0.0f32; arch.outputs()];
    let st = states();
    let mut nan = 0usize;
    let mut mismatches = Vec::new();
    let mut actions = Vec::with_capacity(st.all.len());
    let mut checked = 0usize;
    for (k, s) in st.all.iter().enumerate() {
        if k % stride != 0 {
            // Kept in place for the training comparison, which skips it.
            actions.push(f32::NAN);
            continue;
        }
        checked += 1;
        // Both controllers refuse exactly the states outside the documented
        // range, and return a finite action and torque for all others.
        let accepted = check_state(s).is_ok();
        let dyn_a = dyn_ctl.action(s);
        let dyn_tau = dyn_ctl.torque(s);
        let fixed = ctl(s);
        assert_eq!(
            dyn_a.is_ok(),
            accepted,
            "{label}: state {k} {s:?}: {dyn_a:?}"
        );
        assert_eq!(dyn_tau.is_ok(), accepted, "{label}: state {k} {s:?}");
        assert_eq!(fixed.is_ok(), accepted, "{label}: state {k} {s:?}");
        if let (Err(a), Err(b), Err(c)) = (dyn_a, dyn_tau, fixed) {
            assert!(
                a == b && b == c,
                "{label}: state {k}: errors {a:?} {b:?} {c:?}"
            );
        }
        let (a_c, tau_c) = fixed.unwrap_or((f32::NAN, f32::NAN));
        let (a_dyn, tau_dyn) = (dyn_a.unwrap_or(f32::NAN), dyn_tau.unwrap_or(f32::NAN));
        if accepted {
            assert!(
                a_dyn.is_finite() && tau_dyn.is_finite(),
                "{label}: state {k} {s:?}"
            );
        }
        // forward_dyn is what DynController runs; check it directly on a
        // sample of the accepted states (it costs a third pass).
        let a_fd = if k % 8 == 0 && accepted {
            forward_dyn(&arch, view.params(), &features(s), &mut scratch, &mut out)
                .expect("shapes");
            out[0]
        } else {
            a_dyn
        };
        if !accepted {
            nan += 1;
        }
        if !(same_f32(a_dyn, a_c) && same_f32(a_dyn, a_fd) && same_f32(tau_dyn, tau_c))
            && mismatches.len() < 10
        {
            mismatches.push(format!(
                "state {k} {s:?}: DynController {a_dyn:e} ({:08x}), Controller {a_c:e} ({:08x}), \
                 forward_dyn {a_fd:e} ({:08x}); torques {:08x} {:08x}",
                a_dyn.to_bits(),
                a_c.to_bits(),
                a_fd.to_bits(),
                tau_dyn.to_bits(),
                tau_c.to_bits()
            ));
        }
        actions.push(a_dyn);
    }
    assert!(
        mismatches.is_empty(),
        "{label}: runtime paths differ:\n{}",
        mismatches.join("\n")
    );

    // Along flights flown by the trainer's own evaluation at f32.
    let mut flown = 0usize;
    for (x0, theta0) in [
        (0.0, 0.0),
        (-5.0, 0.3),
        (5.0, -0.5),
        (0.0, 1.5),
        (-10.0, -2.0),
    ] {
        let f = fly(bytes, x0, theta0, Precision::F32).expect("trainer eval flies");
        for (k, r) in f.rows[..f.rows.len() - 1].iter().enumerate() {
            let v: Vec<f32> = r.iter().map(|&v| v as f32).collect();
            for (a, b) in r.iter().zip(&v) {
                assert_eq!(f64::from(*b).to_bits(), a.to_bits(), "{label}: row not f32");
            }
            let s = state([v[1], v[2], v[3], v[4], v[5], v[6]]);
            let (_, tau) = ctl(&s).expect("a flown state is in range");
            assert_eq!(
                tau.to_bits(),
                v[7].to_bits(),
                "{label}: trainer eval torque {k} from ({x0}, {theta0}) differs: {} vs {tau}",
                v[7]
            );
            flown += 1;
        }
    }

    eprintln!(
        "{label}: {checked} of the {} states (stride {stride}) bit-identical across DynController (trainer eval) / Controller \
         (and forward_dyn on 1/8) ({} along flights, {} uniform, {} extreme; {nan} states refused by both \
         controllers as outside the range, e.g. ±1e30, ±inf, NaN), plus {flown} torques of trainer::flight::eval::fly f32 flights",
        st.all.len(),
        st.traj,
        st.uniform,
        st.extreme
    );

    if let Some(net) = train {
        let d = training_vs_runtime(&net, st, &actions, stride);
        eprintln!(
            "{label}: training pass (sgemm) vs runtime, {} ordinary states: {} bit-identical; \
             max |Δ| = {:.3e}, max |Δ|/|a| = {:.3e}, max ULP = {} (where |a| > 1e-3: {}); \
             max |Δ| = {:.2} u·S (S = |b| + Σ|w h| of the output neuron, u = 2^-24); \
             bound 2·E ≤ {:.1} u·S; max |Δ|/(2E) = {:.4} over these and {} finite extreme \
             states ({} non-finite skipped)",
            d.compared,
            d.identical,
            d.max_abs,
            d.max_rel,
            d.max_ulp,
            d.max_ulp_over_1e3,
            d.max_in_u_of_scale,
            d.max_bound_in_u_of_scale,
            d.max_ratio_to_bound,
            d.extreme_checked,
            d.skipped
        );
        assert_eq!(
            d.compared,
            (0..st.traj + st.uniform)
                .filter(|k| k % stride == 0 && k % BOUND_STRIDE == 0)
                .count(),
            "{label}: an ordinary state gave a non-finite result"
        );
        assert!(
            d.max_ratio_to_bound <= 1.0,
            "{label}: the training pass exceeds the rounding bound"
        );
    }
    checked + flown
}

fn racer_case(hidden: &[usize], seed: u64, output_scale: f32, stride: usize) -> usize {
    let racer = random_racer(hidden, seed, output_scale);
    let spec = actor_spec(&racer, "inference_bits", None).expect("export");
    let bytes = encode_spec(&spec).expect("encode");
    let norm = racer.norm.clone().expect("norm");
    let label = format!("trainer 7-{hidden:?}-3 (m exported), seed {seed}");
    check_network(
        &label,
        &bytes,
        Some(TrainNet {
            mlp: racer.net,
            row: OUT_M,
            norm,
        }),
        stride,
    )
}

#[test]
fn trainer_7x64x64_bits_equal() {
    assert!(racer_case(&[64, 64], 11, 1.0, 1) >= 100_000 || cfg!(debug_assertions));
}

#[test]
fn trainer_7x128x128x128_bits_equal() {
    racer_case(&[128, 128, 128], 12, 3.0, 1);
}

#[test]
fn trainer_7x32_bits_equal() {
    racer_case(&[32], 13, 1.0, 2);
}

#[test]
fn trainer_7x128x128_bits_equal() {
    racer_case(&[128, 128], 14, 0.1, 4);
}

#[test]
fn trainer_7x16x16x16_bits_equal() {
    racer_case(&[16, 16, 16], 15, 1.0, 2);
}

#[test]
fn tanh_and_relu_policies_bits_equal() {
    for (hidden, act, seed) in [
        (&[32u32][..], Activation::Tanh, 21),
        (&[64, 64][..], Activation::Relu, 22),
        (&[16, 16, 16][..], Activation::Tanh, 23),
    ] {
        let spec = random_spec(hidden, act, seed);
        let bytes = AlignedBytes::new(&encode(&spec).expect("encode"));
        check_network(&spec.name, &bytes, None, 4);
    }
}

#[test]
fn committed_policies_bits_equal() {
    let files = committed_policies();
    assert!(
        !files.is_empty(),
        "no committed policy found (the firmware's test policy should exist)"
    );
    for path in files {
        let bytes = AlignedBytes::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let view = PolicyView::from_bytes(bytes.as_bytes())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let spec = PolicySpec::from_view(&view);
        let train = (spec.arch.activation() == Activation::Softsign).then(|| {
            let mut sizes = vec![spec.arch.inputs()];
            sizes.extend(spec.arch.hidden().iter().map(|&h| h as usize));
            sizes.push(spec.arch.outputs());
            TrainNet {
                mlp: Mlp {
                    sizes,
                    params: spec.weights.clone(),
                },
                row: 0,
                norm: Standardizer {
                    mean: spec.mean.clone().try_into().expect("7 means"),
                    scale: spec.scale.clone().try_into().expect("7 scales"),
                },
            }
        });
        let label = path
            .strip_prefix(host_tests::workspace_root())
            .unwrap_or(&path)
            .display()
            .to_string();
        check_network(&label, &bytes, train, 1);
    }
}

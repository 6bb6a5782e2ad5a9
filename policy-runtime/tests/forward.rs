//! The forward pass: hand-computed outputs, the fixed summation order, and
//! bit-identity of every entry point.

mod common;

use common::{aligned, example_spec};
use glider_core::State;
use policy_runtime::*;
use proptest::prelude::*;

fn meta() -> Metadata {
    example_spec().metadata
}

fn spec(
    inputs: u32,
    hidden: &[u32],
    act: Activation,
    mean: Vec<f32>,
    scale: Vec<f32>,
    weights: Vec<f32>,
) -> PolicySpec {
    PolicySpec {
        arch: Arch::new(inputs, hidden, act, 1).unwrap(),
        mean,
        scale,
        weights,
        metadata: meta(),
        name: String::new(),
    }
}

#[test]
fn worked_example_by_hand() {
    // x = (3, 0); z = ((3 − 1)·0.5, (0 + 1)·2) = (1, 2).
    // Layer 1: 0 + 1·1 + 1·2 = 3 → softsign 3/4 = 0.75;
    //          −2 − 2·1 + 0.5·2 = −3 → −0.75.
    // Layer 2: 0 + 2·0.75 − 2·(−0.75) = 3 → 0.75;
    //          1 + 0.75 − 0.75 = 1 → 0.5.
    // Output:  0.25 + 4·0.75 − 2·0.5 = 2.25.
    // Every intermediate is exact in f32.
    let buf = aligned(&example_spec());
    let policy = Policy2::<2, 2, 2, 1>::from_bytes(buf.as_bytes()).unwrap();
    assert_eq!(policy.forward(&[3.0, 0.0]), [2.25]);
    let view = PolicyView::from_bytes(buf.as_bytes()).unwrap();
    let mut scratch = vec![f32::NAN; view.arch().scratch_len()];
    let mut out = [0.0];
    view.forward(&[3.0, 0.0], &mut scratch, &mut out).unwrap();
    assert_eq!(out, [2.25]);
    // x = (1, −1): z = 0, so each layer gives softsign(bias):
    // (0, −2) → (0, −2/3); layer 2: 0 + 0 + 4/3 → softsign(4/3) = 4/7,
    // 1 + 0 − 2/3 → softsign(1/3) = 1/4; output 0.25 + 16/7 − 1/2.
    // Not exact in f32, so check against the same operations written out.
    let ss = |x: f32| x / (1.0 + x.abs());
    let h1 = [
        ss(0.0 + 1.0 * 0.0 + 1.0 * 0.0),
        ss(-2.0 + -2.0 * 0.0 + 0.5 * 0.0),
    ];
    let h2 = [
        ss(0.0 + 2.0 * h1[0] + -2.0 * h1[1]),
        ss(1.0 + 1.0 * h1[0] + 1.0 * h1[1]),
    ];
    let y = 0.25 + 4.0 * h2[0] + -2.0 * h2[1];
    assert_eq!(policy.forward(&[1.0, -1.0]), [y]);
}

#[test]
fn summation_order_is_sequential() {
    // 6 → 1, linear. In f32, 2^19 + 2^-6 rounds back to 2^19 (the spacing
    // there is 2^-4), so the sequential order 0 + 2^19 + e + e + e − 2^19 + e
    // (e = 2^-6) gives exactly e. Pairwise, four-accumulator or reversed
    // orders give 0, 2e or 4e instead; this test pins the order of decision
    // 1 (and covers both the unrolled part and the remainder of the inner
    // loop). (Parameters stay within the value checks' |p| ≤ 1e6.)
    let big = 524_288.0f32; // 2^19
    let e = 0.015_625f32; // 2^-6
    let s = spec(
        6,
        &[],
        Activation::Tanh,
        vec![0.0; 6],
        vec![1.0; 6],
        vec![big, e, e, e, -big, e, 0.0],
    );
    let buf = aligned(&s);
    let p = Policy::<6, 0, 0, 0, 1>::from_bytes(buf.as_bytes()).unwrap();
    assert_eq!(p.forward(&[1.0; 6]), [e]);
    // The bias is the accumulator's initial value: with bias 2^19 and
    // weights (e, e, e, e, −2^19, e) the sum is again e.
    let s2 = spec(
        6,
        &[],
        Activation::Tanh,
        vec![0.0; 6],
        vec![1.0; 6],
        vec![e, e, e, e, -big, e, big],
    );
    let buf = aligned(&s2);
    let p = Policy::<6, 0, 0, 0, 1>::from_bytes(buf.as_bytes()).unwrap();
    assert_eq!(p.forward(&[1.0; 6]), [e]);
}

#[test]
fn activations_by_hand() {
    // 1 → 3 → 1 with input weights (1, −1, 0.5), biases 0, z = x = 2:
    // pre-activations (2, −2, 1); output weights 1, bias 0 → sum of the
    // hidden activations.
    let w = vec![1.0, -1.0, 0.5, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0];
    let run = |act| {
        let s = spec(1, &[3], act, vec![0.0], vec![1.0], w.clone());
        let buf = aligned(&s);
        let p = Policy::<1, 3, 0, 0, 1>::from_bytes(buf.as_bytes()).unwrap();
        p.forward(&[2.0])[0]
    };
    // ReLU: 2 + 0 + 1 = 3.
    assert_eq!(run(Activation::Relu), 3.0);
    // Softsign: 2/3 − 2/3 + 1/2: 2/3 and −2/3 cancel exactly → 0.5.
    assert_eq!(run(Activation::Softsign), 0.5);
    // tanh is odd in libm too: tanhf(2) + tanhf(−2) = 0, + tanhf(1).
    assert_eq!(run(Activation::Tanh), libm::tanhf(1.0));
    assert_eq!(Activation::Relu.apply(-0.0), 0.0);
    assert_eq!(Activation::Relu.apply(f32::NAN), 0.0);
    assert_eq!(Activation::Tanh.apply(20.0), 1.0);
}

#[test]
fn dense_kernel() {
    // 2 → 2: rows (1, 2) and (3, 4), biases (0.5, −1), input (1, 1).
    let params = [1.0, 2.0, 3.0, 4.0, 0.5, -1.0];
    let mut out = [0.0; 2];
    dense(&params, &[1.0, 1.0], &mut out, None);
    assert_eq!(out, [3.5, 6.0]);
    dense(&params, &[1.0, 1.0], &mut out, Some(Activation::Relu));
    assert_eq!(out, [3.5, 6.0]);
}

#[test]
#[should_panic(expected = "n_out * (n_in + 1)")]
fn dense_panics_on_bad_lengths() {
    dense(&[1.0; 5], &[1.0, 1.0], &mut [0.0; 2], None);
}

#[test]
fn forward_dyn_checks_shapes() {
    let s = example_spec();
    let buf = aligned(&s);
    let v = PolicyView::from_bytes(buf.as_bytes()).unwrap();
    let arch = v.arch();
    let p = v.params();
    let mut sc = vec![0.0; arch.scratch_len()];
    let mut out = [0.0];
    assert_eq!(arch.scratch_len(), 2 + 2 * 2);
    assert_eq!(
        forward_dyn(arch, &p[1..], &[0.0; 2], &mut sc, &mut out),
        Err(ShapeError::Params)
    );
    assert_eq!(
        forward_dyn(arch, p, &[0.0; 3], &mut sc, &mut out),
        Err(ShapeError::Input)
    );
    assert_eq!(
        forward_dyn(arch, p, &[0.0; 2], &mut sc[1..], &mut out),
        Err(ShapeError::Scratch)
    );
    assert_eq!(
        forward_dyn(arch, p, &[0.0; 2], &mut sc, &mut [0.0; 2]),
        Err(ShapeError::Output)
    );
}

fn random_spec(hidden: &'static [u32], outputs: u32) -> impl Strategy<Value = PolicySpec> {
    let arch = Arch::new(7, hidden, Activation::Softsign, outputs).unwrap();
    let n = arch.weight_count();
    (
        prop::collection::vec(-5.0f32..5.0, 7),
        prop::collection::vec(0.1f32..3.0, 7),
        prop::collection::vec(-1.0f32..1.0, n),
        prop::sample::select(vec![
            Activation::Softsign,
            Activation::Tanh,
            Activation::Relu,
        ]),
    )
        .prop_map(move |(mean, scale, weights, act)| PolicySpec {
            arch: Arch::new(7, hidden, act, outputs).unwrap(),
            mean,
            scale,
            weights,
            metadata: meta(),
            name: "random".into(),
        })
}

/// Const-generic and run-time forward passes give the same bits.
fn same_bits<const H1: usize, const H2: usize, const H3: usize, const OUT: usize>(
    spec: &PolicySpec,
    x: [f32; 7],
) -> Result<(), TestCaseError> {
    let buf = aligned(spec);
    let p = Policy::<7, H1, H2, H3, OUT>::from_bytes(buf.as_bytes()).unwrap();
    let v = PolicyView::from_bytes(buf.as_bytes()).unwrap();
    let mut sc = vec![0.0; v.arch().scratch_len()];
    let mut out = [0.0; OUT];
    v.forward(&x, &mut sc, &mut out).unwrap();
    let y = p.forward(&x);
    prop_assert_eq!(y.map(f32::to_bits), out.map(f32::to_bits));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn const_and_dyn_agree_2_layers(
        s in random_spec(&[9, 5], 2),
        x in prop::array::uniform7(-100.0f32..100.0),
    ) {
        same_bits::<9, 5, 0, 2>(&s, x)?;
    }

    #[test]
    fn const_and_dyn_agree_3_layers(
        s in random_spec(&[16, 3, 8], 1),
        x in prop::array::uniform7(-100.0f32..100.0),
    ) {
        same_bits::<16, 3, 8, 1>(&s, x)?;
    }

    #[test]
    fn const_and_dyn_agree_1_layer(
        s in random_spec(&[13], 1),
        x in prop::array::uniform7(-100.0f32..100.0),
    ) {
        same_bits::<13, 0, 0, 1>(&s, x)?;
    }

    #[test]
    fn controllers_fly_the_policy(
        s in random_spec(&[6, 6], 2),
        st in prop::array::uniform6(-50.0f32..50.0),
    ) {
        let state = State { x: st[0], y: st[1], theta: st[2], u: st[3], v: st[4], w: st[5] };
        let buf = aligned(&s);
        let ctl = Controller::<6, 6, 0, 2>::from_bytes(buf.as_bytes()).unwrap();
        let obs = glider_core::features(&state);
        prop_assert_eq!(Controller::<6, 6, 0, 2>::observation(&state), obs);
        let a = ctl.policy().forward(&obs)[0];
        prop_assert_eq!(ctl.action(&state).unwrap().to_bits(), a.to_bits());
        prop_assert_eq!(ctl.torque(&state).unwrap().to_bits(), libm::tanhf(a).to_bits());
        let mut dynctl = DynController::new(PolicyView::from_bytes(buf.as_bytes()).unwrap()).unwrap();
        prop_assert_eq!(dynctl.action(&state).unwrap().to_bits(), a.to_bits());
        prop_assert_eq!(dynctl.torque(&state).unwrap().to_bits(), libm::tanhf(a).to_bits());
    }
}

#[test]
fn dyn_controller_needs_seven_inputs() {
    let buf = aligned(&example_spec());
    let v = PolicyView::from_bytes(buf.as_bytes()).unwrap();
    assert_eq!(DynController::new(v).unwrap_err(), ShapeError::Input);
}

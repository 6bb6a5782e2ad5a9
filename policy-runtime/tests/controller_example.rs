//! The worked example of the controller in docs/policy-format.md ("The
//! controller"): a state, its features' bits, the standardised inputs, the
//! output and torque bits, for a small 7 → 2 → 1 policy written out in the
//! document, and for the committed time policy.

use glider_core::State;
use policy_runtime::*;

/// The document's 7 → 2 → 1 softsign policy.
fn example_controller_spec() -> PolicySpec {
    PolicySpec {
        arch: Arch::new(7, &[2], Activation::Softsign, 1).unwrap(),
        mean: vec![1.0, 0.0, 0.0, 30.0, -20.0, 0.0, 0.0],
        scale: vec![0.5, 2.0, 4.0, 0.1, 0.1, 1.0, 1.0],
        weights: vec![
            // W1 row 0, row 1, then b1
            0.5, -1.0, 0.25, 1.0, -0.5, 2.0, 1.5, //
            -0.25, 0.75, -1.0, 0.5, 1.0, -1.5, 0.5, //
            0.125, -0.375, //
            // W2, b2
            1.5, -2.0, 0.0625,
        ],
        metadata: Metadata {
            beta: 0.1,
            rho: 200.0,
            objective: Objective::Time,
            dt: 0.5,
            substeps: 100,
            seed: 1,
            training_steps: 0,
            eval: None,
        },
        name: "controller-example".into(),
    }
}

/// The document's state, in f64 (a double-precision body).
fn example_state() -> State<f64> {
    State {
        x: 31.5,
        y: -18.25,
        theta: 2.1,
        u: 1.3,
        v: -0.2,
        w: 0.15,
    }
}

fn bits<const N: usize>(v: [f32; N]) -> [u32; N] {
    v.map(f32::to_bits)
}

#[test]
fn worked_controller_example_gives_the_documented_bits() {
    let s = example_state();
    // Step 1: every component rounded to f32, θ included.
    let s32 = s.cast::<f32>();
    assert_eq!(s32.theta.to_bits(), 0x4006_6666);
    // Step 2: the features, cos/sin by libm's cosf/sinf of the f32 θ.
    let obs = observation(&s);
    assert_eq!(
        bits(obs),
        [
            0x3fa6_6666, // u = 1.3
            0xbe4c_cccd, // v = -0.2
            0x3e19_999a, // w = 0.15
            0x41fc_0000, // x = 31.5
            0xc192_0000, // y = -18.25
            0xbf01_3d97, // cosf(θ) = -0.50484604
            0x3f5c_fb4b, // sinf(θ) = 0.8632094
        ]
    );
    // Not the f64 features rounded: cos and sin differ in the last bit.
    let rounded = glider_core::features(&s).map(|v| v as f32);
    assert_eq!(rounded[5].to_bits(), 0xbf01_3d98);
    assert_eq!(rounded[6].to_bits(), 0x3f5c_fb4a);
    // Steps 3–5: standardisation, the layers, the squash.
    let spec = example_controller_spec();
    let file = AlignedBytes::new(&encode(&spec).unwrap());
    let ctl = Controller::<2, 0, 0, 1>::from_bytes(file.as_bytes()).unwrap();
    let z: Vec<f32> = (0..7)
        .map(|i| (obs[i] - spec.mean[i]) * spec.scale[i])
        .collect();
    let zb: Vec<u32> = z.iter().map(|v| v.to_bits()).collect();
    assert_eq!(
        zb,
        [
            0x3e19_9998,
            0xbecc_cccd,
            0x3f19_999a,
            0x3e19_999a,
            0x3e33_3333,
            0xbf01_3d97,
            0x3f5c_fb4b
        ]
    );
    // Hidden pre-activations 1.097622 (0x3f8c7ee1), 0.12637374
    // (0x3e01681e); softsign 0.5232697 (0x3f05f501), 0.11219521
    // (0x3de5c69a); output a = 0.6230142, torque tanhf(a) = 0.5532232.
    let a = ctl.action_from_observation(&obs).unwrap();
    assert_eq!(a.to_bits(), 0x3f1f_7ddc);
    let tau = ctl.torque(&s32).unwrap();
    assert_eq!(tau.to_bits(), 0x3f0d_a009);
    assert_eq!(tau.to_bits(), squash(a).to_bits());
    // The run-time-sized controller and the f64 state give the same bits.
    let mut dynctl = DynController::new(PolicyView::from_bytes(file.as_bytes()).unwrap()).unwrap();
    assert_eq!(dynctl.torque(&s.cast()).unwrap().to_bits(), 0x3f0d_a009);
}

#[test]
fn committed_time_policy_at_the_example_state() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../policies/time-b0.1-r200.policy"
    );
    let file = AlignedBytes::read(path).unwrap();
    let ctl = Controller::<64, 64, 64, 1>::from_bytes(file.as_bytes()).unwrap();
    let s = example_state();
    let a = ctl.action(&s.cast()).unwrap();
    assert_eq!(a.to_bits(), 0xbf6f_0be9, "a = {a}");
    let tau = ctl.torque(&s.cast()).unwrap();
    assert_eq!(tau.to_bits(), 0xbf3b_7b3e, "tau = {tau}");
    // With the f64 features rounded (the rule training used before) the
    // action differs in its last bits.
    let rounded = glider_core::features(&s).map(|v| v as f32);
    assert_eq!(
        ctl.action_from_observation(&rounded).unwrap().to_bits(),
        0xbf6f_0bfd
    );
}

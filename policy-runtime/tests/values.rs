//! Value checks (docs/policy-format.md, "Value checks"): files with a valid
//! CRC but numbers that cannot be a trained policy are refused, each with
//! its own error; and the controller refuses states outside its range
//! instead of returning a non-finite torque.
mod common;

use common::{aligned, example_spec};
use glider_core::State;
use policy_runtime::*;

/// A 7-input glider policy (7 → 8 → 8 → 1, softsign) with plausible values.
fn glider_spec(act: Activation, hidden: &[u32]) -> PolicySpec {
    let arch = Arch::new(7, hidden, act, 1).unwrap();
    let n = arch.weight_count();
    PolicySpec {
        weights: (0..n).map(|i| ((i % 7) as f32 - 3.0) * 0.05).collect(),
        arch,
        mean: vec![0.5, -0.2, 0.0, 40.0, -20.0, 0.0, 0.1],
        scale: vec![1.2, 3.0, 2.0, 0.03, 0.05, 1.4, 1.4],
        metadata: example_spec().metadata,
        name: "values".into(),
    }
}

fn decode(spec: &PolicySpec) -> Result<(), DecodeError> {
    // `encode` checks structure and finiteness only, so it can write the
    // damaged files; the CRC of each is valid.
    let buf = aligned(spec);
    PolicyView::from_bytes(buf.as_bytes()).map(|_| ())
}

#[test]
fn a_plausible_policy_passes() {
    decode(&glider_spec(Activation::Softsign, &[8, 8])).unwrap();
    decode(&glider_spec(Activation::Relu, &[8, 8, 8])).unwrap();
    decode(&example_spec()).unwrap();
}

#[test]
fn bad_scales_are_refused() {
    let base = glider_spec(Activation::Softsign, &[8, 8]);
    for (v, what) in [
        (0.0, "zero"),
        (-0.0, "negative zero"),
        (-1.5, "negative"),
        (1e-40, "subnormal"),
        (f32::from_bits(1), "smallest subnormal"),
    ] {
        let mut s = base.clone();
        s.scale[3] = v;
        assert_eq!(
            decode(&s),
            Err(DecodeError::InvalidScale { index: 3 }),
            "{what}"
        );
    }
    // A zero scale made the input ignored: the same action for every x.
    let mut s = base.clone();
    s.scale[3] = 0.0;
    let buf = aligned(&s);
    assert!(Controller::<8, 8, 0, 1>::from_bytes(buf.as_bytes()).is_err());
}

#[test]
fn subnormal_and_huge_parameters_are_refused() {
    let base = glider_spec(Activation::Softsign, &[8, 8]);
    let mut s = base.clone();
    s.weights[5] = 1e-39;
    assert_eq!(decode(&s), Err(DecodeError::SubnormalParam { index: 19 }));
    let mut s = base.clone();
    s.mean[2] = -3e-42;
    assert_eq!(decode(&s), Err(DecodeError::SubnormalParam { index: 2 }));
    // A weight of about 1e38: main flew it and returned a NaN torque at rest
    // at the origin.
    let mut s = base.clone();
    s.weights[0] = 1e38;
    assert_eq!(decode(&s), Err(DecodeError::ParamTooLarge { index: 14 }));
    let mut s = base.clone();
    s.mean[0] = 2e6;
    assert_eq!(decode(&s), Err(DecodeError::ParamTooLarge { index: 0 }));
    let mut s = base.clone();
    s.scale[6] = 1.5e6;
    assert_eq!(decode(&s), Err(DecodeError::ParamTooLarge { index: 13 }));
    // The cap itself is accepted.
    let mut s = base;
    s.weights[0] = MAX_PARAM_ABS;
    s.weights[1] = -MAX_PARAM_ABS;
    decode(&s).unwrap();
}

#[test]
fn a_relu_network_that_can_overflow_is_refused() {
    // Every parameter within the cap, but five ReLU layers of 1e6-weights
    // grow by 6.4e7 a layer: for an in-range state the output overflows.
    let mut s = glider_spec(Activation::Relu, &[64, 64, 64, 64, 64]);
    s.scale = vec![1.0; 7];
    s.mean = vec![0.0; 7];
    for w in &mut s.weights {
        *w = MAX_PARAM_ABS;
    }
    let mut scratch = vec![0.0; s.arch.scratch_len()];
    let mut out = [0.0];
    let params: Vec<f32> = s
        .mean
        .iter()
        .chain(&s.scale)
        .chain(&s.weights)
        .copied()
        .collect();
    forward_dyn(&s.arch, &params, &[1e3; 7], &mut scratch, &mut out).unwrap();
    assert!(!out[0].is_finite(), "the unchecked forward pass overflows");
    assert_eq!(decode(&s), Err(DecodeError::MayOverflow { layer: 3 }));
    // Softsign bounds every hidden value by 1: the same weights pass.
    let mut soft = s.clone();
    soft.arch = Arch::new(7, &[64, 64, 64, 64, 64], Activation::Softsign, 1).unwrap();
    decode(&soft).unwrap();
}

#[test]
fn metadata_outside_physical_bounds_is_refused() {
    let base = glider_spec(Activation::Softsign, &[8, 8]);
    type Edit = fn(&mut Metadata);
    let cases: Vec<(Edit, DecodeError)> = vec![
        (|m| m.beta = 0.0, DecodeError::InvalidBeta),
        (|m| m.beta = 1.5, DecodeError::InvalidBeta),
        (|m| m.beta = f64::NAN, DecodeError::InvalidBeta),
        (|m| m.rho = 0.0, DecodeError::InvalidRho),
        (|m| m.rho = -200.0, DecodeError::InvalidRho),
        (|m| m.rho = f64::INFINITY, DecodeError::InvalidRho),
        // Δt = 1e-9 made `glider eval` run without end.
        (|m| m.dt = 1e-9, DecodeError::InvalidDt),
        // Δt = 1e6 "landed" at x_T = 2.5e20.
        (|m| m.dt = 1e6, DecodeError::InvalidDt),
        (|m| m.dt = f64::NAN, DecodeError::InvalidDt),
        (|m| m.substeps = 0, DecodeError::InvalidSubsteps),
        (|m| m.substeps = u32::MAX, DecodeError::InvalidSubsteps),
        (|m| m.substeps = 1, DecodeError::InvalidSubsteps),
        (
            |m| {
                m.dt = 10.0;
                m.substeps = 100;
            },
            DecodeError::InvalidSubsteps,
        ),
        (
            |m| m.eval.as_mut().unwrap().x_t = f64::NAN,
            DecodeError::InvalidEvaluation,
        ),
        (
            |m| m.eval.as_mut().unwrap().theta_t_deg = 400.0,
            DecodeError::InvalidEvaluation,
        ),
        (
            |m| m.eval.as_mut().unwrap().t = -1.0,
            DecodeError::InvalidEvaluation,
        ),
        (
            |m| m.eval.as_mut().unwrap().e = f64::INFINITY,
            DecodeError::InvalidEvaluation,
        ),
    ];
    for (edit, want) in cases {
        let mut s = base.clone();
        edit(&mut s.metadata);
        assert_eq!(decode(&s), Err(want), "{:?}", s.metadata);
        assert_eq!(s.metadata.check(), Err(want));
    }
    // The edges of the documented ranges are accepted.
    for (dt, substeps) in [(MIN_DT, 1), (0.5, 10), (0.5, 5000), (MAX_DT, 200)] {
        let mut s = base.clone();
        s.metadata.dt = dt;
        s.metadata.substeps = substeps;
        s.metadata.beta = 1.0;
        decode(&s).unwrap_or_else(|e| panic!("dt {dt} substeps {substeps}: {e}"));
    }
}

#[test]
fn each_value_error_has_its_own_message() {
    let all = [
        DecodeError::InvalidScale { index: 1 },
        DecodeError::SubnormalParam { index: 1 },
        DecodeError::ParamTooLarge { index: 1 },
        DecodeError::MayOverflow { layer: 1 },
        DecodeError::InvalidBeta,
        DecodeError::InvalidRho,
        DecodeError::InvalidDt,
        DecodeError::InvalidSubsteps,
        DecodeError::InvalidEvaluation,
    ];
    let msgs: Vec<String> = all.iter().map(|e| e.to_string()).collect();
    for (i, m) in msgs.iter().enumerate() {
        assert!(!m.is_empty());
        assert!(msgs[..i].iter().all(|o| o != m), "{m} repeated");
    }
}

/// The committed time-optimal policy (7 → 64 → 64 → 64 → 1).
fn committed() -> AlignedBytes {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../policies/time-b0.1-r200.policy"
    );
    AlignedBytes::read(p).unwrap()
}

#[test]
fn the_controller_refuses_states_outside_its_range() {
    let buf = committed();
    let ctl = Controller::<64, 64, 64, 1>::from_bytes(buf.as_bytes()).unwrap();
    let mut dynctl = DynController::new(PolicyView::from_bytes(buf.as_bytes()).unwrap()).unwrap();
    let rest = State::<f32>::default();
    assert!(ctl.torque(&rest).unwrap().is_finite());
    let set = |k: usize, v: f32| {
        let mut s = rest;
        match k {
            0 => s.x = v,
            1 => s.y = v,
            2 => s.theta = v,
            3 => s.u = v,
            4 => s.v = v,
            _ => s.w = v,
        }
        s
    };
    for k in 0..6 {
        for (v, want) in [
            (f32::NAN, StateError::NonFinite),
            (f32::INFINITY, StateError::NonFinite),
            (f32::NEG_INFINITY, StateError::NonFinite),
            // main returned NaN torques for |u|, |v|, |w| ≳ 5.6e37.
            (5.6e37, StateError::OutOfRange),
            (-1.5e6, StateError::OutOfRange),
        ] {
            let s = set(k, v);
            assert_eq!(ctl.torque(&s), Err(want), "component {k} = {v}");
            assert_eq!(ctl.action(&s), Err(want));
            assert_eq!(dynctl.torque(&s), Err(want));
            assert_eq!(check_state(&s), Err(want));
        }
        // At the limit: a finite torque.
        for v in [STATE_LIMIT, -STATE_LIMIT] {
            let t = ctl.torque(&set(k, v)).unwrap();
            assert!(t.is_finite() && t.abs() <= 1.0, "component {k} = {v}: {t}");
            assert_eq!(dynctl.torque(&set(k, v)).unwrap().to_bits(), t.to_bits());
        }
    }
    // Every corner of the range: finite.
    for bits in 0..64u32 {
        let c = |i: u32| {
            if bits >> i & 1 == 1 {
                STATE_LIMIT
            } else {
                -STATE_LIMIT
            }
        };
        let s = State {
            x: c(0),
            y: c(1),
            theta: c(2),
            u: c(3),
            v: c(4),
            w: c(5),
        };
        assert!(ctl.torque(&s).unwrap().is_finite());
    }
}

//! The task: rewards, termination, observations, parameter validation.

use glider_core::{
    features, ground, training_start, wrap_angle, Closure, Episode, EpisodeError, Objective,
    Outcome, Param, ParamProblem, Params, State, TaskConfig,
};
use proptest::prelude::*;

fn params() -> Params<f64> {
    Params::new(0.1, 200.0).unwrap()
}

/// Flies a torque schedule (the k-th torque held in interval k, the last to
/// the end) and returns (Σ rewards, Σ costs, episode).
fn fly(obj: Objective, start: State<f64>, torques: &[f64]) -> (f64, f64, Episode<f64>) {
    let mut ep = Episode::new(params(), TaskConfig::new(obj), start).unwrap();
    let (mut r, mut c) = (0.0, 0.0);
    let mut k = 0;
    while ep.outcome().is_none() {
        let s = ep.step_torque(torques[k.min(torques.len() - 1)]).unwrap();
        r += s.reward;
        c += s.cost;
        k += 1;
    }
    (r, c, ep)
}

#[test]
fn ground_shape() {
    assert_eq!(ground(0.0), -50.0);
    assert_eq!(ground(50.0), -50.0);
    assert_eq!(ground(75.0), -60.0);
    assert_eq!(ground(100.0), -50.0);
    assert_eq!(ground(150.0), -50.0);
    assert!((ground(60.0f64) + 54.0).abs() < 1e-12);
}

#[test]
fn reward_identity_time_and_energy() {
    // Σ (r_t + c_t) = |x_G − x_0| − |x_G − x_T| + terminal bonus, for flights
    // landing inside and outside the perch window.
    let schedules: [&[f64]; 3] = [&[0.0], &[0.3, 0.3, -0.2, 0.5, 0.1], &[0.25]];
    for obj in [Objective::Time, Objective::Energy] {
        for (i, sch) in schedules.iter().enumerate() {
            let start = State::at_rest(0.0, 0.0, 0.1 * i as f64);
            let (r, c, ep) = fly(obj, start, sch);
            let task = *ep.task();
            let s = *ep.state();
            let bonus = if ep.outcome() == Some(Outcome::Landed) {
                task.landing_bonus(&s)
            } else {
                0.0
            };
            let want = (task.x_goal - start.x).abs() - (task.x_goal - s.x).abs() + bonus;
            assert!(
                (r + c - want).abs() < 1e-9,
                "{obj:?} {i}: {} vs {want}",
                r + c
            );
            match obj {
                Objective::Time => assert!((c - ep.time()).abs() < 1e-9),
                Objective::Energy => assert!((c - ep.energy()).abs() < 1e-9),
            }
        }
    }
}

#[test]
fn terminal_bonus_and_perch_window() {
    let task = TaskConfig::<f64>::new(Objective::Time);
    let perfect = State::at_rest(100.0, -50.0, core::f64::consts::FRAC_PI_4);
    assert!((task.landing_bonus(&perfect) - 100.0).abs() < 1e-12);
    // Many turns later the angle is the same after wrapping.
    let turned = State {
        theta: core::f64::consts::FRAC_PI_4 + 6.0 * core::f64::consts::TAU,
        ..perfect
    };
    assert!((task.landing_bonus(&turned) - 100.0).abs() < 1e-9);
    // Outside 95 < x < 105 only the position term is paid.
    let out = State::at_rest(94.0, -50.0, core::f64::consts::FRAC_PI_4);
    assert!((task.landing_bonus(&out) - 50.0 * (-36.0f64).exp()).abs() < 1e-12);
    let energy = TaskConfig::<f64>::new(Objective::Energy);
    assert!((energy.landing_bonus(&perfect) - 40.0).abs() < 1e-12);
}

#[test]
fn wrap_angle_range() {
    use core::f64::consts::TAU;
    for th in [-100.0, -TAU, -1e-300, 0.0, 1.0, TAU, 389.0851837373277, 1e6] {
        let w = wrap_angle(th);
        assert!((0.0..TAU).contains(&w), "{th} -> {w}");
        let k = ((th - w) / TAU).round();
        assert!((th - w - k * TAU).abs() < 1e-9 * th.abs().max(1.0));
    }
    let w = wrap_angle(-1e-20f32);
    assert!((0.0..core::f32::consts::TAU).contains(&w));
}

#[test]
fn broadside_fall_from_rest_stays_at_x0_and_no_nan() {
    for obj in [Objective::Time, Objective::Energy] {
        let mut ep = Episode::new(params(), TaskConfig::new(obj), State::default()).unwrap();
        while ep.outcome().is_none() {
            let s = ep.step_torque(0.0).unwrap();
            assert!(ep.state().is_finite() && s.reward.is_finite());
            assert_eq!(ep.state().x, 0.0);
            assert_eq!(ep.state().theta, 0.0);
            assert_eq!(ep.state().u, 0.0);
        }
        assert_eq!(ep.outcome(), Some(Outcome::Landed));
        assert!((ep.time() - 60.1961524786431).abs() < 1e-8);
    }
    // f32 too.
    let p = Params::<f32>::new(0.1, 200.0).unwrap();
    let mut ep = Episode::new(p, TaskConfig::new(Objective::Time), State::default()).unwrap();
    while ep.outcome().is_none() {
        ep.step_torque(0.0).unwrap();
        assert!(ep.state().is_finite());
        assert_eq!(ep.state().x, 0.0);
    }
}

#[test]
fn rhs_is_finite_and_continuous_at_rest() {
    let p = params();
    let at = |u: f64, v: f64| {
        p.rhs(
            &State {
                u,
                v,
                ..State::default()
            },
            0.3,
        )
    };
    let zero = at(0.0, 0.0);
    assert!(zero.to_array().iter().all(|v| v.is_finite()));
    for eps in [1e-3, 1e-8, 1e-150, 1e-300, 5e-324] {
        for (u, v) in [(eps, 0.0), (0.0, eps), (eps, -eps), (-eps, eps)] {
            let d = at(u, v);
            for (a, b) in d.to_array().iter().zip(zero.to_array()) {
                assert!(a.is_finite());
                assert!((a - b).abs() < 1e-2 * eps.max(1e-300).sqrt().max(1e-12) + 1e-2);
            }
        }
    }
}

#[test]
fn landing_time_is_continuous_in_the_torque() {
    // T and x_T move smoothly with a tiny change of torque: they are not
    // quantised to the substep h = 0.005.
    let t = |tau: f64| {
        let (_, _, ep) = fly(Objective::Time, State::at_rest(0.0, 0.0, 0.1), &[tau]);
        (ep.time(), ep.state().x)
    };
    let (t0, x0) = t(0.0);
    for d in [1e-7, 1e-6, 1e-5] {
        let (t1, x1) = t(d);
        assert!((t1 - t0).abs() < 1e3 * d, "dT {}", t1 - t0);
        assert!(t1 != t0, "T did not move for dτ = {d}");
        assert!((x1 - x0).abs() < 1e4 * d);
    }
    // Landing state lies on the ground to bisection precision.
    let (_, _, ep) = fly(Objective::Time, State::at_rest(0.0, 0.0, 0.1), &[0.0]);
    let s = ep.state();
    assert!(s.y - ground(s.x) <= 0.0 && s.y - ground(s.x) > -1e-12);
}

#[test]
fn out_of_bounds_and_time_limit() {
    let (_, _, ep) = fly(Objective::Time, State::default(), &[0.3]);
    assert_eq!(ep.outcome(), Some(Outcome::OutOfBounds));
    assert!(ep.state().x > 200.0);
    let mut task = TaskConfig::new(Objective::Time);
    task.t_max = 3.0;
    let mut ep = Episode::new(params(), task, State::default()).unwrap();
    let mut n = 0;
    while ep.outcome().is_none() {
        ep.step_torque(0.0).unwrap();
        n += 1;
    }
    assert_eq!(ep.outcome(), Some(Outcome::TimeLimit));
    assert_eq!(n, 7);
    assert!(matches!(
        ep.step(0.0),
        Err(EpisodeError::Finished(Outcome::TimeLimit))
    ));
}

#[test]
fn non_finite_action_ends_the_episode_distinctly() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut ep =
            Episode::new(params(), TaskConfig::new(Objective::Time), State::default()).unwrap();
        ep.step(0.2).unwrap();
        let before = *ep.state();
        let s = ep.step_torque(bad).unwrap();
        assert_eq!(s.outcome, Some(Outcome::NonFinite));
        assert_eq!(s.reward, 0.0);
        assert_eq!(*ep.state(), before);
        assert!(ep.step(0.0).is_err());
    }
    // An action of ±∞ is a finite torque ±1 through tanh.
    let mut ep =
        Episode::new(params(), TaskConfig::new(Objective::Time), State::default()).unwrap();
    assert_eq!(ep.step(f64::INFINITY).unwrap().tau, 1.0);
    // NaN action -> tanh(NaN) = NaN -> NonFinite.
    assert_eq!(ep.step(f64::NAN).unwrap().outcome, Some(Outcome::NonFinite));
}

#[test]
fn a_state_that_blows_up_ends_as_non_finite() {
    // A huge torque drives w to overflow: reported, never propagated.
    let mut ep =
        Episode::new(params(), TaskConfig::new(Objective::Time), State::default()).unwrap();
    let s = ep.step_torque(1e300).unwrap();
    assert_eq!(s.outcome, Some(Outcome::NonFinite));
    assert!(ep.state().is_finite());
}

#[test]
fn invalid_starts_rejected() {
    let mk = |s| Episode::new(params(), TaskConfig::new(Objective::Time), s);
    assert!(matches!(
        mk(State::at_rest(f64::NAN, 0.0, 0.0)),
        Err(EpisodeError::NonFiniteStart)
    ));
    assert!(matches!(
        mk(State::at_rest(0.0, -60.0, 0.0)),
        Err(EpisodeError::StartBelowGround)
    ));
    let bad = TaskConfig::<f64>::new(Objective::Time).with_substeps(0);
    assert!(matches!(
        Episode::new(params(), bad, State::default()),
        Err(EpisodeError::Param(e)) if e.param == Param::Substeps
    ));
}

#[test]
fn every_invalid_parameter_rejected() {
    let cases: [(f64, f64, Param, ParamProblem); 9] = [
        (0.0, 200.0, Param::Beta, ParamProblem::NotPositive),
        (-0.1, 200.0, Param::Beta, ParamProblem::NotPositive),
        (1.5, 200.0, Param::Beta, ParamProblem::OutOfRange),
        (f64::NAN, 200.0, Param::Beta, ParamProblem::NotFinite),
        (f64::INFINITY, 200.0, Param::Beta, ParamProblem::NotFinite),
        (0.1, 0.0, Param::Rho, ParamProblem::NotPositive),
        (0.1, -3.0, Param::Rho, ParamProblem::NotPositive),
        (0.1, f64::NAN, Param::Rho, ParamProblem::NotFinite),
        (0.1, f64::NEG_INFINITY, Param::Rho, ParamProblem::NotFinite),
    ];
    for (b, r, param, problem) in cases {
        let e = Params::new(b, r).unwrap_err();
        assert_eq!((e.param, e.problem), (param, problem), "beta {b} rho {r}");
        assert!(e.to_string().contains(param.name()));
    }
    assert!(Params::new(1.0, 1e-3).is_ok());
    let base = Closure::<f64>::paper();
    type Field = fn(&mut Closure<f64>) -> &mut f64;
    let fields: [(Field, Param); 6] = [
        (|c| &mut c.a, Param::A),
        (|c| &mut c.b, Param::B),
        (|c| &mut c.mu, Param::Mu),
        (|c| &mut c.nu, Param::Nu),
        (|c| &mut c.c_t, Param::CT),
        (|c| &mut c.c_r, Param::CR),
    ];
    for (field, param) in fields {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let mut c = base;
            *field(&mut c) = bad;
            let e = Params::with_closure(0.1, 200.0, c).unwrap_err();
            assert_eq!(e.param, param);
        }
    }
    let e = Params::new(0.0f32, 200.0).unwrap_err();
    assert_eq!(e.to_string(), "invalid beta = 0: must be positive");
}

#[test]
fn features_and_training_starts() {
    let s = State {
        x: 1.0,
        y: 2.0,
        theta: 0.5,
        u: 3.0,
        v: 4.0,
        w: 5.0,
    };
    let f = features(&s);
    assert_eq!(&f[..5], &[3.0, 4.0, 5.0, 1.0, 2.0]);
    assert_eq!(f[5], libm::cos(0.5));
    assert_eq!(f[6], libm::sin(0.5));
    let lo = training_start([0.0f64; 4]);
    assert_eq!(
        (lo.x, lo.theta, lo.u, lo.v),
        (-10.0, -core::f64::consts::PI, -0.1, -0.1)
    );
    let mid = training_start([0.5f64; 4]);
    assert_eq!(
        (mid.x, mid.y, mid.theta, mid.u, mid.v, mid.w),
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    );
}

#[test]
fn scaled_closure() {
    let c = Closure::<f64>::paper().scaled([2.0, 1.0, 1.0, 1.0, 1.0, 0.5]);
    assert_eq!(c.a, 2.8);
    assert_eq!(c.c_r, core::f64::consts::PI * 0.5);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// From any training start and any bounded torque sequence, every state
    /// stays finite and every episode ends with a non-NaN outcome.
    #[test]
    fn random_flights_stay_finite(u in prop::array::uniform4(0.0f64..1.0), taus in prop::collection::vec(-1.0f64..1.0, 1..20)) {
        let mut task = TaskConfig::new(Objective::Energy);
        task.substeps = 20;
        let mut ep = Episode::new(params(), task, training_start(u)).unwrap();
        let mut k = 0;
        while ep.outcome().is_none() && k < 400 {
            let s = ep.step_torque(taus[k % taus.len()]).unwrap();
            prop_assert!(s.reward.is_finite());
            prop_assert!(ep.state().is_finite());
            k += 1;
        }
        prop_assert_ne!(ep.outcome(), Some(Outcome::NonFinite));
    }
}

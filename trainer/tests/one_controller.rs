//! One controller definition: what the network sees and does in training
//! rollouts is, bit for bit, what the exported policy sees and does in
//! flight (`policy_runtime::observation`, the runtime's forward pass,
//! `tanhf`), for f64 and f32 body states alike.

use glider_core::{Episode, Objective, Params, State, TaskConfig};
use policy_runtime::{observation, squash, AlignedBytes, DynController, PolicyView};
use trainer::algos::racer::{Config, Racer, OUT_M};
use trainer::common::evaluate::actor_spec;
use trainer::common::Algorithm;
use trainer::common::Shared;

fn tiny() -> Config {
    Config {
        shared: Shared {
            seed: 11,
            hidden: vec![16, 16],
            warmup_steps: 512,
            substeps: 10,
            threads: 1,
            ..Shared::default()
        },
        batch_size: 32,
        memory_size: Some(1 << 14),
        ..Config::default()
    }
}

/// f64 states along a flight with a varying torque, and some far angles.
fn states() -> Vec<State<f64>> {
    let params = Params::<f64>::new(0.1, 200.0).unwrap();
    let task = TaskConfig::<f64>::new(Objective::Time).with_substeps(10);
    let mut ep = Episode::new(params, task, State::default()).unwrap();
    let mut out = Vec::new();
    let mut k = 0.0f64;
    while ep.outcome().is_none() && out.len() < 400 {
        out.push(*ep.state());
        ep.step_torque((k * 0.37).sin() * 0.8).unwrap();
        k += 1.0;
    }
    for i in 0..200 {
        let theta = -40.0 + 0.4017 * i as f64;
        out.push(State {
            theta,
            ..out[i % out.len()]
        });
    }
    out
}

#[test]
fn training_observations_are_the_controllers() {
    let mut old_rule_differs = 0;
    for s in states() {
        let train = observation(&s);
        let flight = policy_runtime::Controller::<16, 16, 0, 1>::observation(&s.cast::<f32>());
        assert_eq!(
            train.map(f32::to_bits),
            flight.map(f32::to_bits),
            "state {s:?}"
        );
        // The rule training used before (f64 features rounded to f32)
        // differs on some of these states: the test can tell them apart.
        let old = glider_core::features(&s).map(|v| v as f32);
        if old.map(f32::to_bits) != train.map(f32::to_bits) {
            old_rule_differs += 1;
        }
    }
    assert!(old_rule_differs > 0);
}

#[test]
fn rollout_actions_are_the_exported_controllers() {
    let mut r = Racer::new(tiny()).unwrap();
    while r.norm.is_none() || r.grad_steps < 200 {
        r.run_episode().unwrap();
    }
    let spec = actor_spec(&r, "one-controller", None).unwrap();
    let file = AlignedBytes::new(&policy_runtime::encode(&spec).unwrap());
    let mut ctl = DynController::new(PolicyView::from_bytes(file.as_bytes()).unwrap()).unwrap();
    for s in states() {
        let obs = observation(&s);
        let m = r.outputs(&obs).unwrap()[OUT_M];
        let a = ctl.action(&s.cast::<f32>()).unwrap();
        assert_eq!(m.to_bits(), a.to_bits(), "state {s:?}");
        assert_eq!(
            squash(m).to_bits(),
            ctl.torque(&s.cast::<f32>()).unwrap().to_bits()
        );
    }
}

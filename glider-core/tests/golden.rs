//! The model and integrator against `tests/data/golden/` (independent
//! Dormand–Prince 8(5,3) solutions at rtol 1e-11; how they were made: its
//! README).

use glider_core::{Episode, Objective, Outcome, Params, Real, State, TaskConfig};
use std::path::PathBuf;

struct Golden {
    rows: Vec<[f64; 7]>,
    landed: bool,
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden")
}

fn load(name: &str, landed: bool) -> Golden {
    let text = std::fs::read_to_string(golden_dir().join(name)).unwrap();
    let rows = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3], v[4], v[5], v[6]]
        })
        .collect();
    Golden { rows, landed }
}

/// Flies `g` with constant torque; returns the largest error of (x, y) and of
/// all six state components over its rows, and the landing-time error.
fn fly<R: Real>(
    g: &Golden,
    beta: f64,
    rho: f64,
    theta0: f64,
    tau: f64,
    substeps: u32,
) -> (f64, f64, f64) {
    let p = Params::<R>::new(R::from_f64(beta), R::from_f64(rho)).unwrap();
    let task = TaskConfig::<R>::new(Objective::Time).with_substeps(substeps);
    let start = State::at_rest(R::ZERO, R::ZERO, R::from_f64(theta0));
    let mut ep = Episode::new(p, task, start).unwrap();
    let (mut pos, mut all, mut dt) = (0.0f64, 0.0f64, 0.0f64);
    let n_interval_rows = if g.landed {
        g.rows.len() - 1
    } else {
        g.rows.len()
    };
    let mut compare = |s: &State<R>, row: &[f64; 7]| {
        let a = s.cast::<f64>().to_array();
        let want = [row[1], row[2], row[3], row[4], row[5], row[6]];
        for i in 0..6 {
            let e = (a[i] - want[i]).abs();
            all = all.max(e);
            if i < 2 {
                pos = pos.max(e);
            }
        }
    };
    for (k, row) in g.rows.iter().take(n_interval_rows).enumerate() {
        assert!(ep.outcome().is_none(), "landed early at row {k}");
        assert!((ep.time().to_f64() - row[0]).abs() < 1e-9);
        compare(ep.state(), row);
        if k + 1 < n_interval_rows || g.landed {
            ep.step_torque(R::from_f64(tau)).unwrap();
        }
    }
    if g.landed {
        assert_eq!(ep.outcome(), Some(Outcome::Landed));
        let last = g.rows.last().unwrap();
        compare(ep.state(), last);
        dt = (ep.time().to_f64() - last[0]).abs();
    }
    (pos, all, dt)
}

const PASSIVE: [(&str, f64, f64, f64); 4] = [
    ("passive_b0.1_r200.csv", 0.1, 200.0, 0.0),
    ("passive_b0.1_r200_theta0_0.1.csv", 0.1, 200.0, 0.1),
    ("passive_b0.4_r800_theta0_0.1.csv", 0.4, 800.0, 0.1),
    ("passive_b0.025_r50.csv", 0.025, 50.0, 0.0),
];

#[test]
fn passive_f64_matches_golden_to_1e6() {
    for (name, beta, rho, th) in PASSIVE {
        let g = load(name, true);
        let (pos, all, dt) = fly::<f64>(&g, beta, rho, th, 0.0, glider_core::DEFAULT_SUBSTEPS);
        println!("{name}: max|dpos| {pos:.2e}, max|dstate| {all:.2e}, |dT| {dt:.2e}");
        assert!(pos < 1e-6, "{name}: position error {pos}");
        assert!(all < 1e-6, "{name}: state error {all}");
        assert!(dt < 1e-8, "{name}: landing time error {dt}");
    }
}

#[test]
fn constant_torque_f64_matches_golden() {
    let g = load("const_p0.3_b0.1_r200_first200.csv", false);
    let (pos, all, _) = fly::<f64>(&g, 0.1, 200.0, 0.0, 0.3, glider_core::DEFAULT_SUBSTEPS);
    println!("const torque 0.3, t<=200: max|dpos| {pos:.2e}, max|dstate| {all:.2e}");
    assert!(pos < 1e-6, "position error {pos}");
    assert!(all < 1e-6, "state error {all}");
}

#[test]
fn f32_matches_golden_and_reports_drift() {
    for (name, beta, rho, th) in PASSIVE {
        let g = load(name, true);
        let (pos, all, dt) = fly::<f32>(&g, beta, rho, th, 0.0, glider_core::DEFAULT_SUBSTEPS);
        println!("f32 {name}: max|dpos| {pos:.2e}, max|dstate| {all:.2e}, |dT| {dt:.2e}");
        assert!(pos < 5e-3, "{name}: f32 position error {pos}");
        assert!(dt < 5e-3, "{name}: f32 landing time error {dt}");
    }
    let g = load("const_p0.3_b0.1_r200_first200.csv", false);
    let (pos, all, _) = fly::<f32>(&g, 0.1, 200.0, 0.0, 0.3, glider_core::DEFAULT_SUBSTEPS);
    println!("f32 const torque: max|dpos| {pos:.2e}, max|dstate| {all:.2e}");
    assert!(pos < 3e-2, "f32 const-torque position error {pos}");
}

/// Prints the step-size study quoted in `glider_core::integrator`'s docs.
#[test]
fn step_size_study() {
    let mut prev = f64::INFINITY;
    for n in [5u32, 10, 25, 50, 100] {
        let mut worst = (0.0f64, 0.0f64);
        for (name, beta, rho, th) in PASSIVE {
            let g = load(name, true);
            let (pos, _, dt) = fly::<f64>(&g, beta, rho, th, 0.0, n);
            worst = (worst.0.max(pos), worst.1.max(dt));
        }
        let g = load("const_p0.3_b0.1_r200_first200.csv", false);
        let (cpos, _, _) = fly::<f64>(&g, 0.1, 200.0, 0.0, 0.3, n);
        println!(
            "substeps {n:4} h {:.4}: passive max|dpos| {:.2e} |dT| {:.2e}; const-torque max|dpos| {:.2e}",
            0.5 / n as f64,
            worst.0,
            worst.1,
            cpos
        );
        // Convergence until the golden files' own tolerance is reached.
        assert!(worst.0 < prev.max(1e-10) * 1.5);
        prev = worst.0;
    }
}

/// The same flight in f32 and f64 from the same start: how far they drift.
#[test]
fn f32_and_f64_drift() {
    fn run<R: Real>(tau: f64) -> Vec<[f64; 6]> {
        let p = Params::<R>::new(R::from_f64(0.1), R::from_f64(200.0)).unwrap();
        let start = State::at_rest(R::ZERO, R::ZERO, R::from_f64(0.1));
        let mut ep = Episode::new(p, TaskConfig::new(Objective::Time), start).unwrap();
        let mut v = vec![ep.state().cast::<f64>().to_array()];
        while ep.outcome().is_none() && ep.time() < R::from_f64(200.0) {
            ep.step_torque(R::from_f64(tau)).unwrap();
            v.push(ep.state().cast::<f64>().to_array());
        }
        v
    }
    for (tau, bound) in [(0.0, 1e-4), (0.3, 3e-2)] {
        let (a, b) = (run::<f32>(tau), run::<f64>(tau));
        assert_eq!(a.len(), b.len());
        let drift = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x[0] - y[0]).abs().max((x[1] - y[1]).abs()))
            .fold(0.0f64, f64::max);
        println!("tau {tau}: f32 vs f64 max position drift over the flight {drift:.2e}");
        assert!(drift > 0.0 && drift < bound, "drift {drift}");
    }
}

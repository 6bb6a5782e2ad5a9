//! Issue 13, issue 42: the flight-pattern classifier of `glider sweep`
//! (bounding, tumbling, fluttering, mixed) on constructed flights, on
//! labelled passive and constant-torque flights of the model (`glider
//! simulate`; none of the thresholds was tuned on the sweep's cells) and on
//! the committed policies.

mod common;
use common::tmp;
use std::path::Path;
use std::process::Command;
use trainer::sweep::pattern::{classify, Pattern};

fn ok(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_glider"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// A constructed flight: rows t,x,y,theta,u,v,w,tau at Δt = 0.5.
struct Builder {
    rows: Vec<Vec<f64>>,
    t: f64,
    theta: f64,
}

impl Builder {
    fn new() -> Self {
        Builder {
            rows: Vec::new(),
            t: 0.0,
            theta: 0.0,
        }
    }
    fn push(&mut self, u: f64, v: f64, w: f64, tau: f64) {
        self.rows.push(vec![
            self.t,
            self.t,
            -0.3 * self.t,
            self.theta,
            u,
            v,
            w,
            tau,
        ]);
        self.t += 0.5;
        self.theta += 0.5 * w;
    }
    /// A glide at α ≈ 6° under τ = −0.5, then a 180° turn under τ = +1.
    fn bound(&mut self) {
        for k in 0..20 {
            self.push(1.0, 0.1, if k % 2 == 0 { 0.01 } else { -0.01 }, -0.5);
        }
        for _ in 0..6 {
            self.push(0.3, 0.8, std::f64::consts::PI / 3.0, 1.0);
        }
    }
    /// Steady rotation at w ≈ 0.6 under τ ≈ 0.3, velocity fixed in space.
    fn tumble(&mut self, n: usize) {
        self.tumble_with(n, |k, _| 0.3 + 0.02 * (k as f64).sin());
    }
    /// Steady rotation at w ≈ 0.6 under the torque `tau(k, θ)`.
    fn tumble_with(&mut self, n: usize, tau: impl Fn(usize, f64) -> f64) {
        for k in 0..n {
            let (vx, vy) = (1.0, -0.5);
            let (c, s) = (self.theta.cos(), self.theta.sin());
            let w = 0.6 + 0.05 * (k as f64 * 0.3).sin();
            let t = tau(k, self.theta);
            self.push(c * vx + s * vy, -s * vx + c * vy, w, t);
        }
    }
    /// θ = 0.6 sin(0.4 t): swings of ±34° with no net rotation, gliding
    /// back and forth.
    fn flutter(&mut self, n: usize) {
        for _ in 0..n {
            let t = self.t;
            self.theta = 0.6 * (0.4 * t).sin();
            let w = 0.24 * (0.4 * t).cos();
            let (c, s) = (self.theta.cos(), self.theta.sin());
            let (vx, vy) = (0.8 * (0.4 * t).cos(), -0.4);
            self.rows.push(vec![
                t,
                t,
                -0.4 * t,
                self.theta,
                c * vx - s * vy,
                s * vx + c * vy,
                w,
                0.0,
            ]);
            self.t += 0.5;
        }
    }
}

#[test]
fn classifier_on_constructed_flights() {
    let mut b = Builder::new();
    for _ in 0..10 {
        b.bound();
    }
    let v = classify(&b.rows);
    assert_eq!(v.pattern, Pattern::Bounding, "{v:?}");
    assert!(
        v.features.glide_share > 0.6 && v.features.tau_switches >= 10,
        "{v:?}"
    );

    let mut t = Builder::new();
    t.tumble(300);
    let v = classify(&t.rows);
    assert_eq!(v.pattern, Pattern::Tumbling, "{v:?}");
    assert_eq!(v.features.tau_switches, 0);
    assert_eq!(v.features.glide_share, 0.0, "{v:?}");
    assert_eq!(v.features.monotonicity, 1.0, "{v:?}");

    // A tumble whose torque is modulated at the rotation frequency (sd(τ)
    // ≈ 0.35, the old torque test's failure): still a tumble.
    let mut t = Builder::new();
    t.tumble_with(300, |_, th| 0.3 + 0.5 * th.sin());
    let v = classify(&t.rows);
    assert!(v.features.tau_sd > 0.25, "{v:?}");
    assert_eq!(v.pattern, Pattern::Tumbling, "{v:?}");

    // Swings with no net rotation.
    let mut f = Builder::new();
    f.flutter(300);
    let v = classify(&f.rows);
    assert_eq!(v.pattern, Pattern::Fluttering, "{v:?}");

    // Bounding, then tumbling: the policy alternated.
    let mut m = Builder::new();
    for _ in 0..6 {
        m.bound();
    }
    m.tumble(160);
    let v = classify(&m.rows);
    assert_eq!(
        (v.first_half, v.second_half),
        (Pattern::Bounding, Pattern::Tumbling),
        "{v:?}"
    );
    assert_eq!(v.pattern, Pattern::Mixed);

    // Too short to tell.
    let mut s = Builder::new();
    s.tumble(20);
    assert_eq!(classify(&s.rows).pattern, Pattern::Undetermined);
    assert_eq!(classify(&[]).pattern, Pattern::Undetermined);
}

/// Labelled flights of the model flown open-loop by `glider simulate`:
/// (β, ρ*, θ0, τ, expected pattern). Passive (τ = 0): Andersen et al.'s
/// fluttering for small I = β·ρ* (a light, low-inertia plate: θ swings,
/// no net rotation) and tumbling from I ≈ 1 on (θ turns one way); and
/// constant-torque tumbles. docs/sweep.md gives each one's features.
const LABELLED: [(f64, f64, f64, f64, &str); 16] = [
    (0.1, 1.0, 0.1, 0.0, "fluttering"),
    (0.1, 2.0, 0.1, 0.0, "fluttering"),
    (0.05, 2.0, 0.1, 0.0, "fluttering"),
    (0.05, 4.0, 0.1, 0.0, "fluttering"),
    (0.2, 1.0, 0.1, 0.0, "fluttering"),
    (0.2, 2.0, 0.1, 0.0, "fluttering"),
    (0.4, 1.0, 0.1, 0.0, "fluttering"),
    (0.1, 20.0, 0.1, 0.0, "tumbling"),
    (0.2, 10.0, 0.1, 0.0, "tumbling"),
    (0.4, 5.0, 0.1, 0.0, "tumbling"),
    (0.1, 40.0, 0.5, 0.0, "tumbling"),
    (0.2, 20.0, 0.5, 0.0, "tumbling"),
    (0.1, 200.0, 0.0, 0.3, "tumbling"),
    (0.1, 200.0, 0.0, -0.3, "tumbling"),
    (0.2, 400.0, 0.0, 0.5, "tumbling"),
    (0.4, 100.0, 0.0, 1.0, "tumbling"),
];

#[test]
fn classifier_on_labelled_passive_and_constant_torque_flights() {
    let d = tmp("labelled");
    let mut flights = Vec::new();
    for (i, &(beta, rho, theta0, tau, _)) in LABELLED.iter().enumerate() {
        let out = d.join(format!("{i}.csv"));
        let mut args = vec![
            "simulate".to_string(),
            "--beta".into(),
            beta.to_string(),
            "--rho".into(),
            rho.to_string(),
            "--theta0".into(),
            theta0.to_string(),
            format!("--torque={tau}"),
            "--out".into(),
            s(&out),
        ];
        // The passive flights end at the ground, whatever x.
        if tau == 0.0 {
            args.push("--unbounded".into());
        }
        ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
        flights.push(format!("--flight={}", s(&out)));
    }
    let mut args = vec!["sweep", "pattern"];
    args.extend(flights.iter().map(String::as_str));
    let out = ok(&args);
    let got: Vec<&str> = out
        .lines()
        .map(|l| l.split(": ").nth(1).unwrap().split(' ').next().unwrap())
        .collect();
    let want: Vec<&str> = LABELLED.iter().map(|l| l.4).collect();
    assert_eq!(got, want, "{out}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn classifier_on_the_committed_policies() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies");
    let out = ok(&[
        "sweep",
        "pattern",
        &s(&root.join("time-b0.1-r100.policy")),
        &s(&root.join("time-b0.1-r200.policy")),
        &s(&root.join("energy-b0.1-r200.policy")),
    ]);
    let verdicts: Vec<&str> = out
        .lines()
        .map(|l| l.split(": ").nth(1).unwrap().split(' ').next().unwrap())
        .collect();
    // The paper: (0.1, 100) bounding, (0.1, 200) tumbling. Our time-optimal
    // (0.1, 200) policy bounds (measured: glide share 0.38; docs/sweep.md);
    // the energy-optimal one tumbles, as the paper's energy-optimal flights
    // do.
    assert_eq!(verdicts, ["bounding", "bounding", "tumbling"], "{out}");
}

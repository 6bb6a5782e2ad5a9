//! Issue 13: the flight-pattern classifier of `glider sweep` (bounding,
//! tumbling, mixed) on constructed flights and on the committed policies.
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
        for k in 0..n {
            let (vx, vy) = (1.0, -0.5);
            let (c, s) = (self.theta.cos(), self.theta.sin());
            let w = 0.6 + 0.05 * (k as f64 * 0.3).sin();
            self.push(
                c * vx + s * vy,
                -s * vx + c * vy,
                w,
                0.3 + 0.02 * (k as f64).sin(),
            );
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
        v.features.glide_fraction > 0.6 && v.features.tau_switches >= 10,
        "{v:?}"
    );

    let mut t = Builder::new();
    t.tumble(300);
    let v = classify(&t.rows);
    assert_eq!(v.pattern, Pattern::Tumbling, "{v:?}");
    assert_eq!(v.features.tau_switches, 0);
    assert!(v.features.glide_fraction < 0.3, "{v:?}");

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
    // (0.1, 200) policy bounds (measured; docs/sweep.md); the
    // energy-optimal one tumbles, as the paper's energy-optimal flights do.
    assert_eq!(verdicts, ["bounding", "bounding", "tumbling"], "{out}");
}

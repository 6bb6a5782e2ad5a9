//! The closed-loop flight flown here with glider-core at f32 and
//! policy-runtime equals `glider eval --precision f32` step by step: every
//! time, state and torque bit for bit (read back from its `--out` CSV, whose
//! `{:?}` decimals of f32-valued f64 round-trip exactly), down to the
//! landing state and the JSON summary; and the f64 flight
//! (`--precision f64`, the policy still f32) lands within a stated
//! tolerance of it.
//!
//! Policies: every committed policy file and a trainer-exported network
//! with seeded random weights. Run with `--nocapture` for the figures.

use glider_core::{Episode, Objective, Params, State, TaskConfig};
use host_tests::{committed_policies, const_controller, fresh_temp_dir, glider_binary};
use policy_runtime::{AlignedBytes, DynController, PolicyView};
use std::path::Path;
use std::process::Command;
use trainer::common::evaluate::{actor_spec, encode_spec};
use trainer::flight::eval::{fly, Precision};
mod common;

/// One row: t, x, y, θ, u, v, w, τ (τ of the interval that starts here; the
/// landing row repeats the last torque, as `glider eval` writes it).
type Row = [f32; 8];

/// Flies from rest at (x0, 0) with angle θ0 at f32, τ from the
/// run-time-sized controller, asserting the compile-time-sized one (if this
/// shape is compiled in) gives the same torque at every step.
fn own_flight(bytes: &[u8], x0: f64, theta0: f64) -> (Vec<Row>, String, u32, f32) {
    let view = PolicyView::from_bytes(bytes).expect("valid policy");
    let md = *view.metadata();
    let mut ctl = DynController::new(view).expect("glider policy");
    let fixed = const_controller(bytes).map(|r| r.expect("valid policy"));
    let params = Params::<f32>::new(md.beta as f32, md.rho as f32).expect("body");
    let objective: Objective = md.objective;
    let mut task = TaskConfig::<f32>::new(objective).with_substeps(md.substeps);
    task.dt = md.dt as f32;
    let start = State {
        x: x0 as f32,
        theta: theta0 as f32,
        ..State::default()
    };
    let mut ep = Episode::new(params, task, start).expect("start");
    let mut rows = Vec::new();
    let row = |t: f32, s: &State<f32>, tau: f32| [t, s.x, s.y, s.theta, s.u, s.v, s.w, tau];
    while ep.outcome().is_none() {
        let s = *ep.state();
        let tau = ctl.torque(&s).expect("a flight's state is in range");
        if let Some(f) = &fixed {
            assert_eq!(
                f(&s).expect("in range").1.to_bits(),
                tau.to_bits(),
                "Controller vs DynController"
            );
        }
        rows.push(row(ep.time(), &s, tau));
        ep.step_torque(tau).expect("running");
    }
    let last_tau = rows.last().map_or(0.0, |r| r[7]);
    rows.push(row(ep.time(), ep.state(), last_tau));
    let outcome = ep.outcome().expect("ended").name().to_string();
    (rows, outcome, ep.steps(), ep.energy())
}

/// The f32 value of a decimal the CSV holds, asserting it is exactly an f32.
fn exact_f32(text: &str, what: &str) -> f32 {
    let v: f64 = text
        .parse()
        .unwrap_or_else(|_| panic!("{what}: `{text}` is not a number"));
    let f = v as f32;
    assert!(
        f64::from(f).to_bits() == v.to_bits() || (v.is_nan() && f.is_nan()),
        "{what}: `{text}` is not an f32 value: the CSV lost or added bits"
    );
    f
}

fn compare_rows(label: &str, ours: &[Row], theirs: &[Row]) {
    assert_eq!(ours.len(), theirs.len(), "{label}: row count");
    const NAMES: [&str; 8] = ["t", "x", "y", "theta", "u", "v", "w", "tau"];
    for (k, (a, b)) in ours.iter().zip(theirs).enumerate() {
        for i in 0..8 {
            assert!(
                a[i].to_bits() == b[i].to_bits(),
                "{label}: row {k} {}: ours {:e} ({:08x}), theirs {:e} ({:08x})",
                NAMES[i],
                a[i],
                a[i].to_bits(),
                b[i],
                b[i].to_bits()
            );
        }
    }
}

/// `glider eval --json`'s output: the parsed JSON and its text.
struct EvalJson {
    value: serde_json::Value,
    text: String,
}

impl EvalJson {
    /// The number under `key`, parsed from the text with `str::parse`
    /// (correctly rounded; serde_json's default float parser is not, and
    /// can be 1 ULP off).
    fn num(&self, key: &str) -> f64 {
        let pat = format!("\"{key}\":");
        let at = self
            .text
            .find(&pat)
            .unwrap_or_else(|| panic!("no `{key}` in {}", self.text));
        let rest = self.text[at + pat.len()..].trim_start();
        let end = rest
            .find(|c: char| c == ',' || c == '}' || c.is_whitespace())
            .unwrap_or(rest.len());
        rest[..end]
            .parse()
            .unwrap_or_else(|_| panic!("`{key}`: `{}` is not a number", &rest[..end]))
    }
}

fn run_eval(policy: &Path, x0: f64, theta0: f64, precision: &str, csv: Option<&Path>) -> EvalJson {
    let mut cmd = Command::new(glider_binary());
    cmd.arg("eval")
        .arg("--policy")
        .arg(policy)
        .args([
            "--x0",
            &format!("{x0:?}"),
            "--theta0",
            &format!("{theta0:?}"),
        ])
        .args(["--precision", precision, "--json"]);
    if let Some(c) = csv {
        // The test's own scratch file, rewritten for each policy.
        cmd.arg("--out").arg(c).arg("--force");
    }
    let out = cmd.output().expect("run glider eval");
    assert!(
        out.status.success(),
        "glider eval failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("UTF-8");
    EvalJson {
        value: serde_json::from_str(&text).expect("glider eval --json prints JSON"),
        text,
    }
}

fn read_csv(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path).expect("read the trajectory CSV");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,x,y,theta,u,v,w,tau"), "CSV header");
    lines
        .enumerate()
        .map(|(k, line)| {
            let f: Vec<&str> = line.split(',').collect();
            assert_eq!(f.len(), 8, "CSV row {k}: `{line}`");
            let mut r = [0.0f32; 8];
            for (v, s) in r.iter_mut().zip(&f) {
                *v = exact_f32(s, &format!("CSV row {k}"));
            }
            r
        })
        .collect()
}

/// The f32-vs-f64 landing differences of one flight.
struct F64Gap {
    dx: f64,
    dt: f64,
    dtheta_deg: f64,
    de: f64,
}

fn check_policy(label: &str, path: &Path, dir: &Path) -> Vec<F64Gap> {
    let bytes = AlignedBytes::read(path).expect("read policy");
    let bytes = bytes.as_bytes();
    let mut gaps = Vec::new();
    for (i, (x0, theta0)) in [(0.0, 0.0), (-5.0, 0.3), (5.0, -0.5)]
        .into_iter()
        .enumerate()
    {
        let what = format!("{label} from x0 = {x0}, θ0 = {theta0}");
        let (ours, outcome, steps, energy) = own_flight(bytes, x0, theta0);
        let land = ours.last().copied().expect("rows");

        // The trainer's library evaluation.
        let lib = fly(bytes, x0, theta0, Precision::F32).expect("trainer eval");
        let lib_rows: Vec<Row> = lib
            .rows
            .iter()
            .map(|r| {
                let mut o = [0.0f32; 8];
                for (v, &x) in o.iter_mut().zip(r) {
                    *v = x as f32;
                    assert_eq!(
                        f64::from(*v).to_bits(),
                        x.to_bits(),
                        "{what}: lib row not f32"
                    );
                }
                o
            })
            .collect();
        compare_rows(
            &format!("{what}, trainer::flight::eval::fly"),
            &ours,
            &lib_rows,
        );

        // The binary.
        let csv = dir.join(format!("traj-{i}.csv"));
        let json = run_eval(path, x0, theta0, "f32", Some(&csv));
        let bin_rows = read_csv(&csv);
        compare_rows(
            &format!("{what}, glider eval --precision f32 CSV"),
            &ours,
            &bin_rows,
        );
        assert_eq!(json.value["outcome"], outcome.as_str(), "{what}: outcome");
        assert_eq!(json.value["steps"], steps, "{what}: steps");
        assert_eq!(json.num("x_t"), f64::from(land[1]), "{what}: x_T");
        assert_eq!(json.num("t"), f64::from(land[0]), "{what}: T");
        assert_eq!(json.num("e"), f64::from(energy), "{what}: E");

        // At f64 (the policy still f32): library and binary agree exactly;
        // the landing lies near the f32 one.
        let lib64 = fly(bytes, x0, theta0, Precision::F64).expect("trainer eval f64");
        let json64 = run_eval(path, x0, theta0, "f64", None);
        for k in ["x_t", "t", "e", "theta_t_deg"] {
            let v = match k {
                "x_t" => lib64.x_t,
                "t" => lib64.t,
                "e" => lib64.e,
                _ => lib64.theta_t_deg,
            };
            assert_eq!(json64.num(k), v, "{what}: f64 {k}, binary vs library");
        }
        assert_eq!(
            lib64.outcome, outcome,
            "{what}: f64 outcome differs from f32"
        );
        let mut dth = (lib64.theta_t_deg - json.num("theta_t_deg")).abs();
        dth = dth.min(360.0 - dth);
        let gap = F64Gap {
            dx: (lib64.x_t - f64::from(land[1])).abs(),
            dt: (lib64.t - f64::from(land[0])).abs(),
            dtheta_deg: dth,
            de: (lib64.e - f64::from(energy)).abs(),
        };
        eprintln!(
            "{what}: {} rows ({steps} torques + landing) bit-identical to trainer::flight::eval::fly and \
             `glider eval --precision f32 --out` CSV; {outcome} at x_T = {}, T = {}; f64 flight: \
             |Δx_T| = {:.3e}, |ΔT| = {:.3e}, |Δθ_T| = {:.3e}°, |ΔE| = {:.3e} ({} steps)",
            ours.len(),
            land[1],
            land[0],
            gap.dx,
            gap.dt,
            gap.dtheta_deg,
            gap.de,
            lib64.steps
        );
        gaps.push(gap);
    }
    gaps
}

/// Stated tolerance of the f64 flight's landing against the f32 one (the
/// policy is f32 in both). Worst measured over the committed trained
/// policies from three starts: |Δx_T| 9.2e-3, |ΔT| 1.4e-2, |ΔE| 6.1e-2
/// (all three: policies/time-b0.1-r200.policy of issue 12 from x0 = −5,
/// θ0 = 0.3, relative 1.1e-4 of T and 1.3e-3 of E), |Δθ_T| 0.17° (the
/// energy policy from the origin); the bounds leave a factor of about 4.
/// (Before the re-training of issue 12: 1.0e-3, 2.5e-3, 0.25°, 3.7e-3.)
const TOL_X: f64 = 4e-2;
const TOL_T: f64 = 6e-2;
const TOL_THETA_DEG: f64 = 1.0;
const TOL_E: f64 = 0.25;

#[test]
fn f32_flights_equal_glider_eval_bit_for_bit_and_f64_within_tolerance() {
    let dir = fresh_temp_dir("closed_loop");
    let mut policies: Vec<(String, std::path::PathBuf)> = committed_policies()
        .into_iter()
        .map(|p| {
            let l = p
                .strip_prefix(host_tests::workspace_root())
                .unwrap_or(&p)
                .display()
                .to_string();
            (l, p)
        })
        .collect();
    assert!(!policies.is_empty(), "no committed policy");
    // A trainer-exported network with random weights.
    let racer = common::seeded_racer(&[64, 64], 7);
    let spec = actor_spec(&racer, "closed_loop 64x64 seed 7", None).expect("export");
    let exported = dir.join("exported.policy");
    std::fs::write(&exported, encode_spec(&spec).expect("encode").as_bytes()).expect("write");
    policies.push(("trainer-exported 7-64-64-1, seed 7".into(), exported));

    let mut worst = F64Gap {
        dx: 0.0,
        dt: 0.0,
        dtheta_deg: 0.0,
        de: 0.0,
    };
    for (label, path) in &policies {
        for g in check_policy(label, path, &dir) {
            worst.dx = worst.dx.max(g.dx);
            worst.dt = worst.dt.max(g.dt);
            worst.dtheta_deg = worst.dtheta_deg.max(g.dtheta_deg);
            worst.de = worst.de.max(g.de);
        }
    }
    eprintln!(
        "f32 vs f64 landing, worst over {} flights: |Δx_T| = {:.3e} (tolerance {TOL_X}), \
         |ΔT| = {:.3e} ({TOL_T}), |Δθ_T| = {:.3e}° ({TOL_THETA_DEG}°), |ΔE| = {:.3e} ({TOL_E})",
        3 * policies.len(),
        worst.dx,
        worst.dt,
        worst.dtheta_deg,
        worst.de
    );
    assert!(worst.dx <= TOL_X, "x_T: f32 and f64 differ by {}", worst.dx);
    assert!(worst.dt <= TOL_T, "T: f32 and f64 differ by {}", worst.dt);
    assert!(
        worst.dtheta_deg <= TOL_THETA_DEG,
        "θ_T: f32 and f64 differ by {}°",
        worst.dtheta_deg
    );
    assert!(worst.de <= TOL_E, "E: f32 and f64 differ by {}", worst.de);
    let _ = std::fs::remove_dir_all(&dir);
}

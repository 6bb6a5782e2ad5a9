//! `glider sweep oc` without the solver: the problem list (names, guesses,
//! the bound from an energy cell's policy), and `glider sweep collect` with
//! missing, failed and present optimal-control results (each cell's `oc`,
//! `oc_at_t`, `oc_error` and ratios; `oc-ratio.svg`). The solves themselves
//! are tested in `tests/oc.rs` (feature `oc`).

mod common;
use common::{glider, stand_in_policies, stderr};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn ok(args: &[&str]) -> String {
    let o = glider(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A fresh plan directory `name` of the bodies in `body` (`--rho … --beta …`
/// and any other `sweep plan` flags), 20,000 steps per cell.
fn plan(name: &str, body: &[&str]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("glider-sweep-oc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = s(&dir);
    let mut args = vec!["sweep", "plan", "--dir", &d, "--steps", "20000"];
    args.extend_from_slice(body);
    ok(&args);
    dir
}

/// A plan of the (0.1, 200) body for both objectives; with `finished`, the
/// committed policies stand in as the cells' exported policies.
fn two_cell_plan(name: &str, finished: bool) -> PathBuf {
    let dir = plan(name, &["--rho", "200", "--beta", "0.1"]);
    if finished {
        stand_in_policies(
            &dir,
            &[
                ("000-time-b0.1-r200-s1", "time"),
                ("001-energy-b0.1-r200-s1", "energy"),
            ],
        );
    }
    dir
}

/// Writes `json` as the `summary.json` of an optimal-control problem
/// directory `problem` (created).
fn oc_summary(problem: &Path, json: &str) {
    std::fs::create_dir_all(problem).unwrap();
    std::fs::write(problem.join("summary.json"), json).unwrap();
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn the_problem_list_follows_the_plan_and_the_finished_cells() {
    let dir = two_cell_plan("list", false);
    let out = ok(&["sweep", "oc", "--dir", &s(&dir), "--list"]);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 3, "{out}");
    assert!(
        lines[0].starts_with("0 time-b0.1-r200: from constant torque; pending"),
        "{out}"
    );
    assert!(
        lines[1].starts_with("1 energy-b0.1-r200: from constant torque; pending"),
        "{out}"
    );
    assert!(
        lines[2].starts_with("2 001-energy-b0.1-r200-s1-at-T: from policy")
            && lines[2].ends_with("waits for its cell's policy"),
        "{out}"
    );
    // With the policies there: each problem starts from its own, and the
    // energy cell's bound is its policy's T (from the policy's JSON).
    let dir = two_cell_plan("list2", true);
    let out = ok(&["sweep", "oc", "--dir", &s(&dir), "--list"]);
    let energy: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("policies/energy-b0.1-r200.json")).unwrap(),
    )
    .unwrap();
    let t = energy["eval_f64"]["t"].as_f64().unwrap();
    assert!(
        out.contains("0 time-b0.1-r200: from policy cells/000-time-b0.1-r200-s1/"),
        "{out}"
    );
    assert!(
        out.contains(&format!(
            "2 001-energy-b0.1-r200-s1-at-T, T <= {t:.4}: from policy"
        )),
        "{out}"
    );
    // A policy whose flight lands far from x = 100 is a poor guess: the
    // other objective's policy of the body is taken, and the problem's own
    // policy is still the one compared.
    let json = dir.join("cells/000-time-b0.1-r200-s1/000-time-b0.1-r200-s1.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    v["eval_f64"]["x_t"] = serde_json::json!(60.0);
    std::fs::write(&json, v.to_string()).unwrap();
    let out = ok(&["sweep", "oc", "--dir", &s(&dir), "--list"]);
    assert!(
        out.contains(
            "0 time-b0.1-r200: from other objective's policy cells/001-energy-b0.1-r200-s1/"
        ),
        "{out}"
    );
    // An index out of range is one error line.
    let o = glider(&["sweep", "oc", "--dir", &s(&dir), "--index", "3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("problem index 3 is out of range"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn collect_sets_each_cell_beside_its_optimum_or_says_why_not() {
    let dir = two_cell_plan("collect", true);
    let d = s(&dir);
    // No optimal control yet: every oc field null, nothing counted.
    ok(&["sweep", "collect", "--dir", &d, "--held-out-flights", "0"]);
    let j = summary(&dir);
    assert_eq!(j["oc_valid"], 0);
    for c in j["cells"].as_array().unwrap() {
        for k in ["oc", "oc_at_t", "oc_error", "rl_over_oc", "rl_over_oc_at_t"] {
            assert!(c[k].is_null(), "{k}: {c}");
        }
    }
    // The time problem solved (the committed optimum), the energy one
    // failed, the bounded one solved but not converged.
    let oc = dir.join("oc");
    std::fs::create_dir_all(oc.join("time-b0.1-r200")).unwrap();
    std::fs::copy(
        root().join("results/oc/time/summary.json"),
        oc.join("time-b0.1-r200/summary.json"),
    )
    .unwrap();
    std::fs::write(
        oc.join("energy-b0.1-r200.failed.json"),
        r#"{"status": "failed", "exit_code": 2, "error": "error: no N converged (Maximum_Iterations_Exceeded)"}"#,
    )
    .unwrap();
    oc_summary(
        &oc.join("001-energy-b0.1-r200-s1-at-T"),
        r#"{"T": 130.0, "E": 0.9, "turns": 11, "status": "Maximum_Iterations_Exceeded", "t_max": 134.3}"#,
    );
    ok(&[
        "sweep",
        "collect",
        "--dir",
        &d,
        "--held-out-flights",
        "0",
        "--force",
    ]);
    let j = summary(&dir);
    let cells = j["cells"].as_array().unwrap();
    assert_eq!(j["oc_valid"], 1);
    let time = &cells[0];
    let t_oc = time["oc"]["T"].as_f64().unwrap();
    assert!((114.0..116.0).contains(&t_oc), "{time}");
    assert_eq!(time["oc"]["status"], "Solve_Succeeded");
    let ratio = time["rl_over_oc"].as_f64().unwrap();
    assert_eq!(ratio, time["T"].as_f64().unwrap() / t_oc);
    assert!(
        ratio > 1.0,
        "the policy is slower than the optimum: {ratio}"
    );
    let energy = &cells[1];
    assert!(energy["oc"].is_null());
    assert!(energy["oc_error"]
        .as_str()
        .unwrap()
        .contains("Maximum_Iterations_Exceeded"));
    assert_eq!(energy["oc_at_t"]["turns"], 11);
    assert!(
        energy["rl_over_oc_at_t"].is_null(),
        "no ratio to a solve that did not converge"
    );
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(md.contains("1 of 2 cells have a valid optimum"), "{md}");
    assert!(md.contains("(Maximum_Iterations_Exceeded)"), "{md}");
    let svg = std::fs::read_to_string(dir.join("oc-ratio.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains(&format!("{ratio:.3}")),
        "ratio label"
    );
}

/// A cell whose policy misses the landing gets no ratio to its optimum (its
/// T is that of a landing short of x = 100), and the map says "missed".
#[test]
fn a_policy_that_misses_the_landing_gets_no_ratio() {
    let dir = plan(
        "missed",
        &["--rho", "25", "--beta", "0.025", "--objectives", "time"],
    );
    let d = s(&dir);
    // The committed sweep's cell 000 (this body), which lands at x_T ≈ 96.9.
    let cell = "000-time-b0.025-r25-s1";
    let src = root().join("results/sweep/cells").join(cell);
    std::fs::create_dir_all(dir.join("cells").join(cell)).unwrap();
    for ext in ["policy", "json"] {
        std::fs::copy(
            src.join(format!("{cell}.{ext}")),
            dir.join("cells").join(cell).join(format!("{cell}.{ext}")),
        )
        .unwrap();
    }
    oc_summary(
        &dir.join("oc/time-b0.025-r25"),
        r#"{"T": 78.0, "E": 14.4, "turns": 5, "status": "Solve_Succeeded", "t_max": null}"#,
    );
    ok(&["sweep", "collect", "--dir", &d, "--held-out-flights", "0"]);
    let j = summary(&dir);
    let c = &j["cells"][0];
    assert_eq!(c["within_tolerance"], false, "{c}");
    assert_eq!(c["oc"]["T"], 78.0);
    assert_eq!(j["oc_valid"], 1);
    assert!(c["rl_over_oc"].is_null(), "{c}");
    let svg = std::fs::read_to_string(dir.join("oc-ratio.svg")).unwrap();
    assert!(
        svg.contains("\nmissed\n"),
        "the map says why there is no ratio"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Without the `oc` feature, `sweep oc` says how to get it, once, and
/// solves (and records) nothing.
#[cfg(not(feature = "oc"))]
#[test]
fn without_the_solver_sweep_oc_says_how_to_build_it() {
    let dir = two_cell_plan("no-oc", true);
    let o = glider(&["sweep", "oc", "--dir", &s(&dir)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("--features oc"), "{err}");
    assert!(!dir.join("oc").exists(), "nothing written");
}

/// A results directory keeps its larger flights as `flight.csv.gz`
/// (scripts/lean-results.sh): collect then writes the compressed flight,
/// the same rows, and no plain copy beside it.
#[test]
fn collect_keeps_a_compressed_flight_compressed() {
    use std::io::Read;
    let dir = two_cell_plan("gz", true);
    let d = s(&dir);
    ok(&["sweep", "collect", "--dir", &d, "--held-out-flights", "0"]);
    let cell = dir.join("cells/000-time-b0.1-r200-s1");
    let plain = std::fs::read(cell.join("flight.csv")).unwrap();
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    std::io::Write::write_all(&mut enc, &plain).unwrap();
    std::fs::write(cell.join("flight.csv.gz"), enc.finish().unwrap()).unwrap();
    std::fs::remove_file(cell.join("flight.csv")).unwrap();
    ok(&[
        "sweep",
        "collect",
        "--dir",
        &d,
        "--held-out-flights",
        "0",
        "--force",
    ]);
    assert!(
        !cell.join("flight.csv").exists(),
        "a plain copy beside the .gz"
    );
    let mut text = Vec::new();
    flate2::read::GzDecoder::new(std::fs::File::open(cell.join("flight.csv.gz")).unwrap())
        .read_to_end(&mut text)
        .unwrap();
    assert_eq!(text, plain);
    assert!(cell.join("flight.svg").is_file());
}

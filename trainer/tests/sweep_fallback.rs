//! The built-in fallbacks of `glider sweep run` (docs/sweep.md): their
//! order, their record in `attempts.json` and what collect reports of them.

mod common;
use common::{stand_in_policies, stderr};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The tiny config of `sweep.rs` (a fallback test swaps in the committed
/// policies' 3 × 64 network, since a fallback starts from them).
const TINY: &str = "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\ncheckpoint_every = 1\n";

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn tmp(name: &str) -> PathBuf {
    common::tmp(&format!("fallback-{name}"))
}

/// Runs glider (no Slurm environment, no progress bars); its stdout.
fn ok(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_glider"))
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_CPUS_PER_TASK")
        .env("GLIDER_SWEEP_NO_PROGRESS", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The fallbacks of `glider sweep run`, in their order, on a 2 × 2 grid of
/// tiny trainings that all miss the tolerance: cells 001 (time, ρ* 200) and
/// 002 (energy, ρ* 100) stand solved (the committed policies put in their
/// place), so cell 000 (time, ρ* 100) is trained from the other objective's
/// policy (002), then by continuation from 001 in two steps of √2 in I
/// (ρ* 141.4214, then 100), then with another seed; cell 003 likewise from
/// 001, from 002, then another seed. Every training is recorded in the
/// cell's attempts.json with its wall-clock, and collect reports the
/// attempts and their total cost. A second run has nothing left to try.
#[test]
fn fallbacks_run_in_order_and_are_recorded() {
    let d = tmp("fallback");
    let dir = d.join("p");
    let cfg = d.join("tiny64.toml");
    std::fs::write(&cfg, TINY.replace("[8, 8]", "[64, 64, 64]")).unwrap();
    ok(&[
        "sweep",
        "plan",
        "--dir",
        &s(&dir),
        "--rho",
        "100,200",
        "--beta",
        "0.1",
        "--steps",
        "1200",
        "--config",
        &s(&cfg),
        "--threads",
        "1",
    ]);
    stand_in_policies(
        &dir,
        &[
            ("001-time-b0.1-r200-s1", "time"),
            ("002-energy-b0.1-r100-s1", "energy"),
        ],
    );
    let out = ok(&[
        "sweep",
        "run",
        "--dir",
        &s(&dir),
        "--jobs",
        "1",
        "--cores",
        "1",
    ]);
    assert!(out.contains("fallbacks: 8 trainings"), "{out}");
    let attempts = |cell: &str| -> serde_json::Value {
        serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("cells/{cell}/attempts.json"))).unwrap(),
        )
        .unwrap()
    };
    let order = |v: &serde_json::Value| -> Vec<(String, f64, u64, String)> {
        v["attempts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| {
                assert!(a["done"].as_bool().unwrap() && a["error"].is_null(), "{a}");
                assert!(a["wall_s"].as_f64().unwrap() > 0.0, "{a}");
                (
                    a["name"].as_str().unwrap().to_string(),
                    a["rho"].as_f64().unwrap(),
                    a["seed"].as_u64().unwrap(),
                    a["init_policy"].as_str().unwrap_or("").to_string(),
                )
            })
            .collect()
    };
    let p = |c: &str| format!("cells/{c}/{c}.policy");
    let step = |c: &str, k: &str| format!("cells/{c}/attempts/{k}/{c}.policy");
    let c0 = "000-time-b0.1-r100-s1";
    assert_eq!(
        order(&attempts(c0)),
        [
            (
                "0-other-objective".into(),
                100.0,
                1,
                p("002-energy-b0.1-r100-s1")
            ),
            (
                "1-continuation-1".into(),
                141.4214,
                1,
                p("001-time-b0.1-r200-s1")
            ),
            (
                "1-continuation-2".into(),
                100.0,
                1,
                step(c0, "1-continuation-1")
            ),
            ("3-seed".into(), 100.0, 1001, String::new()),
        ]
    );
    let c3 = "003-energy-b0.1-r200-s1";
    assert_eq!(
        order(&attempts(c3)),
        [
            (
                "0-other-objective".into(),
                200.0,
                1,
                p("001-time-b0.1-r200-s1")
            ),
            (
                "1-continuation-1".into(),
                141.4214,
                1,
                p("002-energy-b0.1-r100-s1")
            ),
            (
                "1-continuation-2".into(),
                200.0,
                1,
                step(c3, "1-continuation-1")
            ),
            ("3-seed".into(), 200.0, 1001, String::new()),
        ]
    );
    // Nothing left to try; the plan's own cells are not trained again.
    let again = ok(&[
        "sweep",
        "run",
        "--dir",
        &s(&dir),
        "--jobs",
        "1",
        "--cores",
        "1",
    ]);
    assert!(
        again.contains("(0 this run)") && again.contains("fallbacks: 0 trainings"),
        "{again}"
    );
    ok(&[
        "sweep",
        "collect",
        "--dir",
        &s(&dir),
        "--held-out-flights",
        "0",
    ]);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let cell0 = &j["cells"][0];
    assert_eq!(cell0["attempts"].as_array().unwrap().len(), 4, "{cell0}");
    assert_eq!(cell0["result"], "plan", "{cell0}");
    let total = cell0["wall_s_total"].as_f64().unwrap();
    assert!(total > cell0["wall_s"].as_f64().unwrap(), "{cell0}");
    assert_eq!(j["cells"][1]["attempts"].as_array().unwrap().len(), 0);
}

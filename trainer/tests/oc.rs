//! `glider oc` (cargo feature `oc`, needs IPOPT): the time-optimal landing
//! of (0.1, 200) replayed interval by interval by glider-core, and refusal
//! of bad input. The solver's own tests are glider-oc's (`glider-oc/tests`).
#![cfg(feature = "oc")]

mod common;
use common::{glider, stand_in_policies};
use glider_core::{advance, height_above_ground, Params, State};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-oc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn read_nodes(dir: &std::path::Path) -> (Vec<f64>, Vec<State<f64>>) {
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,x,y,theta,u,v,w,tau,node"));
    let (mut t, mut s) = (Vec::new(), Vec::new());
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
        if v[8] == 1.0 {
            t.push(v[0]);
            s.push(State {
                x: v[1],
                y: v[2],
                theta: v[3],
                u: v[4],
                v: v[5],
                w: v[6],
            });
        }
    }
    (t, s)
}

/// The time-optimal landing of (β, ρ*) = (0.1, 200) at 9 turns from the
/// committed time policy's flight (full problem: 100 substeps, Δt = 0.5),
/// then every interval replayed from its shooting node by glider-core's
/// `advance` (with ground detection, as an episode flies it).
#[test]
fn time_optimal_solution_replays_interval_by_interval() {
    let out = tmp("time");
    let policy = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../policies/time-b0.1-r200.policy"
    );
    let o = glider(&[
        "oc",
        "--objective",
        "time",
        "--turns",
        "9",
        "--guess",
        policy,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for f in [
        "T",
        "E",
        "turns",
        "status",
        "iterations",
        "max_defect",
        "min_ground_clearance",
        "wall_s",
    ] {
        assert!(summary.get(f).is_some(), "summary.json lacks {f}");
    }
    let t_opt = summary["T"].as_f64().unwrap();
    assert!(t_opt <= 115.5, "T = {t_opt}");
    assert!(summary["max_defect"].as_f64().unwrap() < 1e-8);
    assert!(summary["min_ground_clearance"].as_f64().unwrap() >= 0.0);
    let torques: Vec<f64> = std::fs::read_to_string(out.join("torques.txt"))
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    assert!(torques.iter().all(|t| t.abs() <= 1.0));
    let (t, nodes) = read_nodes(&out);
    assert_eq!(nodes.len(), torques.len() + 1);
    assert!((t[t.len() - 1] - t_opt).abs() < 1e-9);
    let params = Params::new(0.1, 200.0).unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..torques.len() {
        let len = t[k + 1] - t[k];
        if k + 1 < torques.len() {
            assert_eq!(len, 0.5, "interval {k} is on the 0.5 grid");
        }
        let iv = advance(
            &params,
            &nodes[k],
            torques[k],
            len,
            100,
            height_above_ground,
        );
        for (a, b) in iv.state.to_array().iter().zip(nodes[k + 1].to_array()) {
            worst = worst.max((a - b).abs());
        }
    }
    assert!(worst < 1e-8, "replay defect {worst:e}");
    let last = nodes[nodes.len() - 1];
    assert!((last.x - 100.0).abs() < 1e-8 && (last.y + 50.0).abs() < 1e-8);
    let _ = std::fs::remove_dir_all(&out);
}

fn refused(args: &[&str], needle: &str) {
    let out = tmp("refused");
    let mut all: Vec<&str> = vec!["oc"];
    all.extend_from_slice(args);
    let o_s = out.to_str().unwrap().to_string();
    all.extend_from_slice(&["--out", &o_s]);
    let o = glider(&all);
    let err = String::from_utf8_lossy(&o.stderr);
    let error_lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(error_lines.len(), 1, "{args:?}: {err}");
    assert!(
        error_lines[0].contains(needle),
        "{args:?}: expected {needle:?} in {err}"
    );
    assert!(!out.exists(), "{args:?} left {} behind", out.display());
}

#[test]
fn bad_input_gives_one_error_line_and_exit_2() {
    refused(&["--beta", "0"], "beta");
    refused(&["--beta", "-0.1"], "beta");
    refused(&["--turns", "many"], "--turns");
    refused(
        &["--t-max", "0.4", "--guess", "constant"],
        "no feasible number of intervals",
    );
    // No guess: refused at once, naming the flags to pass.
    refused(&[], "--compare POLICY");
    refused(&["--starts", "0", "--guess", "constant"], "--starts");
    refused(&["--x0", "NaN", "--guess", "constant"], "--x0");
    refused(&["--theta0", "40", "--guess", "constant"], "--theta0");
    refused(
        &["--x0", "3", "--guess", "constant"],
        "--guess constant flies from the origin",
    );
    refused(
        &["--x0", "10", "--y0", "-3", "--guess", "constant"],
        "--guess constant flies from the origin",
    );
    refused(&["--x0", "100", "--guess", "constant"], "--x0");
    refused(&["--w0", "20", "--guess", "constant"], "--u0, --v0, --w0");
    refused(&["--y0", "-120", "--guess", "constant"], "--y0");
    refused(
        &["--x0", "10", "--y0", "-50", "--guess", "constant"],
        "not above the ground",
    );
    // The target is out of reach in 30 time units: IPOPT proves the
    // scaled-grid problem infeasible (about 250 iterations, seconds).
    let policy = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../policies/energy-b0.1-r200.policy"
    );
    refused(
        &[
            "--objective",
            "energy",
            "--t-max",
            "30",
            "--turns",
            "3",
            "--guess",
            policy,
        ],
        "no feasible landing found",
    );
}

/// `glider sweep oc` on a 2-cell grid (the (0.1, 200) body, both
/// objectives, the committed policies standing in as the cells' exports),
/// on a coarse grid (10 substeps, Δt = 2) so that each solve takes seconds:
/// the time problem and the energy problem bounded by the energy policy's T
/// are solved from the policies' flights, a second call is a no-op, and
/// collect sets each cell beside its optimum (the free energy problem, not
/// solved, is null).
#[test]
fn sweep_oc_solves_a_small_grid_and_collect_reads_it() {
    let dir = tmp("sweep-oc");
    let d = dir.display().to_string();
    let ok = |args: &[&str]| {
        let o = glider(args);
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    ok(&[
        "sweep", "plan", "--dir", &d, "--rho", "200", "--beta", "0.1", "--steps", "20000",
    ]);
    stand_in_policies(
        &dir,
        &[
            ("000-time-b0.1-r200-s1", "time"),
            ("001-energy-b0.1-r200-s1", "energy"),
        ],
    );
    let small = ["--substeps", "10", "--interval", "2", "--max-iter", "300"];
    for k in ["0", "2"] {
        let mut a = vec!["sweep", "oc", "--dir", &d, "--index", k];
        a.extend(small);
        let out = ok(&a);
        assert!(out.contains("1 of 1 problems solved (1 this run)"), "{out}");
    }
    let mut again = vec!["sweep", "oc", "--dir", &d, "--index", "0"];
    again.extend(small);
    assert!(ok(&again).contains("1 of 1 problems solved (0 this run)"));
    ok(&["sweep", "collect", "--dir", &d, "--held-out-flights", "0"]);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let cells = j["cells"].as_array().unwrap();
    let time = &cells[0];
    assert_eq!(time["oc"]["status"], "Solve_Succeeded", "{time}");
    let t_oc = time["oc"]["T"].as_f64().unwrap();
    // The coarse grid's optimum is near the fine one's (114.85).
    assert!((113.0..117.0).contains(&t_oc), "{time}");
    assert!(time["rl_over_oc"].as_f64().unwrap() > 0.98, "{time}");
    let energy = &cells[1];
    assert!(
        energy["oc"].is_null() && energy["oc_error"].is_null(),
        "{energy}"
    );
    let at_t = &energy["oc_at_t"];
    assert_eq!(at_t["status"], "Solve_Succeeded", "{energy}");
    let t_max = at_t["t_max"].as_f64().unwrap();
    assert!(at_t["T"].as_f64().unwrap() <= t_max + 1e-9, "{energy}");
    assert_eq!(
        t_max,
        energy["T"].as_f64().unwrap(),
        "bounded by the policy's own T"
    );
    // The committed energy policy spends more than the optimum at its T.
    assert!(
        energy["rl_over_oc_at_t"].as_f64().unwrap() > 1.0,
        "{energy}"
    );
    assert_eq!(j["oc_valid"], 1);
}

/// Bellman's principle on the energy optimum from the origin (committed in
/// results/oc/energy): from the state of its flight at t = 130 (a start in
/// flight, `--x0 --y0 --theta0 --u0 --v0 --w0`), warm-started from the rest
/// of that flight, `glider oc` finds the rest of it again: the same landing
/// and the energy the optimum spends after t = 130, within the solver's
/// tolerance.
#[test]
fn the_tail_of_the_optimum_is_optimal_from_a_start_in_flight() {
    let src = concat!(env!("CARGO_MANIFEST_DIR"), "/../results/oc/energy");
    let text = {
        use std::io::Read;
        let mut t = String::new();
        flate2::read::GzDecoder::new(
            std::fs::File::open(format!("{src}/trajectory.csv.gz")).unwrap(),
        )
        .read_to_string(&mut t)
        .unwrap();
        t
    };
    let t_cut = 130.0;
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .filter(|r: &Vec<f64>| r[0] >= t_cut - 1e-9)
        .collect();
    assert_eq!(rows[0][8], 1.0, "t = 130 is a control node");
    // θ shifted by whole turns so that the start lies in (−π, π] (the
    // --theta0 range); the turns left follow from the landing angle.
    let two_pi = 2.0 * std::f64::consts::PI;
    let shift = two_pi * (rows[0][3] / two_pi).round();
    let rows: Vec<Vec<f64>> = rows
        .into_iter()
        .map(|mut r| {
            r[3] -= shift;
            r
        })
        .collect();
    let first = &rows[0];
    let theta_end = rows.last().unwrap()[3];
    let turns = ((theta_end - std::f64::consts::FRAC_PI_4) / two_pi).round();
    let turns = format!("{turns}");
    // The tail as a trajectory.csv that starts at t = 0.
    let out = tmp("tail");
    std::fs::create_dir_all(&out).unwrap();
    let mut tail = String::from("t,x,y,theta,u,v,w,tau,node\n");
    for r in &rows {
        let mut r = r.clone();
        r[0] -= t_cut;
        let cells: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
        tail.push_str(&(cells.join(",") + "\n"));
    }
    let guess = out.join("tail.csv");
    std::fs::write(&guess, tail).unwrap();
    let torques: Vec<f64> = std::fs::read_to_string(format!("{src}/torques.txt"))
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{src}/summary.json")).unwrap())
            .unwrap();
    let k0 = (t_cut / 0.5) as usize;
    let n = torques.len();
    let last = summary["final_interval"].as_f64().unwrap();
    let e_tail: f64 = torques[k0..n - 1].iter().map(|t| t * t * 0.5).sum::<f64>()
        + torques[n - 1] * torques[n - 1] * last;
    let arg = |v: f64| format!("{v:?}");
    let sol = out.join("sol");
    let o = glider(&[
        "oc",
        "--objective",
        "energy",
        "--x0",
        &arg(first[1]),
        "--y0",
        &arg(first[2]),
        "--theta0",
        &arg(first[3]),
        "--u0",
        &arg(first[4]),
        "--v0",
        &arg(first[5]),
        "--w0",
        &arg(first[6]),
        "--turns",
        &turns,
        "--guess",
        guess.to_str().unwrap(),
        "--out",
        sol.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sol.join("summary.json")).unwrap()).unwrap();
    let (t, e) = (s["T"].as_f64().unwrap(), s["E"].as_f64().unwrap());
    let t_tail = summary["T"].as_f64().unwrap() - t_cut;
    assert!(
        (e - e_tail).abs() < 1e-4,
        "E {e} against the tail's {e_tail}"
    );
    assert!(
        (t - t_tail).abs() < 0.05,
        "T {t} against the tail's {t_tail}"
    );
    assert_eq!(s["y0"].as_f64(), Some(first[2]), "the start is recorded");
    assert_eq!(s["open_loop_replay"]["outcome"], "landed");
    assert!((s["open_loop_replay"]["x_t"].as_f64().unwrap() - 100.0).abs() < 1e-3);
}

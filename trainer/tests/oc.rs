//! `glider oc` (cargo feature `oc`, needs IPOPT): a problem with a known
//! answer, exact derivatives against finite differences, the time-optimal
//! landing of (0.1, 200) replayed interval by interval by glider-core, and
//! refusal of bad input.
#![cfg(feature = "oc")]

mod common;
use common::glider;
use glider_core::{advance, height_above_ground, Objective, Params, State};
use std::path::PathBuf;
use trainer::oc::dual::Dual;
use trainer::oc::guess::constant_torque_flight;
use trainer::oc::hyper::Hyper;
use trainer::oc::ipopt::Nlp;
use trainer::oc::solve::{solve, OcSpec};
use trainer::oc::Shooting;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-oc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn spec(objective: Objective, substeps: u32) -> OcSpec {
    OcSpec {
        objective,
        beta: 0.1,
        rho: 200.0,
        turns: Some(0),
        t_max: None,
        interval: 0.5,
        starts: 1,
        substeps,
        seed: 1,
        max_iter: 500,
        tol: 1e-10,
        progress_every: 0,
        exact_hessian: true,
        continuation: None,
        guess_is_solution: false,
        target: None,
    }
}

/// Energy-optimal landing where the passive broadside fall lands (x = 0,
/// θ = 0): the answer is τ ≡ 0, E = 0, and T is the passive flight's.
#[test]
fn known_answer_passive_fall_is_found_from_a_torqued_guess() {
    let params = Params::new(0.1, 200.0).unwrap();
    let substeps = 10;
    let (passive, x_land) = constant_torque_flight(&params, 0.0, 0.5, substeps, 500.0).unwrap();
    assert!(x_land.abs() < 1e-12);
    let (guess, _) = constant_torque_flight(&params, 0.05, 0.5, substeps, 500.0).unwrap();
    let mut s = spec(Objective::Energy, substeps);
    s.target = Some((0.0, 0.0));
    let (sol, _) = solve(&s, &guess).expect("converges");
    assert!(sol.status.solved(), "{}", sol.status.name());
    assert!(sol.max_defect < 1e-8, "defect {}", sol.max_defect);
    assert!(sol.e < 1e-9, "E = {}", sol.e);
    // The fall lasts what glider-core's episode (with located contact) says.
    assert!(
        (sol.t - passive.duration()).abs() < 1e-6,
        "T = {} vs passive {}",
        sol.t,
        passive.duration()
    );
}

fn small_problem(objective: Objective, scaled: bool) -> (Shooting, Vec<f64>) {
    let params = Params::new(0.1, 200.0).unwrap();
    let (r, _) = [0.3, 0.2, 0.1, 0.05]
        .iter()
        .find_map(|&tau| constant_torque_flight(&params, tau, 0.5, 20, 500.0))
        .expect("a constant torque lands");
    let m = 5;
    let (a, b) = if scaled {
        (vec![1.0 / m as f64; m], vec![0.0; m])
    } else {
        (vec![0.0, 0.0, 0.0, 0.0, 1.0], vec![0.5, 0.5, 0.5, 0.5, 0.0])
    };
    let sh = Shooting {
        params,
        dual_params: Params::new(Dual::constant(0.1), Dual::constant(200.0)).unwrap(),
        hyper_params: Some(Params::new(Hyper::constant(0.1), Hyper::constant(200.0)).unwrap()),
        objective,
        substeps: 20,
        a,
        b,
        p_bounds: (0.0, 10.0),
        start: State::default(),
        x_goal: 100.0,
        theta_goal: 1.0,
        progress_every: 0,
        label: String::new(),
    };
    // A point off the solution: the flight's states (at a later, moving
    // part), perturbed, with varied torques.
    let mut x = vec![0.0; sh.n()];
    for k in 0..=m {
        let st = r.state_at(40.0 + 0.5 * k as f64).to_array();
        for (i, v) in st.iter().enumerate() {
            x[sh.node(k) + i] = v + 0.01 * ((k * 6 + i) as f64).sin();
        }
    }
    for k in 0..m {
        x[sh.torque(k)] = 0.8 * ((k as f64) * 1.7).cos();
    }
    x[sh.time_param()] = if scaled { 2.3 } else { 0.37 };
    (sh, x)
}

/// The Jacobian (dual numbers) against central differences of the
/// constraints, the Hessian of the Lagrangian (hyper-duals) against central
/// differences of λᵀJ + σ∇f.
#[test]
fn exact_derivatives_match_finite_differences() {
    for (objective, scaled) in [(Objective::Time, true), (Objective::Energy, false)] {
        let (mut sh, x) = small_problem(objective, scaled);
        let (n, m) = (sh.n(), sh.m());
        let js = Nlp::jacobian_structure(&sh);
        let mut jv = vec![0.0; js.len()];
        sh.jacobian(&x, &mut jv).unwrap();
        let mut dense = vec![vec![0.0; n]; m];
        for (&(r, c), v) in js.iter().zip(&jv) {
            dense[r][c] += v;
        }
        let g_at = |sh: &mut Shooting, x: &[f64]| {
            let mut g = vec![0.0; m];
            sh.constraints(x, &mut g).unwrap();
            g
        };
        let mut worst: f64 = 0.0;
        for c in 0..n {
            let h = 1e-6 * x[c].abs().max(1.0);
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[c] += h;
            xm[c] -= h;
            let (gp, gm) = (g_at(&mut sh, &xp), g_at(&mut sh, &xm));
            for r in 0..m {
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                worst = worst.max((fd - dense[r][c]).abs() / fd.abs().max(1.0));
            }
        }
        assert!(
            worst < 1e-6,
            "{objective:?}: Jacobian vs differences {worst:e}"
        );

        let sigma = 0.7;
        let lambda: Vec<f64> = (0..m).map(|i| ((i as f64) * 0.37).sin()).collect();
        let lag_grad = |sh: &mut Shooting, x: &[f64]| {
            let mut jv = vec![0.0; js.len()];
            sh.jacobian(x, &mut jv).unwrap();
            let mut g = vec![0.0; n];
            sh.gradient(x, &mut g).unwrap();
            let mut out: Vec<f64> = g.iter().map(|v| sigma * v).collect();
            for (&(r, c), v) in js.iter().zip(&jv) {
                out[c] += lambda[r] * v;
            }
            out
        };
        let hs = Nlp::hessian_structure(&sh).unwrap();
        let mut hv = vec![0.0; hs.len()];
        sh.hessian(&x, sigma, &lambda, &mut hv).unwrap();
        let mut hd = vec![vec![0.0; n]; n];
        for (&(r, c), v) in hs.iter().zip(&hv) {
            assert!(r >= c, "lower triangle");
            hd[r][c] += v;
            if r != c {
                hd[c][r] += v;
            }
        }
        let mut worst: f64 = 0.0;
        for c in 0..n {
            let h = 1e-5 * x[c].abs().max(1.0);
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[c] += h;
            xm[c] -= h;
            let (gp, gm) = (lag_grad(&mut sh, &xp), lag_grad(&mut sh, &xm));
            for r in 0..n {
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                worst = worst.max((fd - hd[r][c]).abs() / fd.abs().max(1.0));
            }
        }
        assert!(
            worst < 1e-5,
            "{objective:?}: Hessian vs differences {worst:e}"
        );
    }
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

/// θ_T continuation from a converged solution: from the passive fall (τ ≡ 0,
/// which lands at x = 0, θ = 0) to the landing of the constant torque 0.05
/// (θ_T ≈ 26°) in steps of 10°: every step converges, the landing is at the goal
/// and costs no more than that constant torque does.
#[test]
fn continuation_from_a_solution_reaches_another_landing_angle() {
    let params = Params::new(0.1, 200.0).unwrap();
    let substeps = 10;
    let (passive, _) = constant_torque_flight(&params, 0.0, 0.5, substeps, 500.0).unwrap();
    let (torqued, x_land) = constant_torque_flight(&params, 0.05, 0.5, substeps, 500.0).unwrap();
    let goal = torqued.final_theta();
    let e_const = 0.05 * 0.05 * torqued.duration();
    let mut s = spec(Objective::Energy, substeps);
    s.target = Some((x_land, goal));
    s.continuation = Some(10f64.to_radians());
    s.guess_is_solution = true;
    assert!(
        goal > 2.0 * 10f64.to_radians(),
        "θ_T = {goal}: more than two steps"
    );
    let (sol, _) = solve(&s, &passive).expect("the continuation converges");
    assert!(sol.scaled_solves >= 3, "{} solves", sol.scaled_solves);
    assert!(sol.status.solved(), "{}", sol.status.name());
    assert!(sol.max_defect < 1e-8, "defect {}", sol.max_defect);
    let last = sol.shooting.state(&sol.x, sol.shooting.intervals());
    assert!((last.theta - goal).abs() < 1e-8 && (last.x - x_land).abs() < 1e-8);
    assert!(sol.e <= e_const + 1e-9, "E = {} vs {e_const}", sol.e);
}

//! glider-oc's solver (needs IPOPT): a problem with a known answer, exact
//! derivatives against finite differences, and the θ_T continuation from a
//! converged solution. `glider oc` itself is tested in the trainer
//! (`trainer/tests/oc.rs`, feature `oc`).

use glider_core::{Objective, Params, State};
use glider_oc::dual::Dual;
use glider_oc::guess::constant_torque_flight;
use glider_oc::hyper::Hyper;
use glider_oc::ipopt::Nlp;
use glider_oc::solve::{solve, OcSpec};
use glider_oc::Shooting;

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
        start: glider_core::origin_start(),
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

/// The same known answer from another start: the passive broadside fall
/// from x0 = 5 lands at x = 5 (the ground is flat there), so the energy
/// optimum from that start, landing there, is again τ ≡ 0 — found from a
/// torqued guess shifted to the start.
#[test]
fn known_answer_from_another_start() {
    let params = Params::new(0.1, 200.0).unwrap();
    let substeps = 10;
    let (passive, _) = constant_torque_flight(&params, 0.0, 0.5, substeps, 500.0).unwrap();
    let (mut guess, _) = constant_torque_flight(&params, 0.05, 0.5, substeps, 500.0).unwrap();
    for st in &mut guess.states {
        st.x += 5.0;
    }
    let mut s = spec(Objective::Energy, substeps);
    s.start = State {
        x: 5.0,
        ..State::default()
    };
    s.target = Some((5.0, 0.0));
    let (sol, _) = solve(&s, &guess).expect("converges");
    assert!(sol.status.solved(), "{}", sol.status.name());
    assert!(sol.e < 1e-9, "E = {}", sol.e);
    let sh = &sol.shooting;
    assert_eq!(sh.state(&sol.x, 0).x, 5.0);
    assert!((sh.state(&sol.x, sh.intervals()).x - 5.0).abs() < 1e-8);
    assert!((sol.t - passive.duration()).abs() < 1e-6, "T = {}", sol.t);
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
        ground_margin: 0.0,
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

/// The repair of a flight that dips under the ground between the
/// constrained points raises the lower bound of exactly the ground rows
/// (every midpoint and interior node) to the margin, and nothing else.
#[test]
fn a_ground_margin_bounds_only_the_ground_rows() {
    let (mut sh, _) = small_problem(Objective::Time, false);
    let (lo0, hi0) = sh.constraint_bounds();
    sh.ground_margin = 0.01;
    let (lo, hi) = sh.constraint_bounds();
    assert_eq!(hi, hi0);
    let m = sh.intervals();
    let raised: Vec<usize> = (0..lo.len()).filter(|&r| lo[r] != lo0[r]).collect();
    assert_eq!(
        raised.len(),
        2 * m - 1,
        "M midpoints and M - 1 interior nodes"
    );
    for r in &raised {
        assert_eq!(lo[*r], 0.01);
        assert_eq!(lo0[*r], 0.0);
        assert_eq!(hi[*r], 1e19, "row {r} is an inequality");
    }
    for k in 0..m {
        assert!(raised.contains(&sh.mid_row_of(k)));
    }
}

//! The `glider oc` driver: turns, starts, the two phases (scaled grid, then
//! the fixed Δt grid with a free final interval), best solution kept.

use super::dual::Dual;
use super::guess::Reference;
use super::hyper::Hyper;
use super::ipopt::{self, Opt, Status};
use super::nlp::Shooting;
use glider_core::integrator::MAX_SUBSTEPS;
use glider_core::{Objective, ParamError, Params, State};
use rand::{Rng, SeedableRng};
use std::time::Instant;

/// RK4 substeps per interval of the scaled-grid phase, which only finds T
/// and the warm start of the fixed-grid phase (at h = 0.05 RK4 is within
/// 5e-9 of the 100-substep flight on a passive glide, 5e-4 on a tumbling one).
const COARSE_SUBSTEPS: u32 = 10;

/// With `turns: None`, how many N the turn-count continuation may try
/// beyond the first.
pub const AUTO_EXTRA_TURNS: usize = 6;

/// How far below the ground a substep of the flight may lie (the
/// constraint tolerance is 1e-10) before the solution is refused.
const GROUND_TOL: f64 = 1e-8;

/// Re-solves with a raised ground margin after a dip under the ground
/// between the constrained points, at most.
const REPAIRS: usize = 4;

/// IPOPT iterations per repair solve, at most: it starts from a converged
/// neighbour, and one that does not come back within these is not worth the
/// wait.
const REPAIR_MAX_ITER: i32 = 300;

/// Upper bound on T when it is free.
const T_FREE_MAX: f64 = 2000.0;

/// What to solve.
#[derive(Clone, Debug)]
pub struct OcSpec {
    /// Time or energy.
    pub objective: Objective,
    /// Aspect ratio β.
    pub beta: f64,
    /// Density ratio ρ*.
    pub rho: f64,
    /// Whole turns N in θ_T = π/4 + 2πN; `None`: the guess's N, then a
    /// turn-count continuation up and down while it improves (see [`solve`]).
    pub turns: Option<i32>,
    /// Upper bound on T (`None`: free).
    pub t_max: Option<f64>,
    /// Control interval Δt (0.5).
    pub interval: f64,
    /// Starts per N: the guess, then the guess with perturbed torques.
    pub starts: usize,
    /// RK4 substeps per interval.
    pub substeps: u32,
    /// Seed of the perturbations of starts 2, 3, ….
    pub seed: u64,
    /// IPOPT's iteration limit per phase.
    pub max_iter: i32,
    /// IPOPT's tolerance (`tol`); the constraint tolerance is 1e-10.
    pub tol: f64,
    /// A progress line every this many iterations (0: none).
    pub progress_every: usize,
    /// Exact Hessian (hyper-dual numbers) instead of IPOPT's L-BFGS.
    pub exact_hessian: bool,
    /// θ_T continuation of the scaled-grid phase when it starts from a
    /// converged solution (`--turns auto` walking on from the best N so far,
    /// or a guess with `guess_is_solution`): from that solution's landing
    /// angle to θ_T in steps of at most this many radians, each step
    /// warm-started from the last, a failed step halved (`None`: straight to θ_T).
    pub continuation: Option<f64>,
    /// The guess is an earlier solution (its trajectory.csv), so that the
    /// continuation applies to it too.
    pub guess_is_solution: bool,
    /// Land at this (x_T, θ_T) instead of (100, π/4 + 2πN) (for checks with
    /// a known answer; `turns` is then only a label).
    pub target: Option<(f64, f64)>,
    /// The start state ([`glider_core::origin_start`], rest at the origin,
    /// for the paper's task; another start of the training distribution for
    /// a demonstration flight). The guess should start there too.
    pub start: State<f64>,
}

/// Why `glider oc` failed.
#[derive(Debug, thiserror::Error)]
pub enum OcError {
    /// β, ρ* or a closure value refused by glider-core.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// An option out of range.
    #[error("{0}")]
    Input(String),
    /// No solve converged.
    #[error("no feasible landing found: {0}")]
    Infeasible(String),
}

/// The best solution found.
#[derive(Clone, Debug)]
pub struct OcSolution {
    /// The fixed-grid problem it solves.
    pub shooting: Shooting,
    /// Its variables.
    pub x: Vec<f64>,
    /// IPOPT's status of the fixed-grid solve.
    pub status: Status,
    /// IPOPT iterations of the fixed-grid solve(s).
    pub iterations: usize,
    /// IPOPT iterations of the scaled-grid solve.
    pub scaled_iterations: usize,
    /// IPOPT solves of the scaled grid (1, or the steps of a θ_T continuation).
    pub scaled_solves: usize,
    /// T of the scaled-grid solution (torque on a grid of T/M).
    pub scaled_t: f64,
    /// Whole turns N.
    pub turns: i32,
    /// Landing time.
    pub t: f64,
    /// Control energy.
    pub e: f64,
    /// Largest shooting defect.
    pub max_defect: f64,
    /// Wall-clock seconds of this (N, start) solve, both phases.
    pub wall_s: f64,
}

impl OcSolution {
    /// The objective value.
    pub fn value(&self) -> f64 {
        match self.shooting.objective {
            Objective::Time => self.t,
            Objective::Energy => self.e,
        }
    }
}

fn validate(spec: &OcSpec) -> Result<Params<f64>, OcError> {
    let params = Params::new(spec.beta, spec.rho)?;
    if !(spec.interval.is_finite() && spec.interval > 0.0) {
        return Err(OcError::Input(format!(
            "--interval must be finite and positive, got {}",
            spec.interval
        )));
    }
    if let Some(t) = spec.t_max {
        if !(t.is_finite() && t > spec.interval) {
            return Err(OcError::Input(format!(
                "no feasible number of intervals: --t-max {t} must be finite and above one interval ({})",
                spec.interval
            )));
        }
    }
    if let Some(step) = spec.continuation {
        if !(step.is_finite() && step > 0.0) {
            return Err(OcError::Input(format!(
                "--continuation must be a finite number of degrees ≥ 0, got {}",
                step.to_degrees()
            )));
        }
    }
    if spec.starts == 0 {
        return Err(OcError::Input("--starts must be at least 1".into()));
    }
    if spec.substeps == 0 || spec.substeps > MAX_SUBSTEPS {
        return Err(OcError::Input(format!(
            "--substeps must lie in 1..={MAX_SUBSTEPS}, got {}",
            spec.substeps
        )));
    }
    Ok(params)
}

fn theta_goal(turns: i32) -> f64 {
    let pi = core::f64::consts::PI;
    pi / 4.0 + 2.0 * pi * turns as f64
}

fn base(spec: &OcSpec, params: Params<f64>, turns: i32, a: Vec<f64>, b: Vec<f64>) -> Shooting {
    Shooting {
        params,
        dual_params: Params::<Dual<8>>::new(Dual::constant(spec.beta), Dual::constant(spec.rho))
            .expect("validated"),
        hyper_params: spec.exact_hessian.then(|| {
            Params::new(Hyper::constant(spec.beta), Hyper::constant(spec.rho)).expect("validated")
        }),
        objective: spec.objective,
        substeps: spec.substeps,
        a,
        b,
        p_bounds: (0.0, 0.0),
        start: spec.start,
        x_goal: spec.target.map_or(100.0, |t| t.0),
        theta_goal: spec.target.map_or(theta_goal(turns), |t| t.1),
        progress_every: spec.progress_every,
        label: String::new(),
        ground_margin: 0.0,
    }
}

/// The variables of `sh` sampled from `r`, whose time axis is mapped
/// linearly onto [0, T] (T = sh's total time at `p`).
fn initial(sh: &Shooting, r: &Reference, p: f64) -> Vec<f64> {
    use super::ipopt::Nlp;
    let mut x = vec![0.0; sh.n()];
    x[sh.time_param()] = p;
    let total = sh.total_time(&x);
    let scale = r.duration() / total;
    let mut t = 0.0;
    for k in 0..=sh.intervals() {
        let s = r.state_at(t * scale).to_array();
        x[sh.node(k)..sh.node(k) + 6].copy_from_slice(&s);
        if k < sh.intervals() {
            let len = sh.length(&x, k);
            x[sh.torque(k)] = r.tau_at((t + 0.5 * len) * scale).clamp(-1.0, 1.0);
            t += len;
        }
    }
    x[..6].copy_from_slice(&sh.start.to_array());
    x
}

/// IPOPT's iteration limit for one warm-started step of a θ_T continuation
/// (a step that converges takes tens of iterations; one that wanders is cut
/// short and halved).
const STEP_MAX_ITER: i32 = 300;

/// θ_T continuation on the scaled grid `a` from `x` (a converged solution
/// resampled, landing at `from`) to `a.theta_goal`: solve at `from`, then
/// move the target by at most `step` per solve, each warm-started from the
/// last converged one; a step that fails is halved (down to `step`/16) and
/// a step that converges lets the next grow by half again. Returns the
/// solution at the goal (its iterations summed over every solve) and the
/// number of solves.
fn continuation(
    a: &mut Shooting,
    mut x: Vec<f64>,
    from: f64,
    step: f64,
    spec: &OcSpec,
) -> Result<(ipopt::Solution, usize), String> {
    let goal = a.theta_goal;
    let label = a.label.clone();
    let (mut at, mut h) = (from, 0.0);
    let (mut iterations, mut solves) = (0, 0);
    loop {
        let g = if (goal - at).abs() <= h * (1.0 + 1e-9) {
            goal
        } else {
            at + h * (goal - at).signum()
        };
        a.theta_goal = g;
        a.label = format!("{label}, θ_T → {:.1}°", g.to_degrees());
        let limit = spec.max_iter.min(STEP_MAX_ITER);
        let s = run(a, &x, spec, limit);
        iterations += s.iterations;
        solves += 1;
        if s.status.solved() {
            x.clone_from(&s.x);
            at = g;
            if g == goal {
                a.label = label;
                return Ok((ipopt::Solution { iterations, ..s }, solves));
            }
            h = if h == 0.0 { step } else { (1.5 * h).min(step) };
        } else if h == 0.0 || h < step / 16.0 {
            a.theta_goal = goal;
            a.label = label;
            return Err(format!(
                "{} in the θ_T continuation at {:.1}° (goal {:.1}°, {solves} solves)",
                s.status.name(),
                g.to_degrees(),
                goal.to_degrees()
            ));
        } else {
            h *= 0.5;
        }
    }
}

/// A solution as a reference flight (nodes, cumulative times, torques).
pub fn reference(sh: &Shooting, x: &[f64]) -> Reference {
    let mut t = vec![0.0];
    for k in 0..sh.intervals() {
        t.push(t[k] + sh.length(x, k));
    }
    let mut tau: Vec<f64> = (0..sh.intervals()).map(|k| x[sh.torque(k)]).collect();
    tau.push(*tau.last().unwrap_or(&0.0));
    Reference {
        t,
        states: (0..=sh.intervals()).map(|k| sh.state(x, k)).collect(),
        tau,
    }
}

fn options(spec: &OcSpec) -> Vec<Opt> {
    vec![
        Opt::Int("print_level", 0),
        Opt::Str("sb", "yes"),
        Opt::Num("tol", spec.tol),
        Opt::Num("constr_viol_tol", 1e-10),
        Opt::Num("acceptable_tol", 1e-6),
        Opt::Num("acceptable_constr_viol_tol", 1e-9),
        Opt::Str("mu_strategy", "adaptive"),
        Opt::Int("limited_memory_max_history", 20),
    ]
}

fn run(sh: &mut Shooting, x0: &[f64], spec: &OcSpec, max_iter: i32) -> ipopt::Solution {
    let mut opts = options(spec);
    opts.push(Opt::Int("max_iter", max_iter));
    ipopt::solve(sh, x0, &opts).unwrap_or(ipopt::Solution {
        x: x0.to_vec(),
        objective: f64::NAN,
        status: Status(-199),
        iterations: 0,
    })
}

/// Phase 1 then phase 2 for one N and one start.
fn solve_one(
    spec: &OcSpec,
    params: Params<f64>,
    turns: i32,
    r: &Reference,
    tag: &str,
    step: Option<f64>,
) -> Result<OcSolution, String> {
    let clock = Instant::now();
    let dt = spec.interval;
    let t_hi = spec.t_max.unwrap_or(T_FREE_MAX);
    let t0 = r.duration().min(t_hi);
    let m = ((t0 / dt).round() as usize).max(2);
    let mut a = base(spec, params, turns, vec![1.0 / m as f64; m], vec![0.0; m]);
    a.p_bounds = (dt, t_hi);
    a.substeps = spec.substeps.min(COARSE_SUBSTEPS);
    a.label = format!("{tag} N={turns} scaled grid M={m}, {} substeps", a.substeps);
    let (sa, steps) = match step {
        None => {
            let x0 = initial(&a, &r.with_final_theta(a.theta_goal), t0);
            let s = run(&mut a, &x0, spec, spec.max_iter);
            if !s.status.solved() {
                return Err(format!("N={turns} {tag}: scaled grid {}", s.status.name()));
            }
            (s, 1)
        }
        Some(step) => {
            let x0 = initial(&a, r, t0);
            continuation(&mut a, x0, r.final_theta(), step, spec)
                .map_err(|e| format!("N={turns} {tag}: scaled grid {e}"))?
        }
    };
    let ta = a.total_time(&sa.x);
    let mut rb = reference(&a, &sa.x);
    let mut full = ((ta / dt - 1e-9).ceil() as usize).saturating_sub(1);
    let mut best: Option<(Shooting, ipopt::Solution)> = None;
    let mut dip: Option<f64> = None;
    let mut iterations = 0;
    for _ in 0..4 {
        let upper = dt.min(t_hi - full as f64 * dt);
        if upper < 1e-6 {
            full = full.saturating_sub(1);
            continue;
        }
        let mut av = vec![0.0; full];
        av.push(1.0);
        let mut bv = vec![dt; full];
        bv.push(0.0);
        let mut b = base(spec, params, turns, av, bv);
        b.p_bounds = (1e-6, upper);
        b.label = format!("{tag} N={turns} fixed grid {full}×{dt}+h");
        let h0 = (rb.duration() - full as f64 * dt).clamp(1e-3, upper);
        let xb0 = initial(&b, &rb, h0);
        let mut sb = run(&mut b, &xb0, spec, spec.max_iter);
        iterations += sb.iterations;
        if !sb.status.solved() {
            break;
        }
        // The ground is constrained at the nodes and midpoints only: a
        // flight that dips under it between them would touch down early in
        // the simulator, so it is no solution. Such a flight is repaired by
        // asking for a margin over the ground at the constrained points
        // (twice the margin so far plus the depth, over at most REPAIRS
        // solves, each warm-started from the last): the repaired flight is
        // a valid landing, at most that margin more conservative than the
        // dipping one.
        let (_, mut clearance) = super::flight_rows(&b, &sb.x, 1);
        for _ in 0..REPAIRS {
            if clearance >= -GROUND_TOL {
                break;
            }
            dip = Some(-clearance);
            b.ground_margin = 2.0 * (b.ground_margin - clearance);
            b.label = format!(
                "{tag} N={turns} fixed grid {full}×{dt}+h, ground margin {:.1e}",
                b.ground_margin
            );
            let repaired = run(&mut b, &sb.x, spec, spec.max_iter.min(REPAIR_MAX_ITER));
            iterations += repaired.iterations;
            if !repaired.status.solved() {
                break;
            }
            sb = repaired;
            clearance = super::flight_rows(&b, &sb.x, 1).1;
        }
        let h = sb.x[b.time_param()];
        rb = reference(&b, &sb.x);
        let at_upper = h > upper - 1e-6 && upper >= dt;
        let at_lower = h < 1e-5 && full > 0;
        // The best of the valid solves is kept (a later move of N may find a
        // worse one).
        if clearance < -GROUND_TOL {
            dip = Some(-clearance);
        } else if best
            .as_ref()
            .map_or(true, |(_, bx)| sb.objective < bx.objective)
        {
            best = Some((b, sb));
        }
        if at_upper && spec.objective == Objective::Time {
            full += 1;
        } else if at_lower {
            full -= 1;
        } else {
            break;
        }
    }
    let (b, sb) = match (best, dip) {
        (Some(best), _) => best,
        (None, Some(depth)) => {
            return Err(format!(
                "N={turns} {tag}: the flight passes {depth:.1e} under the ground between the \
                 constrained points"
            ))
        }
        (None, None) => return Err(format!("N={turns} {tag}: fixed grid did not converge")),
    };
    Ok(OcSolution {
        max_defect: b.max_defect(&sb.x),
        t: b.total_time(&sb.x),
        e: b.energy(&sb.x),
        status: sb.status,
        iterations,
        scaled_iterations: sa.iterations,
        scaled_solves: steps,
        scaled_t: ta,
        turns,
        shooting: b,
        x: sb.x,
        wall_s: clock.elapsed().as_secs_f64(),
    })
}

/// Solves `spec` from the reference flight `guess` (every N tried, every
/// start), returning the best solution and one line per (N, start) tried.
///
/// With `turns: None`: N₀ = the guess's N from the guess (or, if no start
/// converges there, N₀ − 1 and N₀ + 1 from the guess), then a turn-count
/// continuation from the best of those, up and down: N ± 1 from the
/// solution at N (θ_T moved in `continuation` steps), on while the
/// objective improves (down only if up did not), at most
/// [`AUTO_EXTRA_TURNS`] N in all.
///
/// # Errors
/// Invalid parameters or options, or no converged solve.
pub fn solve(spec: &OcSpec, guess: &Reference) -> Result<(OcSolution, Vec<String>), OcError> {
    let params = validate(spec)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(spec.seed);
    let mut log = Vec::new();
    let mut failures = Vec::new();
    // The best solution at N over its starts, from the flight `from` (the
    // guess, or a converged solution at a neighbouring N).
    let mut try_n = |n: i32, from: &Reference, from_solution: bool| -> Option<OcSolution> {
        let mut best: Option<OcSolution> = None;
        let step = if from_solution || spec.guess_is_solution {
            spec.continuation
        } else {
            None
        };
        for j in 0..spec.starts {
            let mut r = from.clone();
            if j > 0 {
                for t in &mut r.tau {
                    *t = (*t + rng.gen_range(-0.3..0.3)).clamp(-1.0, 1.0);
                }
            }
            let tag = format!("start {}", j + 1);
            match solve_one(spec, params, n, &r, &tag, step) {
                Ok(s) => {
                    log.push(format!(
                        "N={n} {tag}{}: T = {:.4}, E = {:.4}, {} ({} + {} iterations{}, {:.1} s)",
                        if from_solution {
                            format!(" (from N={}'s solution)", from.turns())
                        } else {
                            String::new()
                        },
                        s.t,
                        s.e,
                        s.status.name(),
                        s.scaled_iterations,
                        s.iterations,
                        if s.scaled_solves > 1 {
                            format!(", {} θ_T continuation solves", s.scaled_solves)
                        } else {
                            String::new()
                        },
                        s.wall_s
                    ));
                    if best.as_ref().map_or(true, |b| s.value() < b.value()) {
                        best = Some(s);
                    }
                }
                Err(e) => {
                    log.push(e.clone());
                    failures.push(e);
                }
            }
        }
        best
    };
    let better =
        |a: &OcSolution, b: &Option<OcSolution>| b.as_ref().map_or(true, |b| a.value() < b.value());
    let mut best: Option<OcSolution> = None;
    match spec.turns {
        Some(n) => best = try_n(n, guess, false),
        None => {
            let g = guess.turns().max(0);
            let mut first: Vec<OcSolution> = try_n(g, guess, false).into_iter().collect();
            if first.is_empty() {
                for n in [g - 1, g + 1].into_iter().filter(|&n| n >= 0) {
                    first.extend(try_n(n, guess, false));
                }
            }
            for s in first {
                if better(&s, &best) {
                    best = Some(s);
                }
            }
            // Turn-count continuation from the best so far: up, then (only
            // if going up did not improve) down.
            let mut budget = AUTO_EXTRA_TURNS;
            let start = best.clone();
            for dir in [1, -1] {
                let Some(mut at) = start.clone() else { break };
                if dir < 0 && best.as_ref().map(|b| b.turns) != Some(at.turns) {
                    break;
                }
                while budget > 0 && at.turns + dir >= 0 {
                    budget -= 1;
                    let from = reference(&at.shooting, &at.x);
                    match try_n(at.turns + dir, &from, true) {
                        Some(s) if s.value() < at.value() => {
                            if better(&s, &best) {
                                best = Some(s.clone());
                            }
                            at = s;
                        }
                        _ => break,
                    }
                }
            }
        }
    }
    best.map(|b| (b, log))
        .ok_or_else(|| OcError::Infeasible(failures.join("; ")))
}

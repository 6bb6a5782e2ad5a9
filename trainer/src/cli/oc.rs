//! `glider oc`: the optimal landing of the same model, with IPOPT (cargo
//! feature `oc`), and its comparison with a policy.
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Optimal control of the glider (multiple shooting with glider-core's RK4,
/// IPOPT): the fastest or cheapest landing at x = 100, θ = 45° + N·360°.
#[derive(Debug, Args)]
pub struct OcArgs {
    /// What to minimise: landing time T or control energy E = Σ τ²Δt.
    #[arg(long, value_parser = trainer::common::parse_objective, default_value = "time")]
    pub objective: glider_core::Objective,
    /// Aspect ratio β = b/a, in (0, 1].
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub beta: f64,
    /// Density ratio ρ* (> 0).
    #[arg(long, default_value_t = 200.0, allow_negative_numbers = true)]
    pub rho: f64,
    /// Whole turns N in θ_T = π/4 + 2πN, or `auto`: the guess's N−1, N, N+1 and
    /// on past whichever end is best (at most 4 more), best kept.
    #[arg(long, default_value = "auto", allow_negative_numbers = true)]
    pub turns: String,
    /// Upper bound on the landing time T (default: free).
    #[arg(long, allow_negative_numbers = true)]
    pub t_max: Option<f64>,
    /// Start position x0 (the body at rest at height 0, as `glider eval
    /// --x0`): the optimum from another start, e.g. of the training
    /// distribution (x0 in [−10, 10]). The --guess and --compare policies
    /// fly from the same start.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub x0: f64,
    /// Start angle θ0 in radians (as `glider eval --theta0`).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub theta0: f64,
    /// Start height y0 (with --u0, --v0, --w0: a start in flight, e.g. a
    /// state of a policy's flight, whose optimum labels that state for
    /// `glider imitate`; within ±100 and above the ground).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub y0: f64,
    /// Start body-frame velocity u0 (within ±10).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub u0: f64,
    /// Start body-frame velocity v0 (within ±10).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub v0: f64,
    /// Start angular velocity w0 (within ±10).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub w0: f64,
    /// Control interval Δt: the torque is constant on this grid.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub interval: f64,
    /// Starts per N (the guess, then the guess with torques perturbed by U(−0.3, 0.3)).
    #[arg(long, default_value_t = 1)]
    pub starts: usize,
    /// Initial guess: the flight of this policy file, an earlier solution's
    /// trajectory.csv (or its compressed trajectory.csv.gz), or `constant` (the constant torque that lands nearest
    /// to x = 100; it converges for few bodies) [default: the --compare
    /// policy; without either, the command refuses at once].
    #[arg(long)]
    pub guess: Option<PathBuf>,
    /// Draw the OC flight next to this policy's (DIR/compare.svg) and print both T and E.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// RK4 substeps per interval (the simulator's default: 100).
    #[arg(long, default_value_t = glider_core::DEFAULT_SUBSTEPS)]
    pub substeps: u32,
    /// θ_T continuation from a converged solution (`--turns auto` walking on
    /// from the best N so far, or a trajectory.csv --guess): reach θ_T in steps
    /// of at most this many degrees, each solve warm-started from the last
    /// (0: straight to θ_T).
    #[arg(long, default_value_t = 90.0, allow_negative_numbers = true)]
    pub continuation: f64,
    /// IPOPT iteration limit per solve.
    #[arg(long, default_value_t = 1000)]
    pub max_iter: i32,
    /// IPOPT tolerance.
    #[arg(long, default_value_t = 1e-8)]
    pub tol: f64,
    /// Use IPOPT's L-BFGS Hessian approximation instead of the exact Hessian.
    #[arg(long)]
    pub lbfgs: bool,
    /// Seed of the perturbed starts.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Instead of solving: fly DIR/torques.txt (DIR = --out, an earlier
    /// solution) open-loop and the --compare policy closed-loop, nominal and
    /// under log-normal noise on Ψ (σ = 0.1, 0.2, 0.4); writes DIR/robustness.csv.
    #[arg(long, requires = "compare")]
    pub robustness: bool,
    /// Noise draws per σ for --robustness.
    #[arg(long, default_value_t = 200)]
    pub draws: usize,
    /// Output directory: torques.txt, trajectory.csv, summary.json.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `glider oc`.
///
/// # Errors
/// Bad options, no feasible landing, I/O; without the `oc` feature always.
#[cfg(not(feature = "oc"))]
pub fn run(_a: OcArgs) -> Result<()> {
    anyhow::bail!(
        "glider was built without optimal control: rebuild with `cargo build --release --features oc` \
         (needs IPOPT: apt-get install coinor-libipopt-dev)"
    )
}

/// Runs `glider oc`.
///
/// # Errors
/// Bad options, no feasible landing, I/O.
#[cfg(feature = "oc")]
pub fn run(a: OcArgs) -> Result<()> {
    with_ipopt::run(a)
}

#[cfg(feature = "oc")]
mod with_ipopt {
    use super::OcArgs;
    use anyhow::{Context, Result};
    use glider_core::{wrap_angle, Params};
    use glider_oc::guess::best_constant_torque;
    use glider_oc::solve::{solve, OcSpec};
    use glider_oc::{flight_rows, replay_defect, Reference};
    use serde::Serialize;
    use std::io::Write as _;
    use std::path::Path;
    use trainer::flight::eval::{fly, read_policy, Flight, Precision};
    use trainer::flight::simulate::{simulate, simulate_from, write_csv, Schedule, SimSpec};
    use trainer::oc::plot::{compare_svg, Curve};

    /// The open-loop replay of the torques from the start (`glider simulate --torques`).
    #[derive(Serialize)]
    struct OpenLoop {
        outcome: String,
        x_t: f64,
        theta_t_deg: f64,
        #[serde(rename = "T")]
        t: f64,
        #[serde(rename = "E")]
        e: f64,
    }

    #[derive(Serialize)]
    struct Summary {
        objective: &'static str,
        beta: f64,
        rho: f64,
        /// The start (x0, θ0 in radians; absent from summaries of the
        /// origin start, as before the option).
        #[serde(skip_serializing_if = "is_zero")]
        x0: f64,
        #[serde(skip_serializing_if = "is_zero")]
        theta0: f64,
        /// The rest of a start in flight (absent when zero).
        #[serde(skip_serializing_if = "is_zero")]
        y0: f64,
        #[serde(skip_serializing_if = "is_zero")]
        u0: f64,
        #[serde(skip_serializing_if = "is_zero")]
        v0: f64,
        #[serde(skip_serializing_if = "is_zero")]
        w0: f64,
        #[serde(rename = "T")]
        t: f64,
        #[serde(rename = "E")]
        e: f64,
        turns: i32,
        theta_t_deg: f64,
        status: &'static str,
        iterations: usize,
        scaled_grid_iterations: usize,
        scaled_grid_t: f64,
        max_defect: f64,
        replay_interval_defect: f64,
        min_ground_clearance: f64,
        /// The least height required at the constrained points: 0, or the
        /// margin that repaired a flight dipping under the ground between
        /// them (glider-oc's solve).
        ground_margin: f64,
        wall_s: f64,
        total_wall_s: f64,
        intervals: usize,
        interval: f64,
        final_interval: f64,
        substeps: u32,
        t_max: Option<f64>,
        open_loop_replay: OpenLoop,
        solves: Vec<String>,
        policy: Option<PolicySummary>,
    }

    #[derive(Serialize)]
    struct PolicySummary {
        file: String,
        outcome: String,
        #[serde(rename = "T")]
        t: f64,
        #[serde(rename = "E")]
        e: f64,
        x_t: f64,
        theta_t_deg: f64,
    }

    #[allow(clippy::trivially_copy_pass_by_ref)]
    fn is_zero(v: &f64) -> bool {
        *v == 0.0
    }

    /// Whether `start` is at rest at height 0 (`--x0 --theta0` only): the
    /// start `glider eval` and `glider simulate` fly from.
    fn at_rest(start: &glider_core::State<f64>) -> bool {
        start.y == 0.0 && start.u == 0.0 && start.v == 0.0 && start.w == 0.0
    }

    fn policy_flight(path: &Path, start: &glider_core::State<f64>) -> Result<Flight> {
        let bytes = read_policy(path)?;
        if at_rest(start) {
            fly(bytes.as_bytes(), start.x, start.theta, Precision::F64)
        } else {
            trainer::flight::eval::fly_from(bytes.as_bytes(), start, [1.0; 6], Precision::F64)
        }
        .with_context(|| format!("flying {}", path.display()))
    }

    pub(super) fn run(a: OcArgs) -> Result<()> {
        if a.robustness {
            trainer::fsio::check_output(&a.out.join("robustness.csv"))?;
            return robustness(&a);
        }
        // Every output is checked before the solve (which takes minutes).
        let mut outputs = vec!["torques.txt", "trajectory.csv", "summary.json"];
        if a.compare.is_some() {
            outputs.push("compare.svg");
        }
        for name in outputs {
            trainer::fsio::check_output(&a.out.join(name))?;
        }
        let clock = std::time::Instant::now();
        let turns = match a.turns.as_str() {
            "auto" => None,
            t => Some(
                t.parse::<i32>()
                    .ok()
                    .filter(|n| (0..=1000).contains(n))
                    .with_context(|| {
                        format!("--turns must be `auto` or an integer in 0..=1000, got {t:?}")
                    })?,
            ),
        };
        let objective = a.objective;
        let params = Params::new(a.beta, a.rho)?;
        if !(a.x0.is_finite()
            && (-50.0..100.0).contains(&a.x0)
            && a.theta0.is_finite()
            && a.theta0.abs() <= 10.0)
        {
            anyhow::bail!(
                "--x0 must lie in [−50, 100) and --theta0 within ±10 rad, got {} and {}",
                a.x0,
                a.theta0
            );
        }
        let start = glider_core::State {
            x: a.x0,
            y: a.y0,
            theta: a.theta0,
            u: a.u0,
            v: a.v0,
            w: a.w0,
        };
        let from_rest = at_rest(&start);
        let in_range = a.y0.is_finite()
            && a.y0.abs() <= 100.0
            && [a.u0, a.v0, a.w0]
                .iter()
                .all(|v| v.is_finite() && v.abs() <= 10.0);
        if !in_range {
            anyhow::bail!(
                "--y0 must be finite within ±100 and --u0, --v0, --w0 within ±10, got {}, {}, {}, {}",
                a.y0,
                a.u0,
                a.v0,
                a.w0
            );
        }
        if glider_core::height_above_ground(&start) <= 0.0 {
            anyhow::bail!(
                "the start (x0 {}, y0 {}) is not above the ground",
                a.x0,
                a.y0
            );
        }
        let compare = a
            .compare
            .as_deref()
            .map(|p| policy_flight(p, &start))
            .transpose()?;
        let guess = match (&a.guess, &compare) {
            (Some(p), _) if p.as_os_str() == "constant" => {
                anyhow::ensure!(
                    a.x0 == 0.0 && a.theta0 == 0.0 && from_rest,
                    "--guess constant flies from the origin: with --x0/--theta0 pass a policy \
                     (flown from that start) or a trajectory.csv as the guess"
                );
                best_constant_torque(&params, 100.0, a.interval.max(1e-3), a.substeps, 1000.0)
            }
            (Some(p), _)
                if p.to_str()
                    .is_some_and(|s| s.ends_with(".csv") || s.ends_with(".csv.gz")) =>
            {
                // A committed solution keeps its trajectory compressed.
                let mut text = String::new();
                trainer::fsio::open_table(p, trainer::fsio::MAX_CSV_BYTES)?
                    .read_to_string(&mut text)
                    .with_context(|| format!("reading {}", p.display()))?;
                Some(Reference::from_trajectory_csv(&text).with_context(|| {
                    format!("{}: not a `glider oc` trajectory.csv", p.display())
                })?)
            }
            (Some(p), _) => Reference::from_rows(&policy_flight(p, &start)?.rows),
            (None, Some(f)) => Reference::from_rows(&f.rows),
            (None, None) => anyhow::bail!(
                "glider oc needs an initial guess that lands near x = 100: pass --compare POLICY \
                 (its flight is the guess, e.g. --compare policies/time-b0.1-r200.policy) or \
                 --guess POLICY|trajectory.csv (--guess constant tries the constant torque that \
                 lands nearest to x = 100, which converges for few bodies)"
            ),
        }
        .context("no usable initial guess (the guess flight does not land)")?;
        if guess
            .states
            .last()
            .is_some_and(|s| (s.x - 100.0).abs() > 50.0)
        {
            eprintln!(
                "oc: note: the initial guess lands at x = {:.1}",
                guess.states.last().map_or(0.0, |s| s.x)
            );
        }
        let spec = OcSpec {
            objective,
            beta: a.beta,
            rho: a.rho,
            turns,
            t_max: a.t_max,
            interval: a.interval,
            starts: a.starts,
            substeps: a.substeps,
            seed: a.seed,
            max_iter: a.max_iter,
            tol: a.tol,
            progress_every: 10,
            exact_hessian: !a.lbfgs,
            continuation: (a.continuation != 0.0).then(|| a.continuation.to_radians()),
            guess_is_solution: a
                .guess
                .as_ref()
                .is_some_and(|p| p.extension().is_some_and(|e| e == "csv")),
            target: None,
            start,
        };
        let (sol, log) = solve(&spec, &guess)?;
        let sh = &sol.shooting;
        let (rows, clearance) = flight_rows(sh, &sol.x, 10);
        let torques: Vec<f64> = (0..sh.intervals()).map(|k| sol.x[sh.torque(k)]).collect();
        let sim = SimSpec {
            beta: a.beta,
            rho: a.rho,
            x0: a.x0,
            theta0: a.theta0,
            schedule: Schedule(torques.clone()),
            substeps: a.substeps,
            unbounded: false,
        };
        // The solution from the start itself (glider simulate reduces θ0
        // beyond ±2π, which a start in flight is not).
        let replay = if from_rest {
            simulate::<f64>(&sim)?
        } else {
            simulate_from::<f64>(&sim, &start)?
        };
        let last = sh.state(&sol.x, sh.intervals());
        let policy = compare.as_ref().map(|f| PolicySummary {
            file: a
                .compare
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            outcome: f.outcome.clone(),
            t: f.t,
            e: f.e,
            x_t: f.x_t,
            theta_t_deg: f.theta_t_deg,
        });
        let summary = Summary {
            objective: objective.name(),
            beta: a.beta,
            rho: a.rho,
            x0: a.x0,
            theta0: a.theta0,
            y0: a.y0,
            u0: a.u0,
            v0: a.v0,
            w0: a.w0,
            t: sol.t,
            e: sol.e,
            turns: sol.turns,
            theta_t_deg: wrap_angle(last.theta).to_degrees(),
            status: sol.status.name(),
            iterations: sol.iterations,
            scaled_grid_iterations: sol.scaled_iterations,
            scaled_grid_t: sol.scaled_t,
            max_defect: sol.max_defect,
            replay_interval_defect: replay_defect(sh, &sol.x),
            min_ground_clearance: clearance,
            ground_margin: sh.ground_margin,
            wall_s: sol.wall_s,
            total_wall_s: clock.elapsed().as_secs_f64(),
            intervals: sh.intervals(),
            interval: a.interval,
            final_interval: sh.length(&sol.x, sh.intervals() - 1),
            substeps: a.substeps,
            t_max: a.t_max,
            open_loop_replay: OpenLoop {
                outcome: replay.outcome.name().into(),
                x_t: replay.end.x,
                theta_t_deg: wrap_angle(replay.end.theta).to_degrees(),
                t: replay.t,
                e: replay.energy,
            },
            solves: log,
            policy,
        };
        // A better solution of the same problem already in DIR (an earlier
        // run, another guess) is never replaced by a worse one.
        if let Some(old) = super::better_earlier(&a.out, &serde_json::to_value(&summary)?) {
            println!(
                "oc: {} already holds a better solution of the same problem: {old}; this run \
                 found T = {:.4}, E = {:.4} (N = {}): kept the earlier one",
                a.out.display(),
                summary.t,
                summary.e,
                summary.turns
            );
            return Ok(());
        }
        // Everything is computed: only now touch the output directory.
        std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
        let mut text = String::new();
        for t in &torques {
            text.push_str(&format!("{t:?}\n"));
        }
        trainer::fsio::write_output(&a.out.join("torques.txt"), text.as_bytes())?;
        let rows: Vec<Vec<f64>> = rows.iter().map(|r| r.to_vec()).collect();
        write_csv(
            &a.out.join("trajectory.csv"),
            "t,x,y,theta,u,v,w,tau,node",
            &rows,
        )?;
        trainer::fsio::write_output(
            &a.out.join("summary.json"),
            (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
        )?;
        for name in ["torques.txt", "trajectory.csv", "summary.json"] {
            trainer::fsio::wrote(&a.out.join(name));
        }
        let mut out = std::io::stdout();
        for l in &summary.solves {
            writeln!(out, "{l}")?;
        }
        writeln!(
            out,
            "OC {}: T = {:.4}, E = {:.4}, N = {} turns, {}, max defect {:.1e}, min clearance {:.3}, {:.1} s",
            objective.name(),
            sol.t,
            sol.e,
            sol.turns,
            sol.status.name(),
            sol.max_defect,
            clearance,
            sol.wall_s
        )?;
        if let Some(f) = &compare {
            let oc_curve = Curve {
                label: format!("OC: T = {:.2}, E = {:.3}", sol.t, sol.e),
                t: rows.iter().filter(|r| r[8] == 1.0).map(|r| r[0]).collect(),
                x: rows.iter().map(|r| r[1]).collect(),
                y: rows.iter().map(|r| r[2]).collect(),
                tau: rows.iter().filter(|r| r[8] == 1.0).map(|r| r[7]).collect(),
            };
            let rl = Curve {
                label: format!("RL: T = {:.2}, E = {:.3}", f.t, f.e),
                t: f.rows.iter().map(|r| r[0]).collect(),
                x: f.rows.iter().map(|r| r[1]).collect(),
                y: f.rows.iter().map(|r| r[2]).collect(),
                tau: f.rows.iter().map(|r| r[7]).collect(),
            };
            let fig = a.out.join("compare.svg");
            compare_svg(
                &[oc_curve, rl],
                &fig,
                &format!(
                    "{}-optimal OC vs policy, beta = {}, rho* = {}",
                    objective.name(),
                    a.beta,
                    a.rho
                ),
            )?;
            trainer::fsio::wrote(&fig);
            writeln!(
                out,
                "RL {}: T = {:.4}, E = {:.4} ({}, x_T = {:.3}, theta_T = {:.2} deg); RL above OC: T {:+.2}%, E {:+.2}%",
                a.compare.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
                f.t,
                f.e,
                f.outcome,
                f.x_t,
                f.theta_t_deg,
                100.0 * (f.t / sol.t - 1.0),
                100.0 * (f.e / sol.e - 1.0),
            )?;
        }
        Ok(())
    }

    fn robustness(a: &OcArgs) -> Result<()> {
        use rand::SeedableRng;
        if a.y0 != 0.0 || a.u0 != 0.0 || a.v0 != 0.0 || a.w0 != 0.0 {
            anyhow::bail!(
                "--robustness flies from rest: --y0, --u0, --v0 and --w0 are not supported"
            );
        }
        use trainer::oc::robust::{fly_policy, fly_schedule, lognormal_factors, spread, Landing};
        let schedule = Schedule::from_file(&a.out.join("torques.txt"))?.0;
        let policy_path = a
            .compare
            .as_ref()
            .context("--robustness needs --compare POLICY")?;
        let bytes = read_policy(policy_path)?;
        if a.draws == 0 {
            anyhow::bail!("--draws must be at least 1");
        }
        let mut rows = Vec::new();
        let mut report = Vec::new();
        for sigma in [0.0, 0.1, 0.2, 0.4] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.seed);
            let n = if sigma == 0.0 { 1 } else { a.draws };
            let (mut oc, mut rl): (Vec<Landing>, Vec<Landing>) = (Vec::new(), Vec::new());
            for d in 0..n {
                let f = if sigma == 0.0 {
                    [1.0; 6]
                } else {
                    lognormal_factors(&mut rng, sigma)
                };
                let o = fly_schedule(a.beta, a.rho, f, &schedule, a.substeps)
                    .context("open-loop flight refused its parameters")?;
                let p = fly_policy(bytes.as_bytes(), f).context("policy flight failed")?;
                for (who, l) in [(0.0, &o), (1.0, &p)] {
                    rows.push(vec![
                        sigma,
                        who,
                        d as f64,
                        l.x_t,
                        l.theta_t_deg,
                        l.t,
                        l.e,
                        f64::from(u8::from(l.outcome == glider_core::Outcome::Landed)),
                    ]);
                }
                oc.push(o);
                rl.push(p);
            }
            for (who, l) in [("OC open-loop", &oc), ("RL policy", &rl)] {
                let s = spread(l);
                report.push(format!(
                    "sigma {sigma:.1} {who:12}: n = {:3}, landed {:5.1}%, |x_T-100| <= 1: {:5.1}%, <= 5: {:5.1}%, median |x_T-100| {:8.3}, p90 {:8.3}, median |theta_T-45| {:6.2} deg",
                    s.n,
                    100.0 * s.landed,
                    100.0 * s.within_1,
                    100.0 * s.within_5,
                    s.median_dx,
                    s.p90_dx,
                    s.median_dtheta
                ));
            }
        }
        write_csv(
            &a.out.join("robustness.csv"),
            "sigma,policy,draw,x_t,theta_t_deg,T,E,landed",
            &rows,
        )?;
        trainer::fsio::wrote(&a.out.join("robustness.csv"));
        let mut out = std::io::stdout();
        for l in &report {
            writeln!(out, "{l}")?;
        }
        Ok(())
    }
}

/// The earlier solution in `dir` (its `summary.json`) if it solves the same
/// problem as `new` (a summary as JSON: objective, body, T bound, grid,
/// substeps), converged, has its torques and trajectory beside it, and has
/// a strictly lower objective (T for time, E for energy); in words.
#[cfg_attr(not(feature = "oc"), allow(dead_code))]
fn better_earlier(dir: &std::path::Path, new: &serde_json::Value) -> Option<String> {
    let text = trainer::fsio::read_text(&dir.join("summary.json"), trainer::fsio::MAX_CONFIG_BYTES)
        .ok()?;
    let old: serde_json::Value = serde_json::from_str(&text).ok()?;
    // The start: absent means the origin (summaries from before --x0).
    let start = |v: &serde_json::Value, k: &str| {
        v.get(k).and_then(serde_json::Value::as_f64).unwrap_or(0.0)
    };
    let same = ["objective", "beta", "rho", "interval", "substeps", "t_max"]
        .iter()
        .all(|k| old.get(k) == new.get(k))
        && ["x0", "theta0", "y0", "u0", "v0", "w0"]
            .iter()
            .all(|k| start(&old, k) == start(new, k));
    let solved = matches!(
        old.get("status")?.as_str()?,
        "Solve_Succeeded" | "Solved_To_Acceptable_Level"
    );
    let key = if new.get("objective")?.as_str()? == "time" {
        "T"
    } else {
        "E"
    };
    let (was, now) = (old.get(key)?.as_f64()?, new.get(key)?.as_f64()?);
    let files = dir.join("torques.txt").is_file()
        && (dir.join("trajectory.csv").is_file() || dir.join("trajectory.csv.gz").is_file());
    (same && solved && files && was < now).then(|| {
        format!(
            "{key} = {was:.4} (N = {})",
            old.get("turns")
                .and_then(serde_json::Value::as_i64)
                .unwrap_or(-1)
        )
    })
}

#[cfg(test)]
mod tests {
    use super::better_earlier;
    use serde_json::json;

    #[test]
    fn a_better_earlier_solution_of_the_same_problem_is_kept() {
        let dir = std::env::temp_dir().join(format!("glider-oc-keep-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let summary = |t: f64, status: &str, rho: f64| {
            json!({"objective": "time", "beta": 0.1, "rho": rho, "interval": 0.5,
                   "substeps": 100, "t_max": null, "T": t, "E": 99.0, "turns": 9,
                   "status": status})
        };
        std::fs::write(
            dir.join("summary.json"),
            summary(114.85, "Solve_Succeeded", 200.0).to_string(),
        )
        .unwrap();
        // Without its torques and trajectory the earlier one is not kept.
        assert_eq!(
            better_earlier(&dir, &summary(114.99, "Solve_Succeeded", 200.0)),
            None
        );
        std::fs::write(dir.join("torques.txt"), "0.1\n").unwrap();
        std::fs::write(dir.join("trajectory.csv.gz"), "").unwrap();
        let kept = better_earlier(&dir, &summary(114.99, "Solve_Succeeded", 200.0));
        assert_eq!(kept.as_deref(), Some("T = 114.8500 (N = 9)"));
        // A better new one, another body, or an earlier failure: replaced.
        assert_eq!(
            better_earlier(&dir, &summary(114.80, "Solve_Succeeded", 200.0)),
            None
        );
        assert_eq!(
            better_earlier(&dir, &summary(114.99, "Solve_Succeeded", 100.0)),
            None
        );
        std::fs::write(
            dir.join("summary.json"),
            summary(114.85, "Maximum_Iterations_Exceeded", 200.0).to_string(),
        )
        .unwrap();
        assert_eq!(
            better_earlier(&dir, &summary(114.99, "Solve_Succeeded", 200.0)),
            None
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

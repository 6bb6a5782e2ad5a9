//! `glider sweep oc`: the optimal-control optimum of every problem of the
//! plan, each solved by `glider oc` (IPOPT; cargo feature `oc`) in its own
//! directory `DIR/oc/NAME/`, so that `glider sweep collect` can set each
//! cell's policy beside the best landing the same simulator allows.
//!
//! The problems ([`problems`]), for every (objective, β, ρ*) of the plan:
//!
//! - `time-bB-rR`: the fastest landing;
//! - `energy-bB-rR`: the cheapest landing with T free;
//! - `CELL-at-T` for each energy cell: the cheapest landing no later than
//!   that cell's policy lands (`--t-max T`), the yardstick at the policy's
//!   own T (it waits until the cell's policy is there).
//!
//! The list depends on the plan alone, so problem K is the same whenever it
//! is asked for (`glider sweep oc --index K`, a Slurm array task).
//!
//! Each solve starts from a guess ([`Guess`]): the finished policy of the
//! same problem if its flight lands within [`GUESS_LANDS_WITHIN`] of
//! x = 100, else the other objective's policy of the same body if that one
//! does, else whichever of the two is there (own first), else the constant
//! torque that lands nearest x = 100. The problem's own policy, where there
//! is one, is always `--compare`d, so its summary holds the policy's T and
//! E. `glider oc --turns auto` walks over the turn
//! counts from the guess's and keeps the best valid solution, and never
//! replaces a better earlier one in its directory.
//!
//! A solve that fails from the policy's flight (a heavy body's many-turn
//! flight leads IPOPT's scaled-grid phase to its iteration limit on every
//! turn count) is tried once more from the **nearest solved optimum** of the
//! same objective ([`neighbour`]: the least |ln I − ln I'| with I = β·ρ*,
//! then |ln β − ln β'|; a bounded problem's own body's free optimum first),
//! its `trajectory.csv` as the guess, so that the θ_T continuation walks
//! from a converged flight of a similar body — a continuation in I. That
//! fallback is recorded in `oc/NAME.fallback.json` (its guess and the first
//! solve's error) and in the log. The sweep talks to `glider oc` through
//! its command line only, as it does to `glider train`.

use super::cell::{last_error, state, take_lock, CellState};
use super::plan::{Objective, Plan};
use super::SweepError;
use crate::fsio::{read_text, MAX_CONFIG_BYTES};
use serde::{Deserialize, Serialize};
use std::fs::OpenOptions;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The sweep's optimal-control directory, inside the sweep directory.
pub const OC_DIR: &str = "oc";
/// A problem's record of a solve that needed the neighbour's guess
/// (`oc/NAME.fallback.json`).
pub const FALLBACK_SUFFIX: &str = ".fallback.json";
/// A problem's record of a failed solve, beside its directory
/// (`oc/NAME.failed.json`).
pub const FAILED_SUFFIX: &str = ".failed.json";

/// How near x = 100 (in x) a policy's flight from the origin must land to
/// be preferred as the guess: the perch's tolerance. A flight that lands
/// far from the target (a do-nothing policy, an overshoot) leads IPOPT to
/// a poor local optimum or none.
pub const GUESS_LANDS_WITHIN: f64 = 1.0;

/// Where a solve starts from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Guess {
    /// The flight of this policy of the same problem (relative to the sweep
    /// directory): `--compare` it too.
    SamePolicy(String),
    /// The flight of this policy of the other objective of the same body.
    OtherPolicy(String),
    /// The constant torque that lands nearest x = 100.
    Constant,
    /// An earlier optimum's `trajectory.csv` (a [`neighbour`]'s).
    Solution(String),
}

/// One optimal-control problem of the sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OcProblem {
    /// Its directory's name under `oc/`.
    pub name: String,
    /// What is minimised.
    pub objective: Objective,
    /// β.
    pub beta: f64,
    /// ρ*.
    pub rho: f64,
    /// The bound on T (the cell's policy's T for `…-at-T`, once it is
    /// there).
    pub t_max: Option<f64>,
    /// The cell whose policy's T bounds it (`…-at-T`).
    pub cell: Option<usize>,
    /// Where the solve starts.
    pub guess: Guess,
    /// The problem's own policy (relative to the sweep directory), when its
    /// cell has finished: `--compare`d.
    pub compare: Option<String>,
}

impl OcProblem {
    /// The policy `glider oc` draws the optimum beside: [`OcProblem::compare`],
    /// else the problem's own policy when it is the guess.
    pub fn compared(&self) -> Option<&str> {
        self.compare.as_deref().or(match &self.guess {
            Guess::SamePolicy(f) => Some(f.as_str()),
            _ => None,
        })
    }
}

/// The name of the free problem of (`objective`, β, ρ*).
pub fn free_name(objective: Objective, beta: f64, rho: f64) -> String {
    format!("{}-b{beta}-r{rho}", objective.name())
}

/// The name of the problem bounded by cell `cell_name`'s T.
pub fn at_t_name(cell_name: &str) -> String {
    format!("{cell_name}-at-T")
}

fn other(o: Objective) -> Objective {
    match o {
        Objective::Time => Objective::Energy,
        Objective::Energy => Objective::Time,
    }
}

/// A number of the policy's deterministic flight from the origin, from the
/// JSON report beside it (`eval_f64.FIELD`).
fn policy_eval(dir: &Path, policy: &str, field: &str) -> Option<f64> {
    let p = dir.join(policy).with_extension("json");
    let text = read_text(&p, MAX_CONFIG_BYTES).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["eval_f64"][field].as_f64().filter(|t| t.is_finite())
}

/// The policy's deterministic T from the origin (`eval_f64.t`).
fn policy_t(dir: &Path, policy: &str) -> Option<f64> {
    policy_eval(dir, policy, "t").filter(|t| *t > 0.0)
}

/// Whether the policy's flight from the origin lands within
/// [`GUESS_LANDS_WITHIN`] of x = 100 (`eval_f64.x_t`).
fn lands_near_target(dir: &Path, policy: &str) -> bool {
    policy_eval(dir, policy, "x_t").is_some_and(|x| (x - 100.0).abs() <= GUESS_LANDS_WITHIN)
}

/// The problems of `plan`, in plan order: the free problems of each body
/// and objective first, then the bounded one of each energy cell; their
/// guesses and bounds as the files in `dir` stand now.
pub fn problems(dir: &Path, plan: &Plan) -> Vec<OcProblem> {
    let finished = |o: Objective, beta: f64, rho: f64| {
        plan.cells
            .iter()
            .filter(|c| c.objective == o && c.beta == beta && c.rho == rho)
            .find(|c| state(dir, c) == CellState::Finished)
            .map(|c| c.policy.clone())
    };
    let guess = |o: Objective, beta: f64, rho: f64| {
        let own = finished(o, beta, rho);
        let theirs = finished(other(o), beta, rho);
        let lands = |p: &str| lands_near_target(dir, p);
        match (own, theirs) {
            (Some(p), _) if lands(&p) => Guess::SamePolicy(p),
            (_, Some(q)) if lands(&q) => Guess::OtherPolicy(q),
            (Some(p), _) => Guess::SamePolicy(p),
            (None, Some(q)) => Guess::OtherPolicy(q),
            (None, None) => Guess::Constant,
        }
    };
    let mut out: Vec<OcProblem> = Vec::new();
    for c in &plan.cells {
        let name = free_name(c.objective, c.beta, c.rho);
        if out.iter().all(|p| p.name != name) {
            out.push(OcProblem {
                name,
                objective: c.objective,
                beta: c.beta,
                rho: c.rho,
                t_max: None,
                cell: None,
                guess: guess(c.objective, c.beta, c.rho),
                compare: finished(c.objective, c.beta, c.rho),
            });
        }
    }
    for c in plan
        .cells
        .iter()
        .filter(|c| c.objective == Objective::Energy)
    {
        let t_max = (state(dir, c) == CellState::Finished)
            .then(|| policy_t(dir, &c.policy))
            .flatten();
        out.push(OcProblem {
            name: at_t_name(&c.name),
            objective: Objective::Energy,
            beta: c.beta,
            rho: c.rho,
            t_max,
            cell: Some(c.index),
            guess: Guess::SamePolicy(c.policy.clone()),
            compare: Some(c.policy.clone()),
        });
    }
    out
}

/// Settings passed to every `glider oc` solve.
#[derive(Clone, Debug, Default)]
pub struct OcOptions {
    /// `--max-iter` (IPOPT iterations per solve), if set.
    pub max_iter: Option<u32>,
    /// `--substeps` (RK4 substeps per interval), if set (tests; the
    /// policies fly the simulator's 100).
    pub substeps: Option<u32>,
    /// `--interval` (the torque grid), if set (tests; the policies fly 0.5).
    pub interval: Option<f64>,
    /// Solve again the problems that failed before.
    pub retry_failed: bool,
    /// Only problem K of [`problems`] (a Slurm array task), if set.
    pub index: Option<usize>,
}

/// Where a problem stands, from its files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum OcState {
    /// Not solved yet.
    Pending,
    /// Solved: `glider oc` wrote its summary (whose IPOPT status may still
    /// be a failure it kept as the best found).
    Solved,
    /// The solve failed: the last error line of its log.
    Failed {
        /// `glider oc`'s exit code.
        exit_code: i32,
        /// Its last `error:` line.
        error: String,
    },
}

/// The state of problem `name` in the sweep directory `dir`.
pub fn oc_state(dir: &Path, name: &str) -> OcState {
    let d = dir.join(OC_DIR);
    if d.join(name).join("summary.json").is_file() {
        return OcState::Solved;
    }
    match read_text(&d.join(format!("{name}{FAILED_SUFFIX}")), MAX_CONFIG_BYTES) {
        Ok(t) => serde_json::from_str(&t).unwrap_or(OcState::Failed {
            exit_code: -1,
            error: "its failed.json does not parse".into(),
        }),
        Err(_) => OcState::Pending,
    }
}

/// The arguments of `glider oc` for problem `p`.
pub fn oc_args(p: &OcProblem, o: &OcOptions) -> Vec<String> {
    let mut a: Vec<String> = vec![
        "oc".into(),
        "--objective".into(),
        p.objective.name().into(),
        "--beta".into(),
        p.beta.to_string(),
        "--rho".into(),
        p.rho.to_string(),
        "--turns".into(),
        "auto".into(),
    ];
    if let Some(t) = p.t_max {
        a.extend(["--t-max".into(), t.to_string()]);
    }
    // Without --guess, glider oc starts from the --compare'd policy.
    match &p.guess {
        Guess::SamePolicy(_) => {}
        Guess::OtherPolicy(f) | Guess::Solution(f) => a.extend(["--guess".into(), f.clone()]),
        Guess::Constant => a.extend(["--guess".into(), "constant".into()]),
    }
    if let Some(c) = p.compared() {
        a.extend(["--compare".into(), c.to_string()]);
    }
    if let Some(m) = o.max_iter {
        a.extend(["--max-iter".into(), m.to_string()]);
    }
    if let Some(s) = o.substeps {
        a.extend(["--substeps".into(), s.to_string()]);
    }
    if let Some(i) = o.interval {
        a.extend(["--interval".into(), i.to_string()]);
    }
    a.extend(["--out".into(), format!("{OC_DIR}/{}", p.name)]);
    a
}

/// What [`solve_all`] did.
#[derive(Clone, Debug, Default)]
pub struct OcReport {
    /// Problems solved before this call.
    pub already: usize,
    /// Problems solved now.
    pub solved: Vec<String>,
    /// Problems that failed now, with why.
    pub failed: Vec<String>,
    /// Problems that failed before and were not retried.
    pub skipped_failed: Vec<String>,
    /// Bounded problems whose cell has no policy yet.
    pub waiting: Vec<String>,
    /// Problems in the list (or 1 with an index).
    pub total: usize,
}

/// Solves, one at a time with the `glider` executable `exe`, every problem
/// of `plan` in `dir` (or only problem `o.index`) not solved yet (and, with
/// `retry_failed`, those that failed; a bounded problem whose cell has no
/// policy yet waits); `progress` sees each problem's name before its solve. Each
/// solve's output is appended to `oc/NAME.log`; a failed one is recorded in
/// `oc/NAME.failed.json` and the others go on.
///
/// # Errors
/// I/O, or the executable cannot be started.
pub fn solve_all(
    dir: &Path,
    plan: &Plan,
    exe: &Path,
    o: &OcOptions,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<OcReport, SweepError> {
    let root = dir.join(OC_DIR);
    std::fs::create_dir_all(&root).map_err(|e| SweepError::io(&root, e))?;
    let all_problems = problems(dir, plan);
    let todo: Vec<OcProblem> = match o.index {
        Some(k) => vec![all_problems.get(k).cloned().ok_or_else(|| {
            SweepError::Invalid(format!(
                "problem index {k} is out of range: the plan has {} problems (0 … {})",
                all_problems.len(),
                all_problems.len().saturating_sub(1)
            ))
        })?],
        None => all_problems.clone(),
    };
    let mut r = OcReport {
        total: todo.len(),
        ..OcReport::default()
    };
    for (k, p) in todo.iter().enumerate() {
        if p.cell.is_some() && p.t_max.is_none() {
            r.waiting.push(p.name.clone());
            continue;
        }
        match oc_state(dir, &p.name) {
            OcState::Solved => {
                r.already += 1;
                continue;
            }
            OcState::Failed { .. } if !o.retry_failed => {
                r.skipped_failed.push(p.name.clone());
                continue;
            }
            _ => {}
        }
        progress(k, todo.len(), &p.name);
        match solve_one(dir, p, &all_problems, exe, o)? {
            Ok(()) => r.solved.push(p.name.clone()),
            Err(why) => r.failed.push(format!("{}: {why}", p.name)),
        }
    }
    Ok(r)
}

/// One solve of `p` (then, if it fails, one from its [`neighbour`]'s
/// optimum): `Ok(Err(why))` for a solve that failed (recorded).
fn solve_one(
    dir: &Path,
    p: &OcProblem,
    all: &[OcProblem],
    exe: &Path,
    o: &OcOptions,
) -> Result<Result<(), String>, SweepError> {
    let root = dir.join(OC_DIR);
    // Held until the solve has ended.
    let Some(_lock) = take_lock(&root.join(format!("{}.lock", p.name)))? else {
        return Ok(Err(
            "is being solved by another process (its .lock is held)".into(),
        ));
    };
    let failed: PathBuf = root.join(format!("{}{FAILED_SUFFIX}", p.name));
    // A retry of a problem that failed from its own guess goes straight to
    // the neighbour's optimum, where there is one.
    let failed_before = match oc_state(dir, &p.name) {
        OcState::Failed { error, .. } => Some(error),
        _ => None,
    };
    if failed.exists() {
        std::fs::remove_file(&failed).map_err(|e| SweepError::io(&failed, e))?;
    }
    let log_path = root.join(format!("{}.log", p.name));
    let run = |args: &[String]| -> Result<std::process::ExitStatus, SweepError> {
        let mut log = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| SweepError::io(&log_path, e))?;
        writeln!(log, "== glider {}", args.join(" ")).map_err(|e| SweepError::io(&log_path, e))?;
        let err_log = log.try_clone().map_err(|e| SweepError::io(&log_path, e))?;
        Command::new(exe)
            .args(args)
            .current_dir(dir)
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err_log)
            .status()
            .map_err(|e| SweepError::Invalid(format!("cannot start {}: {e}", exe.display())))
    };
    let near = neighbour(dir, all, p);
    let mut first_error = failed_before.clone().filter(|_| near.is_some());
    let mut status = None;
    if first_error.is_none() {
        let s = run(&oc_args(p, o))?;
        if s.success() && oc_state(dir, &p.name) == OcState::Solved {
            return Ok(Ok(()));
        }
        first_error = Some(last_error(&log_path));
        status = Some(s);
    }
    if let (Some((name, traj)), Some(first_error)) = (near, first_error) {
        // The neighbour's flight replaces the problem's own guess (its own
        // policy stays --compare'd).
        let from_neighbour = OcProblem {
            guess: Guess::Solution(traj.clone()),
            compare: p.compared().map(str::to_string),
            ..p.clone()
        };
        let s = run(&oc_args(&from_neighbour, o))?;
        let solved = s.success() && oc_state(dir, &p.name) == OcState::Solved;
        status = Some(s);
        if solved {
            let fb = Fallback {
                guess: traj,
                neighbour: name,
                first_error,
            };
            let path = root.join(format!("{}{FALLBACK_SUFFIX}", p.name));
            let text = serde_json::to_string_pretty(&fb).unwrap_or_default() + "\n";
            crate::fsio::write_atomic(&path, text.as_bytes())
                .map_err(|e| SweepError::io(&path, e))?;
            return Ok(Ok(()));
        }
    }
    let exit_code = status.and_then(|s| s.code()).unwrap_or(-1);
    let error = last_error(&log_path);
    let st = OcState::Failed {
        exit_code,
        error: error.clone(),
    };
    let text = serde_json::to_string_pretty(&st).unwrap_or_default() + "\n";
    crate::fsio::write_atomic(&failed, text.as_bytes()).map_err(|e| SweepError::io(&failed, e))?;
    Ok(Err(format!(
        "glider oc failed (exit code {exit_code}): {error} (see {})",
        log_path.display()
    )))
}

/// A problem's result as `summary.json` of the sweep shows it (each cell's
/// `oc`, `oc_at_t`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OcResult {
    /// The problem's directory under `oc/`.
    pub problem: String,
    /// Landing time of the solution.
    #[serde(rename = "T")]
    pub t: f64,
    /// Its energy.
    #[serde(rename = "E")]
    pub e: f64,
    /// Whole turns N (θ_T = 45° + N·360°).
    pub turns: i64,
    /// IPOPT's status of the solve kept.
    pub status: String,
    /// The bound on T, if any.
    pub t_max: Option<f64>,
    /// The neighbour problem whose optimum was the guess, where the solve
    /// from the problem's own guess failed ([`Fallback`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub guess_from: Option<String>,
}

impl OcResult {
    /// Whether IPOPT converged (`Solve_Succeeded` or
    /// `Solved_To_Acceptable_Level`).
    pub fn valid(&self) -> bool {
        matches!(
            self.status.as_str(),
            "Solve_Succeeded" | "Solved_To_Acceptable_Level"
        )
    }
}

/// The result of problem `name` in `dir`, if it was solved and its summary
/// reads.
pub fn read_result(dir: &Path, name: &str) -> Option<OcResult> {
    let p = dir.join(OC_DIR).join(name).join("summary.json");
    let text = read_text(&p, MAX_CONFIG_BYTES).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(OcResult {
        problem: name.to_string(),
        t: v["T"].as_f64()?,
        e: v["E"].as_f64()?,
        turns: v["turns"].as_i64()?,
        status: v["status"].as_str()?.to_string(),
        t_max: v["t_max"].as_f64(),
        guess_from: read_fallback(dir, name).map(|f| f.neighbour),
    })
}

/// What `oc/NAME.fallback.json` records: the solve from the problem's own
/// guess failed, the one from a neighbour's optimum did not.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fallback {
    /// The guess the problem was solved from (relative to the sweep
    /// directory): a neighbour's `trajectory.csv`.
    pub guess: String,
    /// The neighbour problem.
    pub neighbour: String,
    /// The first solve's last `error:` line.
    pub first_error: String,
}

/// The fallback record of problem `name`, if it was solved from a
/// neighbour's optimum.
pub fn read_fallback(dir: &Path, name: &str) -> Option<Fallback> {
    let p = dir.join(OC_DIR).join(format!("{name}{FALLBACK_SUFFIX}"));
    serde_json::from_str(&read_text(&p, MAX_CONFIG_BYTES).ok()?).ok()
}

/// The nearest solved optimum to `p` among the free problems of the same
/// objective in `all` whose directory in `dir` holds a converged solution
/// with its `trajectory.csv`: the least |ln I − ln I'| (I = β·ρ*), then
/// |ln β − ln β'|, then the first in plan order; never `p` itself. Returns
/// the neighbour's name and the path of its trajectory (relative to `dir`).
pub fn neighbour(dir: &Path, all: &[OcProblem], p: &OcProblem) -> Option<(String, String)> {
    let ln_i = |q: &OcProblem| (q.beta * q.rho).ln();
    let key = |q: &OcProblem| ((ln_i(q) - ln_i(p)).abs(), (q.beta.ln() - p.beta.ln()).abs());
    all.iter()
        .filter(|q| q.objective == p.objective && q.t_max.is_none() && q.cell.is_none())
        .filter(|q| q.name != p.name)
        .filter(|q| read_result(dir, &q.name).is_some_and(|r| r.valid()))
        .filter(|q| {
            dir.join(OC_DIR)
                .join(&q.name)
                .join("trajectory.csv")
                .is_file()
        })
        .min_by(|a, b| {
            key(a)
                .partial_cmp(&key(b))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .map(|q| {
            (
                q.name.clone(),
                format!("{OC_DIR}/{}/trajectory.csv", q.name),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem(objective: Objective, beta: f64, rho: f64, t_max: Option<f64>) -> OcProblem {
        OcProblem {
            name: if t_max.is_some() {
                format!("cell-{beta}-{rho}-at-T")
            } else {
                free_name(objective, beta, rho)
            },
            objective,
            beta,
            rho,
            t_max,
            cell: t_max.map(|_| 0),
            guess: Guess::Constant,
            compare: None,
        }
    }

    fn solved(dir: &Path, name: &str, status: &str, trajectory: bool) {
        let d = dir.join(OC_DIR).join(name);
        std::fs::create_dir_all(&d).unwrap();
        let s = serde_json::json!({"T": 150.0, "E": 1.0, "turns": 12, "status": status});
        std::fs::write(d.join("summary.json"), s.to_string()).unwrap();
        if trajectory {
            std::fs::write(d.join("trajectory.csv"), "t,x\n").unwrap();
        }
    }

    #[test]
    fn the_neighbour_is_the_nearest_converged_optimum_in_i_then_beta() {
        let dir = std::env::temp_dir().join(format!("glider-oc-neighbour-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let e = Objective::Energy;
        // I = 40 (the failing one), and candidates at I = 40, 20, 80.
        let p = problem(e, 0.2, 200.0, None);
        let same_i = problem(e, 0.1, 400.0, None);
        let same_i_far_beta = problem(e, 0.025, 1600.0, None);
        let lighter = problem(e, 0.1, 200.0, None);
        let time_same_i = problem(Objective::Time, 0.1, 400.0, None);
        let unconverged = problem(e, 0.4, 100.0, None);
        let all = vec![
            lighter.clone(),
            same_i_far_beta.clone(),
            p.clone(),
            same_i.clone(),
            time_same_i.clone(),
            unconverged.clone(),
        ];
        assert_eq!(neighbour(&dir, &all, &p), None, "nothing solved yet");
        solved(&dir, &lighter.name, "Solve_Succeeded", true);
        solved(&dir, &time_same_i.name, "Solve_Succeeded", true);
        solved(&dir, &unconverged.name, "Maximum_Iterations_Exceeded", true);
        // Only the lighter body qualifies (the time optimum is another
        // objective, the same-I energy one did not converge).
        let n = neighbour(&dir, &all, &p).unwrap();
        assert_eq!(n.0, lighter.name);
        assert_eq!(n.1, format!("oc/{}/trajectory.csv", lighter.name));
        // Equal I: the nearer β wins over the farther one, whatever the order.
        solved(&dir, &same_i_far_beta.name, "Solve_Succeeded", true);
        assert_eq!(neighbour(&dir, &all, &p).unwrap().0, same_i_far_beta.name);
        solved(&dir, &same_i.name, "Solved_To_Acceptable_Level", false);
        assert_eq!(
            neighbour(&dir, &all, &p).unwrap().0,
            same_i_far_beta.name,
            "a solution without its trajectory is no guess"
        );
        std::fs::write(
            dir.join(OC_DIR).join(&same_i.name).join("trajectory.csv"),
            "t\n",
        )
        .unwrap();
        assert_eq!(neighbour(&dir, &all, &p).unwrap().0, same_i.name);
        // Never the problem itself; a bounded problem takes its own body's
        // free optimum first.
        solved(&dir, &p.name, "Solve_Succeeded", true);
        assert_eq!(neighbour(&dir, &all, &p).unwrap().0, same_i.name);
        let at_t = problem(e, 0.2, 200.0, Some(140.0));
        assert_eq!(neighbour(&dir, &all, &at_t).unwrap().0, p.name);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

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
//! replaces a better earlier one in its directory. The sweep talks to
//! `glider oc` through its command line only, as it does to `glider train`.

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
        Guess::OtherPolicy(f) => a.extend(["--guess".into(), f.clone()]),
        Guess::Constant => a.extend(["--guess".into(), "constant".into()]),
    }
    if let Some(c) = p.compare.as_ref().or(match &p.guess {
        Guess::SamePolicy(f) => Some(f),
        _ => None,
    }) {
        a.extend(["--compare".into(), c.clone()]);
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
    let all = problems(dir, plan);
    let todo: Vec<OcProblem> = match o.index {
        Some(k) => vec![all.get(k).cloned().ok_or_else(|| {
            SweepError::Invalid(format!(
                "problem index {k} is out of range: the plan has {} problems (0 … {})",
                all.len(),
                all.len().saturating_sub(1)
            ))
        })?],
        None => all,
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
        match solve_one(dir, p, exe, o)? {
            Ok(()) => r.solved.push(p.name.clone()),
            Err(why) => r.failed.push(format!("{}: {why}", p.name)),
        }
    }
    Ok(r)
}

/// One solve of `p`: `Ok(Err(why))` for a solve that failed (recorded).
fn solve_one(
    dir: &Path,
    p: &OcProblem,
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
    if failed.exists() {
        std::fs::remove_file(&failed).map_err(|e| SweepError::io(&failed, e))?;
    }
    let args = oc_args(p, o);
    let log_path = root.join(format!("{}.log", p.name));
    let mut log = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| SweepError::io(&log_path, e))?;
    writeln!(log, "== glider {}", args.join(" ")).map_err(|e| SweepError::io(&log_path, e))?;
    let err_log = log.try_clone().map_err(|e| SweepError::io(&log_path, e))?;
    let status = Command::new(exe)
        .args(&args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err_log)
        .status()
        .map_err(|e| SweepError::Invalid(format!("cannot start {}: {e}", exe.display())))?;
    if status.success() && oc_state(dir, &p.name) == OcState::Solved {
        return Ok(Ok(()));
    }
    let (exit_code, error) = (status.code().unwrap_or(-1), last_error(&log_path));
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
    })
}

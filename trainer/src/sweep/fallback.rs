//! The built-in fallbacks of `glider sweep run`: a finished cell whose
//! policy does not land within 0.1 of x = 100 and 1° of 45° from the origin
//! (the sweep's tolerance) is trained again, in this order, from
//!
//! 1. **`other-objective`**: the same body's policy of the other objective,
//!    once that cell is solved (`glider train --init-policy`; the light
//!    bodies' time task and the energy task learn from it where they fail
//!    from a random network, results/sweep-retry);
//! 2. **`continuation`**: the solved cell of the same objective nearest in
//!    I = β·ρ* along the grid's row or column (same β or same ρ*), carried
//!    over in steps of at most √2 in I, each an off-grid body trained from
//!    the step before (one step of 2 is too far for a loaded policy,
//!    results/sweep-retry's chains);
//! 3. **`seed`**: another seed (the cell's + [`SEED_OFFSET`]) from a random
//!    network.
//!
//! Each kind is tried at most once per cell, when its source exists; every
//! attempt trains with the cell's own budget and config in
//! `cells/NAME/attempts/K-KIND/` and is recorded in `cells/NAME/attempts.json`
//! with its outcome and wall-clock, so the cell's reported cost is the sum
//! of its attempts'. The first attempt within tolerance becomes the cell's
//! result ([`chosen_policy`]); the plan's own policy file is never replaced.

use super::cell::{run_as, state, CellState};
use super::plan::{flag_value, Cell, Objective, Plan};
use super::SweepError;
use crate::fsio::{read_text, write_atomic, MAX_CONFIG_BYTES};
use crate::robustness::report::{TOL_THETA_DEG, TOL_X};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The record of a cell's fallback attempts, in its run directory.
pub const ATTEMPTS_FILE: &str = "attempts.json";
/// The `seed` fallback's seed: the cell's plus this.
pub const SEED_OFFSET: u64 = 1000;
/// The largest factor in I of one continuation step.
pub const MAX_STEP: f64 = std::f64::consts::SQRT_2;

/// What a fallback starts from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// The same body's solved policy of the other objective.
    OtherObjective,
    /// The nearest solved cell of the same objective, in steps of ≤ √2 in I.
    Continuation,
    /// Another seed, from a random network.
    Seed,
}

impl Kind {
    /// The order they are tried in.
    pub const ORDER: [Kind; 3] = [Kind::OtherObjective, Kind::Continuation, Kind::Seed];

    /// `other-objective`, `continuation`, `seed`.
    pub fn name(self) -> &'static str {
        match self {
            Kind::OtherObjective => "other-objective",
            Kind::Continuation => "continuation",
            Kind::Seed => "seed",
        }
    }
}

/// One training of a fallback (a continuation has one per step).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// The fallback it belongs to.
    pub kind: Kind,
    /// Its directory's name under `attempts/`: `K-KIND` (`K-continuation-S`
    /// for step S of a continuation).
    pub name: String,
    /// The policy it started from (relative to the sweep directory), if any.
    pub init_policy: Option<String>,
    /// The body trained (a continuation's intermediate steps are off the
    /// grid).
    pub beta: f64,
    /// ρ* of the body trained.
    pub rho: f64,
    /// Its seed.
    pub seed: u64,
    /// Its run directory, relative to the sweep directory.
    pub run_dir: String,
    /// Its policy file, relative to the sweep directory.
    pub policy: String,
    /// Whether this training is on the cell's own body (the last step).
    pub on_cell: bool,
    /// The exported policy lands within tolerance from the origin (on the
    /// cell's body only).
    pub within_tolerance: Option<bool>,
    /// x_T of its origin flight.
    #[serde(rename = "x_T")]
    pub x_t: Option<f64>,
    /// θ_T of its origin flight, degrees.
    #[serde(rename = "theta_T")]
    pub theta_t: Option<f64>,
    /// Wall-clock seconds of the training.
    pub wall_s: Option<f64>,
    /// Why it failed, if its training failed.
    pub error: Option<String>,
    /// Whether it has run (a fallback's trainings are recorded before the
    /// first starts, so that a killed continuation resumes at its step).
    #[serde(default)]
    pub done: bool,
}

/// `attempts.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Attempts {
    /// Every training, in the order run.
    pub attempts: Vec<Attempt>,
    /// The index of the attempt that became the cell's result, if any.
    pub chosen: Option<usize>,
}

impl Attempts {
    /// The record in `dir` of `cell` (empty if none or unreadable).
    pub fn load(dir: &Path, cell: &Cell) -> Self {
        read_text(
            &dir.join(&cell.run_dir).join(ATTEMPTS_FILE),
            MAX_CONFIG_BYTES,
        )
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
    }

    fn save(&self, dir: &Path, cell: &Cell) -> Result<(), SweepError> {
        let p = dir.join(&cell.run_dir).join(ATTEMPTS_FILE);
        let text = serde_json::to_string_pretty(self).unwrap_or_default() + "\n";
        write_atomic(&p, text.as_bytes()).map_err(|e| SweepError::io(&p, e))
    }

    /// Whether a fallback of `kind` was tried.
    pub fn tried(&self, kind: Kind) -> bool {
        self.attempts.iter().any(|a| a.kind == kind)
    }

    /// Wall-clock seconds of every attempt.
    pub fn wall_s(&self) -> f64 {
        self.attempts.iter().filter_map(|a| a.wall_s).sum()
    }
}

/// The origin flight recorded in a policy's JSON report: (x_T, θ_T, wall s).
fn report(dir: &Path, policy: &str) -> Option<(f64, f64, Option<f64>)> {
    let p = dir.join(policy).with_extension("json");
    let v: serde_json::Value = serde_json::from_str(&read_text(&p, MAX_CONFIG_BYTES).ok()?).ok()?;
    let f = &v["eval_f64"];
    Some((
        f["x_t"].as_f64()?,
        f["theta_t_deg"].as_f64()?,
        v["wall_s"].as_f64(),
    ))
}

/// Whether the policy at `policy` (relative to `dir`) lands within the
/// sweep's tolerance from the origin, by its JSON report.
pub fn within(dir: &Path, policy: &str) -> Option<bool> {
    let (x, th, _) = report(dir, policy)?;
    Some(glider_core::lands_within(x, th, TOL_X, TOL_THETA_DEG))
}

/// The cell's result policy (relative to `dir`): its own if within
/// tolerance, else the chosen fallback's; `None` if unsolved.
pub fn chosen_policy(dir: &Path, cell: &Cell) -> Option<String> {
    if state(dir, cell) != CellState::Finished {
        return None;
    }
    if within(dir, &cell.policy) == Some(true) {
        return Some(cell.policy.clone());
    }
    let a = Attempts::load(dir, cell);
    a.chosen
        .and_then(|k| a.attempts.get(k))
        .map(|a| a.policy.clone())
}

/// The attempt trainings of the next untried fallback of `cell` whose
/// source is solved now, in order (a continuation has one per step).
pub fn next_fallback(dir: &Path, plan: &Plan, cell: &Cell) -> Option<Vec<Attempt>> {
    next_after(dir, plan, cell, &Attempts::load(dir, cell))
}

fn next_after(dir: &Path, plan: &Plan, cell: &Cell, done: &Attempts) -> Option<Vec<Attempt>> {
    let k0 = done.attempts.len();
    let base = |kind: Kind, name: String, init: Option<String>, rho: f64, seed: u64, on_cell| {
        let run_dir = format!("{}/attempts/{name}", cell.run_dir);
        Attempt {
            kind,
            policy: format!("{run_dir}/{}.policy", cell.name),
            run_dir,
            name,
            init_policy: init,
            beta: cell.beta,
            rho,
            seed,
            on_cell,
            within_tolerance: None,
            x_t: None,
            theta_t: None,
            wall_s: None,
            error: None,
            done: false,
        }
    };
    for kind in Kind::ORDER {
        if done.tried(kind) {
            continue;
        }
        match kind {
            Kind::OtherObjective => {
                let other = plan.cells.iter().find(|c| {
                    c.objective != cell.objective
                        && c.beta == cell.beta
                        && c.rho == cell.rho
                        && c.seed == cell.seed
                });
                if let Some(p) = other.and_then(|c| chosen_policy(dir, c)) {
                    let name = format!("{k0}-{}", kind.name());
                    return Some(vec![base(kind, name, Some(p), cell.rho, cell.seed, true)]);
                }
            }
            Kind::Continuation => {
                let i = cell.beta * cell.rho;
                // Along the row (same β): steps in ρ*; the column (same ρ*)
                // would step β, which changes the body's shape: the row only.
                let src = plan
                    .cells
                    .iter()
                    .filter(|c| {
                        c.objective == cell.objective
                            && c.seed == cell.seed
                            && c.beta == cell.beta
                            && c.index != cell.index
                    })
                    .filter_map(|c| chosen_policy(dir, c).map(|p| (c, p)))
                    .min_by(|(a, _), (b, _)| {
                        let d = |c: &Cell| ((c.beta * c.rho) / i).ln().abs();
                        d(a).total_cmp(&d(b)).then(a.rho.total_cmp(&b.rho))
                    });
                if let Some((c, p)) = src {
                    let ratio = cell.rho / c.rho;
                    let n = (ratio.ln().abs() / MAX_STEP.ln() - 1e-9).ceil().max(1.0) as usize;
                    let mut out = Vec::with_capacity(n);
                    let mut init = p;
                    for s in 1..=n {
                        let rho = if s == n {
                            cell.rho
                        } else {
                            let r = c.rho * ratio.powf(s as f64 / n as f64);
                            (r * 1e4).round() / 1e4
                        };
                        let name = format!("{k0}-{}-{s}", kind.name());
                        let a = base(kind, name, Some(init), rho, cell.seed, s == n);
                        init = a.policy.clone();
                        out.push(a);
                    }
                    return Some(out);
                }
            }
            Kind::Seed => {
                let name = format!("{k0}-{}", kind.name());
                let seed = cell.seed + SEED_OFFSET;
                return Some(vec![base(kind, name, None, cell.rho, seed, true)]);
            }
        }
    }
    None
}

/// The `glider train` arguments of attempt `a` of `cell`: the cell's, with
/// the attempt's body, seed, run directory, policy and starting policy.
pub fn attempt_args(cell: &Cell, a: &Attempt) -> Vec<String> {
    let replaced = ["--rho", "--seed", "--run-dir", "--out", "--init-policy"];
    let mut out = Vec::with_capacity(cell.args.len() + 4);
    let mut it = cell.args.iter();
    while let Some(x) = it.next() {
        if replaced.contains(&x.as_str()) {
            it.next();
        } else if !replaced
            .iter()
            .any(|f| x.strip_prefix(f).is_some_and(|r| r.starts_with('=')))
        {
            out.push(x.clone());
        }
    }
    out.extend([
        "--rho".into(),
        a.rho.to_string(),
        "--seed".into(),
        a.seed.to_string(),
        "--run-dir".into(),
        a.run_dir.clone(),
        "--out".into(),
        a.policy.clone(),
    ]);
    if let Some(p) = &a.init_policy {
        out.extend(["--init-policy".into(), p.clone()]);
    }
    debug_assert!(flag_value(&out, "--objective").is_some());
    out
}

/// Trains attempt `a` of `cell` (a no-op if its policy is there: a run
/// killed after the training and before the record resumes here) and fills
/// in its outcome.
///
/// # Errors
/// I/O; a failed training is recorded in the attempt.
fn train(
    dir: &Path,
    cell: &Cell,
    mut a: Attempt,
    threads: usize,
    exe: &Path,
) -> Result<Attempt, SweepError> {
    let as_cell = Cell {
        run_dir: a.run_dir.clone(),
        policy: a.policy.clone(),
        args: attempt_args(cell, &a),
        rho: a.rho,
        seed: a.seed,
        ..cell.clone()
    };
    match run_as(dir, &as_cell, threads, exe) {
        Ok(_) => {}
        Err(SweepError::Cell { why, .. }) => a.error = Some(why),
        Err(e) => return Err(e),
    }
    if let Some((x, th, wall)) = report(dir, &a.policy) {
        a.x_t = Some(x);
        a.theta_t = Some(th);
        a.wall_s = wall;
        if a.on_cell {
            a.within_tolerance = Some(glider_core::lands_within(x, th, TOL_X, TOL_THETA_DEG));
        }
    }
    a.done = true;
    Ok(a)
}

/// What the fallbacks of one call did.
#[derive(Clone, Debug, Default)]
pub struct FallbackReport {
    /// Trainings run (continuation steps count one each).
    pub trainings: usize,
    /// Cells that a fallback solved, with the kind.
    pub solved: Vec<String>,
    /// Cells still unsolved after every applicable fallback.
    pub unsolved: Vec<String>,
}

/// The cells' order of the fallback pass: time before energy, then lighter
/// I first (a solved light cell is the next heavier one's continuation
/// source), then the plan's order.
fn order(plan: &Plan) -> Vec<&Cell> {
    let mut v: Vec<&Cell> = plan.cells.iter().collect();
    v.sort_by(|a, b| {
        let o = |c: &Cell| u8::from(c.objective == Objective::Energy);
        o(a).cmp(&o(b))
            .then((a.beta * a.rho).total_cmp(&(b.beta * b.rho)))
            .then(a.index.cmp(&b.index))
    });
    v
}

/// Runs the fallbacks of every finished, unsolved cell of `plan` in `dir`
/// with the `glider` executable `exe` and `threads` threads, sweeping the
/// cells until no fallback is left that could run; `progress` sees each
/// training (cell, attempt) before it starts.
///
/// # Errors
/// I/O; a training that fails is recorded in its attempt, not an error.
pub fn run_fallbacks(
    dir: &Path,
    plan: &Plan,
    exe: &Path,
    threads: usize,
    progress: &mut dyn FnMut(&Cell, &Attempt),
) -> Result<FallbackReport, SweepError> {
    let mut r = FallbackReport::default();
    loop {
        let mut ran = false;
        for cell in order(plan) {
            if state(dir, cell) != CellState::Finished || chosen_policy(dir, cell).is_some() {
                continue;
            }
            let mut rec = Attempts::load(dir, cell);
            if rec.attempts.iter().all(|a| a.done) {
                let Some(steps) = next_after(dir, plan, cell, &rec) else {
                    continue;
                };
                rec.attempts.extend(steps);
                rec.save(dir, cell)?;
            }
            ran = true;
            while let Some(k) = rec.attempts.iter().position(|a| !a.done) {
                let a = rec.attempts[k].clone();
                progress(cell, &a);
                r.trainings += 1;
                let a = train(dir, cell, a, threads, exe)?;
                let failed = a.error.is_some();
                let solved = a.within_tolerance == Some(true);
                let kind = a.kind;
                rec.attempts[k] = a;
                if solved {
                    rec.chosen = Some(k);
                }
                if failed {
                    // The later steps of a continuation cannot start.
                    for b in rec.attempts.iter_mut().skip(k + 1) {
                        if !b.done && b.kind == kind {
                            b.done = true;
                            b.error = Some("an earlier step failed".into());
                        }
                    }
                }
                rec.save(dir, cell)?;
            }
            if let Some(k) = rec.chosen {
                r.solved
                    .push(format!("{} ({})", cell.name, rec.attempts[k].kind.name()));
            }
        }
        if !ran {
            break;
        }
    }
    r.unsolved = plan
        .cells
        .iter()
        .filter(|c| state(dir, c) == CellState::Finished && chosen_policy(dir, c).is_none())
        .map(|c| c.name.clone())
        .collect();
    Ok(r)
}

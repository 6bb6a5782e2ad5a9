//! `glider sweep collect`: flies every finished cell's policy
//! deterministically from the origin and from held-out starts, classifies
//! its flight pattern, and writes `DIR/summary.{md,json}`, `DIR/phase.svg`
//! and one flight figure per cell (`cells/NAME/flight.{csv,svg}`).
use super::cell::{state, CellState};
use super::fallback::{chosen_policy, Attempts};
use super::oc::{at_t_name, free_name, oc_state, read_result, OcResult, OcState};
use super::pattern::{classify, Pattern, Verdict};
use super::plan::{Objective, Plan};
use crate::flight::eval::{fly, read_policy, Precision};
use crate::fsio::{read_text, MAX_CONFIG_BYTES};
use crate::robustness::report::{TOL_THETA_DEG, TOL_X};
use crate::robustness::{Condition, StartSet, Study};
use serde::Serialize;
use std::path::Path;

/// The seed of the held-out starts: `glider robustness`'s default
/// (`--seed 1000003`), so `glider robustness --starts train --flights N
/// --sigma 0` flies the same starts.
pub const HELD_OUT_SEED: u64 = 1_000_003;
/// Held-out flights per cell by default.
pub const HELD_OUT_FLIGHTS: u64 = 100;

/// The held-out starts' result of one cell.
#[derive(Clone, Debug, Serialize)]
pub struct HeldOut {
    /// `train` (the training start distribution, drawn with the seed).
    pub starts: String,
    /// Its seed.
    pub seed: u64,
    /// Flights.
    pub flights: u64,
    /// Fraction of them within 0.1 of x = 100 and 1° of 45°.
    pub within_tolerance: f64,
}

/// One cell of the summary.
#[derive(Clone, Debug, Serialize)]
pub struct CellSummary {
    /// Its index.
    pub index: usize,
    /// Its name.
    pub name: String,
    /// `time` or `energy`.
    pub objective: Objective,
    /// β.
    pub beta: f64,
    /// ρ*.
    pub rho: f64,
    /// I = ρ*·β.
    #[serde(rename = "I")]
    pub i: f64,
    /// Seed.
    pub seed: u64,
    /// `pending`, `started`, `finished`, `failed`.
    pub status: String,
    /// Why it failed or could not be flown.
    pub error: Option<String>,
    /// The deterministic flight from the origin landed within 0.1 and 1°.
    pub within_tolerance: Option<bool>,
    /// Its outcome.
    pub outcome: Option<String>,
    /// x_T.
    #[serde(rename = "x_T")]
    pub x_t: Option<f64>,
    /// θ_T in degrees.
    #[serde(rename = "theta_T")]
    pub theta_t: Option<f64>,
    /// T.
    #[serde(rename = "T")]
    pub t: Option<f64>,
    /// E.
    #[serde(rename = "E")]
    pub e: Option<f64>,
    /// The flight pattern of that flight.
    pub pattern: Option<Pattern>,
    /// The classifier's features and half verdicts.
    pub pattern_detail: Option<Verdict>,
    /// The held-out starts.
    pub held_out: Option<HeldOut>,
    /// Environment steps trained (from the policy's JSON).
    pub env_steps: Option<u64>,
    /// Wall-clock seconds of the training (from the policy's JSON).
    pub wall_s: Option<f64>,
    /// Threads the training used (from the policy's JSON).
    pub threads: Option<u64>,
    /// The optimum of the cell's problem (`glider sweep oc`: time, or
    /// energy with T free), if solved; null where there is no solution.
    pub oc: Option<OcResult>,
    /// Energy cells: the optimum with T bounded by the policy's own T.
    pub oc_at_t: Option<OcResult>,
    /// Why the cell's problem has no solution (`glider oc`'s last error
    /// line), if its solve failed.
    pub oc_error: Option<String>,
    /// The policy's cost over the optimum's, where the policy lands within
    /// tolerance and the optimum is valid: T / T_oc (time), E / E_oc with T
    /// free (energy).
    pub rl_over_oc: Option<f64>,
    /// Energy cells: E / E_oc at the policy's own T.
    pub rl_over_oc_at_t: Option<f64>,
    /// Whose policy the figures are of: `plan` (the cell's own training) or
    /// the name of the fallback attempt that reached the tolerance
    /// (`glider sweep run`'s fallbacks, `attempts.json`).
    pub result: Option<String>,
    /// The cell's fallback trainings, in order.
    pub attempts: Vec<super::fallback::Attempt>,
    /// Wall-clock seconds of the cell's own training and all its attempts.
    pub wall_s_total: Option<f64>,
}

/// The whole summary (`summary.json`).
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Cells in the plan.
    pub planned: usize,
    /// Cells finished and flown.
    pub finished: usize,
    /// Finished cells within the tolerance.
    pub within_tolerance: usize,
    /// Names of the cells not finished (pending or started).
    pub missing: Vec<String>,
    /// Names of the failed cells (training failed or the policy cannot be flown).
    pub failed: Vec<String>,
    /// Cells whose own problem has a valid optimum (`oc`, IPOPT converged).
    pub oc_valid: usize,
    /// The per-cell budget.
    pub budget: super::plan::Budget,
    /// Every cell of the plan.
    pub cells: Vec<CellSummary>,
}

/// Options of `collect`.
#[derive(Clone, Copy, Debug)]
pub struct CollectOptions {
    /// Held-out flights per cell (0: none).
    pub held_out_flights: u64,
}

fn policy_json(path: &Path) -> Option<serde_json::Value> {
    let text = read_text(&path.with_extension("json"), MAX_CONFIG_BYTES).ok()?;
    serde_json::from_str(&text).ok()
}

/// The flight's rows as `write_csv` writes them, gzip-compressed (no name,
/// no time stamp: the same bytes for the same flight), to `path`.
fn write_csv_gz(path: &Path, header: &str, rows: &[Vec<f64>]) -> Result<(), String> {
    use std::io::Write as _;
    let text = crate::flight::simulate::csv_text(header, rows);
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    enc.write_all(text.as_bytes()).map_err(|e| e.to_string())?;
    let bytes = enc.finish().map_err(|e| e.to_string())?;
    crate::fsio::write_output(path, &bytes).map_err(|e| e.to_string())
}

fn fly_cell(
    dir: &Path,
    s: &mut CellSummary,
    policy: &str,
    opts: CollectOptions,
) -> Result<(), String> {
    let path = dir.join(policy);
    let bytes = read_policy(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let f = fly(bytes.as_bytes(), 0.0, 0.0, Precision::F64).map_err(|e| e.to_string())?;
    let v = classify(&f.rows);
    let run = path.parent().unwrap_or(dir);
    let csv = run.join("flight.csv");
    let header = crate::plot::flight::COLUMNS.join(",");
    let gz = run.join("flight.csv.gz");
    if gz.is_file() && !csv.exists() {
        // A results directory keeps its larger flights compressed
        // (scripts/lean-results.sh): write the compressed twin, not a
        // plain copy beside it (the figure reads either).
        write_csv_gz(&gz, &header, &f.rows)?;
    } else {
        crate::flight::simulate::write_csv(&csv, &header, &f.rows).map_err(|e| e.to_string())?;
    }
    let title = format!(
        "{} (beta {}, rho* {}): {} x_T {:.3}, theta_T {:.2}°, T {:.2}, E {:.3}, {}",
        s.objective.name(),
        s.beta,
        s.rho,
        f.outcome,
        f.x_t,
        f.theta_t_deg,
        f.t,
        f.e,
        v.pattern.name()
    );
    crate::plot::trajectory_svg(&csv, &run.join("flight.svg"), &title)
        .map_err(|e| e.to_string())?;
    s.within_tolerance = Some(f.within(TOL_X, TOL_THETA_DEG));
    s.outcome = Some(f.outcome.clone());
    s.x_t = Some(f.x_t);
    s.theta_t = Some(f.theta_t_deg);
    s.t = Some(f.t);
    s.e = Some(f.e);
    s.pattern = Some(v.pattern);
    s.pattern_detail = Some(v);
    if let Some(j) = policy_json(&path) {
        s.env_steps = j["env_steps"].as_u64();
        s.wall_s = j["wall_s"].as_f64();
        s.threads = j["config"]["threads"].as_u64();
    }
    if opts.held_out_flights > 0 {
        let study = Study {
            conditions: vec![Condition::model_noise(0.0)],
            flights: opts.held_out_flights,
            starts: StartSet::Train,
            seed: HELD_OUT_SEED,
            precision: Precision::F64,
        };
        let r =
            crate::robustness::run(bytes.as_bytes(), &study, &|| {}).map_err(|e| e.to_string())?;
        let within = r
            .flights
            .iter()
            .filter(|f| {
                f.outcome == "landed"
                    && (f.x_t - 100.0).abs() <= TOL_X
                    && (f.theta_t_deg - 45.0).abs() <= TOL_THETA_DEG
            })
            .count();
        s.held_out = Some(HeldOut {
            starts: "train".into(),
            seed: HELD_OUT_SEED,
            flights: opts.held_out_flights,
            within_tolerance: within as f64 / r.flights.len().max(1) as f64,
        });
    }
    Ok(())
}

/// Flies and classifies every finished cell of `plan` in `dir`; cells not
/// finished, failed, or whose policy cannot be flown are reported in the
/// summary, never an error.
pub fn collect(dir: &Path, plan: &Plan, opts: CollectOptions) -> Summary {
    let mut cells = Vec::with_capacity(plan.cells.len());
    let (mut missing, mut failed) = (Vec::new(), Vec::new());
    for c in &plan.cells {
        let st = state(dir, c);
        let mut s = CellSummary {
            index: c.index,
            name: c.name.clone(),
            objective: c.objective,
            beta: c.beta,
            rho: c.rho,
            i: c.beta * c.rho,
            seed: c.seed,
            status: st.name().into(),
            error: None,
            within_tolerance: None,
            outcome: None,
            x_t: None,
            theta_t: None,
            t: None,
            e: None,
            pattern: None,
            pattern_detail: None,
            held_out: None,
            env_steps: None,
            wall_s: None,
            threads: None,
            oc: None,
            oc_at_t: None,
            oc_error: None,
            rl_over_oc: None,
            rl_over_oc_at_t: None,
            result: None,
            attempts: Vec::new(),
            wall_s_total: None,
        };
        match st {
            CellState::Finished => {
                let rec = Attempts::load(dir, c);
                let policy = chosen_policy(dir, c).unwrap_or_else(|| c.policy.clone());
                s.result = Some(if policy == c.policy {
                    "plan".into()
                } else {
                    rec.attempts
                        .iter()
                        .find(|a| a.policy == policy)
                        .map_or_else(|| policy.clone(), |a| a.name.clone())
                });
                let own_wall = policy_json(&dir.join(&c.policy)).and_then(|j| j["wall_s"].as_f64());
                s.wall_s_total = own_wall.map(|w| w + rec.wall_s());
                s.attempts = rec.attempts;
                if let Err(e) = fly_cell(dir, &mut s, &policy, opts) {
                    s.status = "failed".into();
                    s.error = Some(format!("cannot fly the policy: {e}"));
                    failed.push(c.name.clone());
                }
            }
            CellState::Failed(why) => {
                s.error = Some(why);
                failed.push(c.name.clone());
            }
            CellState::Pending | CellState::Started => missing.push(c.name.clone()),
        }
        add_oc(dir, &mut s);
        cells.push(s);
    }
    let finished = cells.iter().filter(|c| c.status == "finished").count();
    let within = cells
        .iter()
        .filter(|c| c.within_tolerance == Some(true))
        .count();
    let oc_valid = cells
        .iter()
        .filter(|c| c.oc.as_ref().is_some_and(OcResult::valid))
        .count();
    Summary {
        planned: plan.cells.len(),
        finished,
        within_tolerance: within,
        missing,
        failed,
        oc_valid,
        budget: plan.budget.clone(),
        cells,
    }
}

/// The cell's optima (`glider sweep oc`'s results in `dir/oc/`) and the
/// policy's ratios to them.
fn add_oc(dir: &Path, s: &mut CellSummary) {
    let free = free_name(s.objective, s.beta, s.rho);
    s.oc = read_result(dir, &free);
    if s.oc.is_none() {
        if let OcState::Failed { exit_code, error } = oc_state(dir, &free) {
            s.oc_error = Some(format!("exit code {exit_code}: {error}"));
        }
    }
    if s.objective == Objective::Energy {
        s.oc_at_t = read_result(dir, &at_t_name(&s.name));
    }
    let ratio = |policy: Option<f64>, oc: &Option<OcResult>, time: bool| {
        let oc = oc.as_ref().filter(|o| o.valid())?;
        let (p, o) = (policy?, if time { oc.t } else { oc.e });
        (p.is_finite() && o > 0.0).then(|| p / o)
    };
    // A flight that misses the landing has no comparable cost: its T or E
    // is that of another task (a landing short of x = 100, or a tumble).
    let time = s.objective == Objective::Time;
    let cost = match s.within_tolerance {
        Some(true) if time => s.t,
        Some(true) => s.e,
        _ => None,
    };
    s.rl_over_oc = ratio(cost, &s.oc, time);
    if !time {
        s.rl_over_oc_at_t = ratio(cost, &s.oc_at_t, false);
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.digits$}"))
}

/// The summary as Markdown: the counts, then one table row per cell.
pub fn markdown(s: &Summary) -> String {
    let mut m = String::from("# Sweep summary\n\n");
    m += &format!(
        "{} of {} cells finished; {} land within {} of x = 100 and {}° of 45° (deterministic flight from the origin).\n",
        s.finished, s.planned, s.within_tolerance, TOL_X, TOL_THETA_DEG
    );
    if !s.missing.is_empty() {
        m += &format!(
            "\nNot finished ({}): {}\n",
            s.missing.len(),
            s.missing.join(", ")
        );
    }
    if !s.failed.is_empty() {
        m += &format!("\nFailed ({}): {}\n", s.failed.len(), s.failed.join(", "));
    }
    m += &format!(
        "\n{} of {} cells have a valid optimum of their problem (`glider sweep oc`); OC: T of the \
         fastest landing (time) or E of the cheapest with T free (energy), RL/OC the policy's T or E over it; \
         at T: the cheapest landing no later than the policy's.\n",
        s.oc_valid, s.planned
    );
    m += "\n| # | objective | β | ρ* | I | seed | status | within | x_T | θ_T | T | E | pattern | held-out within | steps | wall s | result (attempts) | wall s, all attempts | OC | RL/OC | OC E at T | RL/OC at T |\n";
    m += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for c in &s.cells {
        let oc = |o: &Option<OcResult>, time: bool| match o {
            Some(r) if r.valid() => format!("{:.4}", if time { r.t } else { r.e }),
            Some(r) => format!("({})", r.status),
            None => "–".into(),
        };
        let time = c.objective == Objective::Time;
        m += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.index,
            c.objective.name(),
            c.beta,
            c.rho,
            c.i,
            c.seed,
            match &c.error {
                Some(e) => format!("{} ({})", c.status, e.replace('|', "/")),
                None => c.status.clone(),
            },
            c.within_tolerance
                .map_or("–", |w| if w { "yes" } else { "no" }),
            opt(c.x_t, 3),
            opt(c.theta_t, 2),
            opt(c.t, 2),
            opt(c.e, 3),
            c.pattern.map_or("–", Pattern::name),
            c.held_out.as_ref().map_or("–".into(), |h| format!(
                "{:.0}% of {}",
                100.0 * h.within_tolerance,
                h.flights
            )),
            c.env_steps.map_or("–".into(), |v| v.to_string()),
            opt(c.wall_s, 0),
            c.result.as_ref().map_or("–".into(), |r| format!(
                "{r} ({})",
                c.attempts.len()
            )),
            opt(c.wall_s_total, 0),
            match (&c.oc, &c.oc_error) {
                (None, Some(e)) => format!("failed ({})", e.replace('|', "/")),
                _ => oc(&c.oc, time),
            },
            opt(c.rl_over_oc, 3),
            if time { "".into() } else { oc(&c.oc_at_t, false) },
            opt(c.rl_over_oc_at_t, 3),
        );
    }
    m
}

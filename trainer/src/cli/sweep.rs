//! `glider sweep plan|cell|run|slurm|collect`: the paper's (ρ*, β) study
//! (section 4, Fig. 3) on this machine or as a Slurm job array.
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use std::io::Write;
use std::path::PathBuf;
use trainer::algos::racer::Config;
use trainer::fsio::{read_text, MAX_CONFIG_BYTES};
use trainer::sweep::collect::{CollectOptions, HELD_OUT_FLIGHTS};
use trainer::sweep::plan::{
    parse_list, parse_num, parse_objective, Budget, Grid, Plan, CONFIG_FILE, ENERGY_CONFIG_FILE,
    INIT_POLICY_FILE, TIME_CONFIG_FILE,
};
use trainer::sweep::report::write_summary;
use trainer::sweep::run::{run_all, RunOptions};
use trainer::sweep::slurm::{write_scripts, SlurmOptions};
use trainer::sweep::{cell, pattern};

/// The (ρ*, β) study: plan, run locally or on Slurm, collect.
#[derive(Debug, Args)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: SweepCommand,
}

#[derive(Debug, Subcommand)]
enum SweepCommand {
    /// Write DIR/plan.toml: one numbered `glider train` cell per (objective, β, ρ*, seed).
    Plan(PlanArgs),
    /// Run one cell (resume it from its checkpoint; a finished cell is a no-op).
    Cell(CellArgs),
    /// Run every unfinished cell on this machine, J at a time.
    Run(RunArgs),
    /// Write DIR/sweep.sbatch (a job array) and DIR/collect.sbatch, print the sbatch commands.
    Slurm(SlurmArgs),
    /// Fly every finished cell, classify the flight patterns, write DIR/summary.{md,json} and DIR/phase.svg.
    Collect(CollectArgs),
    /// Classify the flight pattern of policy files (deterministic flight from the origin).
    Pattern(PatternArgs),
    /// Solve every cell's optimal-control problem with `glider oc` (IPOPT; a
    /// glider built with `--features oc`) into DIR/oc/: time, energy with T
    /// free, energy no later than each energy cell's policy; resumable.
    Oc(OcArgs),
}

#[derive(Debug, Args)]
struct OcArgs {
    /// The sweep directory.
    #[arg(long)]
    dir: PathBuf,
    /// Only problem K of the list (`--list`); a Slurm array task takes
    /// `$SLURM_ARRAY_TASK_ID` with `--index slurm`.
    #[arg(long)]
    index: Option<String>,
    /// Print the problems, their guesses and where they stand; solve nothing.
    #[arg(long)]
    list: bool,
    /// Also solve again the problems whose solve failed before.
    #[arg(long)]
    retry_failed: bool,
    /// IPOPT iterations per solve (`glider oc --max-iter`) [default: glider oc's].
    #[arg(long)]
    max_iter: Option<u32>,
    /// RK4 substeps per interval (`glider oc --substeps`) [default: the
    /// simulator's 100, what the policies fly].
    #[arg(long)]
    substeps: Option<u32>,
    /// Control interval (`glider oc --interval`) [default: 0.5, the policies'].
    #[arg(long)]
    interval: Option<f64>,
}

#[derive(Debug, Args)]
struct PlanArgs {
    /// The sweep directory (created).
    #[arg(long)]
    dir: PathBuf,
    /// Density ratios ρ*, comma-separated.
    #[arg(long, default_value = "25,50,100,200,400,800")]
    rho: String,
    /// Aspect ratios β, comma-separated.
    #[arg(long, default_value = "0.025,0.05,0.1,0.2,0.4")]
    beta: String,
    /// Objectives, comma-separated (time, energy).
    #[arg(long, default_value = "time,energy")]
    objectives: String,
    /// Training seeds, comma-separated.
    #[arg(long, default_value = "1")]
    seeds: String,
    /// Environment steps per cell [default: glider train's, 3,600,000].
    #[arg(long, conflicts_with = "minutes")]
    steps: Option<u64>,
    /// Wall-clock minutes per cell (counted across resumes).
    #[arg(long)]
    minutes: Option<f64>,
    /// A training config TOML for every cell (copied to DIR/config.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// A training config TOML for the time-optimal cells instead of
    /// --config (copied to DIR/config-time.toml).
    #[arg(long)]
    time_config: Option<PathBuf>,
    /// A training config TOML for the energy-optimal cells instead of
    /// --config (copied to DIR/config-energy.toml), e.g. one with γ 0.99
    /// and a 2^17 memory, with which the energy task's landings perch.
    #[arg(long)]
    energy_config: Option<PathBuf>,
    /// Pin the threads of every cell (else chosen when a cell starts).
    #[arg(long)]
    threads: Option<usize>,
    /// A policy file every cell starts from (`glider train --init-policy`,
    /// copied to DIR/init.policy), e.g. a neighbouring body's for cells
    /// that fail from a random network.
    #[arg(long, value_name = "FILE")]
    init_policy: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct CellArgs {
    /// The sweep directory.
    #[arg(long)]
    dir: PathBuf,
    /// The cell [default: $SLURM_ARRAY_TASK_ID].
    #[arg(long)]
    index: Option<usize>,
    /// Threads of a cell that starts [default: the plan's, else
    /// $SLURM_CPUS_PER_TASK, else the cores]; a resumed cell keeps its own.
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Debug, Args)]
struct RunArgs {
    /// The sweep directory.
    #[arg(long)]
    dir: PathBuf,
    /// Cells at a time (threads per cell: cores / J).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Cores to share [default: all of this machine's].
    #[arg(long)]
    cores: Option<usize>,
    /// Also retry cells whose training failed in an earlier run.
    #[arg(long)]
    retry_failed: bool,
    /// Do not train the cells outside the tolerance again (the fallbacks:
    /// the other objective's policy, a continuation from the nearest solved
    /// cell, another seed; docs/sweep.md).
    #[arg(long)]
    no_fallbacks: bool,
}

#[derive(Debug, Args)]
struct SlurmArgs {
    /// The sweep directory.
    #[arg(long)]
    dir: PathBuf,
    /// Partition of the jobs.
    #[arg(long)]
    partition: Option<String>,
    /// Time limit of each array task.
    #[arg(long, default_value = "01:00:00")]
    time: String,
    /// CPUs of each task (the threads of its cell).
    #[arg(long, default_value_t = 2)]
    cpus_per_task: usize,
    /// At most this many tasks at once [default: all cells].
    #[arg(long)]
    max_parallel: Option<usize>,
    /// Time limit of the fallback job (every fallback training, one after
    /// another).
    #[arg(long, default_value = "1-00:00:00")]
    fallback_time: String,
}

#[derive(Debug, Args)]
struct CollectArgs {
    /// The sweep directory.
    #[arg(long)]
    dir: PathBuf,
    /// Held-out flights per cell from the training start distribution
    /// (`glider robustness --starts train`'s default seed); 0: none.
    #[arg(long, default_value_t = HELD_OUT_FLIGHTS)]
    held_out_flights: u64,
}

#[derive(Debug, Args)]
struct PatternArgs {
    /// Policy files (each flown deterministically from the origin).
    #[arg(required_unless_present = "flight")]
    policies: Vec<PathBuf>,
    /// A flight CSV `t,x,y,theta,u,v,w,tau` to classify as it is (e.g.
    /// `glider simulate`'s output); repeatable.
    #[arg(long)]
    flight: Vec<PathBuf>,
    /// Print the features as JSON.
    #[arg(long)]
    json: bool,
}

fn exe() -> Result<PathBuf> {
    std::env::current_exe().context("cannot find the glider executable")
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn plan(a: PlanArgs) -> Result<()> {
    let grid = Grid {
        objectives: parse_list("objectives", &a.objectives, parse_objective)?,
        beta: parse_list("beta", &a.beta, |v| parse_num("beta", v))?,
        rho: parse_list("rho", &a.rho, |v| parse_num("rho", v))?,
        seeds: parse_list("seeds", &a.seeds, |v| parse_num("seeds", v))?,
    };
    grid.check()?;
    if a.steps == Some(0) {
        bail!("--steps must be at least 1");
    }
    if a.minutes.is_some_and(|m| !(m.is_finite() && m > 0.0)) {
        bail!("--minutes must be finite and positive");
    }
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    // Each config is checked as `glider train` would, before anything is
    // written; a cell without a config file of its own trains with the
    // defaults.
    let read_config = |p: &Option<PathBuf>| -> Result<Option<(String, Config)>> {
        let Some(p) = p else { return Ok(None) };
        let text = read_text(p, MAX_CONFIG_BYTES)?;
        let cfg: Config = toml::from_str(&text).map_err(|e: toml::de::Error| {
            anyhow::anyhow!("config {}: {}", p.display(), e.message())
        })?;
        cfg.validate()
            .with_context(|| format!("config {}", p.display()))?;
        Ok(Some((text, cfg)))
    };
    let common = read_config(&a.config)?;
    let time = read_config(&a.time_config)?;
    let energy = read_config(&a.energy_config)?;
    if let Some(s) = a.steps {
        let default = Config::default();
        for own in [&time, &energy] {
            let cfg = own
                .as_ref()
                .or(common.as_ref())
                .map_or(&default, |(_, c)| c);
            if s <= cfg.shared.warmup_steps as u64 {
                bail!(
                    "--steps {s} is not more than warmup_steps ({}): training would not start",
                    cfg.shared.warmup_steps
                );
            }
        }
    }
    let config_text = common.map(|(t, _)| t);
    let time_text = time.map(|(t, _)| t);
    let energy_text = energy.map(|(t, _)| t);
    // The init policy must decode (its fit to the cells' network is
    // checked when a cell starts).
    let init = match &a.init_policy {
        Some(p) => {
            let bytes = trainer::fsio::read_regular(p, trainer::fsio::MAX_POLICY_BYTES)?;
            policy_runtime::PolicyView::from_bytes(&bytes)
                .map_err(|e| anyhow::anyhow!("--init-policy {}: {e}", p.display()))?;
            Some(bytes)
        }
        None => None,
    };
    let mut configs: Vec<(&str, &[u8])> = Vec::new();
    for (file, text) in [
        (CONFIG_FILE, &config_text),
        (TIME_CONFIG_FILE, &time_text),
        (ENERGY_CONFIG_FILE, &energy_text),
    ] {
        if let Some(t) = text {
            configs.push((file, t.as_bytes()));
        }
    }
    if let Some(b) = &init {
        configs.push((INIT_POLICY_FILE, b));
    }
    let budget = Budget {
        steps: a.steps,
        minutes: a.minutes,
        config: config_text.as_ref().map(|_| CONFIG_FILE.to_string()),
        time_config: time_text.as_ref().map(|_| TIME_CONFIG_FILE.to_string()),
        energy_config: energy_text.as_ref().map(|_| ENERGY_CONFIG_FILE.to_string()),
        threads: a.threads,
        init_policy: init.as_ref().map(|_| INIT_POLICY_FILE.to_string()),
    };
    let plan = Plan::new(grid, budget)?;
    let wrote = plan.write(&a.dir, &configs)?;
    writeln!(
        std::io::stdout(),
        "{}/plan.toml: {} cells{}",
        a.dir.display(),
        plan.cells.len(),
        if wrote { "" } else { " (unchanged)" }
    )?;
    Ok(())
}

fn run_one(a: CellArgs) -> Result<()> {
    let index = match a.index {
        Some(i) => i,
        None => {
            let v = std::env::var("SLURM_ARRAY_TASK_ID")
                .map_err(|_| anyhow::anyhow!("no --index and SLURM_ARRAY_TASK_ID is not set"))?;
            v.trim()
                .parse()
                .map_err(|_| anyhow::anyhow!("SLURM_ARRAY_TASK_ID {v:?} is not a cell index"))?
        }
    };
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let plan = Plan::load(&a.dir)?;
    plan.cell(index)?;
    let threads = a
        .threads
        .or(plan.budget.threads)
        .or_else(|| {
            std::env::var("SLURM_CPUS_PER_TASK")
                .ok()?
                .trim()
                .parse()
                .ok()
        })
        .unwrap_or_else(cores);
    let ran = cell::run_cell(&a.dir, &plan, index, threads, &exe()?)?;
    let c = &plan.cells[index];
    writeln!(
        std::io::stdout(),
        "cell {index} {}: {}",
        c.name,
        match ran {
            cell::Ran::AlreadyFinished => "already finished",
            cell::Ran::Trained => "trained",
            cell::Ran::Resumed => "resumed and finished",
        }
    )?;
    Ok(())
}

fn run(a: RunArgs) -> Result<()> {
    if a.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    if a.cores == Some(0) {
        bail!("--cores must be at least 1");
    }
    let plan = Plan::load(&a.dir)?;
    let o = RunOptions {
        jobs: a.jobs,
        cores: a.cores.unwrap_or_else(cores),
        retry_failed: a.retry_failed,
        fallbacks: !a.no_fallbacks,
    };
    let r = run_all(&a.dir, &plan, &exe()?, o)?;
    let mut out = std::io::stdout();
    writeln!(
        out,
        "{}: {} of {} cells finished ({} this run)",
        a.dir.display(),
        r.already + r.trained,
        plan.cells.len(),
        r.trained
    )?;
    for f in &r.skipped_failed {
        writeln!(out, "skipped (failed before; --retry-failed to retry): {f}")?;
    }
    if let Some(f) = &r.fallbacks {
        writeln!(
            out,
            "fallbacks: {} trainings, {} cells solved by them{}; {} cells outside the tolerance{}",
            f.trainings,
            f.solved.len(),
            if f.solved.is_empty() {
                String::new()
            } else {
                format!(" ({})", f.solved.join(", "))
            },
            f.unsolved.len(),
            if f.unsolved.is_empty() {
                String::new()
            } else {
                format!(" ({})", f.unsolved.join(", "))
            }
        )?;
    }
    if !r.failed.is_empty() {
        bail!("{} cells failed: {}", r.failed.len(), r.failed.join("; "));
    }
    Ok(())
}

fn oc_cmd(a: OcArgs) -> Result<()> {
    use trainer::sweep::oc::{oc_state, problems, solve_all, Guess, OcOptions, OcState};
    let plan = Plan::load(&a.dir)?;
    let index = match a.index.as_deref() {
        None => None,
        Some("slurm") => {
            let v = std::env::var("SLURM_ARRAY_TASK_ID")
                .map_err(|_| anyhow::anyhow!("--index slurm: SLURM_ARRAY_TASK_ID is not set"))?;
            Some(
                v.trim().parse().map_err(|_| {
                    anyhow::anyhow!("SLURM_ARRAY_TASK_ID {v:?} is not a problem index")
                })?,
            )
        }
        Some(k) => Some(
            k.parse()
                .map_err(|_| anyhow::anyhow!("--index {k:?} is not a problem index or `slurm`"))?,
        ),
    };
    if a.max_iter == Some(0) {
        bail!("--max-iter must be at least 1");
    }
    if a.substeps == Some(0) {
        bail!("--substeps must be at least 1");
    }
    if a.interval.is_some_and(|i| !(i.is_finite() && i > 0.0)) {
        bail!("--interval must be finite and positive");
    }
    let mut out = std::io::stdout();
    if a.list {
        for (k, p) in problems(&a.dir, &plan).iter().enumerate() {
            let guess = match &p.guess {
                Guess::SamePolicy(f) => format!("policy {f}"),
                Guess::OtherPolicy(f) => format!("other objective's policy {f}"),
                Guess::Constant => "constant torque".into(),
                Guess::Solution(f) => format!("earlier optimum {f}"),
            };
            let st = match oc_state(&a.dir, &p.name) {
                _ if p.cell.is_some() && p.t_max.is_none() => "waits for its cell's policy".into(),
                OcState::Pending => "pending".to_string(),
                OcState::Solved => "solved".into(),
                OcState::Failed { exit_code, error } => format!("failed ({exit_code}: {error})"),
            };
            let bound = p.t_max.map_or(String::new(), |t| format!(", T <= {t:.4}"));
            writeln!(out, "{k} {}{bound}: from {guess}; {st}", p.name)?;
        }
        return Ok(());
    }
    if let Some(k) = index {
        let n = problems(&a.dir, &plan).len();
        if k >= n {
            bail!(
                "problem index {k} is out of range: the plan has {n} problems (0 … {})",
                n.saturating_sub(1)
            );
        }
    }
    if !cfg!(feature = "oc") {
        bail!(
            "this glider was built without optimal control, which `sweep oc` runs: rebuild with \
             `cargo build --release -p trainer --features oc` (needs IPOPT: apt-get install \
             coinor-libipopt-dev)"
        );
    }
    let o = OcOptions {
        max_iter: a.max_iter,
        substeps: a.substeps,
        interval: a.interval,
        retry_failed: a.retry_failed,
        index,
    };
    let r = solve_all(&a.dir, &plan, &exe()?, &o, &mut |k, n, name| {
        eprintln!("[{}/{n}] glider oc: {name}", k + 1);
    })?;
    writeln!(
        out,
        "{}: {} of {} problems solved ({} this run), {} waiting for their cell's policy",
        a.dir.display(),
        r.already + r.solved.len(),
        r.total,
        r.solved.len(),
        r.waiting.len()
    )?;
    for f in &r.skipped_failed {
        writeln!(out, "skipped (failed before; --retry-failed to retry): {f}")?;
    }
    if !r.failed.is_empty() {
        bail!("{} solves failed: {}", r.failed.len(), r.failed.join("; "));
    }
    Ok(())
}

fn slurm(a: SlurmArgs) -> Result<()> {
    let plan = Plan::load(&a.dir)?;
    let o = SlurmOptions {
        partition: a.partition,
        time: a.time,
        cpus_per_task: a.cpus_per_task,
        max_parallel: a.max_parallel.unwrap_or(plan.cells.len()),
        fallback_time: a.fallback_time,
    };
    let s = write_scripts(&a.dir, &plan, &exe()?, &o)?;
    let mut out = std::io::stdout();
    writeln!(
        out,
        "wrote {}, {} and {}; submit with:",
        s.sweep.display(),
        s.fallback.display(),
        s.collect.display()
    )?;
    for c in &s.commands {
        writeln!(out, "{c}")?;
    }
    writeln!(
        out,
        "then the optimal control of every cell ({}; a glider built with --features oc), and collect again:",
        s.oc.display()
    )?;
    for c in &s.oc_commands {
        writeln!(out, "{c}")?;
    }
    Ok(())
}

fn collect(a: CollectArgs) -> Result<()> {
    let plan = Plan::load(&a.dir)?;
    let s = write_summary(
        &a.dir,
        &plan,
        CollectOptions {
            held_out_flights: a.held_out_flights,
        },
    )?;
    writeln!(
        std::io::stdout(),
        "{}: {} of {} cells finished, {} within tolerance; {} not finished, {} failed; wrote summary.md, summary.json, phase.svg, oc-ratio.svg",
        a.dir.display(),
        s.finished,
        s.planned,
        s.within_tolerance,
        s.missing.len(),
        s.failed.len()
    )?;
    Ok(())
}

fn pattern_line(name: &str, v: &pattern::Verdict, json: bool) -> String {
    if json {
        return serde_json::json!({"policy": name, "verdict": v}).to_string();
    }
    let ft = &v.features;
    format!(
        "{name}: {} (glide share {:.2}, monotonicity {:.2}, w_cv {:.2}, w reversals {}, half turns {:.1}; tau_sd {:.2}; halves {} / {})",
        v.pattern.name(),
        ft.glide_share,
        ft.monotonicity,
        ft.w_cv,
        ft.w_reversals,
        ft.half_turns,
        ft.tau_sd,
        v.first_half.name(),
        v.second_half.name()
    )
}

fn pattern_cmd(a: PatternArgs) -> Result<()> {
    let mut out = std::io::stdout();
    for p in &a.policies {
        let bytes = trainer::flight::eval::read_policy(p)?;
        let f = trainer::flight::eval::fly(
            bytes.as_bytes(),
            0.0,
            0.0,
            trainer::flight::eval::Precision::F64,
        )?;
        let v = pattern::classify(&f.rows);
        writeln!(
            out,
            "{}",
            pattern_line(&p.display().to_string(), &v, a.json)
        )?;
    }
    for p in &a.flight {
        let t = trainer::plot::flight::Trajectory::read(p)
            .with_context(|| format!("{}: not a flight CSV", p.display()))?;
        let rows: Vec<Vec<f64>> = t.rows.iter().map(|r| r.to_vec()).collect();
        let v = pattern::classify(&rows);
        writeln!(
            out,
            "{}",
            pattern_line(&p.display().to_string(), &v, a.json)
        )?;
    }
    Ok(())
}

/// Runs `glider sweep`.
///
/// # Errors
/// Bad arguments or plan (before anything is written), a failed cell, I/O.
pub fn run_cli(a: SweepArgs) -> Result<()> {
    match a.command {
        SweepCommand::Plan(p) => plan(p),
        SweepCommand::Cell(c) => run_one(c),
        SweepCommand::Run(r) => run(r),
        SweepCommand::Slurm(s) => slurm(s),
        SweepCommand::Collect(c) => collect(c),
        SweepCommand::Pattern(p) => pattern_cmd(p),
        SweepCommand::Oc(o) => oc_cmd(o),
    }
}

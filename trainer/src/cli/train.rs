//! `glider train`: a thin layer over [`trainer::common::run`] — parses the
//! arguments, picks the algorithm, and shows the progress.
use anyhow::{bail, Result};
use clap::Args;
use glider_core::Objective;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use trainer::algos::{config_from_table, take_algo};
use trainer::common::checkpoint::peek_algorithm;
use trainer::common::run::{Fresh, Progress, Resume, Run, RunError, Trained};
use trainer::common::sensors::SensorSpec;
use trainer::common::{AlgoConfig, AlgoName, Algorithm};
use trainer::test_set::{test_figures, TestReport, TEST_FLIGHTS};

/// Train a policy with Racer / ReF-ER (paper section 3.1), or NAF or PPO
/// for the paper's comparison (section 4).
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// The algorithm: racer, naf or ppo [default: racer, or the config
    /// file's `algo`; on resume, the checkpoint's].
    #[arg(long)]
    pub algo: Option<String>,
    /// Time- or energy-optimal [config default: time].
    #[arg(long, value_parser = trainer::common::parse_objective)]
    pub objective: Option<Objective>,
    /// Aspect ratio β of the body [config default: 0.1].
    #[arg(long, allow_negative_numbers = true)]
    pub beta: Option<f64>,
    /// Density ratio ρ* of the body [config default: 200].
    #[arg(long, allow_negative_numbers = true)]
    pub rho: Option<f64>,
    /// Seed [config default: 1].
    #[arg(long, allow_negative_numbers = true, value_parser = super::whole_number)]
    pub seed: Option<u64>,
    /// Threads that split each gradient batch [config default: 2; the result
    /// depends on the count]. `auto` (or 0): measure the gradient steps/s on
    /// 1, 2, … threads now and keep a larger count only where it beats the
    /// one kept so far by 5 % (recorded in the run's config.toml and
    /// run.json). Run one training at a time on a 2-core machine.
    #[arg(long, value_parser = parse_threads)]
    pub threads: Option<usize>,
    /// Policy file to write (and its report NAME.json beside it) [default:
    /// runs/NAME-sSEED/NAME.policy in the run directory, NAME =
    /// [ALGO-]OBJECTIVE-bBETA-rRHO, no prefix for racer]. An existing file is
    /// refused unless --force.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A TOML file with any fields of the algorithm's training config (and
    /// optionally `algo`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Environment steps to train for, in total across resumes [default: 3,600,000].
    #[arg(long, allow_negative_numbers = true, value_parser = super::at_least_one)]
    pub steps: Option<u64>,
    /// Run directory [default: `runs/<policy name>-s<seed>`]. One training
    /// at a time holds it (a lock); a directory that holds a run is refused
    /// unless --resume or --force (which starts it over).
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long, conflicts_with_all = ["objective", "beta", "rho", "seed", "config", "run_dir", "randomize_model", "lockstep", "terminal_weight", "cost_weight", "precision_weight", "select_precise", "select_origin_precise"])]
    pub resume: Option<PathBuf>,
    /// Deterministic evaluation every this many episodes: the flight from
    /// the origin and the config's validation set (`validation_starts`,
    /// default 32). One flight costs ≈ 5 ms, an episode of training
    /// ≈ 190 ms: 33 flights every 10 episodes cost ≈ 9%.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true, value_parser = super::at_least_one)]
    pub eval_every: u64,
    /// Fly the validation set at every evaluation. Without it, once the
    /// best network perches from every validation start and lands within
    /// 0.1 and 1° from the origin, an evaluation whose origin flight misses
    /// that tolerance skips its validation flights (its `evals.csv` row has
    /// `val_flights` 0): such a network cannot be selected, so the selection
    /// and the training are the same, and most late evaluations cost one
    /// flight instead of 33.
    #[arg(long)]
    pub eval_all: bool,
    /// Racer's lockstep schedule (`lockstep = true` in the config): acting
    /// and the Retrace refresh beside the gradient step on a second thread.
    #[arg(long)]
    pub lockstep: bool,
    /// Export the best periodic evaluation instead of the last network:
    /// most validation flights within |x_T − 100| ≤ 1 and |θ_T − 45°| ≤ 5°,
    /// then the origin flight within 0.1 and 1°, then least mean T or E of
    /// those validation flights (docs/training.md).
    #[arg(long)]
    pub keep_best: bool,
    /// Select at the paper's landing precision: among the networks with the
    /// fewest validation misses of 1 and 5° (and the origin flight within
    /// 0.1 and 1°), prefer the one with the most validation flights within
    /// |x_T − 100| ≤ 0.01 and |θ_T − 45°| ≤ 0.5°, then the least mean T or E
    /// (recorded in run.json; a resume keeps it).
    #[arg(long)]
    pub select_precise: bool,
    /// Ask the origin flight for the paper's landing precision in the
    /// selection: among the networks with the fewest validation misses of 1
    /// and 5°, prefer one whose origin flight lands within |x_T − 100| ≤
    /// 0.01 and |θ_T − 45°| ≤ 0.5° (instead of 0.1 and 1°), then the least
    /// mean T or E of the validation flights (recorded in run.json; a resume
    /// keeps it). Combines with --select-precise.
    #[arg(long)]
    pub select_origin_precise: bool,
    /// σ of the log-normal noise on each parameter of Ψ = {A, B, μ, ν,
    /// C_T, C_R}, drawn for every training episode (as `glider robustness
    /// --sigma`); 0 or absent: the nominal model [config default: 0].
    #[arg(long, allow_negative_numbers = true, value_name = "SIGMA")]
    pub randomize_model: Option<f64>,
    /// Terminal-reward weight K of the training reward (`terminal_weight`;
    /// the paper's: 50 time, 20 energy). The evaluations, the selection and
    /// the reported T and E do not depend on it [config default: the paper's].
    #[arg(long, allow_negative_numbers = true, value_name = "K")]
    pub terminal_weight: Option<f64>,
    /// Weight W of the running cost (Δt or τ²Δt) in the training reward
    /// (`cost_weight`; the paper's: 1). The evaluations, the selection and
    /// the reported T and E do not depend on it [config default: 1].
    #[arg(long, allow_negative_numbers = true, value_name = "W")]
    pub cost_weight: Option<f64>,
    /// Weight K_p of an extra landing bonus K_p·(exp(−(Δx/0.25)²) +
    /// exp(−(Δθ/2.5°)²)) in the training reward (`precision_weight`; the
    /// widths are `precision_width_x` and `precision_width_theta` of the
    /// config). The evaluations, the selection and the reported T and E do
    /// not depend on it [config default: none].
    #[arg(long, allow_negative_numbers = true, value_name = "KP")]
    pub precision_weight: Option<f64>,
    /// Stop at the first episode end after this many minutes of wall-clock
    /// (counted across resumes), then export. Where it stops depends on the
    /// machine's speed; `--steps` with the reported step count reproduces it.
    #[arg(long, allow_negative_numbers = true, value_parser = super::positive)]
    pub minutes: Option<f64>,
    /// Start the network from this policy file instead of a random one (Racer):
    /// its hidden layers, its mean output and its input standardisation; V
    /// and the advantage keep their fresh start. The policy may be another
    /// body's or objective's (a continuation over ρ*, β); its hidden widths
    /// must be this run's. The loaded policy flies the warmup episodes.
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    pub init_policy: Option<PathBuf>,
    /// Train with the state estimator in the loop: a sensor set as
    /// `glider robustness --sensors` reads it (`configs/sensors/*.toml`,
    /// docs/sensors.md). The policy is fed the extended Kalman filter's
    /// estimate from the readings in every training episode and in the
    /// run's evaluations (the selection); the reward, T and E stay the true
    /// flight's. Recorded in the run's `run.json` (a resume keeps it).
    #[arg(long, value_name = "FILE.toml", conflicts_with = "resume")]
    pub sensors: Option<PathBuf>,
}

/// Runs `glider train`.
///
/// # Errors
/// Invalid settings, I/O, a diverged run.
pub fn run(a: TrainArgs) -> Result<()> {
    // Argument checks first (the parsers refuse bad numbers): nothing is
    // created for a refused command.
    let asked = match a.algo.as_deref() {
        None => None,
        Some(s) => match AlgoName::parse(s) {
            Some(x) => Some(x),
            None => bail!("--algo {s:?} is not one of racer, naf, ppo"),
        },
    };
    if let Some(dir) = &a.resume {
        trainer::common::run::check_resumable(dir)?;
        let name = peek_algorithm(&dir.join("checkpoint.bin"))?;
        let Some(algo) = AlgoName::parse(&name) else {
            bail!(
                "the checkpoint in {} names an unknown algorithm {name:?}",
                dir.display()
            );
        };
        if let Some(asked) = asked.filter(|&x| x != algo) {
            bail!(
                "--algo {} differs from the run's {name} (the checkpoint in {})",
                asked.as_str(),
                dir.display()
            );
        }
        return match algo {
            AlgoName::Racer => resume::<trainer::algos::racer::Racer>(dir, &a),
            AlgoName::Naf => resume::<trainer::algos::naf::Naf>(dir, &a),
            AlgoName::Ppo => resume::<trainer::algos::ppo::Ppo>(dir, &a),
        };
    }
    let (mut table, path) = super::read_config_table(a.config.as_deref())?;
    let file_algo = take_algo(&mut table, &path)?;
    if a.lockstep {
        let algo = asked.or(file_algo).unwrap_or(AlgoName::Racer);
        if algo != AlgoName::Racer {
            bail!("--lockstep is a setting of racer, not of {}", algo.as_str());
        }
        table.insert("lockstep".into(), toml::Value::Boolean(true));
    }
    if let (Some(asked), Some(file)) = (asked, file_algo) {
        if asked != file {
            bail!(
                "--algo {} differs from algo = {:?} in {}",
                asked.as_str(),
                file.as_str(),
                path.display()
            );
        }
    }
    match asked.or(file_algo).unwrap_or(AlgoName::Racer) {
        AlgoName::Racer => fresh::<trainer::algos::racer::Racer>(table, &path, &a),
        AlgoName::Naf => fresh::<trainer::algos::naf::Naf>(table, &path, &a),
        AlgoName::Ppo => fresh::<trainer::algos::ppo::Ppo>(table, &path, &a),
    }
}

fn fresh<A: Algorithm>(table: toml::Table, path: &Path, a: &TrainArgs) -> Result<()> {
    let mut cfg = config_from_table::<A>(table, path)?;
    let s = cfg.shared_mut();
    if let Some(o) = a.objective {
        s.objective = o;
    }
    if let Some(b) = a.beta {
        s.body_beta = b;
    }
    if let Some(r) = a.rho {
        s.body_rho = r;
    }
    if let Some(seed) = a.seed {
        s.seed = seed;
    }
    if let Some(t) = a.threads {
        s.threads = t;
    }
    if let Some(sigma) = a.randomize_model {
        s.randomize_model = sigma;
    }
    if let Some(k) = a.terminal_weight {
        s.terminal_weight = Some(k);
    }
    if let Some(w) = a.cost_weight {
        s.cost_weight = Some(w);
    }
    if let Some(k) = a.precision_weight {
        s.precision_weight = Some(k);
    }
    if let Some(p) = &a.sensors {
        s.sensors = Some(SensorSpec::load(p).map_err(anyhow::Error::msg)?);
    }
    let run = Run::<A>::fresh(
        cfg,
        Fresh {
            out: a.out.clone(),
            steps: a.steps,
            run_dir: a.run_dir.clone(),
            keep_best: a.keep_best,
            eval_every: a.eval_every,
            eval_all: a.eval_all,
            select_precise: a.select_precise,
            select_origin_precise: a.select_origin_precise,
            init_policy: a.init_policy.clone(),
        },
    )?;
    if let Some(p) = &run.info.thread_pick {
        let rates: Vec<String> = p
            .rates
            .iter()
            .enumerate()
            .map(|(i, r)| format!("{} thread{} {r:.0}/s", i + 1, if i == 0 { "" } else { "s" }))
            .collect();
        eprintln!(
            "threads auto: gradient steps {} ({} CPUs) -> {} thread{}",
            rates.join(", "),
            p.cpus,
            p.threads,
            if p.threads == 1 { "" } else { "s" }
        );
    }
    train(run, a.minutes)
}

fn resume<A: Algorithm>(dir: &Path, a: &TrainArgs) -> Result<()> {
    let run = Run::<A>::resume(
        dir,
        Resume {
            steps: a.steps,
            out: a.out.clone(),
            keep_best: a.keep_best,
            // `auto` on a resume: the count the run picked.
            threads: a.threads.filter(|&t| t != 0),
            eval_all: a.eval_all,
        },
    )?;
    train(run, a.minutes)
}

/// SIGINT and SIGTERM set the returned flag; the run stops at the end of
/// the current episode, writes its checkpoint and logs, and the command
/// exits 130. A second signal while it stops ends the process at once.
fn stop_on_signals() -> Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&flag))?;
        signal_hook::flag::register(sig, Arc::clone(&flag))?;
    }
    Ok(flag)
}

fn train<A: Algorithm>(run: Run<A>, minutes: Option<f64>) -> Result<()> {
    let dir = run.dir.clone();
    // With --minutes the bar counts the wall-clock (whichever of the steps
    // and the minutes ends the run first, the bar shows the minutes).
    let by_clock = minutes.map(|m| (m * 60.0).ceil() as u64);
    let bar = match by_clock {
        Some(s) => {
            let bar = ProgressBar::new(s);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} s, ETA {eta} | {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.set_position(run.info.wall_s as u64);
            bar
        }
        None => {
            let bar = ProgressBar::new(run.info.steps);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} steps, ETA {eta} | {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.set_position(run.algo.counters().env_steps);
            bar
        }
    };
    let quiet = bar.is_hidden();
    let stop = stop_on_signals()?;
    let mut show = |p: &Progress| {
        let msg = p.message();
        if quiet && p.episode % 50 == 0 {
            eprintln!(
                "{msg} | {}/{} steps, {:.0} s",
                p.env_steps, p.steps, p.wall_s
            );
        }
        match by_clock {
            Some(s) => {
                bar.set_message(format!("{} steps | {msg}", p.env_steps));
                bar.set_position((p.wall_s as u64).min(s));
            }
            None => {
                bar.set_message(msg);
                bar.set_position(p.env_steps.min(p.steps));
            }
        }
    };
    let result = run.train(minutes, Some(&stop), &mut show, test_figures);
    let t: Trained<TestReport> = match result {
        Ok(t) => {
            bar.finish();
            t
        }
        Err(e @ RunError::Interrupted { .. }) => {
            bar.abandon();
            eprintln!("{e}");
            std::process::exit(130);
        }
        Err(e) => {
            bar.abandon();
            return Err(e.into());
        }
    };
    trainer::fsio::wrote(&t.out);
    trainer::fsio::wrote(&t.out.with_extension("json"));
    eprintln!(
        "run directory {} (config, checkpoint, logs; more steps: glider train --resume {} --steps N)",
        dir.display(),
        dir.display()
    );
    let f = &t.eval_f64;
    writeln!(
        std::io::stdout(),
        "{}: {} x_T = {:.4}, θ_T = {:.2}°, T = {:.2}, E = {:.3} (episode {}, {} env steps, {:.0} s); \
         validation {}/{} within 1 and 5°; test set ({} flights) {:.1}% within 1, {:.1}% within 1 and 5°",
        t.out.display(),
        f.outcome,
        f.x_t,
        f.theta_t_deg,
        f.t,
        f.e,
        t.selected_episode,
        t.env_steps,
        t.wall_s,
        t.validation.within_1_5deg,
        t.validation.flights,
        TEST_FLIGHTS,
        100.0 * t.test.summary.x_within_1,
        100.0 * t.test.summary.both_1_and_5deg
    )?;
    Ok(())
}

/// `--threads`: a count, or `auto` (0: picked by measurement when the run
/// starts).
fn parse_threads(s: &str) -> Result<usize, String> {
    if s == "auto" {
        return Ok(0);
    }
    s.parse::<usize>()
        .map_err(|_| format!("expected a thread count or `auto`, got {s:?}"))
}

//! `glider train`: Racer training with a run directory, checkpoints, resume
//! and export.
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;
use trainer::eval::{actor_spec, encode_spec, fly, Flight, Precision};
use trainer::fsio::{check_writable, read_text, write_atomic, MAX_CONFIG_BYTES, MAX_CSV_BYTES};
use trainer::racer::{Config, EpisodeSummary, ObjectiveName, Racer, RacerError};
use trainer::robustness::report::{summarise, ConditionSummary};
use trainer::validation::{
    fly_set, score, validation_set, Score, ValidationStart, ValidationSummary, EVAL_COLUMNS,
    TEST_SEED,
};

/// Default training budget in environment steps: about what the 2-core
/// development machine trains in 30 minutes with the default config
/// (3.69 M for the time task in the seed study, 2 threads, one run at a
/// time).
pub const DEFAULT_STEPS: u64 = 3_600_000;

/// Train a policy with Racer / ReF-ER (paper section 3.1).
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Time- or energy-optimal [config default: time].
    #[arg(long, value_enum)]
    pub objective: Option<ObjectiveName>,
    /// Aspect ratio β of the body [config default: 0.1].
    #[arg(long, allow_negative_numbers = true)]
    pub beta: Option<f64>,
    /// Density ratio ρ* of the body [config default: 200].
    #[arg(long, allow_negative_numbers = true)]
    pub rho: Option<f64>,
    /// Seed [config default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Threads that split each gradient batch [config default: 2; the result
    /// depends on the count]. Run one training at a time on a 2-core machine.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Policy file to write [default: policies/OBJECTIVE-bBETA-rRHO.policy].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A TOML file with any fields of the training config.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Environment steps to train for, in total across resumes [default: 3,600,000].
    #[arg(long)]
    pub steps: Option<u64>,
    /// Run directory [default: runs/<policy name>-s<seed>].
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long, conflicts_with_all = ["objective", "beta", "rho", "seed", "config", "run_dir", "randomize_model"])]
    pub resume: Option<PathBuf>,
    /// Deterministic evaluation every this many episodes: the flight from
    /// the origin and the config's validation set (`validation_starts`,
    /// default 32). One flight costs ≈ 5 ms, an episode of training
    /// ≈ 190 ms: 33 flights every 10 episodes cost ≈ 9%.
    #[arg(long, default_value_t = 10)]
    pub eval_every: u64,
    /// Export the best periodic evaluation instead of the last network:
    /// most validation flights within |x_T − 100| ≤ 1 and |θ_T − 45°| ≤ 5°,
    /// then the origin flight within 0.1 and 1°, then least mean T or E of
    /// those validation flights (docs/training.md).
    #[arg(long)]
    pub keep_best: bool,
    /// σ of the log-normal noise on each parameter of Ψ = {A, B, μ, ν,
    /// C_T, C_R}, drawn for every training episode (as `glider robustness
    /// --sigma`); 0 or absent: the nominal model [config default: 0].
    #[arg(long, allow_negative_numbers = true, value_name = "SIGMA")]
    pub randomize_model: Option<f64>,
    /// Stop at the first episode end after this many minutes of wall-clock
    /// (counted across resumes), then export. Where it stops depends on the
    /// machine's speed; `--steps` with the reported step count reproduces it.
    #[arg(long)]
    pub minutes: Option<f64>,
}

/// What a run directory remembers besides the checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct RunInfo {
    out: PathBuf,
    steps: u64,
    keep_best: bool,
    eval_every: u64,
    /// Wall-clock seconds spent up to the last checkpoint.
    wall_s: f64,
    best: Option<Best>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Best {
    episode: u64,
    score: Score,
    flight: Flight,
}

const EPISODE_HEADER: &str = "episode,env_steps,x_T,theta_T,T,E,return,outcome";
/// The origin flight's columns (a contract), then the validation set's
/// ([`EVAL_COLUMNS`]).
fn eval_header() -> String {
    format!("episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E,{EVAL_COLUMNS}")
}

/// Flights of the test set flown for the JSON report (the flights of
/// `glider robustness --starts train --sigma 0 --flights 1000`).
const TEST_FLIGHTS: u64 = 1000;

fn read_config(path: &Path) -> Result<Config> {
    let text = read_text(path, MAX_CONFIG_BYTES)?;
    toml::from_str(&text).with_context(|| format!("config {}", path.display()))
}

/// Keeps the header and the data lines of episodes up to `keep` of a CSV
/// (drops what a killed run wrote after its last checkpoint, including a
/// line cut short by the kill), or creates it with `header`. The kept lines
/// replace the file atomically (never truncated in place), so a kill here
/// leaves the old file, which the next resume filters again.
fn open_csv(path: &Path, header: &str, keep: Option<u64>) -> Result<BufWriter<File>> {
    let ctx = || format!("{}", path.display());
    let mut text = format!("{header}\n");
    if let Some(keep) = keep {
        let old = read_text(path, MAX_CSV_BYTES)?;
        let mut lines = old.split_inclusive('\n');
        if lines.next().map(str::trim_end) != Some(header) {
            bail!(
                "{} does not start with the header {header:?}",
                path.display()
            );
        }
        let fields = header.split(',').count();
        for line in lines.take_while(|l| keep_line(l, keep, fields)) {
            text.push_str(line);
        }
    }
    write_atomic(path, text.as_bytes()).with_context(ctx)?;
    let f = OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(ctx)?;
    Ok(BufWriter::new(f))
}

/// A whole data line (newline-terminated, `fields` fields) whose first field
/// (the episode) is at most `keep`.
fn keep_line(line: &str, keep: u64, fields: usize) -> bool {
    line.ends_with('\n')
        && line.trim_end().split(',').count() == fields
        && line
            .split(',')
            .next()
            .and_then(|e| e.parse::<u64>().ok())
            .is_some_and(|e| e <= keep)
}

fn episode_row(s: &EpisodeSummary) -> String {
    format!(
        "{},{},{},{},{},{},{},{}",
        s.episode,
        s.env_steps,
        s.x_t,
        s.theta_t.to_degrees(),
        s.t,
        s.e,
        s.ret,
        s.outcome.name()
    )
}

/// The origin flight and the validation flights of the current network.
fn evaluate(
    racer: &Racer,
    name: &str,
    precision: Precision,
    set: &[ValidationStart],
) -> Result<(Flight, ValidationSummary)> {
    let spec = actor_spec(racer, name, None)?;
    let bytes = encode_spec(&spec)?;
    let origin = fly(bytes.as_bytes(), 0.0, 0.0, precision)?;
    let val = ValidationSummary::of(&fly_set(bytes.as_bytes(), set, precision)?);
    Ok((origin, val))
}

/// The test set's figures of the policy in `bytes`: the flights of
/// `glider robustness --starts train --sigma 0 --flights 1000` (seed
/// [`TEST_SEED`]), disjoint from the validation set.
fn test_figures(bytes: &[u8]) -> Result<TestReport> {
    use trainer::robustness::{run, Condition, StartSet, Study};
    let study = Study {
        conditions: vec![Condition::model_noise(0.0)],
        flights: TEST_FLIGHTS,
        starts: StartSet::Train,
        seed: TEST_SEED,
        precision: Precision::F64,
    };
    let r = run(bytes, &study, &|| {})?;
    Ok(TestReport {
        seed: TEST_SEED,
        summary: summarise(0, &study.conditions[0], &r.flights),
    })
}

/// The test-set part of the JSON report.
#[derive(Serialize)]
struct TestReport {
    seed: u64,
    summary: ConditionSummary,
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(v)?;
    write_atomic(path, (text + "\n").as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// The JSON written beside the policy file.
#[derive(Serialize)]
struct Report<'a> {
    policy: String,
    config: &'a Config,
    episodes: u64,
    env_steps: u64,
    grad_steps: u64,
    wall_s: f64,
    selected_episode: u64,
    eval_f64: &'a Flight,
    eval_f32: &'a Flight,
    /// The exported network on the validation set (f64 body).
    validation: ValidationSummary,
    /// The exported network on the test set.
    test: TestReport,
}

/// Runs `glider train`.
///
/// # Errors
/// Invalid settings, I/O, a diverged run.
pub fn run(a: TrainArgs) -> Result<()> {
    // Argument checks first: nothing is created for a refused command.
    if a.steps == Some(0) {
        bail!("--steps must be at least 1");
    }
    if a.minutes.is_some_and(|m| !(m.is_finite() && m > 0.0)) {
        bail!("--minutes must be finite and positive");
    }
    if a.eval_every == 0 {
        bail!("--eval-every must be at least 1");
    }
    let (mut racer, run_dir, mut info, resumed) = if let Some(dir) = &a.resume {
        let racer = Racer::load(&dir.join("checkpoint.bin"))?;
        let run_json = dir.join("run.json");
        let text = read_text(&run_json, MAX_CONFIG_BYTES)?;
        let mut info: RunInfo = serde_json::from_str(&text)
            .with_context(|| format!("{} does not parse", run_json.display()))?;
        if let Some(s) = a.steps {
            info.steps = s;
        }
        if let Some(o) = &a.out {
            info.out = o.clone();
        }
        if a.keep_best && !info.keep_best {
            bail!("--keep-best must be given when the run starts (the run did not keep its best evaluations)");
        }
        if let Some(t) = a.threads {
            if t != racer.cfg.threads {
                bail!(
                    "--threads {t} differs from the run's {} (the result would change)",
                    racer.cfg.threads
                );
            }
        }
        check_writable(&info.out).map_err(anyhow::Error::msg)?;
        (racer, dir.clone(), info, true)
    } else {
        let mut cfg = match &a.config {
            Some(p) => read_config(p)?,
            None => Config::default(),
        };
        if let Some(o) = a.objective {
            cfg.objective = o;
        }
        if let Some(b) = a.beta {
            cfg.body_beta = b;
        }
        if let Some(r) = a.rho {
            cfg.body_rho = r;
        }
        if let Some(s) = a.seed {
            cfg.seed = s;
        }
        if let Some(t) = a.threads {
            cfg.threads = t;
        }
        if let Some(s) = a.randomize_model {
            cfg.randomize_model = s;
        }
        // Record the discount and memory size the run uses (the objective's
        // defaults unless set).
        cfg.gamma = Some(cfg.gamma());
        cfg.memory_size = Some(cfg.memory_size());
        cfg.validate()?;
        let steps = a.steps.unwrap_or(DEFAULT_STEPS);
        if steps <= cfg.warmup_steps as u64 {
            bail!(
                "--steps {steps} is not more than warmup_steps ({}): training would not start",
                cfg.warmup_steps
            );
        }
        let out = a.out.clone().unwrap_or_else(|| {
            PathBuf::from(format!(
                "policies/{}-b{}-r{}.policy",
                match cfg.objective {
                    ObjectiveName::Time => "time",
                    ObjectiveName::Energy => "energy",
                },
                cfg.body_beta,
                cfg.body_rho
            ))
        });
        let stem = out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let run_dir = a
            .run_dir
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("runs/{stem}-s{}", cfg.seed)));
        check_writable(&out).map_err(anyhow::Error::msg)?;
        std::fs::create_dir_all(&run_dir)
            .with_context(|| format!("creating {}", run_dir.display()))?;
        let config_toml = run_dir.join("config.toml");
        write_atomic(&config_toml, toml::to_string(&cfg)?.as_bytes())
            .with_context(|| format!("writing {}", config_toml.display()))?;
        let info = RunInfo {
            out,
            steps,
            keep_best: a.keep_best,
            eval_every: a.eval_every,
            wall_s: 0.0,
            best: None,
        };
        (Racer::new(cfg)?, run_dir, info, false)
    };
    let name = info
        .out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "policy".into());
    let keep = resumed.then_some(racer.episodes);
    let mut episodes_csv = open_csv(&run_dir.join("episodes.csv"), EPISODE_HEADER, keep)?;
    let mut evals_csv = open_csv(&run_dir.join("evals.csv"), &eval_header(), keep)?;
    let vset = validation_set(&racer.cfg);
    let ckpt = run_dir.join("checkpoint.bin");
    let energy = racer.cfg.objective == ObjectiveName::Energy;

    let bar = ProgressBar::new(info.steps);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} steps, ETA {eta} | {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_position(racer.env_steps);
    let quiet = bar.is_hidden();
    let start = Instant::now();
    let wall0 = info.wall_s;
    let steps0 = racer.env_steps;
    let mut landings: VecDeque<(f64, f64)> = VecDeque::new();
    let save = |racer: &Racer,
                info: &mut RunInfo,
                ep: &mut BufWriter<File>,
                ev: &mut BufWriter<File>|
     -> Result<()> {
        // The rows up to this checkpoint reach the disk before it does.
        for w in [ep, ev] {
            w.flush()?;
            w.get_ref().sync_data()?;
        }
        info.wall_s = wall0 + start.elapsed().as_secs_f64();
        // run.json before the checkpoint: after a kill between the two, the
        // resumed run replays the episodes since the older checkpoint and
        // finds the same evaluations, none better (strictly) than the best
        // already recorded, so the result is the uninterrupted one's.
        write_json(&run_dir.join("run.json"), info)?;
        racer.save(&ckpt)?;
        Ok(())
    };
    let deadline = a.minutes.map(|m| m * 60.0);
    while racer.env_steps < info.steps {
        if deadline.is_some_and(|d| wall0 + start.elapsed().as_secs_f64() >= d) {
            break;
        }
        let s = match racer.run_episode() {
            Ok(s) => s,
            Err(e @ RacerError::Diverged { .. }) => {
                bar.abandon();
                bail!(
                    "{e}; no policy written; the last good checkpoint is {} (episode {} or earlier)",
                    ckpt.display(),
                    racer.episodes
                );
            }
            Err(e) => return Err(e.into()),
        };
        writeln!(episodes_csv, "{}", episode_row(&s))?;
        if s.outcome == glider_core::Outcome::Landed {
            landings.push_back(((s.x_t - 100.0).abs(), (s.theta_t.to_degrees() - 45.0).abs()));
            if landings.len() > 100 {
                landings.pop_front();
            }
        }
        if racer.norm.is_some() && s.episode % info.eval_every == 0 {
            let (f, val) = evaluate(&racer, &name, Precision::F64, &vset)?;
            let wall = wall0 + start.elapsed().as_secs_f64();
            writeln!(
                evals_csv,
                "{},{},{},{:.1},{},{},{},{},{},{}",
                s.episode,
                s.env_steps,
                s.grad_steps,
                wall,
                f.outcome,
                f.x_t,
                f.theta_t_deg,
                f.t,
                f.e,
                val.csv_fields()
            )?;
            let sc = score(&f, &val, energy);
            if info.best.as_ref().map_or(true, |b| sc < b.score) {
                if info.keep_best {
                    racer.save(&run_dir.join("best.bin"))?;
                }
                info.best = Some(Best {
                    episode: s.episode,
                    score: sc,
                    flight: f,
                });
            }
        }
        let n = landings.len().max(1) as f64;
        let (dx, dth) = landings
            .iter()
            .fold((0.0, 0.0), |(a, b), (x, t)| (a + x, b + t));
        let rate = (racer.env_steps - steps0) as f64 / start.elapsed().as_secs_f64().max(1e-9);
        let best = info.best.as_ref().map_or(String::new(), |b| {
            format!(
                " | best: ep {}, {}/{} val within 1 and 5°",
                b.episode,
                vset.len() as u32 - b.score.misses.min(vset.len() as u32),
                vset.len()
            )
        });
        let msg = format!(
            "ep {} | {:.0} steps/s | last 100 landings: |x_T-100| {:.2}, |θ_T-45°| {:.1}° | σ {:.3} β {:.3}{best}",
            s.episode,
            rate,
            dx / n,
            dth / n,
            racer.sigma(),
            racer.beta_ref
        );
        if quiet && s.episode % 50 == 0 {
            eprintln!(
                "{msg} | {}/{} steps, {:.0} s",
                racer.env_steps,
                info.steps,
                wall0 + start.elapsed().as_secs_f64()
            );
        }
        bar.set_message(msg);
        bar.set_position(racer.env_steps.min(info.steps));
        if racer.cfg.checkpoint_every > 0 && s.episode % racer.cfg.checkpoint_every == 0 {
            save(&racer, &mut info, &mut episodes_csv, &mut evals_csv)?;
        }
    }
    save(&racer, &mut info, &mut episodes_csv, &mut evals_csv)?;
    bar.finish();

    let (exported, selected) = match (&info.best, info.keep_best) {
        (Some(b), true) => (Racer::load(&run_dir.join("best.bin"))?, b.episode),
        _ => (racer, 0),
    };
    let selected = if selected == 0 {
        exported.episodes
    } else {
        selected
    };
    let (f64_flight, validation) = evaluate(&exported, &name, Precision::F64, &vset)?;
    let (f32_flight, _) = evaluate(&exported, &name, Precision::F32, &[])?;
    let spec = actor_spec(&exported, &name, Some(f64_flight.evaluation()))?;
    let bytes = encode_spec(&spec)?;
    let test = test_figures(bytes.as_bytes())?;
    if let Some(parent) = info.out.parent() {
        std::fs::create_dir_all(parent)?;
    }
    write_atomic(&info.out, bytes.as_bytes())
        .with_context(|| format!("writing {}", info.out.display()))?;
    let report = Report {
        policy: info.out.display().to_string(),
        config: &exported.cfg,
        episodes: exported.episodes,
        env_steps: exported.env_steps,
        grad_steps: exported.grad_steps,
        wall_s: info.wall_s,
        selected_episode: selected,
        eval_f64: &f64_flight,
        eval_f32: &f32_flight,
        validation,
        test,
    };
    write_json(&info.out.with_extension("json"), &report)?;
    writeln!(
        std::io::stdout(),
        "{}: {} x_T = {:.4}, θ_T = {:.2}°, T = {:.2}, E = {:.3} (episode {}, {} env steps, {:.0} s); \
         validation {}/{} within 1 and 5°; test set ({} flights) {:.1}% within 1, {:.1}% within 1 and 5°",
        info.out.display(),
        f64_flight.outcome,
        f64_flight.x_t,
        f64_flight.theta_t_deg,
        f64_flight.t,
        f64_flight.e,
        selected,
        exported.env_steps,
        info.wall_s,
        report.validation.within_1_5deg,
        report.validation.flights,
        TEST_FLIGHTS,
        100.0 * report.test.summary.x_within_1,
        100.0 * report.test.summary.both_1_and_5deg
    )?;
    Ok(())
}

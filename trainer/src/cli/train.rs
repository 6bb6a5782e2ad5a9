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
    #[arg(long, conflicts_with_all = ["objective", "beta", "rho", "seed", "config", "run_dir"])]
    pub resume: Option<PathBuf>,
    /// Deterministic evaluation from the origin every this many episodes
    /// (one flight costs ≈ 5 ms, an episode of training ≈ 190 ms: evaluating
    /// every episode costs ≈ 3–5% and gives `--keep-best` every network to
    /// choose from).
    #[arg(long, default_value_t = 1)]
    pub eval_every: u64,
    /// Export the best periodic evaluation (lands within 0.1 and 1°, then
    /// least T or E; else the landing nearest that tolerance, measured as
    /// max(|x_T − 100|/0.1, |θ_T − 45°|/1°)) instead of the last network.
    #[arg(long)]
    pub keep_best: bool,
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
    score: (u8, f64),
    flight: Flight,
}

const EPISODE_HEADER: &str = "episode,env_steps,x_T,theta_T,T,E,return,outcome";
const EVAL_HEADER: &str = "episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E";

fn read_config(path: &Path) -> Result<Config> {
    let text = read_text(path, MAX_CONFIG_BYTES)?;
    toml::from_str(&text).with_context(|| format!("config {}", path.display()))
}

/// Lower is better: (0, cost) for a landing within 0.1 and 1°, else
/// (1, distance to that tolerance: max(|x_T − 100|/0.1, |θ_T − 45°|/1°)),
/// so a landing at the target with a wrong perch angle does not beat one a
/// little off with the right angle.
fn score(f: &Flight, energy: bool) -> (u8, f64) {
    if f.within(0.1, 1.0) {
        (0, if energy { f.e } else { f.t })
    } else if f.outcome == "landed" {
        let dx = (f.x_t - 100.0).abs() / 0.1;
        let dth = (f.theta_t_deg - 45.0).abs();
        (1, dx.max(dth))
    } else {
        (2, f64::INFINITY)
    }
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

fn evaluate(racer: &Racer, name: &str, precision: Precision) -> Result<Flight> {
    let spec = actor_spec(racer, name, None)?;
    let bytes = encode_spec(&spec)?;
    Ok(fly(bytes.as_bytes(), 0.0, 0.0, precision)?)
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
    let mut evals_csv = open_csv(&run_dir.join("evals.csv"), EVAL_HEADER, keep)?;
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
            let f = evaluate(&racer, &name, Precision::F64)?;
            let wall = wall0 + start.elapsed().as_secs_f64();
            writeln!(
                evals_csv,
                "{},{},{},{:.1},{},{},{},{},{}",
                s.episode,
                s.env_steps,
                s.grad_steps,
                wall,
                f.outcome,
                f.x_t,
                f.theta_t_deg,
                f.t,
                f.e
            )?;
            let sc = score(&f, energy);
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
        let msg = format!(
            "ep {} | {:.0} steps/s | last 100 landings: |x_T-100| {:.2}, |θ_T-45°| {:.1}° | σ {:.3} β {:.3}",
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
    let f64_flight = evaluate(&exported, &name, Precision::F64)?;
    let f32_flight = evaluate(&exported, &name, Precision::F32)?;
    let spec = actor_spec(&exported, &name, Some(f64_flight.evaluation()))?;
    let bytes = encode_spec(&spec)?;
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
    };
    write_json(&info.out.with_extension("json"), &report)?;
    writeln!(
        std::io::stdout(),
        "{}: {} x_T = {:.4}, θ_T = {:.2}°, T = {:.2}, E = {:.3} (episode {}, {:.0} s)",
        info.out.display(),
        f64_flight.outcome,
        f64_flight.x_t,
        f64_flight.theta_t_deg,
        f64_flight.t,
        f64_flight.e,
        selected,
        info.wall_s
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use trainer::eval::Precision;

    fn flight(outcome: &str, x_t: f64, theta_t_deg: f64, t: f64, e: f64) -> Flight {
        Flight {
            outcome: outcome.into(),
            x_t,
            theta_t_deg,
            t,
            e,
            steps: 0,
            precision: Precision::F64,
            x0: 0.0,
            theta0: 0.0,
            rows: Vec::new(),
        }
    }

    #[test]
    fn keep_best_ranking() {
        let at_figure = flight("landed", 100.05, 45.5, 130.0, 9.0);
        let faster = flight("landed", 99.95, 44.5, 125.0, 12.0);
        let wrong_angle = flight("landed", 100.001, 103.0, 110.0, 2.0);
        let near = flight("landed", 100.3, 46.0, 140.0, 2.0);
        let oob = flight("out_of_bounds", 200.1, 0.0, 90.0, 1.0);
        // Within tolerance: least T (time) or E (energy).
        assert!(score(&faster, false) < score(&at_figure, false));
        assert!(score(&at_figure, true) < score(&faster, true));
        // Any landing within tolerance beats every other flight.
        assert!(score(&at_figure, false) < score(&wrong_angle, false));
        // Outside it, distance to the tolerance in units of it: 3 (x off by
        // 0.3) beats 58 (perch 58° off), whatever the cost.
        let (tier, d) = score(&near, false);
        assert!(tier == 1 && (d - 3.0).abs() < 1e-9, "{d}");
        assert!(score(&near, false) < score(&wrong_angle, false));
        assert!(score(&wrong_angle, true) < score(&oob, true));
    }
}

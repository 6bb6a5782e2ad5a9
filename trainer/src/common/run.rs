//! The training-run loop as a library, for any [`Algorithm`]: the run
//! directory (`config.toml`, `run.json`, `checkpoint.bin`, `best.bin`,
//! `episodes.csv`, `evals.csv`), the periodic deterministic evaluation,
//! checkpoints, resume (bit for bit the uninterrupted run), keep-best, and
//! the export of the policy file with its JSON report (`run/export.rs`).
//! `glider train` is a thin layer over [`Run`].
//!
//! [`Run::train`]'s loop is made of named parts: the logs, the wall-clock
//! and the checkpoints (`run/checkpointer.rs`), the periodic evaluation
//! with the validation-skip decision, the confirmation set and keep-best
//! (`Evaluator`, `run/eval.rs`), the landing window and the progress line
//! (`run/progress.rs`). The test-set figures of the report are the
//! caller's (`glider train`: [`crate::test_set`]): nothing in `run` names
//! `robustness` or `plot`.

use crate::common::checkpoint::{parse_run_id, RunMark};
use crate::common::csvlog::{EpisodeRow, LogError};
use crate::common::validation::{best_leaves_origin_only, Score, Selection, ValidationSummary};
use crate::common::{AlgoConfig, Algorithm, TrainError};
use crate::flight::eval::{EvalError, Flight};
use crate::fsio::{check_output, read_text, write_atomic, MAX_CONFIG_BYTES};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// Default training budget in environment steps: about what the 2-core
/// development machine trains in 30 minutes with Racer's default config
/// (3.69 M for the time task in the seed study, 2 threads, one run at a
/// time).
pub const DEFAULT_STEPS: u64 = 3_600_000;

/// Why a run cannot be started, resumed or finished.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A setting refused before anything is written; the message says why.
    #[error("{0}")]
    Refused(String),
    /// An output that cannot be written (checked before anything is).
    #[error(transparent)]
    Output(#[from] crate::fsio::OutputError),
    /// The algorithm refused its config, or a checkpoint.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// Training went non-finite.
    #[error(
        "no policy written; the last good checkpoint is {checkpoint} (episode {episodes} or earlier)"
    )]
    Diverged {
        /// The run's checkpoint.
        checkpoint: PathBuf,
        /// Episodes finished.
        episodes: u64,
        /// The divergence.
        #[source]
        source: TrainError,
    },
    /// A CSV log.
    #[error(transparent)]
    Log(#[from] LogError),
    /// An evaluation or the export.
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// A file that cannot be read.
    #[error(transparent)]
    Input(#[from] crate::fsio::InputError),
    /// A file that cannot be written.
    #[error("writing {path}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// `run.json` that does not parse, or a report that does not serialise.
    #[error("{path}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: serde_json::Error,
    },
    /// A config that does not serialise.
    #[error("config")]
    Toml(#[source] toml::ser::Error),
    /// The test-set flights of the exported policy ([`Run::train`]'s `test`).
    #[error("test-set flights")]
    Test(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// Another training holds the run directory's lock.
    #[error("run directory {dir} is in use by another training ({holder}); wait for it or use another --run-dir")]
    Busy {
        /// The run directory.
        dir: PathBuf,
        /// Who holds it, as its lock file says (`PID n`).
        holder: String,
    },
    /// Stopped by SIGINT or SIGTERM: the checkpoint and the logs are written.
    #[error(
        "interrupted after episode {episodes}: checkpoint and logs written; resume with: \
         glider train --resume {}",
        dir.display()
    )]
    Interrupted {
        /// The run directory.
        dir: PathBuf,
        /// Episodes finished (all in the checkpoint).
        episodes: u64,
    },
}

mod checkpointer;
mod dir;
mod export;
mod progress;
use checkpointer::{Checkpointer, Clock, Logs};
use dir::new_run_id;
pub use dir::{check_resumable, RunLock, RUN_FILES};
use export::export;
pub use export::file_sha256;
use progress::Landings;
pub use progress::Progress;

/// What a run directory remembers besides the checkpoint (`run.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunInfo {
    /// The policy file to write.
    pub out: PathBuf,
    /// Environment steps to train for, in total across resumes.
    pub steps: u64,
    /// Whether the best evaluation is exported instead of the last network.
    pub keep_best: bool,
    /// Evaluate every this many episodes.
    pub eval_every: u64,
    /// Fly the validation set at every evaluation, also where its flights
    /// cannot change the selection (`--eval-all`; see
    /// [`validation_can_matter`](crate::common::validation::validation_can_matter)). The selection and the training are the
    /// same either way; only the `val_*` columns of those rows differ.
    #[serde(default)]
    pub eval_all: bool,
    /// Rank the validation flights' misses of the paper's precision (0.01
    /// and 0.5°) before the cost (`--select-precise`;
    /// [`Score::precise_misses`]). Absent from `run.json` when false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub select_precise: bool,
    /// Ask the origin flight for the paper's precision (0.01 and 0.5°) in
    /// its tier of the score (`--select-origin-precise`;
    /// [`Selection::origin_precise`]). Absent from `run.json` when false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub select_origin_precise: bool,
    /// The episode of the first evaluation whose network had no validation
    /// miss and an origin flight within 0.1 and 1° (the best from then on
    /// stays so, [`best_leaves_origin_only`]): the evaluations after it may
    /// skip their validation flights. Kept here, not read off `best`, so
    /// that a run resumed from a checkpoint older than this file replays
    /// the same evaluations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub perfect_since: Option<u64>,
    /// Wall-clock seconds spent up to the last checkpoint.
    pub wall_s: f64,
    /// The best evaluation so far.
    pub best: Option<Best>,
    /// The policy file the run started from (`--init-policy`), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_policy: Option<PathBuf>,
    /// How the thread count was picked, for a run started with `threads = 0`
    /// (`--threads auto`); the count itself is in `config.toml`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thread_pick: Option<ThreadPick>,
    /// The run's id (32 hexadecimal digits, drawn when it starts); every
    /// checkpoint of the run records it, so a checkpoint copied from another
    /// run is refused.
    #[serde(default)]
    pub run_id: String,
    /// SHA-256 (hexadecimal) of the policy file this run exported last (a
    /// resume may replace that file; any other existing file needs
    /// `--force`). Not a CRC-32: every policy file ends with the CRC-32 of
    /// what precedes it, so the CRC-32 of any whole valid policy file is the
    /// same constant (0x2144DF1C) and could not tell the run's export from
    /// another policy. A run directory from before this field (it recorded
    /// `exported_crc`, now ignored) needs `--force` to replace its export.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exported_sha256: Option<String>,
    /// SHA-256 (hexadecimal) of the JSON report written beside that policy
    /// file (`NAME.json`): a resume may replace it only while it holds
    /// these bytes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exported_report_sha256: Option<String>,
    /// The sensor set the policy flies from in training and in the run's
    /// evaluations (`--sensors`; [`Shared::sensors`](crate::common::Shared::sensors)),
    /// if any: a resume restores it from here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensors: Option<crate::common::sensors::SensorSpec>,
}

impl RunInfo {
    /// The selection this run ranks its networks by.
    pub fn selection(&self) -> Selection {
        Selection {
            precise: self.select_precise,
            origin_precise: self.select_origin_precise,
        }
    }
}

/// The measurement behind a thread count picked at run time
/// ([`pick_threads`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThreadPick {
    /// CPUs the process could use (`std::thread::available_parallelism`).
    pub cpus: usize,
    /// Gradient steps per second on 1, 2, … threads ([`Algorithm::gradient_rates`]).
    pub rates: Vec<f64>,
    /// The count picked.
    pub threads: usize,
}

/// How much faster a thread count must be than the best smaller one to be
/// picked (5 %): a split that saves less is within the machine's noise and
/// costs a core.
pub const THREAD_GAIN: f64 = 1.05;

/// The thread count to use from the gradient steps/s on 1, 2, … threads
/// (`rates[0]`: 1 thread): going up from 1, a count replaces the one kept so
/// far only where its rate beats the kept one's by [`THREAD_GAIN`] (so
/// 1000, 1040, 1080 steps/s give 3: 1080 beats 1000 by 8 %). Rates that are
/// not finite and positive never win; no rates give 1.
pub fn pick_threads(rates: &[f64]) -> usize {
    let mut best = 1;
    let mut best_rate = rates
        .first()
        .copied()
        .filter(|r| r.is_finite() && *r > 0.0)
        .unwrap_or(0.0);
    for (i, &r) in rates.iter().enumerate().skip(1) {
        if r.is_finite() && r > 0.0 && r > best_rate * THREAD_GAIN {
            best = i + 1;
            best_rate = r;
        }
    }
    best
}

pub mod eval;
use eval::Evaluator;
pub use eval::{actor_net, evaluate, fly_evaluation, fly_origin, fly_summary};

/// The best periodic evaluation of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Best {
    /// The episode after which it was taken.
    pub episode: u64,
    /// Its [`score`](crate::common::validation::score).
    pub score: Score,
    /// The flight.
    pub flight: Flight,
}

/// How a fresh run is set up (besides the algorithm's config).
#[derive(Clone, Debug, Default)]
pub struct Fresh {
    /// Policy file [default: `runs/NAME-sSEED/NAME.policy` in the run
    /// directory, NAME = `[ALGO-]OBJECTIVE-bBETA-rRHO`, the algorithm's
    /// name left out for Racer].
    pub out: Option<PathBuf>,
    /// Environment steps [default: [`DEFAULT_STEPS`]].
    pub steps: Option<u64>,
    /// Run directory (default: `runs/<policy name>-s<seed>`).
    pub run_dir: Option<PathBuf>,
    /// Export the best evaluation instead of the last network.
    pub keep_best: bool,
    /// Evaluate every this many episodes.
    pub eval_every: u64,
    /// Fly the validation set at every evaluation ([`RunInfo::eval_all`]).
    pub eval_all: bool,
    /// Select on the paper's precision ([`RunInfo::select_precise`]).
    pub select_precise: bool,
    /// Ask the origin flight for the paper's precision
    /// ([`RunInfo::select_origin_precise`]).
    pub select_origin_precise: bool,
    /// Start the actor from this policy file
    /// ([`Algorithm::init_from_policy`]).
    pub init_policy: Option<PathBuf>,
}

/// What a resume may change.
#[derive(Clone, Debug, Default)]
pub struct Resume {
    /// A new total of environment steps.
    pub steps: Option<u64>,
    /// Another policy file.
    pub out: Option<PathBuf>,
    /// Must match the run's.
    pub keep_best: bool,
    /// Must match the run's.
    pub threads: Option<usize>,
    /// Fly the validation set at every evaluation from now on
    /// ([`RunInfo::eval_all`]; it does not change the result).
    pub eval_all: bool,
}

/// What a finished run exported; `T`: its test-set figures ([`Run::train`]'s
/// `test`).
#[derive(Debug)]
pub struct Trained<T> {
    /// The policy file written.
    pub out: PathBuf,
    /// SHA-256 of its bytes, hexadecimal ([`file_sha256`]).
    pub policy_sha256: String,
    /// SHA-256 of the JSON report written beside it.
    pub report_sha256: String,
    /// Its deterministic flight from the origin, f64 body.
    pub eval_f64: Flight,
    /// The same at f32.
    pub eval_f32: Flight,
    /// The episode whose network was exported.
    pub selected_episode: u64,
    /// Its environment steps.
    pub env_steps: u64,
    /// Its validation flights (f64 body).
    pub validation: ValidationSummary,
    /// Its test-set flights.
    pub test: T,
    /// Wall-clock seconds, across resumes.
    pub wall_s: f64,
}

/// A run ready to train: the algorithm's state and its run directory.
pub struct Run<A> {
    /// The algorithm's state.
    pub algo: A,
    /// The run directory.
    pub dir: PathBuf,
    /// `run.json`.
    pub info: RunInfo,
    /// The checkpoint's record of the logs (a resumed run).
    resumed: Option<RunMark>,
    /// Held for the run's life.
    _lock: RunLock,
}

/// Writes `v` as pretty JSON (and a newline) to `path`, atomically; returns
/// the SHA-256 of the bytes written ([`file_sha256`]).
fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<String, RunError> {
    let text = serde_json::to_string_pretty(v).map_err(|source| RunError::Json {
        path: path.to_path_buf(),
        source,
    })? + "\n";
    write_atomic(path, text.as_bytes()).map_err(|source| RunError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(file_sha256(text.as_bytes()))
}

/// The default name of a config trained by `algo`:
/// `[ALGO-]OBJECTIVE-bBETA-rRHO` (no prefix for Racer).
pub fn default_name(algo: &str, cfg: &impl AlgoConfig) -> String {
    let s = cfg.shared();
    let prefix = if algo == "racer" {
        String::new()
    } else {
        format!("{algo}-")
    };
    format!(
        "{prefix}{}-b{}-r{}",
        s.objective.name(),
        s.body_beta,
        s.body_rho
    )
}

/// The default policy file of a config trained by `algo`: in its default
/// run directory, `runs/NAME-sSEED/NAME.policy` ([`default_name`]), so a
/// training never writes into `policies/` unless asked to.
pub fn default_out(algo: &str, cfg: &impl AlgoConfig) -> PathBuf {
    let name = default_name(algo, cfg);
    PathBuf::from(format!("runs/{name}-s{}/{name}.policy", cfg.shared().seed))
}

impl<A: Algorithm> Run<A> {
    /// A fresh run of `cfg`: checks everything first (nothing is created for
    /// a refused run), then creates the run directory with `config.toml`
    /// (the config as the run uses it, `algo` first).
    ///
    /// # Errors
    /// [`RunError::Refused`], an invalid config, I/O.
    pub fn fresh(mut cfg: A::Config, f: Fresh) -> Result<Self, RunError> {
        // Record the objective-dependent settings the run uses.
        cfg.resolve();
        let thread_pick = if cfg.shared().threads == 0 {
            Some(Self::pick_thread_count(&mut cfg)?)
        } else {
            None
        };
        // A::new checks the config: the one check of it (nothing is written yet).
        let mut algo = A::new(cfg)?;
        let s = algo.config().shared();
        let steps = f.steps.unwrap_or(DEFAULT_STEPS);
        if steps <= s.warmup_steps as u64 {
            return Err(RunError::Refused(format!(
                "--steps {steps} is not more than warmup_steps ({}): training would not start",
                s.warmup_steps
            )));
        }
        let out = f.out.unwrap_or_else(|| default_out(A::NAME, algo.config()));
        let stem = out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let dir = f
            .run_dir
            .unwrap_or_else(|| PathBuf::from(format!("runs/{stem}-s{}", s.seed)));
        check_output(&out)?;
        check_output(&out.with_extension("json"))?;
        if dir.exists() && !dir.is_dir() {
            return Err(RunError::Refused(format!(
                "--run-dir {} exists and is not a directory",
                dir.display()
            )));
        }
        if let Some(p) = &f.init_policy {
            let bytes = crate::fsio::read_regular(p, crate::fsio::MAX_POLICY_BYTES)?;
            algo.init_from_policy(&bytes)
                .map_err(|e| RunError::Refused(format!("{}: {e}", p.display())))?;
        }
        std::fs::create_dir_all(&dir).map_err(|source| RunError::Write {
            path: dir.clone(),
            source,
        })?;
        // The lock first: of two trainings started into one directory, the
        // second is refused here, naming the first. Taking it changes no
        // file (the PID is written once the run starts).
        let lock = RunLock::take(&dir)?;
        let held: Vec<&str> = RUN_FILES
            .iter()
            .copied()
            .filter(|n| dir.join(n).exists())
            .collect();
        if !held.is_empty() {
            if !crate::fsio::force() {
                return Err(RunError::Refused(format!(
                    "run directory {} holds a run ({}): continue it with --resume {}, or pass \
                     --force to start it over (its checkpoint and logs are then removed)",
                    dir.display(),
                    held.join(", "),
                    dir.display()
                )));
            }
            for n in held {
                let p = dir.join(n);
                std::fs::remove_file(&p).map_err(|source| RunError::Write { path: p, source })?;
            }
        }
        let config_toml = dir.join("config.toml");
        let text = toml::to_string(algo.config()).map_err(RunError::Toml)?;
        let text = format!("algo = \"{}\"\n{text}", A::NAME);
        write_atomic(&config_toml, text.as_bytes()).map_err(|source| RunError::Write {
            path: config_toml,
            source,
        })?;
        let info = RunInfo {
            out,
            steps,
            keep_best: f.keep_best,
            eval_every: f.eval_every,
            eval_all: f.eval_all,
            select_precise: f.select_precise,
            select_origin_precise: f.select_origin_precise,
            perfect_since: None,
            wall_s: 0.0,
            best: None,
            init_policy: f.init_policy,
            thread_pick,
            run_id: new_run_id(),
            exported_sha256: None,
            exported_report_sha256: None,
            sensors: algo.config().shared().sensors.clone(),
        };
        Ok(Self {
            algo,
            dir,
            info,
            resumed: None,
            _lock: lock,
        })
    }

    /// `threads = 0`: checks the rest of the config, measures the gradient
    /// steps/s on 1, 2, … threads (up to the CPUs this process may use) and
    /// writes the count [`pick_threads`] gives into `cfg`.
    fn pick_thread_count(cfg: &mut A::Config) -> Result<ThreadPick, RunError> {
        let mut probe = cfg.clone();
        probe.shared_mut().threads = 1;
        probe.validate()?;
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let rates = A::gradient_rates(&probe, cpus).ok_or_else(|| {
            RunError::Refused(format!(
                "threads = 0 (pick the count by measurement) is not supported by {}: give a count",
                A::NAME
            ))
        })??;
        let threads = pick_threads(&rates);
        cfg.shared_mut().threads = threads;
        Ok(ThreadPick {
            cpus,
            rates,
            threads,
        })
    }

    /// The run in `dir`, from its last checkpoint.
    ///
    /// # Errors
    /// [`RunError::Refused`] for a change that would alter the result, a
    /// damaged or another algorithm's checkpoint, I/O.
    pub fn resume(dir: &Path, r: Resume) -> Result<Self, RunError> {
        check_resumable(dir)?;
        let ckpt = dir.join("checkpoint.bin");
        let lock = RunLock::take(dir)?;
        let (mut algo, mark) = A::load_marked(&ckpt)?;
        let run_json = dir.join("run.json");
        let text = read_text(&run_json, MAX_CONFIG_BYTES)?;
        let mut info: RunInfo = serde_json::from_str(&text).map_err(|source| RunError::Json {
            path: run_json.clone(),
            source,
        })?;
        if parse_run_id(&info.run_id) != Some(mark.run_id) {
            return Err(RunError::Refused(format!(
                "{} belongs to run {}, but {} is run {}: a checkpoint from another run is \
                 refused (it would continue that run and cut this run's logs)",
                ckpt.display(),
                mark.run_id_hex(),
                run_json.display(),
                if info.run_id.is_empty() {
                    "(none)"
                } else {
                    &info.run_id
                }
            )));
        }
        if let Some(s) = r.steps {
            info.steps = s;
        }
        if let Some(o) = r.out {
            info.out = o;
        }
        info.eval_all |= r.eval_all;
        // A run from before `perfect_since`: its rows so far flew every
        // validation set; from its best on, skip as a fresh run would.
        if info.perfect_since.is_none() {
            let b = info.best.as_ref();
            if best_leaves_origin_only(b.map(|b| &b.score)) {
                info.perfect_since = b.map(|b| b.episode);
            }
        }
        if r.keep_best && !info.keep_best {
            return Err(RunError::Refused(
                "--keep-best must be given when the run starts (the run did not keep its best evaluations)".into(),
            ));
        }
        let threads = algo.config().shared().threads;
        if let Some(t) = r.threads {
            if t != threads {
                return Err(RunError::Refused(format!(
                    "--threads {t} differs from the run's {threads} (the result would change)"
                )));
            }
        }
        // The run may replace the policy file and the report it exported
        // itself (same bytes as it recorded); any other existing file
        // needs --force.
        let own = |path: &Path, sha: Option<&str>| {
            sha.is_some_and(|sha| {
                crate::fsio::read_regular(path, crate::fsio::MAX_POLICY_BYTES)
                    .is_ok_and(|b| file_sha256(&b) == sha)
            })
        };
        if !own(&info.out, info.exported_sha256.as_deref()) {
            check_output(&info.out)?;
        }
        let report = info.out.with_extension("json");
        if !own(&report, info.exported_report_sha256.as_deref()) {
            check_output(&report)?;
        }
        crate::fsio::check_writable(&info.out)?;
        algo.config_mut().shared_mut().sensors = info.sensors.clone();
        Ok(Self {
            algo,
            dir: dir.to_path_buf(),
            info,
            resumed: Some(mark),
            _lock: lock,
        })
    }

    /// Trains until the run's steps (or `minutes` of wall-clock across
    /// resumes, at an episode end), checkpointing, then exports the policy
    /// file and its JSON report, with `test`'s figures of the policy file's
    /// bytes (`glider train`: [`crate::test_set::test_figures`]). `progress`
    /// sees every episode.
    ///
    /// # Errors
    /// [`RunError::Diverged`], I/O, `test`'s error.
    pub fn train<T: Serialize>(
        self,
        minutes: Option<f64>,
        stop: Option<&AtomicBool>,
        progress: &mut dyn FnMut(&Progress),
        test: impl FnOnce(&[u8]) -> Result<T, RunError>,
    ) -> Result<Trained<T>, RunError> {
        let Run {
            mut algo,
            dir,
            mut info,
            resumed,
            _lock: mut lock,
        } = self;
        let name = info
            .out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "policy".into());
        let mut logs = Logs::open(&dir, resumed.as_ref())?;
        lock.claim()?;
        let saver = Checkpointer::new(&dir, &info);
        let evaluator = Evaluator::new(algo.config())?;
        let clock = Clock::start(info.wall_s);
        let steps0 = algo.counters().env_steps;
        let mut landings = Landings::default();
        let best = dir.join("best.bin");
        let every = algo.config().shared().checkpoint_every;
        let deadline = minutes.map(|m| m * 60.0);
        while algo.counters().env_steps < info.steps {
            if deadline.is_some_and(|d| clock.wall() >= d) {
                break;
            }
            if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                saver.save(&algo, &mut info, &mut logs, &clock)?;
                return Err(RunError::Interrupted {
                    dir,
                    episodes: algo.counters().episodes,
                });
            }
            let s = match algo.run_episode() {
                Ok(s) => s,
                Err(source @ TrainError::Diverged { .. }) => {
                    return Err(RunError::Diverged {
                        checkpoint: saver.path(),
                        episodes: algo.counters().episodes,
                        source,
                    })
                }
                Err(e) => return Err(e.into()),
            };
            logs.episodes.write(&EpisodeRow::of(&s))?;
            landings.push(&s);
            if algo.actor().is_some() && s.episode % info.eval_every == 0 {
                evaluator.evaluate(&algo, &s, &clock, &mut info, &mut logs.evals, &best)?;
            }
            progress(&Progress::after(
                &algo,
                s.episode,
                &info,
                &clock,
                steps0,
                &landings,
                evaluator.vset.len(),
            ));
            if every > 0 && s.episode % every == 0 {
                saver.save(&algo, &mut info, &mut logs, &clock)?;
            }
        }
        saver.save(&algo, &mut info, &mut logs, &clock)?;
        let trained = export(algo, &dir, &info, &name, &evaluator.vset, test)?;
        // Remember what was exported, so that a resume may replace it.
        info.exported_sha256 = Some(trained.policy_sha256.clone());
        info.exported_report_sha256 = Some(trained.report_sha256.clone());
        write_json(&dir.join("run.json"), &info)?;
        Ok(trained)
    }
}

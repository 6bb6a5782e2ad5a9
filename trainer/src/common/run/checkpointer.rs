//! What a training run writes as it goes: its two CSV logs ([`Logs`]), and
//! its checkpoints ([`Checkpointer`]), timed by the run's wall-clock
//! across resumes ([`Clock`]).

use super::{write_json, RunError, RunInfo};
use crate::common::checkpoint::{parse_run_id, RunMark, RUN_ID_LEN};
use crate::common::csvlog::{EpisodeRow, EvalRow, Log};
use crate::common::Algorithm;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The run's wall-clock: the seconds of the sessions before this one
/// (`run.json`'s `wall_s`) and this session's.
pub(super) struct Clock {
    start: Instant,
    before: f64,
}

impl Clock {
    /// Starts this session's count, after `before` seconds of earlier ones.
    pub(super) fn start(before: f64) -> Self {
        Self {
            start: Instant::now(),
            before,
        }
    }

    /// Seconds of this session.
    pub(super) fn session(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Seconds across sessions.
    pub(super) fn wall(&self) -> f64 {
        self.before + self.session()
    }
}

/// The run's `episodes.csv` and `evals.csv`.
pub(super) struct Logs {
    /// One row per episode.
    pub(super) episodes: Log<EpisodeRow>,
    /// One row per evaluation.
    pub(super) evals: Log<EvalRow>,
}

impl Logs {
    /// The logs in `dir`, cut back to what the checkpoint `resumed` records
    /// (a resumed run) or started afresh.
    ///
    /// # Errors
    /// [`RunError::Log`].
    pub(super) fn open(dir: &Path, resumed: Option<&RunMark>) -> Result<Self, RunError> {
        Ok(Self {
            episodes: Log::open(&dir.join("episodes.csv"), resumed.map(|m| &m.episodes))?,
            evals: Log::open(&dir.join("evals.csv"), resumed.map(|m| &m.evals))?,
        })
    }
}

/// Writes the run's checkpoint: the logs' rows up to it reach the disk
/// first, then `run.json`, then `checkpoint.bin`, marked with the run's id
/// and how far the logs go.
pub(super) struct Checkpointer {
    dir: PathBuf,
    run_id: [u8; RUN_ID_LEN],
}

impl Checkpointer {
    /// The checkpoints of the run in `dir` whose `run.json` is `info`.
    pub(super) fn new(dir: &Path, info: &RunInfo) -> Self {
        Self {
            dir: dir.to_path_buf(),
            run_id: parse_run_id(&info.run_id).unwrap_or_default(),
        }
    }

    /// The checkpoint file.
    pub(super) fn path(&self) -> PathBuf {
        self.dir.join("checkpoint.bin")
    }

    /// Writes `algo`'s checkpoint, and `info` with the wall-clock so far.
    ///
    /// # Errors
    /// I/O, [`RunError::Log`].
    pub(super) fn save<A: Algorithm>(
        &self,
        algo: &A,
        info: &mut RunInfo,
        logs: &mut Logs,
        clock: &Clock,
    ) -> Result<(), RunError> {
        // The rows up to this checkpoint reach the disk before it does.
        logs.episodes.sync()?;
        logs.evals.sync()?;
        info.wall_s = clock.wall();
        // run.json before the checkpoint: after a kill between the two,
        // the resumed run replays the episodes since the older
        // checkpoint and finds the same evaluations, none better
        // (strictly) than the best already recorded, so the result is
        // the uninterrupted one's.
        write_json(&self.dir.join("run.json"), info)?;
        let mark = RunMark {
            run_id: self.run_id,
            episodes: logs.episodes.mark(),
            evals: logs.evals.mark(),
        };
        algo.save_marked(&self.path(), &mark)?;
        Ok(())
    }
}

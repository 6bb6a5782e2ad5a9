//! One cell: its state on disk, and running it (or resuming it from its
//! checkpoint) by spawning the `glider` executable with the cell's `train`
//! arguments, from the sweep directory.
//!
//! Files in the cell's run directory besides those of `glider train`:
//! `train.log` (the training's stdout and stderr, appended by every
//! attempt), `failed.json` (the exit code and last error line of a
//! training that failed; removed when the cell is tried again) and `.lock`
//! (held while the cell runs, by this process and by the training it
//! spawned, so two runners never train the same cell at once).
use super::plan::{flag_value, Cell, Plan};
use super::SweepError;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The training log inside a cell's run directory.
pub const LOG_FILE: &str = "train.log";
/// The record of a failed training inside a cell's run directory.
pub const FAILED_FILE: &str = "failed.json";
/// The lock file inside a cell's run directory.
pub const LOCK_FILE: &str = ".lock";

/// Where a cell stands, from the files in its run directory.
#[derive(Clone, Debug, PartialEq)]
pub enum CellState {
    /// Nothing trained yet.
    Pending,
    /// Started and stopped (killed, time limit) or running: it resumes from
    /// its checkpoint.
    Started,
    /// The policy and its JSON are written.
    Finished,
    /// The training failed (diverged, bad config): the reason.
    Failed(String),
}

impl CellState {
    /// `pending`, `started`, `finished` or `failed`.
    pub fn name(&self) -> &'static str {
        match self {
            CellState::Pending => "pending",
            CellState::Started => "started",
            CellState::Finished => "finished",
            CellState::Failed(_) => "failed",
        }
    }
}

/// What `failed.json` records.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Failure {
    /// The training's exit code.
    pub exit_code: i32,
    /// Its last `error:` line (or last line) in `train.log`.
    pub error: String,
}

/// The state of `cell` in the sweep directory `dir`.
pub fn state(dir: &Path, cell: &Cell) -> CellState {
    let run = dir.join(&cell.run_dir);
    let policy = dir.join(&cell.policy);
    if policy.is_file() && policy.with_extension("json").is_file() {
        return CellState::Finished;
    }
    if let Ok(text) = std::fs::read_to_string(run.join(FAILED_FILE)) {
        let why = serde_json::from_str::<Failure>(&text)
            .map(|f| format!("exit code {}: {}", f.exit_code, f.error))
            .unwrap_or_else(|_| "failed.json does not parse".into());
        return CellState::Failed(why);
    }
    if run.join("checkpoint.bin").exists() {
        CellState::Started
    } else {
        CellState::Pending
    }
}

/// Flags of a fresh `glider train` that `--resume` refuses or takes from
/// the checkpoint (each with its value).
const NOT_ON_RESUME: [&str; 8] = [
    "--objective",
    "--beta",
    "--rho",
    "--seed",
    "--config",
    "--run-dir",
    "--threads",
    "--init-policy",
];

/// The arguments that resume `cell` from its checkpoint: `train --resume
/// RUN_DIR` and the cell's other options (budget, output, `--keep-best`).
pub fn resume_args(cell: &Cell) -> Vec<String> {
    let mut out = vec!["train".to_string(), "--resume".into(), cell.run_dir.clone()];
    let mut it = cell.args.iter().skip(1);
    while let Some(a) = it.next() {
        if NOT_ON_RESUME.contains(&a.as_str()) {
            it.next();
        } else if !NOT_ON_RESUME
            .iter()
            .any(|f| a.strip_prefix(f).is_some_and(|r| r.starts_with('=')))
        {
            out.push(a.clone());
        }
    }
    out
}

/// The arguments that start `cell` afresh with `threads` threads (unless
/// its args pin `--threads`).
pub fn fresh_args(cell: &Cell, threads: usize) -> Vec<String> {
    let mut out = cell.args.clone();
    // The sweep owns its cells' run directories: a cell that failed before
    // its first checkpoint starts over in its own directory.
    if !out.iter().any(|a| a == "--force") {
        out.push("--force".into());
    }
    if flag_value(&out, "--threads").is_none() {
        out.extend(["--threads".into(), threads.to_string()]);
    }
    out
}

/// The last `error:` line of the log's last 16 kB, else its last line.
pub fn last_error(log: &Path) -> String {
    let tail = tail(log, 16 << 10);
    tail.lines()
        .rev()
        .find(|l| l.starts_with("error:"))
        .or_else(|| tail.lines().rev().find(|l| !l.trim().is_empty()))
        .unwrap_or("(no output)")
        .to_string()
}

/// The last `bytes` bytes of a file, lossily decoded ("" if unreadable).
pub fn tail(path: &Path, bytes: u64) -> String {
    let Ok(mut f) = File::open(path) else {
        return String::new();
    };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(bytes)));
    let mut buf = Vec::new();
    let _ = f.read_to_end(&mut buf);
    String::from_utf8_lossy(&buf).into_owned()
}

/// What [`run_cell`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ran {
    /// The cell was finished already: nothing ran.
    AlreadyFinished,
    /// It trained from the start to the end of its budget.
    Trained,
    /// It resumed from its checkpoint and finished.
    Resumed,
}

/// Opens (creating) the lock file `path` and takes its lock: `None` if
/// another process holds it.
///
/// # Errors
/// I/O.
pub(super) fn take_lock(path: &Path) -> Result<Option<File>, SweepError> {
    let lock = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .map_err(|e| SweepError::io(path, e))?;
    let held = crate::fsio::try_lock(&lock).map_err(|e| SweepError::io(path, e))?;
    Ok(held.then_some(lock))
}

/// Sets up the spawned training: it dies with this thread (so a killed
/// runner leaves no training behind) and inherits the lock file (so the
/// lock lasts until the training has gone too).
fn guard_child(cmd: &mut Command, lock: &File) {
    use std::os::unix::io::AsRawFd;
    use std::os::unix::process::CommandExt;
    let fd = lock.as_raw_fd();
    // SAFETY: only async-signal-safe calls (prctl, getppid, fcntl, _exit)
    // run between fork and exec, on values copied into the closure.
    let parent = std::process::id() as libc::pid_t;
    unsafe {
        cmd.pre_exec(move || {
            #[cfg(target_os = "linux")]
            {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The parent died before prctl: do not train unguarded.
                if libc::getppid() != parent {
                    libc::_exit(137);
                }
            }
            let flags = libc::fcntl(fd, libc::F_GETFD);
            if flags < 0 || libc::fcntl(fd, libc::F_SETFD, flags & !libc::FD_CLOEXEC) < 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// Runs cell `index` of `plan` in the sweep directory `dir` with the
/// `glider` executable `exe`: resumes it from its checkpoint if it has one,
/// else starts it with `threads` threads; a finished cell is a no-op. The
/// training's output goes to the cell's `train.log`.
///
/// # Errors
/// An index out of range, a cell that another process is running, a
/// training that fails (then `failed.json` records it) or is killed (it
/// resumes on the next call), I/O.
pub fn run_cell(
    dir: &Path,
    plan: &Plan,
    index: usize,
    threads: usize,
    exe: &Path,
) -> Result<Ran, SweepError> {
    run_as(dir, plan.cell(index)?, threads, exe)
}

/// [`run_cell`] of any `cell` (a plan's, or a fallback attempt's: its own
/// run directory, policy and arguments; [`super::fallback`]).
///
/// # Errors
/// As [`run_cell`].
pub fn run_as(dir: &Path, cell: &Cell, threads: usize, exe: &Path) -> Result<Ran, SweepError> {
    let index = cell.index;
    if threads == 0 {
        return Err(SweepError::Invalid("threads must be at least 1".into()));
    }
    let cerr = |why: String| SweepError::Cell {
        index,
        name: cell.name.clone(),
        why,
    };
    let run: PathBuf = dir.join(&cell.run_dir);
    std::fs::create_dir_all(&run).map_err(|e| SweepError::io(&run, e))?;
    let Some(lock) = take_lock(&run.join(LOCK_FILE))? else {
        return Err(cerr(
            "is being run by another process (its .lock is held)".into(),
        ));
    };
    if state(dir, cell) == CellState::Finished {
        return Ok(Ran::AlreadyFinished);
    }
    let failed = run.join(FAILED_FILE);
    if failed.exists() {
        std::fs::remove_file(&failed).map_err(|e| SweepError::io(&failed, e))?;
    }
    let resume = run.join("checkpoint.bin").exists();
    let args = if resume {
        resume_args(cell)
    } else {
        fresh_args(cell, threads)
    };
    let log_path = run.join(LOG_FILE);
    let mut log = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| SweepError::io(&log_path, e))?;
    writeln!(
        log,
        "== glider {} ({})",
        args.join(" "),
        if resume { "resumed" } else { "fresh" }
    )
    .map_err(|e| SweepError::io(&log_path, e))?;
    let err_log = log.try_clone().map_err(|e| SweepError::io(&log_path, e))?;
    let mut cmd = Command::new(exe);
    cmd.args(&args)
        .current_dir(dir)
        .env_remove("GLIDER_FAULT_WRITE")
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err_log);
    guard_child(&mut cmd, &lock);
    let status = cmd
        .status()
        .map_err(|e| cerr(format!("cannot start {}: {e}", exe.display())))?;
    match status.code() {
        Some(0) if state(dir, cell) == CellState::Finished => {
            Ok(if resume { Ran::Resumed } else { Ran::Trained })
        }
        Some(0) => Err(cerr(format!(
            "glider train exited 0 but {} or its JSON is missing",
            cell.policy
        ))),
        Some(code) => {
            let f = Failure {
                exit_code: code,
                error: last_error(&log_path),
            };
            let text = serde_json::to_string_pretty(&f).unwrap_or_default() + "\n";
            crate::fsio::write_atomic(&failed, text.as_bytes())
                .map_err(|e| SweepError::io(&failed, e))?;
            Err(cerr(format!(
                "glider train failed (exit code {code}): {} (see {})",
                f.error,
                log_path.display()
            )))
        }
        None => {
            use std::os::unix::process::ExitStatusExt;
            Err(cerr(format!(
                "glider train was killed (signal {}); run the cell again to resume it",
                status.signal().unwrap_or(0)
            )))
        }
    }
}

/// Progress of a running cell from the last status line of its
/// `train.log` (`… | STEPS/TOTAL steps, SECONDS s`): (steps, seconds).
pub fn progress(dir: &Path, cell: &Cell) -> Option<(u64, f64)> {
    let t = tail(&dir.join(&cell.run_dir).join(LOG_FILE), 4096);
    t.lines().rev().find_map(|l| {
        let last = l.rsplit(" | ").next()?;
        let (steps, rest) = last.split_once(" steps, ")?;
        let (done, _) = steps.split_once('/')?;
        let secs = rest.strip_suffix(" s")?;
        Some((done.trim().parse().ok()?, secs.trim().parse().ok()?))
    })
}

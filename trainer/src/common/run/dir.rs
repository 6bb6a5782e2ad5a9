//! The run directory's ownership: the files that make a run, the lock one
//! training holds on the directory for its life, the check that a
//! directory can be resumed, and the run id.

use super::RunError;
use crate::common::checkpoint::RunMark;
use std::path::{Path, PathBuf};

/// The files of a run directory that belong to the run: a fresh run
/// refuses a directory holding any of them (unless `--force`, which removes
/// them first).
pub const RUN_FILES: [&str; 6] = [
    "config.toml",
    "run.json",
    "checkpoint.bin",
    "best.bin",
    "episodes.csv",
    "evals.csv",
];

/// The advisory lock a training holds on its run directory for its whole
/// life (`DIR/train.lock`, holding the PID of the holder).
#[derive(Debug)]
pub struct RunLock {
    file: std::fs::File,
    path: PathBuf,
}

impl RunLock {
    /// Takes the lock of run directory `dir` (which must exist).
    ///
    /// # Errors
    /// [`RunError::Busy`] naming the holder's PID, or I/O.
    pub fn take(dir: &Path) -> Result<Self, RunError> {
        use std::io::Read as _;
        let path = dir.join("train.lock");
        let werr = |source| RunError::Write {
            path: path.clone(),
            source,
        };
        let mut f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(werr)?;
        match crate::fsio::try_lock(&f) {
            Ok(true) => {}
            Ok(false) => {
                let mut text = String::new();
                let _ = f.read_to_string(&mut text);
                let holder = match text.trim() {
                    "" => "its lock is held".to_string(),
                    t => t.to_string(),
                };
                return Err(RunError::Busy {
                    dir: dir.to_path_buf(),
                    holder,
                });
            }
            Err(e) => return Err(werr(e)),
        }
        Ok(Self { file: f, path })
    }

    /// Writes this process's PID into the lock file (once the run has
    /// passed its checks: a refused command changes nothing).
    ///
    /// # Errors
    /// I/O.
    pub fn claim(&mut self) -> Result<(), RunError> {
        use std::io::{Seek as _, Write as _};
        let werr = |source| RunError::Write {
            path: self.path.clone(),
            source,
        };
        self.file.set_len(0).map_err(werr)?;
        self.file.rewind().map_err(werr)?;
        writeln!(self.file, "PID {}", std::process::id()).map_err(werr)
    }
}

/// Checks that `dir` is a run directory with a checkpoint, saying what to
/// do if not.
///
/// # Errors
/// [`RunError::Refused`].
pub fn check_resumable(dir: &Path) -> Result<(), RunError> {
    if !dir.is_dir() {
        return Err(RunError::Refused(format!(
            "--resume {}: no such run directory",
            dir.display()
        )));
    }
    if !dir.join("checkpoint.bin").exists() {
        return Err(RunError::Refused(format!(
            "--resume {}: the run has no checkpoint yet (it stopped before its first, \
             `checkpoint_every` episodes in); start it again without --resume (--force \
             replaces what it left)",
            dir.display()
        )));
    }
    Ok(())
}

/// A fresh random run id (32 hexadecimal digits), from the OS's entropy.
pub(super) fn new_run_id() -> String {
    use rand::RngCore as _;
    let mut id = [0u8; crate::common::checkpoint::RUN_ID_LEN];
    rand::rngs::OsRng.fill_bytes(&mut id);
    RunMark {
        run_id: id,
        ..RunMark::default()
    }
    .run_id_hex()
}

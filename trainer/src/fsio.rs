//! Reading and writing files safely: inputs must be regular files under a
//! size limit (so `/dev/zero` or a FIFO cannot hang a command or exhaust
//! memory), and outputs are written atomically (a temporary file beside the
//! target, flushed to disk, then renamed over it), so a kill at any moment
//! leaves either the old file or the new one, never a partial one.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// Size limit of a policy file (`glider eval --policy`): 64 MiB.
pub const MAX_POLICY_BYTES: u64 = 64 << 20;
/// Size limit of a torques file (`glider simulate --torques`): 64 MiB.
pub const MAX_TORQUES_BYTES: u64 = 64 << 20;
/// Size limit of a training config (`--config`) and of `run.json`: 1 MiB.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// Size limit of a CSV read by `glider plot` and `glider study`, and of a
/// run's `episodes.csv`/`evals.csv` on resume: 1 GiB.
pub const MAX_CSV_BYTES: u64 = 1 << 30;
/// Size limit of a checkpoint: 16 GiB.
pub const MAX_CHECKPOINT_BYTES: u64 = 16 << 30;

/// Why an input file was not read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The OS refused (missing file, permissions, ...). The OS error is
    /// part of the message (not a separate `source`, so that an error chain
    /// does not print it twice).
    #[error("cannot read {path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        cause: std::io::Error,
    },
    /// A directory, device, FIFO or socket.
    #[error("{path} is not a regular file")]
    NotAFile {
        /// The file.
        path: String,
    },
    /// Larger than the command's limit.
    #[error("{path} is larger than the {limit}-byte limit for this input")]
    TooLarge {
        /// The file.
        path: String,
        /// The limit in bytes.
        limit: u64,
    },
    /// A text input that is not UTF-8.
    #[error("{path} is not UTF-8 text")]
    NotText {
        /// The file.
        path: String,
    },
}

impl InputError {
    /// What went wrong, without the file's name (for a message that names
    /// the file in its own words).
    pub fn reason(&self) -> String {
        match self {
            InputError::Io { cause, .. } => cause.to_string(),
            InputError::NotAFile { .. } => "not a regular file".into(),
            InputError::TooLarge { limit, .. } => {
                format!("larger than the {limit}-byte limit for this input")
            }
            InputError::NotText { .. } => "not UTF-8 text".into(),
        }
    }
}

/// Opens `path` for reading if it is a regular file of at most `limit`
/// bytes (checked before any byte is read; a FIFO is never opened).
///
/// # Errors
/// [`InputError`].
pub fn open_regular(path: &Path, limit: u64) -> Result<File, InputError> {
    let p = || path.display().to_string();
    let io = |cause| InputError::Io { path: p(), cause };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(InputError::NotAFile { path: p() });
    }
    if meta.len() > limit {
        return Err(InputError::TooLarge { path: p(), limit });
    }
    File::open(path).map_err(io)
}

/// Reads a regular file of at most `limit` bytes (see [`open_regular`]);
/// a file that grows past the limit while being read is refused too.
///
/// # Errors
/// [`InputError`].
pub fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, InputError> {
    let f = open_regular(path, limit)?;
    let mut bytes = Vec::new();
    f.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|cause| InputError::Io {
            path: path.display().to_string(),
            cause,
        })?;
    if bytes.len() as u64 > limit {
        return Err(InputError::TooLarge {
            path: path.display().to_string(),
            limit,
        });
    }
    Ok(bytes)
}

/// [`read_regular`] for UTF-8 text.
///
/// # Errors
/// [`InputError`].
pub fn read_text(path: &Path, limit: u64) -> Result<String, InputError> {
    String::from_utf8(read_regular(path, limit)?).map_err(|_| InputError::NotText {
        path: path.display().to_string(),
    })
}

/// The suffix of a gzip-compressed table that [`open_table`] reads in
/// place of the plain one (`episodes.csv.gz` for `episodes.csv`).
pub const GZ_SUFFIX: &str = ".gz";

/// `path` with [`GZ_SUFFIX`] appended: where the compressed copy of a
/// table is kept.
pub fn gz_twin(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(GZ_SUFFIX);
    PathBuf::from(s)
}

/// Opens a text table (a CSV log) for reading, compressed or not: `path`
/// itself when it exists (gzip-decoded when its name ends in `.gz`),
/// otherwise its compressed copy [`gz_twin`]`(path)`. The file must be a
/// regular file of at most `limit` bytes, and its decompressed contents
/// may not exceed `limit` either (a read past it fails with an error that
/// names the limit), so a small compressed file cannot expand without
/// bound.
///
/// # Errors
/// [`InputError`]; a missing table is reported under `path`'s own name.
pub fn open_table(path: &Path, limit: u64) -> Result<Box<dyn Read>, InputError> {
    let twin = gz_twin(path);
    let (file, gz) = if !path.exists() && twin.is_file() {
        (open_regular(&twin, limit)?, true)
    } else {
        let gz = path.to_str().is_some_and(|s| s.ends_with(GZ_SUFFIX));
        (open_regular(path, limit)?, gz)
    };
    if !gz {
        return Ok(Box::new(file));
    }
    Ok(Box::new(Capped {
        inner: flate2::read::MultiGzDecoder::new(std::io::BufReader::new(file)),
        left: limit,
        limit,
    }))
}

/// A reader that fails once more than `limit` bytes have been read.
struct Capped<R> {
    inner: R,
    left: u64,
    limit: u64,
}

impl<R: Read> Read for Capped<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        match self.left.checked_sub(n as u64) {
            Some(left) => {
                self.left = left;
                Ok(n)
            }
            None => Err(std::io::Error::other(format!(
                "decompressed contents exceed the {}-byte limit for this input",
                self.limit
            ))),
        }
    }
}

/// The temporary file [`write_atomic`] writes before renaming it to `path`:
/// `.NAME.tmp` in the same directory (so the rename stays on one file
/// system).
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp"))
}

/// Writes `bytes` to `path` atomically: to [`temp_path`], `fsync`, rename
/// over `path`, then `fsync` of the directory (on Unix), so that after a
/// kill or a crash `path` holds either its old or its new contents. The
/// temporary file is removed if anything fails.
///
/// # Errors
/// The I/O error.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_path(path);
    let fault = fault_point();
    let res = (|| {
        let mut f = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)?;
        if fault == Some(Fault::MidWrite) {
            f.write_all(&bytes[..bytes.len() / 2])?;
            f.sync_all()?;
            std::process::abort();
        }
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        if fault == Some(Fault::BeforeRename) {
            std::process::abort();
        }
        std::fs::rename(&tmp, path)?;
        sync_dir(path);
        Ok(())
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Where [`write_atomic`] stops the process under the test hook.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Fault {
    /// Half the bytes are in the temporary file.
    MidWrite,
    /// The temporary file is complete and synced, not yet renamed.
    BeforeRename,
}

/// Fault injection for the kill test (`trainer/tests/kill_resume.rs`):
/// with `GLIDER_FAULT_WRITE=K:h` (or `K:r`) in the environment, the K-th
/// call of [`write_atomic`] in the process (counted from 1) aborts it
/// half-way through writing the temporary file (`h`) or after its fsync,
/// before the rename (`r`) — the two moments a kill signal can rarely be
/// timed to hit from outside on a fast disk. Unset: no effect.
fn fault_point() -> Option<Fault> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let n = WRITES.fetch_add(1, Ordering::Relaxed) + 1;
    let spec = std::env::var("GLIDER_FAULT_WRITE").ok()?;
    let (k, phase) = spec.split_once(':')?;
    if k.parse::<u64>().ok()? != n {
        return None;
    }
    match phase {
        "h" => Some(Fault::MidWrite),
        "r" => Some(Fault::BeforeRename),
        _ => None,
    }
}

/// Flushes the directory entry of `path` to disk (best effort: not every
/// platform can open a directory).
pub fn sync_dir(path: &Path) {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// An output that cannot be written ([`check_writable`], [`check_output`],
/// [`write_output`]). As in [`InputError`], the OS error is part of the
/// message, not a `source`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The output exists and this process did not create it: the one rule
    /// of every command (`--force` overwrites).
    #[error("{path} exists; pass --force to overwrite it")]
    Exists {
        /// The path.
        path: String,
    },
    /// The output path names a device, FIFO or socket (never written, even
    /// with `--force`).
    #[error("{path} exists and is not a regular file")]
    NotAFile {
        /// The path.
        path: String,
    },
    /// The output path is a directory.
    #[error("{path} is a directory")]
    IsDir {
        /// The path.
        path: String,
    },
    /// Its directory is missing and cannot be created.
    #[error("cannot create {path}: {cause}")]
    Create {
        /// The path.
        path: String,
        /// The cause.
        cause: std::io::Error,
    },
    /// Its directory does not accept a new file.
    #[error("cannot write {path}: {cause}")]
    Write {
        /// The path.
        path: String,
        /// The cause.
        cause: std::io::Error,
    },
}

/// Checks, before any work, that `path` can be written: its directory
/// exists (or can be created) and accepts a new file, and `path` itself is
/// not a directory. Leaves nothing behind that was not there (a directory
/// it had to create is removed again).
///
/// # Errors
/// [`OutputError`], naming `path`.
pub fn check_writable(path: &Path) -> Result<(), OutputError> {
    let shown = || path.display().to_string();
    if path.is_dir() {
        return Err(OutputError::IsDir { path: shown() });
    }
    let parent = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    // The highest missing ancestor, to remove again after the probe.
    let mut created = None;
    if !parent.exists() {
        let mut top = parent.clone();
        while let Some(up) = top.parent() {
            if up.as_os_str().is_empty() || up.exists() {
                break;
            }
            top = up.to_path_buf();
        }
        std::fs::create_dir_all(&parent).map_err(|cause| OutputError::Create {
            path: shown(),
            cause,
        })?;
        created = Some(top);
    }
    // A name of its own (not `temp_path`, which a killed write may have
    // left behind), overwritten if a killed probe left it.
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let probe = path.with_file_name(format!(".{name}.probe"));
    let res = OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(&probe)
        .map(drop);
    let _ = std::fs::remove_file(&probe);
    if let Some(top) = created {
        let _ = std::fs::remove_dir_all(top);
    }
    res.map_err(|cause| OutputError::Write {
        path: shown(),
        cause,
    })
}

/// Takes the exclusive `flock` of `f` without waiting: `Ok(false)` if
/// another open file description holds it (the run directory's and a
/// sweep cell's locks).
///
/// # Errors
/// The OS error of `flock` other than `EWOULDBLOCK`.
pub fn try_lock(f: &File) -> std::io::Result<bool> {
    use std::os::unix::io::AsRawFd;
    // SAFETY: flock on a file descriptor this `File` owns.
    if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
        Ok(false)
    } else {
        Err(e)
    }
}

static FORCE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The files this process wrote with [`write_output`] (absolute paths): a
/// command may replace what it created itself in this run.
static CREATED: std::sync::Mutex<std::collections::BTreeSet<PathBuf>> =
    std::sync::Mutex::new(std::collections::BTreeSet::new());

/// Sets whether outputs that exist may be overwritten (the command line's
/// `--force`, one flag for every command).
pub fn set_force(force: bool) {
    FORCE.store(force, std::sync::atomic::Ordering::Relaxed);
}

/// Whether `--force` was given ([`set_force`]).
pub fn force() -> bool {
    FORCE.load(std::sync::atomic::Ordering::Relaxed)
}

fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

/// Whether this process created `path` with [`write_output`].
pub fn created_here(path: &Path) -> bool {
    CREATED
        .lock()
        .map(|c| c.contains(&absolute(path)))
        .unwrap_or(false)
}

/// Checks, before any work, that `path` may be written by this command:
/// [`check_writable`], and if it exists, that it is a regular file that this
/// process created or `--force` was given ([`set_force`]).
///
/// # Errors
/// [`OutputError::Exists`] (the message names `--force`),
/// [`OutputError::NotAFile`], or [`check_writable`]'s.
pub fn check_output(path: &Path) -> Result<(), OutputError> {
    let shown = || path.display().to_string();
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        if meta.is_dir() {
            return Err(OutputError::IsDir { path: shown() });
        }
        let meta = std::fs::metadata(path).unwrap_or(meta);
        if !meta.is_file() {
            return Err(OutputError::NotAFile { path: shown() });
        }
        if !force() && !created_here(path) {
            return Err(OutputError::Exists { path: shown() });
        }
    }
    check_writable(path)
}

/// Writes an output file of a command: [`check_output`], its directory
/// created if missing, then [`write_atomic`]; the path is remembered as
/// created by this process.
///
/// # Errors
/// [`OutputError`].
pub fn write_output(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    check_output(path)?;
    let shown = || path.display().to_string();
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|cause| OutputError::Create {
            path: shown(),
            cause,
        })?;
    }
    write_atomic(path, bytes).map_err(|cause| OutputError::Write {
        path: shown(),
        cause,
    })?;
    if let Ok(mut c) = CREATED.lock() {
        c.insert(absolute(path));
    }
    Ok(())
}

/// Says on standard error that a command wrote `path` (one `wrote …` line
/// per file, every command).
pub fn wrote(path: &Path) {
    eprintln!("wrote {}", path.display());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_read_plain_or_compressed_within_the_limit() {
        let dir = std::env::temp_dir().join(format!("glider-fsio-gz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = "a,b\n1,2\n".repeat(100);
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        enc.write_all(text.as_bytes()).unwrap();
        let packed = enc.finish().unwrap();
        let plain = dir.join("t.csv");
        std::fs::write(gz_twin(&plain), &packed).unwrap();
        let read = |p: &Path, limit| -> std::io::Result<String> {
            let mut s = String::new();
            open_table(p, limit).unwrap().read_to_string(&mut s)?;
            Ok(s)
        };
        // Only the compressed copy exists: read through the plain name.
        assert_eq!(read(&plain, 1 << 20).unwrap(), text);
        assert_eq!(read(&gz_twin(&plain), 1 << 20).unwrap(), text);
        // Expanding past the limit fails; the compressed file is under it.
        assert!(packed.len() < 200);
        let e = read(&plain, 200).unwrap_err();
        assert!(e.to_string().contains("200-byte limit"), "{e}");
        // The plain file wins when both exist.
        std::fs::write(&plain, "x\n").unwrap();
        assert_eq!(read(&plain, 1 << 20).unwrap(), "x\n");
        // Neither: the error names the plain file.
        let missing = dir.join("none.csv");
        let e = open_table(&missing, 1 << 20).err().unwrap();
        assert!(
            e.to_string().contains("none.csv") && !e.to_string().contains(".gz"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn outputs_are_not_overwritten_unless_created_here() {
        let dir = std::env::temp_dir().join(format!("glider-fsio-out-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let old = dir.join("old.txt");
        std::fs::write(&old, b"user's").unwrap();
        let e = write_output(&old, b"ours").unwrap_err();
        assert!(matches!(e, OutputError::Exists { .. }), "{e}");
        assert!(e.to_string().contains("--force"), "{e}");
        assert_eq!(std::fs::read(&old).unwrap(), b"user's");
        let new = dir.join("sub/new.txt");
        write_output(&new, b"one").unwrap();
        // What this process created it may replace.
        write_output(&new, b"two").unwrap();
        assert_eq!(std::fs::read(&new).unwrap(), b"two");
        let e = check_output(Path::new("/dev/null")).unwrap_err();
        assert!(matches!(e, OutputError::NotAFile { .. }), "{e}");
        assert!(matches!(
            check_output(&dir).unwrap_err(),
            OutputError::IsDir { .. }
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn devices_and_fifos_are_refused_without_reading() {
        let e = read_regular(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(matches!(e, InputError::NotAFile { .. }), "{e}");
        let dir = std::env::temp_dir().join(format!("glider-fsio-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let big = dir.join("big");
        std::fs::write(&big, vec![0u8; 100]).unwrap();
        let e = read_regular(&big, 99).unwrap_err();
        assert!(matches!(e, InputError::TooLarge { limit: 99, .. }), "{e}");
        assert_eq!(read_regular(&big, 100).unwrap().len(), 100);
        write_atomic(&big, b"new").unwrap();
        assert_eq!(std::fs::read(&big).unwrap(), b"new");
        assert!(!temp_path(&big).exists());
        assert!(check_writable(&dir).is_err());
        assert!(check_writable(&dir.join("a/b/c.policy")).is_ok());
        // A temporary file left by a killed write does not block the check
        // (the kill test found that).
        std::fs::write(temp_path(&big), b"half").unwrap();
        assert!(check_writable(&big).is_ok());
        write_atomic(&big, b"again").unwrap();
        assert!(!temp_path(&big).exists());
        assert!(!dir.join("a").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

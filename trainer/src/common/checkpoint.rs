//! The checkpoint file: a header naming the algorithm, with the body's
//! length and CRC-32, so that another algorithm's checkpoint, another
//! version's, and any damage (a flipped byte, a truncation, appended bytes)
//! is refused instead of resumed.
//!
//! Layout (all little-endian), [`CHECKPOINT_VERSION`] 8:
//!
//! | bytes | field |
//! |---|---|
//! | 12 | [`CHECKPOINT_MAGIC`] `GLIDER-TRAIN` |
//! | 2 | version (u16) |
//! | 8 | the algorithm's name ([`crate::common::Algorithm::NAME`]), ASCII, zero-padded (the padding must be zero) |
//! | 16 | the run id ([`RunMark::run_id`]; all zero for a state saved outside a run) |
//! | 8 + 8 + 4 | `episodes.csv` up to this checkpoint: rows (u64), bytes (u64, header line included), CRC-32 of those bytes (u32) |
//! | 8 + 8 + 4 | `evals.csv`, the same |
//! | 8 | body length in bytes (u64) |
//! | 4 | CRC-32 (ISO-HDLC) of every header byte after the magic and before this field, then the body (u32) |
//! | length | the body: the postcard serialisation of the algorithm's state |
//!
//! The header ([`HEADER_LEN`] bytes) is read and checked before the body:
//! a file whose size disagrees with its header is refused without reading
//! it. Version 7 had no run id and no log marks, and its CRC covered the
//! body only.
//!
//! Versions 1–5 were Racer's alone, with the magic `GLIDER-RACER` and no
//! algorithm field; they are refused with a message saying so. The file is
//! written with [`write_atomic`](crate::fsio::write_atomic).

use crate::common::Algorithm;
use std::path::Path;

/// The first bytes of a checkpoint file.
pub const CHECKPOINT_MAGIC: &[u8; 12] = b"GLIDER-TRAIN";

/// The magic of the Racer-only checkpoints (versions 1–5).
pub const OLD_RACER_MAGIC: &[u8; 12] = b"GLIDER-RACER";

/// Checkpoint layout version, after [`CHECKPOINT_MAGIC`]. Changes whenever
/// the serialised state of any algorithm or the frame changes (6: the
/// algorithm's name in the header; the shared modules' state layout; 7:
/// Racer's `lockstep` and `lockstep_split` settings; 8: the run id and the
/// logs' marks in the header, the CRC over the header too).
pub const CHECKPOINT_VERSION: u16 = 8;

/// Bytes of the algorithm's name in the header.
pub const ALGO_LEN: usize = 8;

/// Bytes of the run id.
pub const RUN_ID_LEN: usize = 16;

/// Bytes of one log's mark: rows, bytes, CRC-32.
const MARK_LEN: usize = 8 + 8 + 4;

/// Bytes before the body.
pub const HEADER_LEN: usize = 12 + 2 + ALGO_LEN + RUN_ID_LEN + 2 * MARK_LEN + 8 + 4;

/// How much of a CSV log a checkpoint covers: its first `bytes` bytes (the
/// header line and `rows` whole rows), whose CRC-32 is `crc`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LogMark {
    /// Rows (lines after the header).
    pub rows: u64,
    /// Bytes, the header line included.
    pub bytes: u64,
    /// CRC-32 (ISO-HDLC) of those bytes.
    pub crc: u32,
}

/// What a checkpoint records of the run it belongs to: the run's id (also
/// in its `run.json`) and how far each of its logs had been written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunMark {
    /// Random, drawn when the run starts; all zero outside a run.
    pub run_id: [u8; RUN_ID_LEN],
    /// `episodes.csv`.
    pub episodes: LogMark,
    /// `evals.csv`.
    pub evals: LogMark,
}

impl RunMark {
    /// The run id as 32 hexadecimal digits (as in `run.json`).
    pub fn run_id_hex(&self) -> String {
        self.run_id.iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// Parses 32 hexadecimal digits into a run id.
pub fn parse_run_id(hex: &str) -> Option<[u8; RUN_ID_LEN]> {
    if hex.len() != 2 * RUN_ID_LEN || !hex.is_ascii() {
        return None;
    }
    let mut id = [0u8; RUN_ID_LEN];
    for (i, b) in id.iter_mut().enumerate() {
        *b = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(id)
}

/// Why a checkpoint cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Reading or writing the file.
    #[error("checkpoint {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A checkpoint written by another version of the trainer (or not a
    /// checkpoint at all).
    #[error(
        "checkpoint {path} is not a version-{expected} glider checkpoint ({found}); \
         resume it with the glider build that wrote it"
    )]
    Version {
        /// The file.
        path: String,
        /// What the header holds.
        found: String,
        /// [`CHECKPOINT_VERSION`].
        expected: u16,
    },
    /// Another algorithm's checkpoint.
    #[error(
        "checkpoint {path} holds a {found} run, not {expected}: resume it with --algo {found} \
         (or leave --algo out)"
    )]
    Algorithm {
        /// The file.
        path: String,
        /// The algorithm named in its header.
        found: String,
        /// The algorithm that was asked to load it.
        expected: &'static str,
    },
    /// A checkpoint that does not encode or decode.
    #[error("checkpoint {path} does not encode or decode")]
    Codec {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: postcard::Error,
    },
    /// A damaged checkpoint: wrong length or CRC.
    #[error("checkpoint {path} refused: {what}")]
    Corrupt {
        /// The file.
        path: String,
        /// What failed.
        what: String,
    },
    /// A checkpoint that is not a regular file or is too large.
    #[error(transparent)]
    Input(#[from] crate::fsio::InputError),
}

fn algo_field(name: &str) -> [u8; ALGO_LEN] {
    let mut f = [0u8; ALGO_LEN];
    let n = name.len().min(ALGO_LEN);
    f[..n].copy_from_slice(&name.as_bytes()[..n]);
    f
}

/// The whole file for `body`, written by algorithm `algo`, for the run
/// `mark`.
pub fn frame(algo: &str, mark: &RunMark, body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + body.len());
    out.extend_from_slice(CHECKPOINT_MAGIC);
    out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    out.extend_from_slice(&algo_field(algo));
    out.extend_from_slice(&mark.run_id);
    for m in [&mark.episodes, &mark.evals] {
        out.extend_from_slice(&m.rows.to_le_bytes());
        out.extend_from_slice(&m.bytes.to_le_bytes());
        out.extend_from_slice(&m.crc.to_le_bytes());
    }
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    let mut h = crc32fast::Hasher::new();
    h.update(&out[CHECKPOINT_MAGIC.len()..]);
    h.update(body);
    out.extend_from_slice(&h.finalize().to_le_bytes());
    out.extend_from_slice(body);
    out
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut x = [0u8; 8];
    x.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(x)
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    let mut x = [0u8; 4];
    x.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(x)
}

/// The run mark of a whole header (`HEADER_LEN` bytes).
fn mark_of(header: &[u8]) -> RunMark {
    let at = 12 + 2 + ALGO_LEN;
    let mut run_id = [0u8; RUN_ID_LEN];
    run_id.copy_from_slice(&header[at..at + RUN_ID_LEN]);
    let log = |at: usize| LogMark {
        rows: u64_at(header, at),
        bytes: u64_at(header, at + 8),
        crc: u32_at(header, at + 16),
    };
    let at = at + RUN_ID_LEN;
    RunMark {
        run_id,
        episodes: log(at),
        evals: log(at + MARK_LEN),
    }
}

/// The algorithm named in the header of `bytes` (read from `path`), after
/// checking the magic and version.
///
/// # Errors
/// [`CheckpointError::Version`] for another magic or version,
/// [`CheckpointError::Corrupt`] for a header cut short.
pub fn algorithm_of(path: &str, bytes: &[u8]) -> Result<String, CheckpointError> {
    let n = CHECKPOINT_MAGIC.len();
    let found = match bytes.get(..n + 2) {
        Some(h) if &h[..n] == CHECKPOINT_MAGIC => {
            let v = u16::from_le_bytes([h[n], h[n + 1]]);
            (v != CHECKPOINT_VERSION).then(|| format!("version {v}"))
        }
        Some(h) if &h[..n] == OLD_RACER_MAGIC => Some(format!(
            "a version-{} Racer checkpoint of an older glider",
            u16::from_le_bytes([h[n], h[n + 1]])
        )),
        _ => Some("no checkpoint header".into()),
    };
    if let Some(found) = found {
        return Err(CheckpointError::Version {
            path: path.into(),
            found,
            expected: CHECKPOINT_VERSION,
        });
    }
    let field = bytes
        .get(n + 2..n + 2 + ALGO_LEN)
        .ok_or_else(|| CheckpointError::Corrupt {
            path: path.into(),
            what: format!("truncated header ({} of {HEADER_LEN} bytes)", bytes.len()),
        })?;
    let name: Vec<u8> = field.iter().copied().take_while(|&b| b != 0).collect();
    if field[name.len()..].iter().any(|&b| b != 0) {
        return Err(CheckpointError::Corrupt {
            path: path.into(),
            what: "the algorithm field's padding is not zero: the header is damaged".into(),
        });
    }
    Ok(String::from_utf8_lossy(&name).into_owned())
}

/// Checks a checkpoint's header (its first [`HEADER_LEN`] bytes, read
/// from `path`, a file of `file_len` bytes): magic, version, algorithm
/// (`algo`), and that the body length it gives is what the file holds.
/// Returns the body length and the run mark.
///
/// # Errors
/// [`CheckpointError::Version`], [`CheckpointError::Algorithm`],
/// [`CheckpointError::Corrupt`] naming what failed.
pub fn check_header(
    path: &str,
    algo: &'static str,
    header: &[u8],
    file_len: u64,
) -> Result<(u64, RunMark), CheckpointError> {
    let found = algorithm_of(path, header)?;
    if found != algo {
        return Err(CheckpointError::Algorithm {
            path: path.into(),
            found,
            expected: algo,
        });
    }
    if header.len() < HEADER_LEN {
        return Err(CheckpointError::Corrupt {
            path: path.into(),
            what: format!("truncated header ({} of {HEADER_LEN} bytes)", header.len()),
        });
    }
    let len = u64_at(header, HEADER_LEN - 12);
    let held = file_len - HEADER_LEN as u64;
    if held != len {
        return Err(CheckpointError::Corrupt {
            path: path.into(),
            what: format!(
                "the header gives a {len}-byte body, the file holds {held} bytes after the header \
                 (truncated or appended to)"
            ),
        });
    }
    Ok((len, mark_of(&header[..HEADER_LEN])))
}

/// The body and run mark of a checkpoint file read from `path`, after
/// checking the header ([`check_header`]) and the CRC.
///
/// # Errors
/// [`CheckpointError::Version`], [`CheckpointError::Algorithm`],
/// [`CheckpointError::Corrupt`] naming what failed.
pub fn unframe<'a>(
    path: &str,
    algo: &'static str,
    bytes: &'a [u8],
) -> Result<(&'a [u8], RunMark), CheckpointError> {
    let header = &bytes[..bytes.len().min(HEADER_LEN)];
    let (_, mark) = check_header(path, algo, header, bytes.len() as u64)?;
    let stored = u32_at(bytes, HEADER_LEN - 4);
    let body = &bytes[HEADER_LEN..];
    let mut h = crc32fast::Hasher::new();
    h.update(&bytes[CHECKPOINT_MAGIC.len()..HEADER_LEN - 4]);
    h.update(body);
    let computed = h.finalize();
    if computed != stored {
        return Err(CheckpointError::Corrupt {
            path: path.into(),
            what: format!(
                "CRC-32 mismatch (stored {stored:#010x}, computed {computed:#010x}): the file is damaged"
            ),
        });
    }
    Ok((body, mark))
}

/// Reads a checkpoint file: the header first, checked against the file's
/// size before the body is read ([`check_header`]), then the body.
fn read_checked(path: &Path, algo: &'static str) -> Result<Vec<u8>, CheckpointError> {
    use std::io::Read as _;
    let shown = path.display().to_string();
    let io = |source| CheckpointError::Io {
        path: shown.clone(),
        source,
    };
    let f = crate::fsio::open_regular(path, crate::fsio::MAX_CHECKPOINT_BYTES)?;
    let file_len = f.metadata().map_err(io)?.len();
    let mut header = Vec::with_capacity(HEADER_LEN);
    let mut f = f;
    (&mut f)
        .take(HEADER_LEN as u64)
        .read_to_end(&mut header)
        .map_err(io)?;
    check_header(&shown, algo, &header, file_len)?;
    let mut bytes = header;
    bytes.reserve_exact((file_len as usize).saturating_sub(HEADER_LEN));
    f.read_to_end(&mut bytes).map_err(io)?;
    Ok(bytes)
}

/// The algorithm that wrote the checkpoint at `path`.
///
/// # Errors
/// As [`algorithm_of`], and [`CheckpointError::Input`].
pub fn peek_algorithm(path: &Path) -> Result<String, CheckpointError> {
    use std::io::Read as _;
    let f = crate::fsio::open_regular(path, crate::fsio::MAX_CHECKPOINT_BYTES)?;
    let mut header = Vec::with_capacity(HEADER_LEN);
    f.take(HEADER_LEN as u64)
        .read_to_end(&mut header)
        .map_err(|source| CheckpointError::Io {
            path: path.display().to_string(),
            source,
        })?;
    algorithm_of(&path.display().to_string(), &header)
}

/// Writes `state` to `path`, framed, atomically
/// ([`crate::fsio::write_atomic`]: temporary file, fsync, rename), so a kill
/// leaves the previous checkpoint intact. Outside a run (no logs): an all
/// zero [`RunMark`].
///
/// # Errors
/// [`CheckpointError::Codec`], [`CheckpointError::Io`].
pub fn save<A: Algorithm>(state: &A, path: &Path) -> Result<(), CheckpointError> {
    save_marked(state, path, &RunMark::default())
}

/// [`save`] for a run: the header records `mark`.
///
/// # Errors
/// [`CheckpointError::Codec`], [`CheckpointError::Io`].
pub fn save_marked<A: Algorithm>(
    state: &A,
    path: &Path,
    mark: &RunMark,
) -> Result<(), CheckpointError> {
    let shown = || path.display().to_string();
    let body = postcard::to_stdvec(state).map_err(|source| CheckpointError::Codec {
        path: shown(),
        source,
    })?;
    crate::fsio::write_atomic(path, &frame(A::NAME, mark, &body)).map_err(|source| {
        CheckpointError::Io {
            path: shown(),
            source,
        }
    })
}

/// Reads a state written by [`save`] for algorithm `A`.
///
/// # Errors
/// [`CheckpointError`].
pub fn load<A: Algorithm>(path: &Path) -> Result<A, CheckpointError> {
    load_marked(path).map(|(a, _)| a)
}

/// Reads a state written by [`save_marked`] and its run mark.
///
/// # Errors
/// [`CheckpointError`].
pub fn load_marked<A: Algorithm>(path: &Path) -> Result<(A, RunMark), CheckpointError> {
    let bytes = read_checked(path, A::NAME)?;
    let shown = path.display().to_string();
    let (body, mark) = unframe(&shown, A::NAME, &bytes)?;
    let a = postcard::from_bytes(body).map_err(|source| CheckpointError::Codec {
        path: shown,
        source,
    })?;
    Ok((a, mark))
}

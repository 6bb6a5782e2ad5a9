//! The checkpoint file: a header naming the algorithm, with the body's
//! length and CRC-32, so that another algorithm's checkpoint, another
//! version's, and any damage (a flipped byte, a truncation, appended bytes)
//! is refused instead of resumed.
//!
//! Layout (all little-endian), [`CHECKPOINT_VERSION`] 7:
//!
//! | bytes | field |
//! |---|---|
//! | 12 | [`CHECKPOINT_MAGIC`] `GLIDER-TRAIN` |
//! | 2 | version (u16) |
//! | 8 | the algorithm's name ([`crate::common::Algorithm::NAME`]), ASCII, zero-padded |
//! | 8 | body length in bytes (u64) |
//! | 4 | CRC-32 (ISO-HDLC, `policy_runtime::crc32`) of the body (u32) |
//! | length | the body: the postcard serialisation of the algorithm's state |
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
/// Racer's `lockstep` and `lockstep_split` settings).
pub const CHECKPOINT_VERSION: u16 = 7;

/// Bytes of the algorithm's name in the header.
pub const ALGO_LEN: usize = 8;

/// Bytes before the body.
pub const HEADER_LEN: usize = 12 + 2 + ALGO_LEN + 8 + 4;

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

/// The whole file for `body`, written by algorithm `algo`.
pub fn frame(algo: &str, body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + body.len());
    out.extend_from_slice(CHECKPOINT_MAGIC);
    out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    out.extend_from_slice(&algo_field(algo));
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&policy_runtime::crc32(body).to_le_bytes());
    out.extend_from_slice(body);
    out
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
    Ok(String::from_utf8_lossy(&name).into_owned())
}

/// The body of a checkpoint file read from `path`, after checking the
/// magic, version, algorithm (`algo`), length and CRC.
///
/// # Errors
/// [`CheckpointError::Version`], [`CheckpointError::Algorithm`],
/// [`CheckpointError::Corrupt`] naming what failed.
pub fn unframe<'a>(
    path: &str,
    algo: &'static str,
    bytes: &'a [u8],
) -> Result<&'a [u8], CheckpointError> {
    let found = algorithm_of(path, bytes)?;
    if found != algo {
        return Err(CheckpointError::Algorithm {
            path: path.into(),
            found,
            expected: algo,
        });
    }
    let corrupt = |what: String| CheckpointError::Corrupt {
        path: path.into(),
        what,
    };
    let header = bytes.get(..HEADER_LEN).ok_or_else(|| {
        corrupt(format!(
            "truncated header ({} of {HEADER_LEN} bytes)",
            bytes.len()
        ))
    })?;
    let at = 12 + 2 + ALGO_LEN;
    let mut len = [0u8; 8];
    len.copy_from_slice(&header[at..at + 8]);
    let len = u64::from_le_bytes(len);
    let mut crc = [0u8; 4];
    crc.copy_from_slice(&header[at + 8..at + 12]);
    let stored = u32::from_le_bytes(crc);
    let body = &bytes[HEADER_LEN..];
    if body.len() as u64 != len {
        return Err(corrupt(format!(
            "the header gives a {len}-byte body, the file holds {} bytes after the header \
             (truncated or appended to)",
            body.len()
        )));
    }
    let computed = policy_runtime::crc32(body);
    if computed != stored {
        return Err(corrupt(format!(
            "CRC-32 mismatch (stored {stored:#010x}, computed {computed:#010x}): the file is damaged"
        )));
    }
    Ok(body)
}

/// The algorithm that wrote the checkpoint at `path`.
///
/// # Errors
/// As [`algorithm_of`], and [`CheckpointError::Input`].
pub fn peek_algorithm(path: &Path) -> Result<String, CheckpointError> {
    let bytes = crate::fsio::read_regular(path, crate::fsio::MAX_CHECKPOINT_BYTES)?;
    algorithm_of(&path.display().to_string(), &bytes)
}

/// Writes `state` to `path`, framed, atomically
/// ([`crate::fsio::write_atomic`]: temporary file, fsync, rename), so a kill
/// leaves the previous checkpoint intact.
///
/// # Errors
/// [`CheckpointError::Codec`], [`CheckpointError::Io`].
pub fn save<A: Algorithm>(state: &A, path: &Path) -> Result<(), CheckpointError> {
    let shown = || path.display().to_string();
    let body = postcard::to_stdvec(state).map_err(|source| CheckpointError::Codec {
        path: shown(),
        source,
    })?;
    crate::fsio::write_atomic(path, &frame(A::NAME, &body)).map_err(|source| CheckpointError::Io {
        path: shown(),
        source,
    })
}

/// Reads a state written by [`save`] for algorithm `A`.
///
/// # Errors
/// [`CheckpointError`].
pub fn load<A: Algorithm>(path: &Path) -> Result<A, CheckpointError> {
    let bytes = crate::fsio::read_regular(path, crate::fsio::MAX_CHECKPOINT_BYTES)?;
    let shown = path.display().to_string();
    let body = unframe(&shown, A::NAME, &bytes)?;
    postcard::from_bytes(body).map_err(|source| CheckpointError::Codec {
        path: shown,
        source,
    })
}

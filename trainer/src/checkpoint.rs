//! The checkpoint file's frame: a header with the body's length and CRC-32,
//! so that any damage (a flipped byte, a truncation, appended bytes) is
//! refused instead of resumed.
//!
//! Layout (all little-endian), [`CHECKPOINT_VERSION`] 5:
//!
//! | bytes | field |
//! |---|---|
//! | 12 | [`CHECKPOINT_MAGIC`] `GLIDER-RACER` |
//! | 2 | version (u16) |
//! | 8 | body length in bytes (u64) |
//! | 4 | CRC-32 (ISO-HDLC, `policy_runtime::crc32`) of the body (u32) |
//! | length | the body: the postcard serialisation of [`Racer`](crate::racer::Racer) |
//!
//! The file is written with [`write_atomic`](crate::fsio::write_atomic).

use crate::racer::{RacerError, CHECKPOINT_MAGIC, CHECKPOINT_VERSION};

/// Bytes before the body.
pub const HEADER_LEN: usize = 12 + 2 + 8 + 4;

/// The whole file for `body`.
pub fn frame(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + body.len());
    out.extend_from_slice(CHECKPOINT_MAGIC);
    out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&policy_runtime::crc32(body).to_le_bytes());
    out.extend_from_slice(body);
    out
}

/// The body of a checkpoint file read from `path`, after checking the
/// magic, version, length and CRC.
///
/// # Errors
/// [`RacerError::Version`] for another magic or version,
/// [`RacerError::Corrupt`] naming what failed.
pub fn unframe<'a>(path: &str, bytes: &'a [u8]) -> Result<&'a [u8], RacerError> {
    let n = CHECKPOINT_MAGIC.len();
    let version = match bytes.get(..n + 2) {
        Some(h) if &h[..n] == CHECKPOINT_MAGIC => Some(u16::from_le_bytes([h[n], h[n + 1]])),
        _ => None,
    };
    if version != Some(CHECKPOINT_VERSION) {
        return Err(RacerError::Version {
            path: path.into(),
            found: version.map_or("no checkpoint header".into(), |v| format!("version {v}")),
            expected: CHECKPOINT_VERSION,
        });
    }
    let corrupt = |what: String| RacerError::Corrupt {
        path: path.into(),
        what,
    };
    let header = bytes.get(..HEADER_LEN).ok_or_else(|| {
        corrupt(format!(
            "truncated header ({} of {HEADER_LEN} bytes)",
            bytes.len()
        ))
    })?;
    let mut len = [0u8; 8];
    len.copy_from_slice(&header[n + 2..n + 10]);
    let len = u64::from_le_bytes(len);
    let mut crc = [0u8; 4];
    crc.copy_from_slice(&header[n + 10..n + 14]);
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

//! The validated policy: a file decoded in place ([`crate::format`]'s
//! structure and checksum) and then value-checked ([`crate::validate`]).
//! Here, not in `format.rs`, so that decoding and the value checks do not
//! import each other.

use crate::crc::crc32;
use crate::format::{
    check_canonical, f32_view, map_postcard, DecodeError, FileIn, Metadata, FORMAT_VERSION, MAGIC,
    MAX_NAME_LEN,
};
use crate::mlp::{forward_dyn, Arch, ShapeError};
use crate::validate::check_params;

/// A validated policy whose sizes are known at run time, borrowing its
/// parameters from the file's bytes (zero-copy).
///
/// Obtained from [`PolicyView::from_bytes`]; after that, inference only fails
/// on caller-supplied slices of the wrong length ([`ShapeError`]).
#[derive(Clone, Debug)]
pub struct PolicyView<'a> {
    arch: Arch,
    metadata: Metadata,
    name: &'a str,
    params: &'a [f32],
}

impl<'a> PolicyView<'a> {
    /// Decodes and validates a policy file in place.
    ///
    /// `bytes` must start 4-byte aligned (the encoder places the parameter
    /// block at a file offset that is a multiple of 4); in flash use
    /// [`include_policy!`](crate::include_policy), on a host
    /// `AlignedBytes` (feature `std`).
    ///
    /// # Errors
    /// The first defect found, checked in this order: [`DecodeError::Truncated`]
    /// / [`BadMagic`](DecodeError::BadMagic) /
    /// [`UnsupportedVersion`](DecodeError::UnsupportedVersion) from the first
    /// fields; then the structure ([`Truncated`](DecodeError::Truncated),
    /// [`Malformed`](DecodeError::Malformed),
    /// [`TrailingBytes`](DecodeError::TrailingBytes)); then
    /// [`BadChecksum`](DecodeError::BadChecksum); then the contents (name,
    /// architecture, parameter count, alignment, finiteness); then the
    /// value checks of [`check_params`](crate::check_params) and
    /// [`Metadata::check`].
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self, DecodeError> {
        let magic = bytes.get(..4).ok_or(DecodeError::Truncated)?;
        if magic != MAGIC {
            return Err(DecodeError::BadMagic);
        }
        let ((_, version), _) =
            postcard::take_from_bytes::<([u8; 4], u16)>(bytes).map_err(map_postcard)?;
        if version != FORMAT_VERSION {
            return Err(DecodeError::UnsupportedVersion { found: version });
        }
        let (file, rest) = postcard::take_from_bytes::<FileIn<'a>>(bytes).map_err(map_postcard)?;
        debug_assert_eq!(file.magic, MAGIC);
        debug_assert_eq!(file.version, FORMAT_VERSION);
        if !rest.is_empty() {
            return Err(DecodeError::TrailingBytes { extra: rest.len() });
        }
        if file.pad.len() > 3 || file.pad.iter().any(|&b| b != 0) {
            return Err(DecodeError::Malformed);
        }
        check_canonical(&file, bytes)?;
        // The CRC is the last four bytes (no trailing bytes remain).
        let covered = &bytes[..bytes.len() - 4];
        let stored = u32::from_le_bytes(file.crc);
        let computed = crc32(covered);
        if stored != computed {
            return Err(DecodeError::BadChecksum { stored, computed });
        }
        if file.name.len() > MAX_NAME_LEN {
            return Err(DecodeError::NameTooLong);
        }
        file.arch
            .check()
            .map_err(DecodeError::InvalidArchitecture)?;
        let expected = file.arch.param_count();
        if file.params.len() != expected * 4 {
            return Err(DecodeError::WrongParamCount {
                expected,
                found_bytes: file.params.len(),
            });
        }
        let params = f32_view(file.params)?;
        if let Some(index) = params.iter().position(|p| !p.is_finite()) {
            return Err(DecodeError::NonFinite { index });
        }
        check_params(&file.arch, params)?;
        file.metadata.check()?;
        Ok(Self {
            arch: file.arch,
            metadata: file.metadata,
            name: file.name,
            params,
        })
    }

    /// The network's shape.
    pub fn arch(&self) -> &Arch {
        &self.arch
    }

    /// Training and evaluation metadata.
    pub fn metadata(&self) -> &Metadata {
        &self.metadata
    }

    /// The policy's free-text name (at most [`MAX_NAME_LEN`] bytes).
    pub fn name(&self) -> &'a str {
        self.name
    }

    /// The whole parameter block: `mean`, `scale`, then the layers.
    pub fn params(&self) -> &'a [f32] {
        self.params
    }

    /// Standardisation means, one per input.
    pub fn mean(&self) -> &'a [f32] {
        &self.params[..self.arch.inputs()]
    }

    /// Standardisation scales (1/std), one per input.
    pub fn scale(&self) -> &'a [f32] {
        &self.params[self.arch.inputs()..2 * self.arch.inputs()]
    }

    /// The dense layers' weights and biases, first layer first.
    pub fn weights(&self) -> &'a [f32] {
        &self.params[2 * self.arch.inputs()..]
    }

    /// Runs the network: [`forward_dyn`] on this policy.
    ///
    /// # Errors
    /// [`ShapeError`] if `input`, `scratch` or `output` has the wrong length
    /// (`scratch` needs [`Arch::scratch_len`]).
    pub fn forward(
        &self,
        input: &[f32],
        scratch: &mut [f32],
        output: &mut [f32],
    ) -> Result<(), ShapeError> {
        forward_dyn(&self.arch, self.params, input, scratch, output)
    }
}

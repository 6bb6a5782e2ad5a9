//! The policy file: its fields, the structural decoding that the
//! validating zero-copy view ([`crate::PolicyView`], `view.rs`) builds on,
//! and the allocation-free encoder ([`encode_into`]). The byte layout is specified in
//! `docs/policy-format.md`.

use serde::{Deserialize, Serialize};

use crate::canonical::{pad_len, varint_len, Compare};
use crate::crc::crc32;
use crate::mlp::{Arch, ArchError};

/// The first four bytes of every policy file.
pub const MAGIC: [u8; 4] = *b"GLPF";

/// The format version this crate reads and writes. Bumped whenever the
/// bytes of a file change meaning or layout.
pub const FORMAT_VERSION: u16 = 1;

/// Longest policy name, in bytes of UTF-8.
pub const MAX_NAME_LEN: usize = 64;

/// Which cost the policy was trained to minimise (paper section 3.2): the
/// workspace's one objective type, [`glider_core::Objective`].
///
/// Serialised as a postcard varint: `Time` = 0, `Energy` = 1.
pub use glider_core::Objective;

/// The evaluation the policy was exported with: one deterministic flight
/// (the policy mean) from the evaluation start.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Landing position x_T.
    pub x_t: f64,
    /// Landing angle θ_T in **degrees**, wrapped into [0, 360).
    pub theta_t_deg: f64,
    /// Landing time T.
    pub t: f64,
    /// Energy E = Σ τ²·Δt.
    pub e: f64,
}

/// What a user needs to trust a policy file: the body and task it was
/// trained for, how, and how well it flew when exported.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    /// Aspect ratio β.
    pub beta: f64,
    /// Density ratio ρ*.
    pub rho: f64,
    /// Time- or energy-optimal.
    pub objective: Objective,
    /// Control interval Δt.
    pub dt: f64,
    /// RK4 substeps per control interval.
    pub substeps: u32,
    /// Seed of the training run.
    pub seed: u64,
    /// Gradient steps of training.
    pub training_steps: u64,
    /// The evaluation at export time, if one was run.
    pub eval: Option<Evaluation>,
}

/// Why a byte buffer is not a usable policy. Checked in the order of the
/// variants below, so a file has exactly one reported defect.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum DecodeError {
    /// The data ends before the structure does.
    Truncated,
    /// The first four bytes are not [`MAGIC`].
    BadMagic,
    /// The format version is not [`FORMAT_VERSION`].
    UnsupportedVersion {
        /// The version found in the file.
        found: u16,
    },
    /// A field cannot be decoded (bad varint, enum tag, option tag, UTF-8,
    /// more than [`MAX_HIDDEN_LAYERS`](crate::MAX_HIDDEN_LAYERS) hidden
    /// layers, or padding that is not 0–3 zero bytes).
    Malformed,
    /// Bytes follow the checksum.
    TrailingBytes {
        /// How many.
        extra: usize,
    },
    /// The CRC-32 does not match the bytes before it.
    BadChecksum {
        /// CRC stored in the file.
        stored: u32,
        /// CRC of the bytes before it.
        computed: u32,
    },
    /// The name is longer than [`MAX_NAME_LEN`] bytes.
    NameTooLong,
    /// The architecture is not a usable network.
    InvalidArchitecture(ArchError),
    /// The parameter block's length is not `4 · Arch::param_count()`.
    WrongParamCount {
        /// f32 count the architecture needs.
        expected: usize,
        /// Bytes in the block.
        found_bytes: usize,
    },
    /// The architecture differs from the sizes compiled into the
    /// [`Policy`](crate::Policy) type (or a controller needs 7 inputs and at
    /// least one output).
    ArchitectureMismatch,
    /// The parameter block is not 4-byte aligned in memory: align the buffer
    /// (see [`include_policy!`](crate::include_policy) and
    /// `AlignedBytes` (feature `std`)).
    Misaligned,
    /// A standardisation value or weight is NaN or infinite.
    NonFinite {
        /// Its index in the parameter block (`mean`, `scale`, weights).
        index: usize,
    },
    // Value checks (`validate.rs`, docs/policy-format.md "Value checks"):
    // after all of the above, in this order.
    /// A standardisation scale is zero, negative or subnormal.
    InvalidScale {
        /// Its input index (0 = the first scale).
        index: usize,
    },
    /// A mean, weight or bias is subnormal.
    SubnormalParam {
        /// Its index in the parameter block.
        index: usize,
    },
    /// A parameter's magnitude exceeds
    /// [`MAX_PARAM_ABS`](crate::MAX_PARAM_ABS).
    ParamTooLarge {
        /// Its index in the parameter block.
        index: usize,
    },
    /// A layer's pre-activations could exceed
    /// [`MAX_PREACTIVATION`](crate::MAX_PREACTIVATION) for an input within
    /// ±[`STATE_LIMIT`](crate::STATE_LIMIT) (see
    /// [`check_params`](crate::check_params)).
    MayOverflow {
        /// The layer (0 = the first hidden layer; the output layer last).
        layer: usize,
    },
    /// The aspect ratio β is not in (0, 1].
    InvalidBeta,
    /// The density ratio ρ* is not finite and positive.
    InvalidRho,
    /// The control interval Δt is outside
    /// [`MIN_DT`](crate::MIN_DT)..=[`MAX_DT`](crate::MAX_DT).
    InvalidDt,
    /// substeps is 0, above glider-core's `MAX_SUBSTEPS`, or makes the RK4
    /// step Δt/substeps leave [`MIN_H`](crate::MIN_H)..=[`MAX_H`](crate::MAX_H).
    InvalidSubsteps,
    /// The evaluation record has a non-finite field, θ_T outside [0, 360),
    /// or a negative T or E.
    InvalidEvaluation,
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::Truncated => f.write_str("policy file is truncated"),
            DecodeError::BadMagic => f.write_str("not a policy file (wrong magic)"),
            DecodeError::UnsupportedVersion { found } => write!(
                f,
                "unsupported policy format version {found} (this build reads {FORMAT_VERSION})"
            ),
            DecodeError::Malformed => f.write_str("policy file has a malformed field"),
            DecodeError::TrailingBytes { extra } => {
                write!(f, "{extra} bytes follow the policy file's checksum")
            }
            DecodeError::BadChecksum { stored, computed } => write!(
                f,
                "policy file checksum mismatch (stored {stored:#010x}, computed {computed:#010x})"
            ),
            DecodeError::NameTooLong => {
                write!(f, "policy name longer than {MAX_NAME_LEN} bytes")
            }
            DecodeError::InvalidArchitecture(e) => write!(f, "invalid architecture: {e}"),
            DecodeError::WrongParamCount {
                expected,
                found_bytes,
            } => write!(
                f,
                "parameter block has {found_bytes} bytes, the architecture needs {expected} f32"
            ),
            DecodeError::ArchitectureMismatch => {
                f.write_str("policy architecture differs from the compiled one")
            }
            DecodeError::Misaligned => {
                f.write_str("policy parameter block is not 4-byte aligned in memory")
            }
            DecodeError::NonFinite { index } => {
                write!(f, "parameter {index} of the policy is not finite")
            }
            DecodeError::InvalidScale { index } => write!(
                f,
                "standardisation scale {index} of the policy is not a positive normal f32"
            ),
            DecodeError::SubnormalParam { index } => {
                write!(f, "parameter {index} of the policy is subnormal")
            }
            DecodeError::ParamTooLarge { index } => write!(
                f,
                "parameter {index} of the policy exceeds ±{:e}",
                crate::MAX_PARAM_ABS
            ),
            DecodeError::MayOverflow { layer } => write!(
                f,
                "layer {layer} of the policy can exceed {:e} for a state within ±{:e}",
                crate::MAX_PREACTIVATION,
                crate::STATE_LIMIT
            ),
            DecodeError::InvalidBeta => f.write_str("policy metadata: beta is not in (0, 1]"),
            DecodeError::InvalidRho => {
                f.write_str("policy metadata: rho is not finite and positive")
            }
            DecodeError::InvalidDt => write!(
                f,
                "policy metadata: dt is not in [{}, {}]",
                crate::MIN_DT,
                crate::MAX_DT
            ),
            DecodeError::InvalidSubsteps => write!(
                f,
                "policy metadata: substeps must make dt/substeps lie in [{:e}, {}]",
                crate::MIN_H,
                crate::MAX_H
            ),
            DecodeError::InvalidEvaluation => {
                f.write_str("policy metadata: the evaluation record is not finite or out of range")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DecodeError {}

pub(crate) fn map_postcard(e: postcard::Error) -> DecodeError {
    match e {
        postcard::Error::DeserializeUnexpectedEnd => DecodeError::Truncated,
        _ => DecodeError::Malformed,
    }
}

/// The fields before the padding, as serialised.
#[derive(Serialize)]
struct HeaderOut<'a> {
    magic: [u8; 4],
    version: u16,
    arch: &'a Arch,
    metadata: &'a Metadata,
    name: &'a str,
}

/// The whole file, as deserialised.
#[derive(Deserialize)]
pub(crate) struct FileIn<'a> {
    pub(crate) magic: [u8; 4],
    pub(crate) version: u16,
    pub(crate) arch: Arch,
    pub(crate) metadata: Metadata,
    #[serde(borrow)]
    pub(crate) name: &'a str,
    #[serde(borrow)]
    pub(crate) pad: &'a [u8],
    #[serde(borrow)]
    pub(crate) params: &'a [u8],
    pub(crate) crc: [u8; 4],
}

/// Views a 4-aligned byte slice whose length is a multiple of 4 as f32.
pub(crate) fn f32_view(bytes: &[u8]) -> Result<&[f32], DecodeError> {
    #[cfg(not(target_endian = "little"))]
    compile_error!("policy-runtime reads f32 in place and supports little-endian targets only");
    if bytes.as_ptr().align_offset(core::mem::align_of::<f32>()) != 0 {
        return Err(DecodeError::Misaligned);
    }
    if bytes.len() % 4 != 0 {
        // Unreachable after the parameter-count check; kept so the cast
        // below stands on its own.
        return Err(DecodeError::Malformed);
    }
    // SAFETY: the pointer is non-null and aligned for f32 (checked above),
    // `bytes.len() / 4` f32 cover exactly the bytes of `bytes`, which are
    // initialised and immutably borrowed for the returned lifetime; every
    // bit pattern is a valid f32; and on a little-endian target (enforced at
    // compile time) the in-memory f32 equals `f32::from_le_bytes` of its four
    // bytes, which is what the format stores.
    Ok(unsafe { core::slice::from_raw_parts(bytes.as_ptr().cast::<f32>(), bytes.len() / 4) })
}

/// Refuses a file that is not the one the encoder writes for its contents:
/// a varint longer than its shortest form (`81 00` for 1), or padding other
/// than the alignment rule's. Without this, one policy would have several
/// encodings (and CRCs). [`DecodeError::Malformed`] if so.
pub(crate) fn check_canonical(file: &FileIn<'_>, bytes: &[u8]) -> Result<(), DecodeError> {
    let header = HeaderOut {
        magic: file.magic,
        version: file.version,
        arch: &file.arch,
        metadata: &file.metadata,
        name: file.name,
    };
    // Fields 1–15 re-serialised must equal the file's first bytes.
    let h = postcard::serialize_with_flavor(&header, Compare::new(bytes))
        .map_err(|_| DecodeError::Malformed)?;
    let params = file.params.len();
    // The rest (pad length, pad, params length, params, CRC) has its
    // shortest length only if both lengths are one-form varints; the whole
    // file was consumed, so its length tells.
    let canonical_len = h + 1 + file.pad.len() + varint_len(params) + params + 4;
    if canonical_len != bytes.len() || file.pad.len() != pad_len(h, params) {
        return Err(DecodeError::Malformed);
    }
    Ok(())
}

/// Why [`encode_into`] refused to write a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum EncodeError {
    /// The architecture is not a usable network.
    InvalidArchitecture(ArchError),
    /// `mean`, `scale` or `weights` has the wrong length for the
    /// architecture.
    WrongParamCount,
    /// The name is longer than [`MAX_NAME_LEN`] bytes.
    NameTooLong,
    /// A standardisation value or weight is NaN or infinite.
    NonFinite {
        /// Its index in the parameter block (`mean`, `scale`, weights).
        index: usize,
    },
    /// `out` is shorter than [`encoded_len`].
    BufferTooSmall {
        /// Bytes the file needs.
        needed: usize,
    },
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::InvalidArchitecture(e) => write!(f, "invalid architecture: {e}"),
            EncodeError::WrongParamCount => {
                f.write_str("mean, scale or weights length differs from the architecture's")
            }
            EncodeError::NameTooLong => write!(f, "policy name longer than {MAX_NAME_LEN} bytes"),
            EncodeError::NonFinite { index } => {
                write!(f, "parameter {index} of the policy is not finite")
            }
            EncodeError::BufferTooSmall { needed } => {
                write!(
                    f,
                    "output buffer too small: the policy file needs {needed} bytes"
                )
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for EncodeError {}

/// Borrowed contents of a policy file, for [`encode_into`].
#[derive(Clone, Copy, Debug)]
pub struct PolicyParts<'a> {
    /// The network's shape.
    pub arch: &'a Arch,
    /// Standardisation means, `arch.inputs()` of them.
    pub mean: &'a [f32],
    /// Standardisation scales (1/std), `arch.inputs()` of them.
    pub scale: &'a [f32],
    /// The dense layers' `W` (row-major `[out][in]`) and `bias`, first layer
    /// first: `arch.weight_count()` values.
    pub weights: &'a [f32],
    /// Training and evaluation metadata.
    pub metadata: &'a Metadata,
    /// Free-text name, at most [`MAX_NAME_LEN`] bytes.
    pub name: &'a str,
}

fn write_varint(mut n: usize, out: &mut [u8]) -> usize {
    let mut i = 0;
    while n >= 0x80 {
        out[i] = (n as u8) | 0x80;
        n >>= 7;
        i += 1;
    }
    out[i] = n as u8;
    i + 1
}

/// Layout of an encoded file: header length, pad length, total length.
struct Layout {
    header: usize,
    pad: usize,
    params_bytes: usize,
    total: usize,
}

fn layout(parts: &PolicyParts<'_>) -> Result<Layout, EncodeError> {
    parts
        .arch
        .check()
        .map_err(EncodeError::InvalidArchitecture)?;
    let n_in = parts.arch.inputs();
    if parts.mean.len() != n_in
        || parts.scale.len() != n_in
        || parts.weights.len() != parts.arch.weight_count()
    {
        return Err(EncodeError::WrongParamCount);
    }
    if parts.name.len() > MAX_NAME_LEN {
        return Err(EncodeError::NameTooLong);
    }
    let all = parts.mean.iter().chain(parts.scale).chain(parts.weights);
    if let Some(index) = all.clone().position(|p| !p.is_finite()) {
        return Err(EncodeError::NonFinite { index });
    }
    let header =
        postcard::serialize_with_flavor(&header_of(parts), postcard::ser_flavors::Size::default())
            // The size flavour cannot fail and the header has no unsized sequences.
            .map_err(|_| EncodeError::WrongParamCount)?;
    let params_bytes = parts.arch.param_count() * 4;
    // Header, the pad field's one-byte length, the padding, the parameter
    // block's varint length, the block, the CRC.
    let pad = pad_len(header, params_bytes);
    let total = header + 1 + pad + varint_len(params_bytes) + params_bytes + 4;
    Ok(Layout {
        header,
        pad,
        params_bytes,
        total,
    })
}

fn header_of<'a>(parts: &PolicyParts<'a>) -> HeaderOut<'a> {
    HeaderOut {
        magic: MAGIC,
        version: FORMAT_VERSION,
        arch: parts.arch,
        metadata: parts.metadata,
        name: parts.name,
    }
}

/// Length in bytes of the file [`encode_into`] writes for `parts`.
///
/// # Errors
/// As [`encode_into`], except [`EncodeError::BufferTooSmall`].
pub fn encoded_len(parts: &PolicyParts<'_>) -> Result<usize, EncodeError> {
    Ok(layout(parts)?.total)
}

/// Writes the policy file for `parts` into the start of `out`, without
/// allocating, and returns its length. The bytes are exactly those
/// `docs/policy-format.md` describes.
///
/// # Errors
/// [`EncodeError`] if the parts are inconsistent or not finite, the name is
/// too long, or `out` is shorter than [`encoded_len`].
pub fn encode_into(parts: &PolicyParts<'_>, out: &mut [u8]) -> Result<usize, EncodeError> {
    let l = layout(parts)?;
    let out = out
        .get_mut(..l.total)
        .ok_or(EncodeError::BufferTooSmall { needed: l.total })?;
    let header = postcard::to_slice(&header_of(parts), out)
        .map_err(|_| EncodeError::BufferTooSmall { needed: l.total })?
        .len();
    debug_assert_eq!(header, l.header);
    let mut at = header;
    at += write_varint(l.pad, &mut out[at..]);
    out[at..at + l.pad].fill(0);
    at += l.pad;
    at += write_varint(l.params_bytes, &mut out[at..]);
    debug_assert_eq!(at % 4, 0);
    let all = parts.mean.iter().chain(parts.scale).chain(parts.weights);
    for (dst, p) in out[at..at + l.params_bytes].chunks_exact_mut(4).zip(all) {
        dst.copy_from_slice(&p.to_le_bytes());
    }
    at += l.params_bytes;
    let crc = crc32(&out[..at]);
    out[at..at + 4].copy_from_slice(&crc.to_le_bytes());
    Ok(l.total)
}

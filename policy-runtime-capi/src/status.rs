//! The status codes of the C ABI and the one mapping from the Rust errors.

use core::ffi::c_char;

use policy_runtime::{DecodeError, StateError};

/// What a C ABI call did. `GLIDER_STATUS_OK` (0) is success; 1–31 are the
/// policy file's defects (one per `policy_runtime::DecodeError`), 32–63 an
/// input refused (a state the controller refuses, a measurement or torque
/// the estimator refuses), 64 and up misuse of the API.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GliderStatus {
    /// Success.
    Ok = 0,
    /// The blob ends before the policy file does.
    Truncated = 1,
    /// The blob does not start with `GLPF`.
    BadMagic = 2,
    /// The format version is not the one this library reads.
    UnsupportedVersion = 3,
    /// A field cannot be decoded, or is not in its one canonical encoding.
    Malformed = 4,
    /// Bytes follow the checksum.
    TrailingBytes = 5,
    /// The CRC-32 does not match.
    BadChecksum = 6,
    /// The name is longer than 64 bytes.
    NameTooLong = 7,
    /// The architecture is not a usable network.
    InvalidArchitecture = 8,
    /// The parameter block's length does not match the architecture.
    WrongParamCount = 9,
    /// The architecture differs from what the caller needs.
    ArchitectureMismatch = 10,
    /// The blob is not 4-byte aligned in memory.
    Misaligned = 11,
    /// A parameter is NaN or infinite.
    NonFinite = 12,
    /// A standardisation scale is zero, negative or subnormal.
    InvalidScale = 13,
    /// A mean, weight or bias is subnormal.
    SubnormalParam = 14,
    /// A parameter's magnitude exceeds the format's limit.
    ParamTooLarge = 15,
    /// A layer's pre-activations could overflow for an accepted state.
    MayOverflow = 16,
    /// The aspect ratio β is not in (0, 1].
    InvalidBeta = 17,
    /// The density ratio ρ* is not finite and positive.
    InvalidRho = 18,
    /// The control interval Δt is out of range.
    InvalidDt = 19,
    /// The RK4 substeps are out of range.
    InvalidSubsteps = 20,
    /// The stored evaluation has an impossible value.
    InvalidEvaluation = 21,
    /// A defect of the policy file this version of the C ABI has no own code
    /// for (a newer `policy-runtime` error).
    OtherDecodeError = 31,
    /// A state (or observation) component is NaN or infinite; no torque was
    /// computed.
    NonFiniteState = 32,
    /// A state (or observation) component is beyond ±10⁶
    /// (`policy_runtime::STATE_LIMIT`); no torque was computed.
    StateOutOfRange = 33,
    /// The policy's action came out non-finite (unreachable for a validated
    /// policy and an accepted state); no torque is written.
    NonFiniteAction = 34,
    /// A measurement component the estimator would use is NaN or infinite;
    /// the estimate is kept.
    NonFiniteMeasurement = 35,
    /// The torque given to the estimator's prediction is NaN or infinite;
    /// the estimate is kept.
    NonFiniteTorque = 36,
    /// The estimator's step would leave its state non-finite or its
    /// covariance not positive; the estimate is kept.
    EstimatorDiverged = 37,
    /// A refused state this version of the C ABI has no own code for.
    OtherStateError = 63,
    /// A required pointer is NULL.
    NullPointer = 64,
    /// The `scratch` buffer is shorter than `glider_policy_scratch_len`.
    ScratchTooSmall = 65,
    /// The policy is not a glider controller (it does not take 7 inputs).
    NotAController = 66,
    /// The storage was not filled by a successful `glider_policy_validate`
    /// (or `glider_sim_init`).
    NotInitialised = 67,
    /// The plant refuses the body or task in the policy's metadata.
    SimRejected = 68,
    /// `glider_sim_step` after the flight ended.
    SimFinished = 69,
    /// A length does not fit in the address space.
    TooLong = 70,
    /// The estimator refuses its noise, its initial estimate or the
    /// policy's body (ρ* ≤ 1).
    EstimatorRejected = 71,
}

/// The status for a policy-file defect: the one mapping from
/// `policy_runtime::DecodeError` to the C ABI.
pub fn decode_status(e: &DecodeError) -> GliderStatus {
    match e {
        DecodeError::Truncated => GliderStatus::Truncated,
        DecodeError::BadMagic => GliderStatus::BadMagic,
        DecodeError::UnsupportedVersion { .. } => GliderStatus::UnsupportedVersion,
        DecodeError::Malformed => GliderStatus::Malformed,
        DecodeError::TrailingBytes { .. } => GliderStatus::TrailingBytes,
        DecodeError::BadChecksum { .. } => GliderStatus::BadChecksum,
        DecodeError::NameTooLong => GliderStatus::NameTooLong,
        DecodeError::InvalidArchitecture(_) => GliderStatus::InvalidArchitecture,
        DecodeError::WrongParamCount { .. } => GliderStatus::WrongParamCount,
        DecodeError::ArchitectureMismatch => GliderStatus::ArchitectureMismatch,
        DecodeError::Misaligned => GliderStatus::Misaligned,
        DecodeError::NonFinite { .. } => GliderStatus::NonFinite,
        DecodeError::InvalidScale { .. } => GliderStatus::InvalidScale,
        DecodeError::SubnormalParam { .. } => GliderStatus::SubnormalParam,
        DecodeError::ParamTooLarge { .. } => GliderStatus::ParamTooLarge,
        DecodeError::MayOverflow { .. } => GliderStatus::MayOverflow,
        DecodeError::InvalidBeta => GliderStatus::InvalidBeta,
        DecodeError::InvalidRho => GliderStatus::InvalidRho,
        DecodeError::InvalidDt => GliderStatus::InvalidDt,
        DecodeError::InvalidSubsteps => GliderStatus::InvalidSubsteps,
        DecodeError::InvalidEvaluation => GliderStatus::InvalidEvaluation,
        _ => GliderStatus::OtherDecodeError,
    }
}

/// The status for a state the controller refuses: the one mapping from
/// `policy_runtime::StateError` to the C ABI.
pub fn state_status(e: &StateError) -> GliderStatus {
    match e {
        StateError::NonFinite => GliderStatus::NonFiniteState,
        StateError::OutOfRange => GliderStatus::StateOutOfRange,
        StateError::NonFiniteAction => GliderStatus::NonFiniteAction,
        _ => GliderStatus::OtherStateError,
    }
}

impl GliderStatus {
    /// Every status, in code order (for tests and tables).
    pub const ALL: [GliderStatus; 38] = [
        GliderStatus::Ok,
        GliderStatus::Truncated,
        GliderStatus::BadMagic,
        GliderStatus::UnsupportedVersion,
        GliderStatus::Malformed,
        GliderStatus::TrailingBytes,
        GliderStatus::BadChecksum,
        GliderStatus::NameTooLong,
        GliderStatus::InvalidArchitecture,
        GliderStatus::WrongParamCount,
        GliderStatus::ArchitectureMismatch,
        GliderStatus::Misaligned,
        GliderStatus::NonFinite,
        GliderStatus::InvalidScale,
        GliderStatus::SubnormalParam,
        GliderStatus::ParamTooLarge,
        GliderStatus::MayOverflow,
        GliderStatus::InvalidBeta,
        GliderStatus::InvalidRho,
        GliderStatus::InvalidDt,
        GliderStatus::InvalidSubsteps,
        GliderStatus::InvalidEvaluation,
        GliderStatus::OtherDecodeError,
        GliderStatus::NonFiniteState,
        GliderStatus::StateOutOfRange,
        GliderStatus::NonFiniteAction,
        GliderStatus::NonFiniteMeasurement,
        GliderStatus::NonFiniteTorque,
        GliderStatus::EstimatorDiverged,
        GliderStatus::OtherStateError,
        GliderStatus::NullPointer,
        GliderStatus::ScratchTooSmall,
        GliderStatus::NotAController,
        GliderStatus::NotInitialised,
        GliderStatus::SimRejected,
        GliderStatus::SimFinished,
        GliderStatus::TooLong,
        GliderStatus::EstimatorRejected,
    ];

    /// A one-line English description, NUL-terminated.
    pub fn message(self) -> &'static str {
        match self {
            GliderStatus::Ok => "ok\0",
            GliderStatus::Truncated => "policy file is truncated\0",
            GliderStatus::BadMagic => "not a policy file (wrong magic)\0",
            GliderStatus::UnsupportedVersion => "unsupported policy format version\0",
            GliderStatus::Malformed => "policy file has a malformed or non-canonical field\0",
            GliderStatus::TrailingBytes => "bytes follow the policy file's checksum\0",
            GliderStatus::BadChecksum => "policy file checksum mismatch\0",
            GliderStatus::NameTooLong => "policy name longer than 64 bytes\0",
            GliderStatus::InvalidArchitecture => "invalid policy architecture\0",
            GliderStatus::WrongParamCount => {
                "parameter block length differs from the architecture's\0"
            }
            GliderStatus::ArchitectureMismatch => {
                "policy architecture differs from the one required\0"
            }
            GliderStatus::Misaligned => "policy blob is not 4-byte aligned in memory\0",
            GliderStatus::NonFinite => "a policy parameter is not finite\0",
            GliderStatus::InvalidScale => {
                "a standardisation scale is zero, negative or subnormal\0"
            }
            GliderStatus::SubnormalParam => "a policy parameter is subnormal\0",
            GliderStatus::ParamTooLarge => "a policy parameter is too large\0",
            GliderStatus::MayOverflow => "a layer of the policy could overflow\0",
            GliderStatus::InvalidBeta => "the policy's aspect ratio is not in (0, 1]\0",
            GliderStatus::InvalidRho => "the policy's density ratio is not finite and positive\0",
            GliderStatus::InvalidDt => "the policy's control interval is out of range\0",
            GliderStatus::InvalidSubsteps => "the policy's RK4 substeps are out of range\0",
            GliderStatus::InvalidEvaluation => "the policy's stored evaluation is invalid\0",
            GliderStatus::NonFiniteState => "a state component is not finite; no torque\0",
            GliderStatus::StateOutOfRange => "a state component is beyond 1e6; no torque\0",
            GliderStatus::NonFiniteAction => "the policy's action is not finite; no torque\0",
            GliderStatus::NonFiniteMeasurement => {
                "a measurement component is not finite; estimate kept\0"
            }
            GliderStatus::NonFiniteTorque => "the torque is not finite; estimate kept\0",
            GliderStatus::EstimatorDiverged => {
                "the estimator's step would not stay finite and positive; estimate kept\0"
            }
            GliderStatus::OtherStateError => "state refused (reason without its own code)\0",
            GliderStatus::OtherDecodeError => {
                "policy file rejected (defect without its own code)\0"
            }
            GliderStatus::NullPointer => "a required pointer is NULL\0",
            GliderStatus::ScratchTooSmall => {
                "scratch buffer shorter than glider_policy_scratch_len\0"
            }
            GliderStatus::NotAController => "policy does not take the 7 glider observations\0",
            GliderStatus::NotInitialised => "storage not initialised by a successful call\0",
            GliderStatus::SimRejected => "plant refuses the policy's body or task\0",
            GliderStatus::SimFinished => "the simulated flight has already ended\0",
            GliderStatus::TooLong => "length does not fit in the address space\0",
            GliderStatus::EstimatorRejected => {
                "estimator refuses its noise, initial estimate or the policy's body\0"
            }
        }
    }
}

/// The description of `status` (any value, also one this library does not
/// know), as a static NUL-terminated string.
#[no_mangle]
pub extern "C" fn glider_status_message(status: u32) -> *const c_char {
    let known = GliderStatus::ALL.iter().find(|s| **s as u32 == status);
    known
        .map_or("unknown status\0", |s| s.message())
        .as_ptr()
        .cast()
}

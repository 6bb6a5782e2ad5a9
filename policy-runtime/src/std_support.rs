//! Host-side conveniences (feature `std`): the allocating encoder, aligned
//! buffers for files read at run time, and a controller for policies whose
//! sizes are only known at run time.

use std::string::String;
use std::vec;
use std::vec::Vec;

use glider_core::{State, N_FEATURES};

use crate::control::observation;

use crate::format::{encode_into, encoded_len, EncodeError, Metadata, PolicyParts};
use crate::mlp::{Arch, ShapeError};
use crate::state::{check_state, StateError};
use crate::view::PolicyView;

/// Everything a policy file holds, owned — what the trainer exports.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicySpec {
    /// The network's shape.
    pub arch: Arch,
    /// Standardisation means, `arch.inputs()` of them.
    pub mean: Vec<f32>,
    /// Standardisation scales (1/std), `arch.inputs()` of them.
    pub scale: Vec<f32>,
    /// The dense layers' `W` (row-major `[out][in]`) and `bias`, first layer
    /// first: `arch.weight_count()` values.
    pub weights: Vec<f32>,
    /// Training and evaluation metadata.
    pub metadata: Metadata,
    /// Free-text name, at most [`MAX_NAME_LEN`](crate::MAX_NAME_LEN) bytes.
    pub name: String,
}

impl PolicySpec {
    /// The borrowed form [`encode_into`] takes.
    pub fn parts(&self) -> PolicyParts<'_> {
        PolicyParts {
            arch: &self.arch,
            mean: &self.mean,
            scale: &self.scale,
            weights: &self.weights,
            metadata: &self.metadata,
            name: &self.name,
        }
    }

    /// The spec of a decoded policy (a lossless copy).
    pub fn from_view(view: &PolicyView<'_>) -> Self {
        Self {
            arch: view.arch().clone(),
            mean: view.mean().to_vec(),
            scale: view.scale().to_vec(),
            weights: view.weights().to_vec(),
            metadata: *view.metadata(),
            name: view.name().into(),
        }
    }
}

/// Encodes a policy file (the bytes of `docs/policy-format.md`).
///
/// # Errors
/// [`EncodeError`] if the spec is inconsistent, not finite, or its name is
/// too long.
pub fn encode(spec: &PolicySpec) -> Result<Vec<u8>, EncodeError> {
    let parts = spec.parts();
    let mut out = vec![0u8; encoded_len(&parts)?];
    let n = encode_into(&parts, &mut out)?;
    debug_assert_eq!(n, out.len());
    Ok(out)
}

/// A byte buffer that starts 4-byte aligned, for decoding a policy read
/// from a file (`std::fs::read` gives no alignment guarantee).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AlignedBytes {
    words: Vec<u32>,
    len: usize,
}

impl AlignedBytes {
    /// Copies `bytes` into an aligned buffer.
    pub fn new(bytes: &[u8]) -> Self {
        let mut words = vec![0u32; bytes.len().div_ceil(4)];
        for (w, chunk) in words.iter_mut().zip(bytes.chunks(4)) {
            let mut b = [0u8; 4];
            b[..chunk.len()].copy_from_slice(chunk);
            *w = u32::from_ne_bytes(b);
        }
        Self {
            words,
            len: bytes.len(),
        }
    }

    /// Reads a file into an aligned buffer.
    ///
    /// # Errors
    /// The I/O error of reading the file.
    pub fn read(path: impl AsRef<std::path::Path>) -> std::io::Result<Self> {
        Ok(Self::new(&std::fs::read(path)?))
    }

    /// The bytes, starting at a 4-aligned address.
    pub fn as_bytes(&self) -> &[u8] {
        // SAFETY: `words` owns `4 * words.len() >= len` initialised bytes at
        // an address aligned for u32; u8 has alignment 1 and no invalid
        // values; the slice borrows `self`, so the buffer outlives it.
        unsafe { core::slice::from_raw_parts(self.words.as_ptr().cast::<u8>(), self.len) }
    }
}

/// The glider controller for a policy whose sizes are known only at run
/// time (e.g. `glider eval --policy FILE`). Same numbers as
/// [`Controller`](crate::Controller) for the same file.
#[derive(Clone, Debug)]
pub struct DynController<'a> {
    view: PolicyView<'a>,
    scratch: Vec<f32>,
    out: Vec<f32>,
}

impl<'a> DynController<'a> {
    /// A controller for `view`.
    ///
    /// # Errors
    /// [`ShapeError::Input`] if the policy does not take the
    /// [`N_FEATURES`] glider features.
    pub fn new(view: PolicyView<'a>) -> Result<Self, ShapeError> {
        if view.arch().inputs() != N_FEATURES {
            return Err(ShapeError::Input);
        }
        let scratch = vec![0.0; view.arch().scratch_len()];
        let out = vec![0.0; view.arch().outputs()];
        Ok(Self { view, scratch, out })
    }

    /// The policy flown.
    pub fn view(&self) -> &PolicyView<'a> {
        &self.view
    }

    /// All policy outputs for this state, unchecked (the state is not range
    /// checked and the outputs may be non-finite for a refused state: fly
    /// with [`DynController::torque`]).
    pub fn outputs(&mut self, state: &State<f32>) -> &[f32] {
        self.outputs_from_observation(&observation(state))
    }

    /// All policy outputs for a raw observation.
    pub fn outputs_from_observation(&mut self, obs: &[f32; N_FEATURES]) -> &[f32] {
        // Lengths were fixed from the architecture in `new`.
        let r = self.view.forward(obs, &mut self.scratch, &mut self.out);
        debug_assert!(r.is_ok());
        &self.out
    }

    /// The policy mean `a` (output 0) for this state.
    ///
    /// # Errors
    /// As [`Controller::action`](crate::Controller::action).
    pub fn action(&mut self, state: &State<f32>) -> Result<f32, StateError> {
        check_state(state)?;
        let a = self.outputs(state)[0];
        if a.is_finite() {
            Ok(a)
        } else {
            Err(StateError::NonFiniteAction)
        }
    }

    /// The torque `τ = squash(a) = tanhf(a)`, finite.
    ///
    /// # Errors
    /// As [`Controller::action`](crate::Controller::action).
    pub fn torque(&mut self, state: &State<f32>) -> Result<f32, StateError> {
        self.action(state).map(crate::control::squash)
    }
}

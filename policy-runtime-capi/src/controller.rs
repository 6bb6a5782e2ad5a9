//! Validating a policy blob into caller-owned storage, its architecture and
//! metadata, and the controller step.

use core::ffi::c_char;
use core::mem::{align_of, size_of};

use glider_core::{State, N_FEATURES};
use policy_runtime::{check_state, observation, squash, Activation, PolicyView, StateError};

use crate::status::{decode_status, state_status, GliderStatus};
use crate::{GLIDER_MAX_HIDDEN_LAYERS, GLIDER_NAME_BUF_LEN};

/// 64-bit words of [`GliderPolicy`]'s storage.
pub const GLIDER_POLICY_STORAGE_WORDS: usize = 48;

/// Caller-owned storage for one validated policy (384 bytes, 8-byte
/// aligned). Filled by `glider_policy_validate`; it borrows the blob, which
/// must stay where it is, unchanged, while the policy is used (a blob in
/// flash does). Treat it as opaque; do not copy it before validation.
#[repr(C)]
pub struct GliderPolicy {
    /// Opaque.
    pub storage: [u64; GLIDER_POLICY_STORAGE_WORDS],
}

/// Marks storage that holds a validated policy.
const LIVE: u32 = 0x474c_5046;

struct Inner {
    live: u32,
    view: PolicyView<'static>,
}

const _: () = assert!(size_of::<Inner>() <= size_of::<GliderPolicy>());
const _: () = assert!(align_of::<Inner>() <= align_of::<GliderPolicy>());

/// The shape of a policy network.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GliderArch {
    /// Inputs (7 for a glider controller).
    pub inputs: u32,
    /// Outputs (output 0 is the action).
    pub outputs: u32,
    /// Number of hidden layers, 0–8.
    pub n_hidden: u32,
    /// Hidden widths, first layer first; zeros after `n_hidden`.
    pub hidden: [u32; GLIDER_MAX_HIDDEN_LAYERS],
    /// Hidden activation: 0 softsign, 1 tanh, 2 ReLU.
    pub activation: u32,
    /// f32 values in the parameter block (standardisation and layers).
    pub param_count: usize,
    /// Multiply-accumulates of one forward pass.
    pub macs: usize,
    /// f32 the `scratch` buffer of a controller step needs.
    pub scratch_len: usize,
}

/// What the policy was trained for and how it flew when exported.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GliderMetadata {
    /// Aspect ratio β.
    pub beta: f64,
    /// Density ratio ρ*.
    pub rho: f64,
    /// 0 time-optimal, 1 energy-optimal.
    pub objective: u32,
    /// RK4 substeps per control interval.
    pub substeps: u32,
    /// Control interval Δt.
    pub dt: f64,
    /// Seed of the training run.
    pub seed: u64,
    /// Gradient steps of training.
    pub training_steps: u64,
    /// 1 if the stored evaluation below is present, else 0 (and the four
    /// values are 0).
    pub has_eval: u32,
    /// Evaluation: landing x_T.
    pub eval_x_t: f64,
    /// Evaluation: landing angle θ_T in degrees, in [0, 360).
    pub eval_theta_t_deg: f64,
    /// Evaluation: landing time T.
    pub eval_t: f64,
    /// Evaluation: energy E.
    pub eval_e: f64,
    /// The policy's name, UTF-8, NUL-terminated.
    pub name: [c_char; GLIDER_NAME_BUF_LEN],
}

/// A body state in f32 (the plant's variables).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GliderState {
    /// Position x.
    pub x: f32,
    /// Position y.
    pub y: f32,
    /// Angle θ (radians).
    pub theta: f32,
    /// Body-frame velocity u.
    pub u: f32,
    /// Body-frame velocity v.
    pub v: f32,
    /// Angular velocity w.
    pub w: f32,
}

/// A body state in f64 (a plant simulated in double precision); the
/// controller rounds every component to f32 first.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GliderStateF64 {
    /// Position x.
    pub x: f64,
    /// Position y.
    pub y: f64,
    /// Angle θ (radians).
    pub theta: f64,
    /// Body-frame velocity u.
    pub u: f64,
    /// Body-frame velocity v.
    pub v: f64,
    /// Angular velocity w.
    pub w: f64,
}

impl From<GliderState> for State<f32> {
    fn from(s: GliderState) -> Self {
        State {
            x: s.x,
            y: s.y,
            theta: s.theta,
            u: s.u,
            v: s.v,
            w: s.w,
        }
    }
}

impl From<State<f32>> for GliderState {
    fn from(s: State<f32>) -> Self {
        GliderState {
            x: s.x,
            y: s.y,
            theta: s.theta,
            u: s.u,
            v: s.v,
            w: s.w,
        }
    }
}

impl From<GliderStateF64> for State<f64> {
    fn from(s: GliderStateF64) -> Self {
        State {
            x: s.x,
            y: s.y,
            theta: s.theta,
            u: s.u,
            v: s.v,
            w: s.w,
        }
    }
}

/// The validated policy in `p`, if `p` is non-NULL and holds one.
///
/// # Safety
/// `p` is NULL or points to a readable `GliderPolicy`.
pub(crate) unsafe fn policy_ref<'a>(
    p: *const GliderPolicy,
) -> Result<&'a PolicyView<'static>, GliderStatus> {
    if p.is_null() {
        return Err(GliderStatus::NullPointer);
    }
    let inner = p.cast::<Inner>();
    // SAFETY: `p` is non-NULL and points to a GliderPolicy (caller), which
    // is large and aligned enough for `Inner` (asserted above); its first
    // field is a `u32` whatever the storage holds.
    let live = unsafe { core::ptr::addr_of!((*inner).live).read() };
    if live != LIVE {
        return Err(GliderStatus::NotInitialised);
    }
    // SAFETY: `live` is only LIVE after `glider_policy_validate` wrote a
    // whole `Inner` into this storage.
    Ok(unsafe { &(*inner).view })
}

/// Validates the policy file `blob[0..len]` (every check of
/// `docs/policy-format.md`) and, on success, stores it in `*out`.
///
/// `blob` must be 4-byte aligned (`GLIDER_STATUS_MISALIGNED` otherwise) and
/// must outlive every use of `*out`: the parameters are read in place, no
/// copy is made. On failure `*out` is marked invalid and every later call
/// with it returns `GLIDER_STATUS_NOT_INITIALISED`.
///
/// # Safety
/// `blob` is NULL or points to `len` readable bytes that stay unchanged
/// while `*out` is used; `out` is NULL or points to writable storage.
#[no_mangle]
pub unsafe extern "C" fn glider_policy_validate(
    blob: *const u8,
    len: usize,
    out: *mut GliderPolicy,
) -> GliderStatus {
    if blob.is_null() || out.is_null() {
        return GliderStatus::NullPointer;
    }
    let inner = out.cast::<Inner>();
    // SAFETY: `out` is non-NULL, writable, large and aligned enough for
    // `Inner` (asserted above).
    unsafe { core::ptr::addr_of_mut!((*inner).live).write(0) };
    if len > isize::MAX as usize {
        return GliderStatus::TooLong;
    }
    // SAFETY: `blob` points to `len` readable bytes that stay valid and
    // unchanged while the policy is used (caller's contract, which is what
    // the 'static stands for here).
    let bytes: &'static [u8] = unsafe { core::slice::from_raw_parts(blob, len) };
    match PolicyView::from_bytes(bytes) {
        Ok(view) => {
            // SAFETY: as above; a whole `Inner` is written in one go.
            unsafe { inner.write(Inner { live: LIVE, view }) };
            GliderStatus::Ok
        }
        Err(e) => decode_status(&e),
    }
}

/// The architecture of a validated policy.
///
/// # Safety
/// `policy` is NULL or points to a `GliderPolicy`; `out` is NULL or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn glider_policy_arch(
    policy: *const GliderPolicy,
    out: *mut GliderArch,
) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let view = match unsafe { policy_ref(policy) } {
        Ok(v) => v,
        Err(s) => return s,
    };
    if out.is_null() {
        return GliderStatus::NullPointer;
    }
    let arch = view.arch();
    let mut hidden = [0u32; GLIDER_MAX_HIDDEN_LAYERS];
    for (h, &w) in hidden.iter_mut().zip(arch.hidden()) {
        *h = w;
    }
    let a = GliderArch {
        inputs: arch.inputs() as u32,
        outputs: arch.outputs() as u32,
        n_hidden: arch.hidden().len() as u32,
        hidden,
        activation: match arch.activation() {
            Activation::Softsign => 0,
            Activation::Tanh => 1,
            Activation::Relu => 2,
        },
        param_count: arch.param_count(),
        macs: arch.layers().map(|(i, o)| i * o).sum(),
        scratch_len: scratch_len(view),
    };
    // SAFETY: `out` is non-NULL and writable (caller).
    unsafe { out.write(a) };
    GliderStatus::Ok
}

fn scratch_len(view: &PolicyView<'_>) -> usize {
    view.arch().scratch_len() + view.arch().outputs()
}

/// f32 values the `scratch` buffer of a controller step needs for this
/// policy (`inputs + 2·max(hidden) + outputs`); 0 if `policy` holds none.
///
/// # Safety
/// `policy` is NULL or points to a `GliderPolicy`.
#[no_mangle]
pub unsafe extern "C" fn glider_policy_scratch_len(policy: *const GliderPolicy) -> usize {
    // SAFETY: forwarded caller contract.
    unsafe { policy_ref(policy) }.map_or(0, scratch_len)
}

/// The metadata of a validated policy (the name is copied, NUL-terminated).
///
/// # Safety
/// `policy` is NULL or points to a `GliderPolicy`; `out` is NULL or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn glider_policy_metadata(
    policy: *const GliderPolicy,
    out: *mut GliderMetadata,
) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let view = match unsafe { policy_ref(policy) } {
        Ok(v) => v,
        Err(s) => return s,
    };
    if out.is_null() {
        return GliderStatus::NullPointer;
    }
    let m = view.metadata();
    let mut name = [0 as c_char; GLIDER_NAME_BUF_LEN];
    // At most 64 bytes (validated), so the last byte stays NUL.
    for (d, &b) in name.iter_mut().zip(view.name().as_bytes()) {
        *d = b as c_char;
    }
    let e = m.eval;
    let md = GliderMetadata {
        beta: m.beta,
        rho: m.rho,
        objective: match m.objective {
            policy_runtime::Objective::Time => 0,
            policy_runtime::Objective::Energy => 1,
        },
        substeps: m.substeps,
        dt: m.dt,
        seed: m.seed,
        training_steps: m.training_steps,
        has_eval: e.is_some() as u32,
        eval_x_t: e.map_or(0.0, |e| e.x_t),
        eval_theta_t_deg: e.map_or(0.0, |e| e.theta_t_deg),
        eval_t: e.map_or(0.0, |e| e.t),
        eval_e: e.map_or(0.0, |e| e.e),
        name,
    };
    // SAFETY: `out` is non-NULL and writable (caller).
    unsafe { out.write(md) };
    GliderStatus::Ok
}

/// The controller on a raw observation: forward pass, squash.
///
/// # Safety
/// `scratch` is NULL or points to `scratch_len` writable f32; `torque` is
/// NULL or writable.
unsafe fn step(
    view: &PolicyView<'_>,
    obs: &[f32; N_FEATURES],
    scratch: *mut f32,
    scratch_len_: usize,
    torque: *mut f32,
) -> GliderStatus {
    if scratch.is_null() || torque.is_null() {
        return GliderStatus::NullPointer;
    }
    if view.arch().inputs() != N_FEATURES {
        return GliderStatus::NotAController;
    }
    let need = scratch_len(view);
    if scratch_len_ < need {
        return GliderStatus::ScratchTooSmall;
    }
    // The range `policy_runtime::Controller` accepts (its value checks
    // guarantee a finite action inside it).
    if obs.iter().any(|v| !v.is_finite()) {
        return state_status(&StateError::NonFinite);
    }
    if obs
        .iter()
        .any(|v| abs_bits(*v) > policy_runtime::STATE_LIMIT)
    {
        return state_status(&StateError::OutOfRange);
    }
    // SAFETY: `scratch` points to at least `need` writable f32 (caller).
    let buf = unsafe { core::slice::from_raw_parts_mut(scratch, need) };
    let (work, out) = buf.split_at_mut(view.arch().scratch_len());
    if view.forward(obs, work, out).is_err() {
        // Unreachable: the lengths were taken from the architecture.
        return GliderStatus::ScratchTooSmall;
    }
    let a = out[0];
    if !a.is_finite() {
        return state_status(&StateError::NonFiniteAction);
    }
    // SAFETY: `torque` is non-NULL and writable (caller).
    unsafe { torque.write(squash(a)) };
    GliderStatus::Ok
}

fn abs_bits(v: f32) -> f32 {
    f32::from_bits(v.to_bits() & 0x7fff_ffff)
}

/// The controller step: the torque τ for the body state `*state` (f32),
/// exactly `policy_runtime`'s controller (observation, standardisation,
/// forward pass, `tanhf`). Writes `*torque` only on success; a state with a
/// NaN/infinite component or one beyond ±10⁶ gets
/// `GLIDER_STATUS_NON_FINITE_STATE` / `GLIDER_STATUS_STATE_OUT_OF_RANGE`
/// and no torque (the caller decides what to command instead).
///
/// # Safety
/// `policy` and `state` are NULL or valid for reads; `scratch` is NULL or
/// points to `scratch_len` writable f32; `torque` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn glider_controller_torque(
    policy: *const GliderPolicy,
    state: *const GliderState,
    scratch: *mut f32,
    scratch_len: usize,
    torque: *mut f32,
) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let view = match unsafe { policy_ref(policy) } {
        Ok(v) => v,
        Err(s) => return s,
    };
    if state.is_null() {
        return GliderStatus::NullPointer;
    }
    // SAFETY: `state` is non-NULL and readable (caller).
    let s: State<f32> = unsafe { state.read() }.into();
    if let Err(e) = check_state(&s) {
        return state_status(&e);
    }
    // SAFETY: forwarded caller contract.
    unsafe { step(view, &observation(&s), scratch, scratch_len, torque) }
}

/// The controller step for a body simulated in f64: the same function of
/// the state rounded to f32 (see `docs/policy-format.md`).
///
/// # Safety
/// As [`glider_controller_torque`].
#[no_mangle]
pub unsafe extern "C" fn glider_controller_torque_f64(
    policy: *const GliderPolicy,
    state: *const GliderStateF64,
    scratch: *mut f32,
    scratch_len: usize,
    torque: *mut f32,
) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let view = match unsafe { policy_ref(policy) } {
        Ok(v) => v,
        Err(s) => return s,
    };
    if state.is_null() {
        return GliderStatus::NullPointer;
    }
    // SAFETY: `state` is non-NULL and readable (caller).
    let s: State<f64> = unsafe { state.read() }.into();
    // Checked after the rounding to f32 (an f64 beyond f32's range rounds
    // to an infinity and is refused as not finite).
    if let Err(e) = check_state(&s.cast::<f32>()) {
        return state_status(&e);
    }
    // SAFETY: forwarded caller contract.
    unsafe { step(view, &observation(&s), scratch, scratch_len, torque) }
}

/// The controller step from a raw observation `obs[0..7]` =
/// `(u, v, w, x, y, cos θ, sin θ)` (not standardised; the policy does it).
///
/// # Safety
/// `obs` is NULL or points to 7 readable f32; otherwise as
/// [`glider_controller_torque`].
#[no_mangle]
pub unsafe extern "C" fn glider_controller_torque_from_observation(
    policy: *const GliderPolicy,
    obs: *const f32,
    scratch: *mut f32,
    scratch_len: usize,
    torque: *mut f32,
) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let view = match unsafe { policy_ref(policy) } {
        Ok(v) => v,
        Err(s) => return s,
    };
    if obs.is_null() {
        return GliderStatus::NullPointer;
    }
    // SAFETY: `obs` points to 7 readable f32 (caller); f32 has no invalid
    // bit patterns and `read_unaligned` needs no alignment beyond f32's.
    let o: [f32; N_FEATURES] = unsafe { obs.cast::<[f32; N_FEATURES]>().read_unaligned() };
    // SAFETY: forwarded caller contract.
    unsafe { step(view, &o, scratch, scratch_len, torque) }
}

/// The observation the controller builds from `*state`:
/// `(u, v, w, x, y, cosf θ, sinf θ)` into `obs[0..7]`.
///
/// # Safety
/// `state` is NULL or readable; `obs` is NULL or points to 7 writable f32.
#[no_mangle]
pub unsafe extern "C" fn glider_observation(
    state: *const GliderState,
    obs: *mut f32,
) -> GliderStatus {
    if state.is_null() || obs.is_null() {
        return GliderStatus::NullPointer;
    }
    // SAFETY: `state` is readable (caller).
    let s: State<f32> = unsafe { state.read() }.into();
    // SAFETY: `obs` points to 7 writable f32 (caller).
    unsafe {
        obs.cast::<[f32; N_FEATURES]>()
            .write_unaligned(observation(&s))
    };
    GliderStatus::Ok
}

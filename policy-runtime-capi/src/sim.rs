//! Software in the loop: `glider-core`'s f32 plant (body, RK4, task) behind
//! the C ABI, so a C program flies the closed loop exactly as the Rust
//! firmware does (`firmware/c-example/`).

use core::mem::{align_of, size_of};

use glider_core::{origin_start, Episode, Outcome, Params, TaskConfig};

use crate::controller::{policy_ref, GliderPolicy, GliderState};
use crate::status::GliderStatus;

/// 64-bit words of [`GliderSim`]'s storage.
pub const GLIDER_SIM_STORAGE_WORDS: usize = 32;

/// Caller-owned storage of one simulated flight (256 bytes). Filled by
/// `glider_sim_init`; opaque.
#[repr(C)]
pub struct GliderSim {
    /// Opaque.
    pub storage: [u64; GLIDER_SIM_STORAGE_WORDS],
}

/// `GliderSimStatus.outcome` while the flight goes on.
pub const GLIDER_OUTCOME_FLYING: u32 = 0;
/// Touched the ground.
pub const GLIDER_OUTCOME_LANDED: u32 = 1;
/// Left −50 ≤ x ≤ 200.
pub const GLIDER_OUTCOME_OUT_OF_BOUNDS: u32 = 2;
/// Passed the time limit.
pub const GLIDER_OUTCOME_TIME_LIMIT: u32 = 3;
/// A NaN or infinite torque or state.
pub const GLIDER_OUTCOME_NON_FINITE: u32 = 4;

/// Where a simulated flight stands.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GliderSimStatus {
    /// `GLIDER_OUTCOME_*`.
    pub outcome: u32,
    /// Control intervals flown.
    pub steps: u32,
    /// Time flown (the landing time T once landed).
    pub time: f32,
    /// Control energy E = Σ τ²·(time held).
    pub energy: f32,
    /// The body state.
    pub state: GliderState,
}

const LIVE: u32 = 0x5349_4d31;

struct Inner {
    live: u32,
    episode: Episode<f32>,
}

const _: () = assert!(size_of::<Inner>() <= size_of::<GliderSim>());
const _: () = assert!(align_of::<Inner>() <= align_of::<GliderSim>());

fn outcome_code(o: Option<Outcome>) -> u32 {
    match o {
        None => GLIDER_OUTCOME_FLYING,
        Some(Outcome::Landed) => GLIDER_OUTCOME_LANDED,
        Some(Outcome::OutOfBounds) => GLIDER_OUTCOME_OUT_OF_BOUNDS,
        Some(Outcome::TimeLimit) => GLIDER_OUTCOME_TIME_LIMIT,
        Some(Outcome::NonFinite) => GLIDER_OUTCOME_NON_FINITE,
    }
}

/// Starts a flight of the body and task in the policy's metadata (β, ρ*,
/// objective, Δt, substeps, converted to f32) from rest at the origin, as
/// the Rust firmware flies it.
///
/// # Safety
/// `sim` is NULL or writable storage; `policy` is NULL or points to a
/// `GliderPolicy`.
#[no_mangle]
pub unsafe extern "C" fn glider_sim_init(
    sim: *mut GliderSim,
    policy: *const GliderPolicy,
) -> GliderStatus {
    if sim.is_null() {
        return GliderStatus::NullPointer;
    }
    let inner = sim.cast::<Inner>();
    // SAFETY: non-NULL, writable, large and aligned enough (asserted).
    unsafe { core::ptr::addr_of_mut!((*inner).live).write(0) };
    // SAFETY: forwarded caller contract.
    let view = match unsafe { policy_ref(policy) } {
        Ok(v) => v,
        Err(s) => return s,
    };
    let m = view.metadata();
    let Ok(params) = Params::<f32>::new(m.beta as f32, m.rho as f32) else {
        return GliderStatus::SimRejected;
    };
    let mut task = TaskConfig::<f32>::new(m.objective).with_substeps(m.substeps);
    task.dt = m.dt as f32;
    let Ok(episode) = Episode::new(params, task, origin_start()) else {
        return GliderStatus::SimRejected;
    };
    // SAFETY: as above.
    unsafe {
        inner.write(Inner {
            live: LIVE,
            episode,
        })
    };
    GliderStatus::Ok
}

/// # Safety
/// `sim` is NULL or points to a `GliderSim`.
unsafe fn sim_mut<'a>(sim: *mut GliderSim) -> Result<&'a mut Episode<f32>, GliderStatus> {
    if sim.is_null() {
        return Err(GliderStatus::NullPointer);
    }
    let inner = sim.cast::<Inner>();
    // SAFETY: non-NULL and points to a GliderSim (caller); the first field
    // is a u32 whatever the storage holds.
    if unsafe { core::ptr::addr_of!((*inner).live).read() } != LIVE {
        return Err(GliderStatus::NotInitialised);
    }
    // SAFETY: LIVE only after `glider_sim_init` wrote a whole `Inner`.
    Ok(unsafe { &mut (*inner).episode })
}

/// [`sim_mut`] for reading only.
///
/// # Safety
/// As [`sim_mut`].
unsafe fn sim_ref<'a>(sim: *const GliderSim) -> Result<&'a Episode<f32>, GliderStatus> {
    if sim.is_null() {
        return Err(GliderStatus::NullPointer);
    }
    let inner = sim.cast::<Inner>();
    // SAFETY: non-NULL and points to a GliderSim (caller); the first field
    // is a u32 whatever the storage holds.
    if unsafe { core::ptr::addr_of!((*inner).live).read() } != LIVE {
        return Err(GliderStatus::NotInitialised);
    }
    // SAFETY: LIVE only after `glider_sim_init` wrote a whole `Inner`.
    Ok(unsafe { &(*inner).episode })
}

/// Where the flight stands: outcome, steps, time, energy, state.
/// It only reads the simulator (`const GliderSim *`).
///
/// # Safety
/// `sim` is NULL or points to a `GliderSim`; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn glider_sim_status(
    sim: *const GliderSim,
    out: *mut GliderSimStatus,
) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let ep = match unsafe { sim_ref(sim) } {
        Ok(e) => e,
        Err(s) => return s,
    };
    if out.is_null() {
        return GliderStatus::NullPointer;
    }
    let st = GliderSimStatus {
        outcome: outcome_code(ep.outcome()),
        steps: ep.steps(),
        time: ep.time(),
        energy: ep.energy(),
        state: (*ep.state()).into(),
    };
    // SAFETY: `out` is non-NULL and writable (caller).
    unsafe { out.write(st) };
    GliderStatus::Ok
}

/// Holds `torque` for one control interval (`Episode::step_torque`).
/// `GLIDER_STATUS_SIM_FINISHED` once the flight has ended.
///
/// # Safety
/// `sim` is NULL or points to a `GliderSim`.
#[no_mangle]
pub unsafe extern "C" fn glider_sim_step(sim: *mut GliderSim, torque: f32) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let ep = match unsafe { sim_mut(sim) } {
        Ok(e) => e,
        Err(s) => return s,
    };
    match ep.step_torque(torque) {
        Ok(_) => GliderStatus::Ok,
        Err(_) => GliderStatus::SimFinished,
    }
}

//! Flies a learned glider policy on an emulated Cortex-M4F (QEMU
//! `mps2-an386`; the same image runs on the Cortex-M7 `mps2-an500`), with
//! `glider-core` at f32 as the plant, and prints through semihosting the
//! bits of every torque and of the landing state.
//!
//! The policy file is embedded at build time (`GLIDER_POLICY=path`, see
//! build.rs) and validated at boot by `policy-runtime`; the body and task
//! (β, ρ*, objective, Δt, substeps) come from its metadata. The flight
//! starts at rest at the origin; each control interval holds
//! τ = `Controller::torque(state)` = tanhf(policy mean).
//!
//! A state the controller refuses (a NaN, infinite or beyond ±10⁶
//! component: `policy_runtime::StateError`) never reaches the actuator as a
//! NaN: the interval holds the last torque (0 before the first) and prints
//! `HOLD`; after [`MAX_HELD`] refusals in a row the flight fails safe —
//! zero torque is commanded and the image exits with code 4.
//!
//! Output, one record a line (hex = `f32::to_bits`, 8 digits):
//!
//! ```text
//! BOOT glider-firmware
//! POLICY <shape> <activation> <n> bytes <n> macs <name>
//! TAU <k> <tau>
//! HOLD <k> <tau held> <why>        (only for a refused state)
//! LAND <outcome> <steps> <x> <y> <theta> <u> <v> <w> <T> <E>
//! STACK <peak stack bytes>
//! DONE
//! ```
//!
//! Exit codes (semihosting `SYS_EXIT_EXTENDED`): 0 success, 2 policy file
//! rejected, 3 body/task of the policy rejected by glider-core, 4 the
//! controller refused [`MAX_HELD`] states in a row (fail safe), 101 panic,
//! 102 HardFault.
#![no_std]
#![no_main]

mod out;
use glider_firmware_support::stack;

use cortex_m_rt::{entry, exception, ExceptionFrame};

mod policy_arch {
    include!(concat!(env!("OUT_DIR"), "/policy_arch.rs"));
}
use policy_arch::{FlightController, MACS, SHAPE};

/// The policy file, 4-byte aligned in flash.
static POLICY: &[u8] = policy_runtime::include_policy!(concat!(env!("OUT_DIR"), "/policy.bin"));

/// Exit code for a policy file that does not validate.
const EXIT_POLICY: u32 = 2;
/// Exit code when glider-core refuses the policy's body or task.
#[cfg(not(feature = "measure"))]
const EXIT_EPISODE: u32 = 3;
/// Exit code when the controller refused [`MAX_HELD`] states in a row.
#[cfg(not(feature = "measure"))]
const EXIT_STATE: u32 = 4;
/// Consecutive refused states (intervals flown on a held torque) before the
/// flight fails safe.
#[cfg(not(feature = "measure"))]
const MAX_HELD: u32 = 4;

#[entry]
fn main() -> ! {
    stack::paint();
    out::line(format_args!("BOOT glider-firmware"));
    selftest_fault();
    let ctl = match FlightController::from_bytes(POLICY) {
        Ok(c) => c,
        Err(e) => out::fail(EXIT_POLICY, format_args!("ERROR policy rejected: {e}")),
    };
    let policy = ctl.policy();
    out::line(format_args!(
        "POLICY {SHAPE} {:?} {} bytes {MACS} macs {}",
        policy.activation(),
        POLICY.len(),
        policy.name()
    ));
    #[cfg(feature = "measure")]
    measure::run(&ctl);
    #[cfg(all(not(feature = "measure"), feature = "sensors"))]
    sensors::fly(&ctl);
    #[cfg(all(not(feature = "measure"), not(feature = "sensors")))]
    fly(&ctl)
}

#[cfg(all(feature = "sensors", not(feature = "measure")))]
mod sensors {
    //! Flying from sensors: the plant is measured by glider-core's sensor
    //! model (the nominal set, seed [`SENSOR_SEED`]) and the controller is
    //! handed the state estimator's state. Extra records:
    //!
    //! ```text
    //! EST <k> <x> <y> <theta> <u> <v> <w> <bias>   (after the update of interval k)
    //! REFUSED <k> <why>                            (an update or prediction the filter refused)
    //! ```
    use super::{out, FlightController, EXIT_EPISODE, EXIT_STATE, MAX_HELD};
    use glider_core::sensors::{SensorConfig, Sensors};
    use glider_core::{origin_start, Episode, Params, TaskConfig};
    use glider_estimator::{initial_sigma, Ekf, EstimatorConfig, NoiseModel, DEFAULT_SUBSTEPS};

    /// The sensors' seed (host-tests flies the same).
    pub const SENSOR_SEED: u64 = 46;

    /// The estimator of a flight of `params` from the origin, nominal noise.
    pub fn filter(params: Params<f32>, dt: f32) -> (Sensors<f32>, Ekf) {
        let cfg = SensorConfig::<f32>::nominal(SENSOR_SEED);
        let sensors = match Sensors::new(cfg, params) {
            Ok(s) => s,
            Err(e) => out::fail(EXIT_EPISODE, format_args!("ERROR sensors: {e}")),
        };
        let config = EstimatorConfig {
            params,
            dt,
            substeps: DEFAULT_SUBSTEPS,
            noise: NoiseModel::from_sensors(&cfg),
        };
        let sigma = initial_sigma(&cfg, 0.05, 0.01, 0.01);
        match Ekf::new(config, origin_start(), 0.0, sigma) {
            Ok(f) => (sensors, f),
            Err(e) => out::fail(EXIT_EPISODE, format_args!("ERROR estimator: {e}")),
        }
    }

    pub fn fly(ctl: &FlightController<'_>) -> ! {
        let m = *ctl.policy().metadata();
        let params = match Params::<f32>::new(m.beta as f32, m.rho as f32) {
            Ok(p) => p,
            Err(e) => out::fail(EXIT_EPISODE, format_args!("ERROR policy body: {e}")),
        };
        let mut task = TaskConfig::<f32>::new(m.objective).with_substeps(m.substeps);
        task.dt = m.dt as f32;
        let mut ep = match Episode::new(params, task, origin_start()) {
            Ok(ep) => ep,
            Err(e) => out::fail(EXIT_EPISODE, format_args!("ERROR policy task: {e}")),
        };
        let (mut sensors, mut ekf) = filter(params, task.dt);
        let mut k = 0u32;
        let mut last = 0.0f32;
        let mut held = 0u32;
        while ep.outcome().is_none() {
            let z = sensors.measure(ep.state());
            if let Err(e) = ekf.update(&z) {
                out::line(format_args!("REFUSED {k} {e}"));
            }
            let s = ekf.state();
            out::line(format_args!(
                "EST {k} {:08x} {:08x} {:08x} {:08x} {:08x} {:08x} {:08x}",
                s.x.to_bits(),
                s.y.to_bits(),
                s.theta.to_bits(),
                s.u.to_bits(),
                s.v.to_bits(),
                s.w.to_bits(),
                ekf.bias().to_bits()
            ));
            let tau = match ctl.torque(&s) {
                Ok(tau) => {
                    held = 0;
                    last = tau;
                    out::line(format_args!("TAU {k} {:08x}", tau.to_bits()));
                    tau
                }
                Err(e) => {
                    held += 1;
                    if held >= MAX_HELD {
                        out::fail(
                            EXIT_STATE,
                            format_args!(
                                "ERROR step {k}: {held} states refused in a row ({e}); torque 0"
                            ),
                        );
                    }
                    out::line(format_args!("HOLD {k} {:08x} {e}", last.to_bits()));
                    last
                }
            };
            if let Err(e) = ep.step_torque(tau) {
                out::fail(EXIT_EPISODE, format_args!("ERROR step {k}: {e}"));
            }
            if let Err(e) = ekf.predict(tau) {
                out::line(format_args!("REFUSED {k} {e}"));
            }
            k += 1;
        }
        super::land(&ep)
    }
}

/// Flies the episode from rest at the origin and prints the records.
#[cfg(all(not(feature = "measure"), not(feature = "sensors")))]
fn fly(ctl: &FlightController<'_>) -> ! {
    use glider_core::{origin_start, Episode, Params, TaskConfig};
    let m = *ctl.policy().metadata();
    let params = match Params::<f32>::new(m.beta as f32, m.rho as f32) {
        Ok(p) => p,
        Err(e) => out::fail(EXIT_EPISODE, format_args!("ERROR policy body: {e}")),
    };
    let mut task = TaskConfig::<f32>::new(m.objective).with_substeps(m.substeps);
    task.dt = m.dt as f32;
    let mut ep = match Episode::new(params, task, origin_start()) {
        Ok(ep) => ep,
        Err(e) => out::fail(EXIT_EPISODE, format_args!("ERROR policy task: {e}")),
    };
    let mut k = 0u32;
    let mut last = 0.0f32;
    let mut held = 0u32;
    while ep.outcome().is_none() {
        let state = selftest_state(k, *ep.state());
        let tau = match ctl.torque(&state) {
            Ok(tau) => {
                held = 0;
                last = tau;
                out::line(format_args!("TAU {k} {:08x}", tau.to_bits()));
                tau
            }
            Err(e) => {
                held += 1;
                if held >= MAX_HELD {
                    // Fail safe: command zero torque and stop flying.
                    out::fail(
                        EXIT_STATE,
                        format_args!(
                            "ERROR step {k}: {held} states refused in a row ({e}); torque 0"
                        ),
                    );
                }
                out::line(format_args!("HOLD {k} {:08x} {e}", last.to_bits()));
                last
            }
        };
        if let Err(e) = ep.step_torque(tau) {
            out::fail(EXIT_EPISODE, format_args!("ERROR step {k}: {e}"));
        }
        k += 1;
    }
    land(&ep)
}

/// Prints the LAND, STACK and DONE records and exits 0.
#[cfg(not(feature = "measure"))]
fn land(ep: &glider_core::Episode<f32>) -> ! {
    let s = *ep.state();
    let outcome = ep.outcome().map_or("none", |o| o.name());
    out::line(format_args!(
        "LAND {outcome} {} {:08x} {:08x} {:08x} {:08x} {:08x} {:08x} {:08x} {:08x}",
        ep.steps(),
        s.x.to_bits(),
        s.y.to_bits(),
        s.theta.to_bits(),
        s.u.to_bits(),
        s.v.to_bits(),
        s.w.to_bits(),
        ep.time().to_bits(),
        ep.energy().to_bits(),
    ));
    out::line(format_args!("STACK {}", stack::peak()));
    out::line(format_args!("DONE"));
    out::exit(0)
}

/// The state handed to the controller at interval `k`: the plant's, or
/// with the feature `selftest-bad-state` a NaN one at intervals 10, 11 and
/// 20–23 (a test of the hold and fail-safe rule).
#[cfg(all(not(feature = "measure"), not(feature = "sensors")))]
fn selftest_state(k: u32, s: glider_core::State<f32>) -> glider_core::State<f32> {
    #[cfg(feature = "selftest-bad-state")]
    if k == 10 || k == 11 || (20..24).contains(&k) {
        return glider_core::State { u: f32::NAN, ..s };
    }
    let _ = k;
    s
}

/// Marks the start of a measured region: the instructions executed between
/// a call of `marker_start` and the next call of [`marker_end`] are counted
/// by scripts/measure-firmware.sh.
#[no_mangle]
#[inline(never)]
pub extern "C" fn marker_start() {
    // A volatile store: a side effect, so the call is never removed, and
    // distinct values, so the two markers are never merged into one symbol.
    // SAFETY: the pointer is the static's own, valid and aligned.
    unsafe { core::ptr::write_volatile(MARK.as_ptr(), 1) };
}

/// Marks the end of a measured region (see [`marker_start`]).
#[no_mangle]
#[inline(never)]
pub extern "C" fn marker_end() {
    // SAFETY: as in `marker_start`.
    unsafe { core::ptr::write_volatile(MARK.as_ptr(), 2) };
}

static MARK: core::sync::atomic::AtomicU32 = core::sync::atomic::AtomicU32::new(0);

#[cfg(feature = "measure")]
mod measure {
    //! One forward pass and one controller step between markers.
    use super::{marker_end, marker_start, out, FlightController, MACS};
    use core::hint::black_box;
    use glider_core::{features, State};

    /// A mid-flight state (so that sin, cos and the activations take their
    /// general paths, not the shortcuts at 0).
    fn state() -> State<f32> {
        State {
            x: 31.5,
            y: -18.25,
            theta: 2.1,
            u: 1.3,
            v: -0.2,
            w: 0.15,
        }
    }

    /// Regions 2 and 3: one estimator prediction (the held torque over one
    /// Δt) and one update with a gyro, accelerometer and position reading,
    /// from the mid-flight state.
    #[cfg(feature = "sensors")]
    fn estimator(ctl: &FlightController<'_>, s: State<f32>) {
        use glider_core::sensors::{SensorConfig, Sensors};
        use glider_core::Params;
        use glider_estimator::{initial_sigma, Ekf, EstimatorConfig, NoiseModel, DEFAULT_SUBSTEPS};
        let m = *ctl.policy().metadata();
        let Ok(params) = Params::<f32>::new(m.beta as f32, m.rho as f32) else {
            return;
        };
        let cfg = SensorConfig::<f32>::nominal(46);
        let Ok(mut sensors) = Sensors::new(cfg, params) else {
            return;
        };
        let config = EstimatorConfig {
            params,
            dt: m.dt as f32,
            substeps: DEFAULT_SUBSTEPS,
            noise: NoiseModel::from_sensors(&cfg),
        };
        let Ok(mut ekf) = Ekf::new(config, s, 0.0, initial_sigma(&cfg, 0.05, 0.01, 0.01)) else {
            return;
        };
        let z = black_box(sensors.measure(&s));
        marker_start();
        let r1 = black_box(ekf.predict(black_box(0.3)));
        marker_end();
        marker_start();
        let r2 = black_box(ekf.update(&z));
        marker_end();
        out::line(format_args!(
            "MEASURE-EST regions predict,update ok {} {} x {:08x}",
            r1.is_ok(),
            r2.is_ok(),
            ekf.state().x.to_bits()
        ));
    }

    /// Regions after the controller's (after the estimator's with
    /// `sensors`): 64 calls of libm's `sincosf`, of micromath's `sin` and
    /// `cos`, of libm's `sqrtf` and of micromath's `sqrt`, on the angles and
    /// speeds a flight meets; then micromath's largest absolute error
    /// against libm over 4096 angles in [0, 100) and speeds in (0, 4].
    #[cfg(feature = "elementary")]
    fn elementary() {
        const N: usize = 64;
        let angle = |k: usize| 0.37 * k as f32;
        let speed = |k: usize| 0.05 + 0.03 * k as f32;
        let mut acc = 0.0f32;
        marker_start();
        for k in 0..N {
            let (s, c) = libm::sincosf(black_box(angle(k)));
            acc += s + c;
        }
        marker_end();
        let a0 = black_box(acc);
        acc = 0.0;
        marker_start();
        for k in 0..N {
            let x = black_box(angle(k));
            acc += micromath::F32Ext::sin(x) + micromath::F32Ext::cos(x);
        }
        marker_end();
        let a1 = black_box(acc);
        acc = 0.0;
        marker_start();
        for k in 0..N {
            acc += libm::sqrtf(black_box(speed(k)));
        }
        marker_end();
        let a2 = black_box(acc);
        acc = 0.0;
        marker_start();
        for k in 0..N {
            acc += micromath::F32Ext::sqrt(black_box(speed(k)));
        }
        marker_end();
        let a3 = black_box(acc);
        let (mut es, mut ec, mut eq) = (0.0f32, 0.0f32, 0.0f32);
        for k in 0..4096 {
            let x = 100.0 * k as f32 / 4096.0;
            let (s, c) = libm::sincosf(x);
            es = es.max(libm::fabsf(micromath::F32Ext::sin(x) - s));
            ec = ec.max(libm::fabsf(micromath::F32Ext::cos(x) - c));
            let v = 4.0 * (k + 1) as f32 / 4096.0;
            eq = eq.max(libm::fabsf(micromath::F32Ext::sqrt(v) - libm::sqrtf(v)) / libm::sqrtf(v));
        }
        out::line(format_args!(
            "MEASURE-ELEM regions libm-sincos,micromath-sincos,libm-sqrt,micromath-sqrt calls {N} \
             sums {a0:e} {a1:e} {a2:e} {a3:e} maxerr sin {es:e} cos {ec:e} sqrt-rel {eq:e}"
        ));
    }

    pub fn run(ctl: &FlightController<'_>) -> ! {
        let s = black_box(state());
        let obs = black_box(features(&s));
        // `black_box` after `marker_start` and before `marker_end` pins the
        // computation between the markers (the optimiser may not move it
        // across them).
        // Region 0: the network alone (standardisation, dense layers,
        // hidden activations).
        marker_start();
        let input = black_box(obs);
        let y = black_box(ctl.policy().forward(&input));
        marker_end();
        // Region 1: the whole controller step, state → torque (features,
        // forward pass, tanhf).
        marker_start();
        let st = black_box(s);
        // A refused state would be held; the measured one is in range.
        let tau = black_box(ctl.torque(&st).unwrap_or(0.0));
        marker_end();
        #[cfg(feature = "sensors")]
        estimator(ctl, st);
        #[cfg(feature = "elementary")]
        elementary();
        out::line(format_args!(
            "MEASURE macs {MACS} regions forward,controller a {:08x} tau {:08x}",
            y[0].to_bits(),
            tau.to_bits()
        ));
        out::line(format_args!("STACK {}", super::stack::peak()));
        out::exit(0)
    }
}

/// With the feature `selftest-panic` or `selftest-hardfault` the image
/// fails on purpose at boot, so that a test sees the handlers' exit codes.
fn selftest_fault() {
    #[cfg(feature = "selftest-panic")]
    panic!("selftest-panic");
    #[cfg(feature = "selftest-hardfault")]
    cortex_m::asm::udf();
}

#[exception]
unsafe fn HardFault(ef: &ExceptionFrame) -> ! {
    out::fail(
        out::EXIT_HARDFAULT,
        format_args!("HARDFAULT pc={:#010x} lr={:#010x}", ef.pc(), ef.lr()),
    )
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    out::fail(out::EXIT_PANIC, format_args!("PANIC {info}"))
}

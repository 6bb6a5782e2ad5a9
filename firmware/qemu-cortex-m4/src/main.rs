//! Flies the glider on an emulated Cortex-M4F (QEMU `mps2-an386`) with
//! `glider-core` at f32 as the plant, and prints through semihosting the
//! bits of every torque and of the landing state.
//!
//! Output, one record a line (hex = `f32::to_bits`, 8 digits):
//!
//! ```text
//! BOOT glider-firmware
//! TAU <k> <tau hex>
//! LAND <outcome> <steps> <x> <y> <theta> <u> <v> <w> <T> <E>
//! DONE
//! ```
//!
//! Exit codes (semihosting `SYS_EXIT_EXTENDED`): 0 success, 3 episode
//! error, 101 panic, 102 HardFault.
#![no_std]
#![no_main]

mod out;

use cortex_m_rt::{entry, exception, ExceptionFrame};
use glider_core::{origin_start, Episode, Objective, Params, Real, State, TaskConfig};

/// Exit code when the episode cannot be set up or stepped.
const EXIT_EPISODE: u32 = 3;

/// A fixed torque schedule: τ_k = 0.5·sin(0.3·k).
fn schedule_torque(k: u32, _state: &State<f32>) -> f32 {
    0.5 * Real::sin(0.3 * k as f32)
}

#[entry]
fn main() -> ! {
    out::line(format_args!("BOOT glider-firmware"));
    selftest_fault();
    let params = match Params::<f32>::new(0.1, 200.0) {
        Ok(p) => p,
        Err(e) => out::fail(EXIT_EPISODE, format_args!("ERROR params: {e}")),
    };
    let task = TaskConfig::<f32>::new(Objective::Time);
    let mut ep = match Episode::new(params, task, origin_start()) {
        Ok(ep) => ep,
        Err(e) => out::fail(EXIT_EPISODE, format_args!("ERROR episode: {e}")),
    };
    let mut k = 0u32;
    while ep.outcome().is_none() {
        let tau = schedule_torque(k, ep.state());
        out::line(format_args!("TAU {k} {:08x}", tau.to_bits()));
        if let Err(e) = ep.step_torque(tau) {
            out::fail(EXIT_EPISODE, format_args!("ERROR step {k}: {e}"));
        }
        k += 1;
    }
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
    out::line(format_args!("DONE"));
    out::exit(0)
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

//! The firmware on emulated Cortex-M4F and Cortex-M7 flies bit for bit the
//! flight the host computes with glider-core at f32.

use glider_core::Real;
use host_tests::{
    build_firmware, flight_differences, host_flight, parse_flight, qemu_required, run_qemu, Board,
    CORTEX_M4, CORTEX_M7,
};
use std::time::Duration;

const TIMEOUT: Duration = Duration::from_secs(60);

fn schedule(k: u32) -> f32 {
    0.5 * Real::sin(0.3 * k as f32)
}

fn fly_on(board: Board) {
    let elf = build_firmware("default", None, &[]).unwrap_or_else(|e| panic!("{e}"));
    let run = run_qemu(&elf, board, TIMEOUT).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        !run.timed_out && run.code == Some(0),
        "{}: exit {:?} (timed out: {})\nstdout:\n{}\nstderr:\n{}",
        board.machine,
        run.code,
        run.timed_out,
        run.stdout,
        run.stderr
    );
    let device = parse_flight(&run.stdout).unwrap_or_else(|e| panic!("{e}\n{}", run.stdout));
    let host = host_flight(|k, _| schedule(k));
    let diff = flight_differences(&device, &host);
    assert!(diff.is_empty(), "{}: {}", board.machine, diff.join("\n"));
    eprintln!(
        "{}: {} torques and the landing state ({}) equal the host's bit for bit",
        board.machine,
        device.taus.len(),
        device.landing.outcome
    );
}

#[test]
fn cortex_m4_flies_the_host_flight_bit_for_bit() {
    if qemu_required("cortex_m4_flies_the_host_flight_bit_for_bit") {
        fly_on(CORTEX_M4);
    }
}

#[test]
fn cortex_m7_flies_the_host_flight_bit_for_bit() {
    if qemu_required("cortex_m7_flies_the_host_flight_bit_for_bit") {
        fly_on(CORTEX_M7);
    }
}

fn expect_failure(feature: &str, code: i32, message: &str) {
    let elf = build_firmware(feature, None, &[feature]).unwrap_or_else(|e| panic!("{e}"));
    let run = run_qemu(&elf, CORTEX_M4, TIMEOUT).unwrap_or_else(|e| panic!("{e}"));
    assert!(!run.timed_out, "{feature}: timed out\n{}", run.stdout);
    assert_eq!(run.code, Some(code), "{feature}: stdout:\n{}", run.stdout);
    assert!(
        run.stdout.contains(message),
        "{feature}: `{message}` not printed:\n{}",
        run.stdout
    );
}

#[test]
fn panic_exits_non_zero() {
    if qemu_required("panic_exits_non_zero") {
        expect_failure("selftest-panic", 101, "PANIC");
    }
}

#[test]
fn hardfault_exits_non_zero() {
    if qemu_required("hardfault_exits_non_zero") {
        expect_failure("selftest-hardfault", 102, "HARDFAULT");
    }
}

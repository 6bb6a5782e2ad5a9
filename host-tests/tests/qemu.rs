//! The firmware (`firmware/qemu-cortex-m4`) on emulated Cortex-M4F and
//! Cortex-M7 flies, bit for bit, the flight the host computes with
//! glider-core and policy-runtime at f32; a corrupt policy, a panic and a
//! HardFault end the emulation with a message and a non-zero exit code.
//!
//! Needs `qemu-system-arm` (CI installs it); `GLIDER_SKIP_QEMU=1` skips
//! these tests on a machine without it.

use host_tests::{
    build_firmware, default_policy_path, firmware_target_dir, flight_differences,
    host_policy_flight, parse_flight, qemu_required, run_qemu, test_policy_bytes, test_policy_spec,
    Board, RunOutput, CORTEX_M4, CORTEX_M7,
};
use std::path::Path;
use std::time::Duration;

/// Far above the ~1 s a flight takes in QEMU.
const TIMEOUT: Duration = Duration::from_secs(120);

fn run(elf: &Path, board: Board) -> RunOutput {
    let run = run_qemu(elf, board, TIMEOUT).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        !run.timed_out,
        "{}: QEMU timed out after {TIMEOUT:?}\nstdout:\n{}",
        board.machine, run.stdout
    );
    run
}

fn fly_on(board: Board) {
    fly_policy_on(board, "default", &default_policy_path(), false);
}

/// Builds the firmware with `policy` embedded (`None` in the build: the
/// default), flies it on `board` and compares every bit with the host.
fn fly_policy_on(board: Board, name: &str, policy: &Path, embed: bool) {
    let elf = build_firmware(name, embed.then_some(policy), &[]).unwrap_or_else(|e| panic!("{e}"));
    let run = run(&elf, board);
    assert_eq!(
        run.code,
        Some(0),
        "{}: stdout:\n{}\nstderr:\n{}",
        board.machine,
        run.stdout,
        run.stderr
    );
    let device = parse_flight(&run.stdout).unwrap_or_else(|e| panic!("{e}\n{}", run.stdout));
    let policy = std::fs::read(policy).expect("read the policy");
    let host = host_policy_flight(&policy).unwrap_or_else(|e| panic!("{e}"));
    let diff = flight_differences(&device, &host);
    assert!(
        diff.is_empty(),
        "{}: device and host differ:\n{}",
        board.machine,
        diff.join("\n")
    );
    assert!(!device.taus.is_empty());
    eprintln!(
        "{} ({}): {} torques and the landing state ({}, x = {}) equal the host's bit for bit",
        board.machine,
        board.cpu,
        device.taus.len(),
        device.landing.outcome,
        f32::from_bits(device.landing.bits[0])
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

/// The trained policies committed under `policies/` fly on the emulated
/// Cortex-M4F exactly as on the host.
#[test]
fn cortex_m4_flies_the_trained_policies_bit_for_bit() {
    if !qemu_required("cortex_m4_flies_the_trained_policies_bit_for_bit") {
        return;
    }
    let trained: Vec<_> = host_tests::committed_policies()
        .into_iter()
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("policy"))
        .collect();
    eprintln!("{} trained policies under policies/", trained.len());
    for p in trained {
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        fly_policy_on(CORTEX_M4, &name, &p, true);
    }
}

#[test]
fn committed_test_policy_is_reproducible() {
    let committed = std::fs::read(default_policy_path()).expect("read the default policy");
    assert!(
        committed == test_policy_bytes(),
        "{} differs from host_tests::test_policy_spec(); rewrite it with \
         `cargo run -p host-tests --example make-test-policy`",
        default_policy_path().display()
    );
}

fn expect_rejected(name: &str, bytes: &[u8], message: &str) {
    let dir = firmware_target_dir().join("policies");
    std::fs::create_dir_all(&dir).expect("create the policy directory");
    let path = dir.join(format!("{name}.glpf"));
    std::fs::write(&path, bytes).expect("write the corrupt policy");
    let elf = build_firmware(name, Some(&path), &[]).unwrap_or_else(|e| panic!("{e}"));
    let run = run(&elf, CORTEX_M4);
    assert_eq!(run.code, Some(2), "{name}: stdout:\n{}", run.stdout);
    assert!(
        run.stdout
            .contains(&format!("ERROR policy rejected: {message}")),
        "{name}: `{message}` not printed:\n{}",
        run.stdout
    );
    assert!(
        !run.stdout.contains("TAU"),
        "{name}: flew a rejected policy"
    );
}

#[test]
fn corrupt_policy_is_rejected_at_boot() {
    if !qemu_required("corrupt_policy_is_rejected_at_boot") {
        return;
    }
    let good = test_policy_bytes();
    // One bit of one weight flipped, as a flash error would.
    let mut flipped = good.clone();
    let i = good.len() / 2;
    flipped[i] ^= 0x10;
    expect_rejected("corrupt-bitflip", &flipped, "policy file checksum mismatch");
    // Cut short, as an interrupted flash write would.
    expect_rejected(
        "corrupt-truncated",
        &good[..good.len() - 1000],
        "policy file is truncated",
    );
}

#[test]
fn policy_with_nonsense_values_is_rejected_at_boot() {
    if !qemu_required("policy_with_nonsense_values_is_rejected_at_boot") {
        return;
    }
    // A valid CRC, but a zero standardisation scale (the input would be
    // ignored) and, separately, a control interval of 1e-9 (a flight
    // without end): refused by the value checks, never flown.
    let mut zero_scale = test_policy_spec();
    zero_scale.scale[2] = 0.0;
    expect_rejected(
        "value-zero-scale",
        &policy_runtime::encode(&zero_scale).unwrap(),
        "standardisation scale 2 of the policy is not a positive normal f32",
    );
    let mut tiny_dt = test_policy_spec();
    tiny_dt.metadata.dt = 1e-9;
    expect_rejected(
        "value-tiny-dt",
        &policy_runtime::encode(&tiny_dt).unwrap(),
        "policy metadata: dt is not in",
    );
}

#[test]
fn a_refused_state_holds_the_last_torque_then_fails_safe() {
    if !qemu_required("a_refused_state_holds_the_last_torque_then_fails_safe") {
        return;
    }
    let feature = "selftest-bad-state";
    let elf = build_firmware(feature, None, &[feature]).unwrap_or_else(|e| panic!("{e}"));
    let run = run(&elf, CORTEX_M4);
    let out = &run.stdout;
    let tau = |k: u32| -> String {
        let p = format!("TAU {k} ");
        out.lines()
            .find_map(|l| l.strip_prefix(&p))
            .unwrap_or_else(|| panic!("no TAU {k} in:\n{out}"))
            .to_string()
    };
    // Intervals 10 and 11 hold the torque of interval 9; 12 flies again.
    let held = tau(9);
    for k in [10, 11] {
        assert!(
            out.lines()
                .any(|l| l.starts_with(&format!("HOLD {k} {held} "))),
            "HOLD {k} {held}:\n{out}"
        );
        assert!(!out.contains(&format!("TAU {k} ")), "{out}");
    }
    tau(12);
    // Four refusals in a row (20–23): zero torque, exit 4, no landing.
    assert_eq!(run.code, Some(4), "stdout:\n{out}");
    assert!(
        out.contains("ERROR step 23: 4 states refused in a row"),
        "{out}"
    );
    assert!(!out.contains("LAND"), "{out}");
    assert!(!out.contains("NaN") && !out.contains("7fc00000"), "{out}");
}

fn expect_failure(feature: &str, code: i32, message: &str) {
    let elf = build_firmware(feature, None, &[feature]).unwrap_or_else(|e| panic!("{e}"));
    let run = run(&elf, CORTEX_M4);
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

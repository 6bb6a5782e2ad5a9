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

/// The sensors' seed of the firmware's `sensors` feature.
const SENSOR_SEED: u64 = 46;

/// The firmware's `sensors` flight on the host: the plant measured by the
/// nominal sensor set, the controller handed the estimator's state; the
/// torque bits, the landing and every estimate's bits (x, y, θ, u, v, w, b).
fn host_sensor_flight(bytes: &[u8]) -> (host_tests::Flight, Vec<[u32; 7]>) {
    use glider_core::sensors::{SensorConfig, Sensors};
    use glider_core::{origin_start, Params};
    use glider_estimator::{initial_sigma, Ekf, EstimatorConfig, NoiseModel, DEFAULT_SUBSTEPS};
    use policy_runtime::{AlignedBytes, DynController, PolicyView};
    let file = AlignedBytes::new(bytes);
    let view = PolicyView::from_bytes(file.as_bytes()).unwrap();
    let setup = host_tests::FlightSetup::from_metadata(view.metadata());
    let mut ctl = DynController::new(view).unwrap();
    let params = Params::<f32>::new(setup.beta, setup.rho).unwrap();
    let cfg = SensorConfig::<f32>::nominal(SENSOR_SEED);
    let mut sensors = Sensors::new(cfg, params).unwrap();
    let config = EstimatorConfig {
        params,
        dt: setup.dt,
        substeps: DEFAULT_SUBSTEPS,
        noise: NoiseModel::from_sensors(&cfg),
    };
    let mut ekf = Ekf::new(
        config,
        origin_start(),
        0.0,
        initial_sigma(&cfg, 0.05, 0.01, 0.01),
    )
    .unwrap();
    let mut ests = Vec::new();
    let mut last = 0.0;
    let mut pending: Option<f32> = None;
    let flight = host_tests::host_flight(setup, |_, s| {
        // The prediction of the interval just flown, then this one's update.
        if let Some(tau) = pending {
            let _ = ekf.predict(tau);
        }
        let _ = ekf.update(&sensors.measure(s));
        let e = ekf.state();
        ests.push([
            e.x.to_bits(),
            e.y.to_bits(),
            e.theta.to_bits(),
            e.u.to_bits(),
            e.v.to_bits(),
            e.w.to_bits(),
            ekf.bias().to_bits(),
        ]);
        if let Ok(tau) = ctl.torque(&e) {
            last = tau;
        }
        pending = Some(last);
        last
    });
    (flight, ests)
}

fn parse_estimates(stdout: &str) -> Vec<[u32; 7]> {
    stdout
        .lines()
        .filter(|l| l.starts_with("EST "))
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            assert_eq!(f.len(), 9, "malformed `{l}`");
            std::array::from_fn(|i| u32::from_str_radix(f[2 + i], 16).expect("hex"))
        })
        .collect()
}

/// Estimator and controller on the chip, from simulated sensor readings:
/// every estimate, every torque and the landing are the host's bits, for
/// both committed policies.
#[test]
fn cortex_m4_flies_from_sensors_through_the_estimator_bit_for_bit() {
    if !qemu_required("cortex_m4_flies_from_sensors_through_the_estimator_bit_for_bit") {
        return;
    }
    let root = host_tests::workspace_root();
    for name in ["time-b0.1-r200", "energy-b0.1-r200"] {
        let policy = root.join(format!("policies/{name}.policy"));
        let elf = build_firmware(&format!("sensors-{name}"), Some(&policy), &["sensors"])
            .unwrap_or_else(|e| panic!("{e}"));
        let run = run(&elf, CORTEX_M4);
        assert_eq!(run.code, Some(0), "{name}: {}\n{}", run.stdout, run.stderr);
        assert!(!run.stdout.contains("REFUSED"), "{name}: {}", run.stdout);
        let device = parse_flight(&run.stdout).unwrap_or_else(|e| panic!("{e}"));
        let ests = parse_estimates(&run.stdout);
        let (host, host_ests) = host_sensor_flight(&std::fs::read(&policy).unwrap());
        let diff = flight_differences(&device, &host);
        assert!(diff.is_empty(), "{name}: {}", diff.join("\n"));
        assert_eq!(ests.len(), device.taus.len(), "{name}");
        assert_eq!(ests, host_ests, "{name}: estimates differ");
        let x_t = f32::from_bits(device.landing.bits[0]);
        assert!((x_t - 100.0).abs() < 1.0, "{name}: x_T = {x_t}");
        eprintln!(
            "{name}: {} estimates and torques from sensors equal the host's bit for bit (x_T = {x_t})",
            ests.len()
        );
    }
}

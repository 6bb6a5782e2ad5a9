//! The C example (`firmware/c-example/`) links `policy-runtime-capi`,
//! embeds each committed policy as a C array from `glider export`, and flies
//! the closed loop: built with `cc` on the host and with `arm-none-eabi-gcc`
//! for QEMU `mps2-an386`, its torques and landing equal the host's (Rust,
//! `DynController`) bit for bit. A corrupt blob is refused with its status,
//! never a crash.
//!
//! The QEMU tests need `qemu-system-arm` and `arm-none-eabi-gcc`
//! (scripts/test.sh installs them); `GLIDER_SKIP_QEMU=1` skips them.

use host_tests::c_example::{arm_gcc_required, build_c_example, CTarget};
use host_tests::{
    committed_policies, flight_differences, host_policy_flight, parse_flight, qemu_required,
    run_qemu, workspace_root, CORTEX_M4,
};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const TIMEOUT: Duration = Duration::from_secs(120);

/// (code, stdout) of the example for `policy` on `target`.
fn fly(name: &str, policy: &Path, target: CTarget, corrupt_at: Option<usize>) -> (i32, String) {
    let exe = build_c_example(name, policy, target, corrupt_at).unwrap_or_else(|e| panic!("{e}"));
    match target {
        CTarget::Host => {
            let out = Command::new(&exe).output().expect("run the C example");
            (
                out.status.code().unwrap_or(-1),
                String::from_utf8_lossy(&out.stdout).into_owned(),
            )
        }
        CTarget::Mps2An386 => {
            let run = run_qemu(&exe, CORTEX_M4, TIMEOUT).unwrap_or_else(|e| panic!("{e}"));
            assert!(!run.timed_out, "QEMU timed out:\n{}", run.stdout);
            (run.code.unwrap_or(-1), run.stdout)
        }
    }
}

/// The trained policies under `policies/` (not the firmware's test policy).
fn trained_policies() -> Vec<std::path::PathBuf> {
    let dir = workspace_root().join("policies");
    committed_policies()
        .into_iter()
        .filter(|p| p.starts_with(&dir))
        .collect()
}

fn flies_the_committed_policies(target: CTarget) {
    let policies = trained_policies();
    assert!(
        policies.len() >= 2,
        "the time and the energy policy at least"
    );
    for policy in &policies {
        let stem = policy.file_stem().unwrap().to_string_lossy().into_owned();
        let (code, stdout) = fly(&format!("{target:?}-{stem}"), policy, target, None);
        assert_eq!(code, 0, "{target:?} {stem}:\n{stdout}");
        let device = parse_flight(&stdout).unwrap_or_else(|e| panic!("{e}\n{stdout}"));
        let host = host_policy_flight(&std::fs::read(policy).unwrap()).unwrap();
        let diff = flight_differences(&device, &host);
        assert!(
            diff.is_empty(),
            "{target:?} {stem}: C and host differ:\n{}",
            diff.join("\n")
        );
        assert!(device.taus.len() > 200, "{stem}: a whole flight");
        assert_eq!(device.landing.outcome, "landed");
        eprintln!(
            "{target:?} {stem}: {} torques and the landing equal the host's bit for bit",
            device.taus.len()
        );
    }
}

#[test]
fn c_example_on_the_host_flies_the_committed_policies_bit_for_bit() {
    flies_the_committed_policies(CTarget::Host);
}

#[test]
fn c_example_on_qemu_flies_the_committed_policies_bit_for_bit() {
    let test = "c_example_on_qemu_flies_the_committed_policies_bit_for_bit";
    if qemu_required(test) && arm_gcc_required(test) {
        flies_the_committed_policies(CTarget::Mps2An386);
    }
}

/// Byte 200 lies in the parameter block: the CRC no longer matches.
fn refuses_a_corrupt_blob(target: CTarget) {
    let policy = &trained_policies()[0];
    let (code, stdout) = fly(&format!("{target:?}-corrupt"), policy, target, Some(200));
    assert_eq!(code, 2, "{target:?}:\n{stdout}");
    assert!(
        stdout.contains("ERROR 6 policy file checksum mismatch"),
        "{target:?}:\n{stdout}"
    );
    assert!(!stdout.contains("TAU"));
}

#[test]
fn c_example_on_the_host_refuses_a_corrupt_blob() {
    refuses_a_corrupt_blob(CTarget::Host);
}

#[test]
fn c_example_on_qemu_refuses_a_corrupt_blob() {
    let test = "c_example_on_qemu_refuses_a_corrupt_blob";
    if qemu_required(test) && arm_gcc_required(test) {
        refuses_a_corrupt_blob(CTarget::Mps2An386);
    }
}

/// Two C files include one exported header: the file without
/// `GLIDER_POLICY_DECLARE_ONLY` defines the array, the other declares it
/// (one copy in the program); without the define in either, the program does
/// not link (rather than store the bytes twice).
#[test]
fn exported_header_defines_the_array_once() {
    let dir = host_tests::c_example::c_target_dir().join("two-files");
    std::fs::create_dir_all(&dir).unwrap();
    let policy = workspace_root().join("policies/time-b0.1-r200.policy");
    let (header, id) = host_tests::c_example::export_c(&policy, &dir).unwrap();
    let upper = id.to_ascii_uppercase();
    let inc = format!("#include \"{}\"\n", header.display());
    let a = dir.join("a.c");
    let b = dir.join("b.c");
    let b_declares = dir.join("b_declares.c");
    std::fs::write(
        &a,
        format!("{inc}unsigned first(void) {{ return {id}[0]; }}\nunsigned last(void);\nint main(void) {{ return (first() == 0x47 && last() == {id}[{upper}_LEN - 1]) ? 0 : 1; }}\n"),
    )
    .unwrap();
    let body = format!("unsigned last(void) {{ return {id}[{upper}_LEN - 1]; }}\n");
    std::fs::write(
        &b_declares,
        format!("#define GLIDER_POLICY_DECLARE_ONLY\n{inc}{body}"),
    )
    .unwrap();
    std::fs::write(&b, format!("{inc}{body}")).unwrap();
    let exe = dir.join("two");
    let cc = |second: &Path| {
        Command::new("cc")
            .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-o"])
            .arg(&exe)
            .arg(&a)
            .arg(second)
            .output()
            .unwrap()
    };
    let ok = cc(&b_declares);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let run = Command::new(&exe).status().unwrap();
    assert!(
        run.success(),
        "the array's first byte is the magic's G, both files see one array"
    );
    let twice = cc(&b);
    assert!(!twice.status.success(), "two definitions must not link");
}

/// The generated header is valid C++ too (`extern "C"`, `enum : uint32_t`):
/// flight stacks like PX4 and ArduPilot are C++.
#[test]
fn header_compiles_as_c_plus_plus() {
    let dir = host_tests::c_example::c_target_dir();
    std::fs::create_dir_all(&dir).unwrap();
    let src = dir.join("header_check.cpp");
    std::fs::write(
        &src,
        "#include \"glider_policy.h\"\n\
         static_assert(sizeof(GliderPolicy) == 8 * GLIDER_POLICY_STORAGE_WORDS, \"storage\");\n\
         int main() { GliderPolicy p; GliderStatus s = glider_policy_validate(nullptr, 0, &p);\n\
                      return s == GLIDER_STATUS_NULL_POINTER ? 0 : 1; }\n",
    )
    .unwrap();
    let include = workspace_root().join("policy-runtime-capi").join("include");
    let out = Command::new("c++")
        .args([
            "-std=c++11",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-fsyntax-only",
            "-I",
        ])
        .arg(&include)
        .arg(&src)
        .output()
        .expect("c++ (scripts/test.sh installs g++)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

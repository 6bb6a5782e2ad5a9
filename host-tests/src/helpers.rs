//! Helpers of the inference, closed-loop and export-chain tests
//! (`tests/inference_bits.rs`, `tests/closed_loop.rs`, `tests/export_chain.rs`):
//! the committed policies, compile-time-sized controllers, f32 comparison,
//! the `glider` binary and temporary directories.

use crate::{firmware_dir, workspace_root, ActionTorque};
use glider_core::State;
use policy_runtime::PolicyView;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The committed policy files: every `policies/*.policy` at the workspace
/// root (trained policies, when committed) and every
/// `firmware/qemu-cortex-m4/policies/*.glpf`, sorted by path.
pub fn committed_policies() -> Vec<PathBuf> {
    let mut found = Vec::new();
    for (dir, ext) in [
        (workspace_root().join("policies"), "policy"),
        (firmware_dir().join("policies"), "glpf"),
    ] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_file() && p.extension().and_then(|x| x.to_str()) == Some(ext) {
                found.push(p);
            }
        }
    }
    found.sort();
    found
}

/// A glider controller with compile-time sizes as a closure
/// `state → (action, torque)` ([`policy_runtime::Controller::action`] and
/// [`policy_runtime::Controller::torque`]), for the shapes compiled in here:
/// 7→16→16→16→1, 7→32→1, 7→64→64→1, 7→128→128→1, 7→128→128→128→1,
/// 7→256→256→1. `None` for any other shape.
///
/// # Errors
/// (Inside the `Some`) what [`policy_runtime::Controller::from_bytes`]
/// reports.
pub fn const_controller<'a>(
    bytes: &'a [u8],
) -> Option<Result<Box<ActionTorque<'a>>, policy_runtime::DecodeError>> {
    fn make<'a, const H1: usize, const H2: usize, const H3: usize>(
        bytes: &'a [u8],
    ) -> Result<Box<ActionTorque<'a>>, policy_runtime::DecodeError> {
        let ctl = policy_runtime::Controller::<'a, H1, H2, H3, 1>::from_bytes(bytes)?;
        Ok(Box::new(move |s: &State<f32>| {
            Ok((ctl.action(s)?, ctl.torque(s)?))
        }))
    }
    let view = PolicyView::from_bytes(bytes).ok()?;
    let arch = view.arch();
    if arch.inputs() != glider_core::N_FEATURES || arch.outputs() != 1 {
        return None;
    }
    Some(match arch.hidden() {
        [16, 16, 16] => make::<16, 16, 16>(bytes),
        [32] => make::<32, 0, 0>(bytes),
        [64, 64] => make::<64, 64, 0>(bytes),
        [64, 64, 64] => make::<64, 64, 64>(bytes),
        [128, 128] => make::<128, 128, 0>(bytes),
        [128, 128, 128] => make::<128, 128, 128>(bytes),
        [256, 256] => make::<256, 256, 0>(bytes),
        _ => return None,
    })
}

/// Distance in units in the last place between two finite f32 (the number
/// of representable f32 between them; +0 and −0 are 0 apart).
pub fn ulp_distance(a: f32, b: f32) -> u64 {
    fn ordered(x: f32) -> i64 {
        let b = x.to_bits() as i32;
        let m = if b < 0 { i32::MIN.wrapping_sub(b) } else { b };
        m as i64
    }
    (ordered(a) - ordered(b)).unsigned_abs()
}

/// Whether two f32 are the same result: identical bits, or both NaN (Rust
/// does not guarantee NaN payloads, so NaN bits are not compared).
pub fn same_f32(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

static GLIDER_BIN: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();

/// The `glider` binary of the profile these tests were built with
/// (`target/<profile>/glider` beside the test executable), built (or
/// brought up to date) once per test process with
/// `cargo build [--release] -p trainer --bin glider`.
///
/// # Panics
/// If cargo cannot build it.
pub fn glider_binary() -> PathBuf {
    GLIDER_BIN
        .get_or_init(|| {
            let exe = std::env::current_exe().map_err(|e| format!("current_exe: {e}"))?;
            // <target>/<profile>/deps/<test>-<hash>
            let profile_dir = exe
                .parent()
                .and_then(Path::parent)
                .ok_or("test executable outside a target directory")?
                .to_path_buf();
            let release = profile_dir.file_name().and_then(|n| n.to_str()) == Some("release");
            let target_dir = profile_dir
                .parent()
                .ok_or("profile directory without a parent")?;
            let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
            let mut cmd = Command::new(cargo);
            cmd.current_dir(workspace_root())
                .args(["build", "--quiet", "-p", "trainer", "--bin", "glider"])
                .arg("--target-dir")
                .arg(target_dir);
            if release {
                cmd.arg("--release");
            }
            let out = cmd.output().map_err(|e| format!("cannot run cargo: {e}"))?;
            if !out.status.success() {
                return Err(format!(
                    "cargo build -p trainer --bin glider failed:\n{}",
                    String::from_utf8_lossy(&out.stderr)
                ));
            }
            let bin = profile_dir.join(format!("glider{}", std::env::consts::EXE_SUFFIX));
            if bin.is_file() {
                Ok(bin)
            } else {
                Err(format!("{} missing after the build", bin.display()))
            }
        })
        .clone()
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A fresh, empty temporary directory for one test (removed first if a
/// previous run left it).
///
/// # Panics
/// If it cannot be created.
pub fn fresh_temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("glider-host-tests-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

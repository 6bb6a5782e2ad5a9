//! The C example (`firmware/c-example/`): builds `policy-runtime-capi`'s
//! static library for the host and for `thumbv7em-none-eabihf`, exports a
//! policy as a C array with `glider export --format c`, compiles the example
//! with `cc` (host) or `arm-none-eabi-gcc` (Cortex-M4F, QEMU `mps2-an386`)
//! and runs it.

use crate::{err, glider_binary, workspace_root, HarnessError};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// Where the C builds go.
pub fn c_target_dir() -> PathBuf {
    workspace_root().join("target").join("c-example")
}

static LOCK: Mutex<()> = Mutex::new(());

fn run(cmd: &mut Command, what: &str) -> Result<(), HarnessError> {
    let out = cmd
        .output()
        .map_err(|e| err(format!("cannot run {what}: {e}")))?;
    if !out.status.success() {
        return Err(err(format!(
            "{what} failed ({}):\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    Ok(())
}

/// Builds the C ABI's static library (`--profile capi`: release,
/// `panic = "abort"`) for `target` (`None`: the host) and returns its path.
///
/// # Errors
/// If cargo fails.
pub fn build_capi(target: Option<&str>) -> Result<PathBuf, HarnessError> {
    let _g = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let dir = c_target_dir().join("cargo");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(workspace_root())
        .args([
            "build",
            "--quiet",
            "-p",
            "policy-runtime-capi",
            "--profile",
            "capi",
        ])
        .arg("--target-dir")
        .arg(&dir);
    for var in [
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_BUILD_RUSTFLAGS",
        "CARGO_BUILD_TARGET",
        "CARGO_TARGET_DIR",
    ] {
        cmd.env_remove(var);
    }
    let lib = match target {
        Some(t) => {
            cmd.args(["--target", t]);
            dir.join(t).join("capi")
        }
        None => dir.join("capi"),
    }
    .join("libpolicy_runtime_capi.a");
    run(
        &mut cmd,
        "cargo build -p policy-runtime-capi --profile capi",
    )?;
    Ok(lib)
}

/// `glider export --policy POLICY --format c --out <dir>/<stem>.h`; returns
/// the header and the array's identifier.
///
/// # Errors
/// If the export fails.
pub fn export_c(policy: &Path, dir: &Path) -> Result<(PathBuf, String), HarnessError> {
    let stem = policy
        .file_stem()
        .and_then(|s| s.to_str())
        .ok_or_else(|| err("policy path without a name"))?;
    let header = dir.join(format!("{stem}.h"));
    run(
        Command::new(glider_binary())
            // The build directory is the tests' own: re-exported each run.
            .args(["--force", "export", "--format", "c", "--policy"])
            .arg(policy)
            .arg("--out")
            .arg(&header),
        "glider export",
    )?;
    let id: String = stem
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect::<String>()
        .to_ascii_lowercase();
    Ok((header, id))
}

/// Which compiler and platform.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CTarget {
    /// `cc` for this machine.
    Host,
    /// `arm-none-eabi-gcc` for the Cortex-M4F of QEMU `mps2-an386`.
    Mps2An386,
}

/// Compiles the C example with `policy` embedded (byte `corrupt_at` of the
/// blob flipped first if given) and returns the executable / ELF.
///
/// # Errors
/// A failing export, library build or compiler.
pub fn build_c_example(
    name: &str,
    policy: &Path,
    target: CTarget,
    corrupt_at: Option<usize>,
) -> Result<PathBuf, HarnessError> {
    let out_dir = c_target_dir().join(name);
    std::fs::create_dir_all(&out_dir).map_err(|e| err(format!("{}: {e}", out_dir.display())))?;
    let (header, id) = export_c(policy, &out_dir)?;
    let src = workspace_root().join("firmware").join("c-example");
    let include = workspace_root().join("policy-runtime-capi").join("include");
    let (compiler, lib, exe) = match target {
        CTarget::Host => ("cc", build_capi(None)?, out_dir.join("flight")),
        CTarget::Mps2An386 => (
            "arm-none-eabi-gcc",
            build_capi(Some("thumbv7em-none-eabihf"))?,
            out_dir.join("flight.elf"),
        ),
    };
    let mut cmd = Command::new(compiler);
    cmd.args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror"])
        .arg("-I")
        .arg(&include)
        .arg(format!("-DGLIDER_BLOB_HEADER=\"{}\"", header.display()))
        .arg(format!("-DGLIDER_BLOB={id}"));
    if let Some(k) = corrupt_at {
        cmd.arg(format!("-DGLIDER_CORRUPT_AT={k}"));
    }
    match target {
        CTarget::Host => {
            cmd.arg(src.join("main_host.c"))
                .arg(src.join("flight.c"))
                .arg(&lib)
                .args(["-lm", "-lpthread", "-ldl"]);
        }
        CTarget::Mps2An386 => {
            cmd.args([
                "-mcpu=cortex-m4",
                "-mthumb",
                "-mfloat-abi=hard",
                "-mfpu=fpv4-sp-d16",
            ])
            .args(["-ffunction-sections", "-fdata-sections", "-nostartfiles"])
            .args(["--specs=nano.specs", "--specs=rdimon.specs"])
            .arg("-T")
            .arg(src.join("mps2-an386.ld"))
            .args(["-Wl,--gc-sections", "-Wl,--no-warn-execstack"])
            .arg(src.join("main_mps2.c"))
            .arg(src.join("flight.c"))
            .arg(&lib)
            .arg("-lm");
        }
    }
    cmd.arg("-o").arg(&exe);
    run(&mut cmd, compiler)?;
    Ok(exe)
}

/// Whether `arm-none-eabi-gcc` (Debian `gcc-arm-none-eabi` with
/// `libnewlib-arm-none-eabi`) is on the PATH; like
/// [`qemu_required`](crate::qemu_required), a missing one fails unless
/// `GLIDER_SKIP_QEMU=1`.
///
/// # Panics
/// If it is missing and the skip variable is not set.
pub fn arm_gcc_required(test: &str) -> bool {
    let found = Command::new("arm-none-eabi-gcc")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if found {
        return true;
    }
    if std::env::var(crate::SKIP_ENV).as_deref() == Ok("1") {
        eprintln!(
            "SKIPPED {test}: arm-none-eabi-gcc not found and {}=1",
            crate::SKIP_ENV
        );
        return false;
    }
    panic!(
        "{test}: arm-none-eabi-gcc not found; install it (apt-get install -y gcc-arm-none-eabi \
         libnewlib-arm-none-eabi) or set {}=1 to skip the cross-compiled C tests",
        crate::SKIP_ENV
    );
}

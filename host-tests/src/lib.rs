//! Tests across crates, and the harness that builds the Cortex-M firmware
//! (`firmware/qemu-cortex-m4`), boots it in QEMU and reads what it prints.
//!
//! The firmware prints one record a line, floats as the 8 hex digits of
//! `f32::to_bits`:
//!
//! ```text
//! TAU <k> <tau>
//! LAND <outcome> <steps> <x> <y> <theta> <u> <v> <w> <T> <E>
//! DONE
//! ```
//!
//! [`host_flight`] flies the same episode on the host with `glider-core` at
//! f32 and returns the same record, so a test compares the two bit for bit;
//! [`host_policy_flight`] does so with a policy file through
//! `policy-runtime`'s run-time-sized [`DynController`], the entry point the
//! trainer uses (the firmware flies the compile-time-sized `Controller`).

pub mod c_example;
mod helpers;

pub use helpers::{
    committed_policies, const_controller, fresh_temp_dir, glider_binary, same_f32, ulp_distance,
};

use glider_core::{origin_start, Episode, Objective, Params, State, TaskConfig};
use policy_runtime::{
    encode, Activation, AlignedBytes, Arch, DynController, Metadata, PolicySpec, PolicyView,
};
use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::thread;
use std::time::{Duration, Instant};

/// A QEMU board and CPU.
#[derive(Clone, Copy, Debug)]
pub struct Board {
    /// `-machine`.
    pub machine: &'static str,
    /// `-cpu`.
    pub cpu: &'static str,
}

/// Cortex-M4F on the MPS2 AN386 FPGA image.
pub const CORTEX_M4: Board = Board {
    machine: "mps2-an386",
    cpu: "cortex-m4",
};

/// Cortex-M7 on the MPS2 AN500 FPGA image (same memory map as AN386).
pub const CORTEX_M7: Board = Board {
    machine: "mps2-an500",
    cpu: "cortex-m7",
};

/// The environment variable that lets a developer without QEMU skip the
/// QEMU tests (CI installs QEMU and never sets it).
pub const SKIP_ENV: &str = "GLIDER_SKIP_QEMU";

/// Whether the QEMU tests should run: `true` if `qemu-system-arm` is on the
/// PATH; `false` (with a note on stderr) if it is missing and
/// `GLIDER_SKIP_QEMU=1`.
///
/// # Panics
/// If `qemu-system-arm` is missing and the skip variable is not set: the
/// test must fail loudly rather than pass without having run.
pub fn qemu_required(test: &str) -> bool {
    let found = Command::new("qemu-system-arm")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if found {
        return true;
    }
    if std::env::var(SKIP_ENV).as_deref() == Ok("1") {
        eprintln!("SKIPPED {test}: qemu-system-arm not found and {SKIP_ENV}=1");
        return false;
    }
    panic!(
        "{test}: qemu-system-arm not found; install it (apt-get install -y qemu-system-arm) \
         or set {SKIP_ENV}=1 to skip the QEMU tests"
    );
}

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("host-tests lies inside the workspace")
        .to_path_buf()
}

/// The firmware crate.
pub fn firmware_dir() -> PathBuf {
    workspace_root().join("firmware").join("qemu-cortex-m4")
}

/// Where the harness builds the firmware and keeps the images it built.
pub fn firmware_target_dir() -> PathBuf {
    workspace_root()
        .join("target")
        .join("firmware-qemu-cortex-m4")
}

/// Serialises firmware builds: they share one target directory and the
/// image is copied away before the next build overwrites it.
static BUILD_LOCK: Mutex<()> = Mutex::new(());

/// A firmware build or run that did not work.
#[derive(Debug)]
pub struct HarnessError(pub String);

impl fmt::Display for HarnessError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for HarnessError {}

fn err(msg: impl Into<String>) -> HarnessError {
    HarnessError(msg.into())
}

/// Builds the release firmware with `policy` embedded (the firmware's
/// default policy if `None`) and the cargo `features`, and copies the ELF to
/// `<firmware_target_dir>/images/<name>.elf`.
///
/// # Errors
/// If cargo cannot be started or the build fails (the message carries
/// cargo's stderr).
pub fn build_firmware(
    name: &str,
    policy: Option<&Path>,
    features: &[&str],
) -> Result<PathBuf, HarnessError> {
    let _guard = BUILD_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let target_dir = firmware_target_dir();
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(firmware_dir())
        .args(["build", "--release", "--quiet", "--target-dir"])
        .arg(&target_dir);
    if !features.is_empty() {
        cmd.arg("--features").arg(features.join(","));
    }
    // The firmware's .cargo/config.toml sets the target and the linker
    // script; flags from the outer build would replace them.
    for var in [
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_BUILD_RUSTFLAGS",
        "CARGO_BUILD_TARGET",
        "CARGO_TARGET_DIR",
        "GLIDER_POLICY",
    ] {
        cmd.env_remove(var);
    }
    if let Some(p) = policy {
        cmd.env("GLIDER_POLICY", p);
    }
    let out = cmd
        .output()
        .map_err(|e| err(format!("cannot run cargo for the firmware: {e}")))?;
    if !out.status.success() {
        return Err(err(format!(
            "firmware build `{name}` failed ({}):\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    let built = target_dir
        .join("thumbv7em-none-eabihf")
        .join("release")
        .join("glider-firmware-qemu-m4");
    let images = target_dir.join("images");
    std::fs::create_dir_all(&images)
        .map_err(|e| err(format!("cannot create {}: {e}", images.display())))?;
    let dest = images.join(format!("{name}.elf"));
    std::fs::copy(&built, &dest).map_err(|e| {
        err(format!(
            "cannot copy {} to {}: {e}",
            built.display(),
            dest.display()
        ))
    })?;
    Ok(dest)
}

/// What a QEMU run printed and how it ended.
#[derive(Debug)]
pub struct RunOutput {
    /// The exit code (`None` if killed by a signal or by the timeout).
    pub code: Option<i32>,
    /// Whether the timeout killed it.
    pub timed_out: bool,
    /// Everything the firmware printed through semihosting.
    pub stdout: String,
    /// QEMU's own messages.
    pub stderr: String,
}

/// Boots `elf` on `board` with semihosting and returns what it printed;
/// kills QEMU after `timeout`.
///
/// # Errors
/// If QEMU cannot be started.
pub fn run_qemu(elf: &Path, board: Board, timeout: Duration) -> Result<RunOutput, HarnessError> {
    let mut child = Command::new("qemu-system-arm")
        .args(["-machine", board.machine, "-cpu", board.cpu])
        .args(["-nographic", "-monitor", "none", "-serial", "none"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .arg("-kernel")
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| err(format!("cannot start qemu-system-arm: {e}")))?;
    let mut out_pipe = child.stdout.take().expect("stdout is piped");
    let mut err_pipe = child.stderr.take().expect("stderr is piped");
    let out_reader = thread::spawn(move || {
        let mut s = Vec::new();
        let _ = out_pipe.read_to_end(&mut s);
        s
    });
    let err_reader = thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err_pipe.read_to_end(&mut s);
        s
    });
    let deadline = Instant::now() + timeout;
    let mut timed_out = false;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break Some(status),
            Ok(None) if Instant::now() >= deadline => {
                timed_out = true;
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            Ok(None) => thread::sleep(Duration::from_millis(20)),
            Err(e) => return Err(err(format!("waiting for qemu: {e}"))),
        }
    };
    let stdout = String::from_utf8_lossy(&out_reader.join().unwrap_or_default()).into_owned();
    let stderr = String::from_utf8_lossy(&err_reader.join().unwrap_or_default()).into_owned();
    Ok(RunOutput {
        code: status.and_then(|s| s.code()),
        timed_out,
        stdout,
        stderr,
    })
}

/// The landing record: outcome, control intervals, and the bits of
/// x, y, θ, u, v, w, T and E.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Landing {
    /// [`glider_core::Outcome::name`].
    pub outcome: String,
    /// Control intervals flown.
    pub steps: u32,
    /// Bits of x, y, θ, u, v, w, landing time T and energy E.
    pub bits: [u32; 8],
}

/// Names of [`Landing::bits`], in order.
pub const LANDING_FIELDS: [&str; 8] = ["x", "y", "theta", "u", "v", "w", "T", "E"];

/// One flight as the firmware reports it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Flight {
    /// Bits of the torque of each control interval.
    pub taus: Vec<u32>,
    /// The end of the flight.
    pub landing: Landing,
}

fn hex(s: &str) -> Result<u32, HarnessError> {
    if s.len() != 8 {
        return Err(err(format!("`{s}` is not 8 hex digits")));
    }
    u32::from_str_radix(s, 16).map_err(|_| err(format!("`{s}` is not 8 hex digits")))
}

/// Reads the `TAU` / `LAND` / `DONE` records from the firmware's output
/// (other lines are ignored).
///
/// # Errors
/// A malformed record, torques out of order, a missing `LAND` or `DONE`.
pub fn parse_flight(stdout: &str) -> Result<Flight, HarnessError> {
    let mut taus = Vec::new();
    let mut landing = None;
    let mut done = false;
    for line in stdout.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.first().copied() {
            Some("TAU") => {
                if f.len() != 3 {
                    return Err(err(format!("malformed line `{line}`")));
                }
                let k: usize = f[1]
                    .parse()
                    .map_err(|_| err(format!("malformed line `{line}`")))?;
                if k != taus.len() {
                    return Err(err(format!("torque {k} out of order in `{line}`")));
                }
                taus.push(hex(f[2])?);
            }
            Some("LAND") => {
                if f.len() != 11 {
                    return Err(err(format!("malformed line `{line}`")));
                }
                let steps = f[2]
                    .parse()
                    .map_err(|_| err(format!("malformed line `{line}`")))?;
                let mut bits = [0u32; 8];
                for (b, s) in bits.iter_mut().zip(&f[3..]) {
                    *b = hex(s)?;
                }
                landing = Some(Landing {
                    outcome: f[1].to_string(),
                    steps,
                    bits,
                });
            }
            Some("DONE") => done = true,
            _ => {}
        }
    }
    let landing = landing.ok_or_else(|| err("no LAND record"))?;
    if !done {
        return Err(err("no DONE record"));
    }
    Ok(Flight { taus, landing })
}

/// The body and task a flight is flown with.
#[derive(Clone, Copy, Debug)]
pub struct FlightSetup {
    /// Aspect ratio β.
    pub beta: f32,
    /// Density ratio ρ*.
    pub rho: f32,
    /// Time or energy.
    pub objective: Objective,
    /// Control interval Δt.
    pub dt: f32,
    /// RK4 substeps per interval.
    pub substeps: u32,
}

impl FlightSetup {
    /// What the firmware flies for a policy: β, ρ*, objective, Δt and
    /// substeps from its metadata, converted to f32 as the firmware does.
    pub fn from_metadata(m: &Metadata) -> Self {
        Self {
            beta: m.beta as f32,
            rho: m.rho as f32,
            objective: m.objective,
            dt: m.dt as f32,
            substeps: m.substeps,
        }
    }
}

/// Flies an episode on the host from rest at the origin, at f32, with
/// `torque(k, state)` held over interval `k`, calling `glider-core` exactly
/// as the firmware does.
///
/// # Panics
/// If glider-core refuses the setup or the episode.
pub fn host_flight(setup: FlightSetup, mut torque: impl FnMut(u32, &State<f32>) -> f32) -> Flight {
    let params = Params::<f32>::new(setup.beta, setup.rho).expect("valid body parameters");
    let mut task = TaskConfig::<f32>::new(setup.objective).with_substeps(setup.substeps);
    task.dt = setup.dt;
    let mut ep = Episode::new(params, task, origin_start()).expect("valid task and start");
    let mut taus = Vec::new();
    let mut k = 0u32;
    while ep.outcome().is_none() {
        let tau = torque(k, ep.state());
        taus.push(tau.to_bits());
        ep.step_torque(tau).expect("episode not yet ended");
        k += 1;
    }
    let s = *ep.state();
    Flight {
        taus,
        landing: Landing {
            outcome: ep.outcome().map_or("none", |o| o.name()).to_string(),
            steps: ep.steps(),
            bits: [
                s.x.to_bits(),
                s.y.to_bits(),
                s.theta.to_bits(),
                s.u.to_bits(),
                s.v.to_bits(),
                s.w.to_bits(),
                ep.time().to_bits(),
                ep.energy().to_bits(),
            ],
        },
    }
}

/// Flies the policy file `bytes` on the host as the firmware flies it: the
/// body and task of its metadata, τ = [`DynController::torque`].
///
/// # Errors
/// If the file is not a valid glider policy.
pub fn host_policy_flight(bytes: &[u8]) -> Result<Flight, HarnessError> {
    let file = AlignedBytes::new(bytes);
    let view = PolicyView::from_bytes(file.as_bytes())
        .map_err(|e| err(format!("policy rejected on the host: {e}")))?;
    let setup = FlightSetup::from_metadata(view.metadata());
    let mut ctl = DynController::new(view).map_err(|e| err(format!("not a glider policy: {e}")))?;
    // As the firmware: a refused state holds the last torque.
    let mut last = 0.0;
    Ok(host_flight(setup, |_, s| {
        if let Ok(tau) = ctl.torque(s) {
            last = tau;
        }
        last
    }))
}

/// A controller as a closure: `Controller::action` and `Controller::torque`
/// of a state, or why it refused the state.
pub type ActionTorque<'a> =
    dyn Fn(&State<f32>) -> Result<(f32, f32), policy_runtime::StateError> + 'a;

/// The firmware's default policy, committed in the repository and
/// reproduced by [`test_policy_spec`] (`cargo run -p host-tests --example
/// make-test-policy` rewrites it).
pub fn default_policy_path() -> PathBuf {
    firmware_dir()
        .join("policies")
        .join("test-7x128x128x128x1.glpf")
}

/// SplitMix64: a tiny, fully specified generator, so the test policy's
/// weights never depend on a crate's version.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [−1, 1), a multiple of 2⁻²³.
    fn symmetric(&mut self) -> f32 {
        let m = (self.next_u64() >> 40) as u32; // 24 bits
        (m as f32) * (1.0 / 8_388_608.0) - 1.0
    }
}

/// Seed of the test policy.
pub const TEST_POLICY_SEED: u64 = 2019;

/// Input standardisation of the test networks, per feature (u, v, w, x, y,
/// cos θ, sin θ): a plausible mean over a flight.
pub const TEST_MEAN: [f32; 7] = [1.0, 0.0, 0.0, 40.0, -25.0, 0.0, 0.0];
/// Input scale (1/std) of the test networks, per feature.
pub const TEST_SCALE: [f32; 7] = [1.0, 2.0, 1.0, 1.0 / 40.0, 1.0 / 15.0, 1.0, 1.0];

/// The untrained test policy the firmware embeds by default: the paper's
/// network shape (7 → 128 → 128 → 128 → 1, softsign), Glorot-uniform
/// weights from [`TEST_POLICY_SEED`] (the output layer's ×3, so that the
/// torques reach |τ| ≈ 0.3 and the flight is far from the passive one),
/// small biases, a plausible standardisation, and the paper's headline body
/// (β = 0.1, ρ* = 200, time-optimal).
///
/// # Panics
/// Never for these constants (the architecture is valid).
pub fn test_policy_spec() -> PolicySpec {
    let arch = Arch::new(7, &[128, 128, 128], Activation::Softsign, 1).expect("valid arch");
    let mut rng = SplitMix64(TEST_POLICY_SEED);
    let mut weights = Vec::with_capacity(arch.weight_count());
    let n_layers = arch.layers().count();
    for (l, (n_in, n_out)) in arch.layers().enumerate() {
        let limit = (6.0 / (n_in + n_out) as f32).sqrt();
        let gain = if l + 1 == n_layers { 3.0 } else { 1.0 };
        for _ in 0..n_in * n_out {
            weights.push(gain * limit * rng.symmetric());
        }
        for _ in 0..n_out {
            weights.push(0.05 * rng.symmetric());
        }
    }
    PolicySpec {
        arch,
        mean: TEST_MEAN.to_vec(),
        scale: TEST_SCALE.to_vec(),
        weights,
        metadata: Metadata {
            beta: 0.1,
            rho: 200.0,
            objective: policy_runtime::Objective::Time,
            dt: 0.5,
            substeps: 100,
            seed: TEST_POLICY_SEED,
            training_steps: 0,
            eval: None,
        },
        name: "test: untrained 7-128-128-128-1 softsign, seed 2019".into(),
    }
}

/// The bytes of [`test_policy_spec`]'s file.
///
/// # Panics
/// Never for the test policy (it is finite and consistent).
pub fn test_policy_bytes() -> Vec<u8> {
    encode(&test_policy_spec()).expect("the test policy encodes")
}

/// Compares two flights and describes every difference (empty if equal).
pub fn flight_differences(device: &Flight, host: &Flight) -> Vec<String> {
    let mut d = Vec::new();
    if device.taus.len() != host.taus.len() {
        d.push(format!(
            "torque count: device {} host {}",
            device.taus.len(),
            host.taus.len()
        ));
    }
    for (k, (a, b)) in device.taus.iter().zip(&host.taus).enumerate() {
        if a != b {
            d.push(format!(
                "tau[{k}]: device {a:08x} ({}) host {b:08x} ({})",
                f32::from_bits(*a),
                f32::from_bits(*b)
            ));
        }
    }
    let (a, b) = (&device.landing, &host.landing);
    if a.outcome != b.outcome {
        d.push(format!("outcome: device {} host {}", a.outcome, b.outcome));
    }
    if a.steps != b.steps {
        d.push(format!("steps: device {} host {}", a.steps, b.steps));
    }
    for (i, name) in LANDING_FIELDS.iter().enumerate() {
        if a.bits[i] != b.bits[i] {
            d.push(format!(
                "{name}: device {:08x} ({}) host {:08x} ({})",
                a.bits[i],
                f32::from_bits(a.bits[i]),
                b.bits[i],
                f32::from_bits(b.bits[i])
            ));
        }
    }
    d
}

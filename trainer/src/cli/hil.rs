//! `glider hil`: the flight controller in the loop, over the link of
//! docs/hil-protocol.md (`glider-link`).
//!
//! * `glider hil fly`: the host simulates the glider (glider-core) and asks
//!   the controller for every torque; same flight, CSV and report as
//!   `glider eval`, plus the round-trip time per control step.
//! * `glider hil upload`: sends a policy file; the controller validates it
//!   and swaps it in, or refuses it and keeps the old one.
//! * `glider hil status`: what the controller flies.
//!
//! Every reply must arrive within `--timeout-ms`; otherwise the command
//! fails (`error: …timed out…`, exit 2) before writing anything.
use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, Subcommand};
use glider_link::{
    decode, mode, policy_crc, policy_rejection, status_flags, Deframer, ErrorCode, Frame, Message,
    Status, MAX_CHUNK, MAX_FRAME, MAX_PAYLOAD,
};
use policy_runtime::{PolicyView, StateError};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use trainer::flight::eval::{fly_with, read_policy, EvalError, Precision};
use trainer::flight::meta::{write_trajectory, FlightMeta};

/// Fly a policy with the flight controller in the loop, or upload one to it.
#[derive(Debug, Args)]
pub struct HilArgs {
    #[command(subcommand)]
    command: HilCommand,
}

#[derive(Debug, Subcommand)]
enum HilCommand {
    /// Simulate the glider on the host; every torque comes from the controller.
    Fly(FlyArgs),
    /// Send a policy file to the controller, which validates it and flies it from then on.
    Upload(UploadArgs),
    /// Print the controller's status (policy CRC, steps, cycles, peak stack).
    Status(PortArgs),
}

/// Where the controller is.
#[derive(Debug, Args)]
pub struct PortArgs {
    /// A serial device (115200 8N1, e.g. /dev/ttyUSB0) or `tcp:HOST:PORT`
    /// (QEMU's serial on a socket).
    #[arg(long)]
    pub port: String,
    /// Longest wait for each reply (and, for tcp:, for the connection), ms.
    #[arg(long, default_value_t = 1000)]
    pub timeout_ms: u64,
}

/// `glider hil fly`.
#[derive(Debug, Args)]
pub struct FlyArgs {
    #[command(flatten)]
    pub link: PortArgs,
    /// The policy file the controller flies (checked by CRC against the
    /// controller's; its metadata gives the body and task).
    #[arg(long)]
    pub policy: PathBuf,
    /// Start x (y0 = 0, at rest).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub x0: f64,
    /// Start angle θ0 in radians.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub theta0: f64,
    /// Precision of the simulated body (the controller is f32).
    #[arg(long, value_enum, default_value_t = Precision::F32)]
    pub precision: Precision,
    /// Write the trajectory (t,x,y,theta,u,v,w,tau) to this CSV and its
    /// sidecar `.meta.json`, as `glider eval --out` does.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// Fly from several starts instead of --x0/--theta0: `origin`,
    /// `paper` (rest at x0 = −40 … 40 in steps of 5), `train` (the
    /// training start distribution, drawn with --seed), or a CSV file with
    /// columns x,y,theta,u,v,w (as `glider robustness --starts`).
    #[arg(long, conflicts_with_all = ["x0", "theta0"])]
    pub starts: Option<String>,
    /// σ of the proportional log-normal noise on Ψ = {A, B, μ, ν, C_T,
    /// C_R} (mean 1), drawn per flight with --seed; 0: the nominal model.
    #[arg(long, default_value_t = 0.0)]
    pub sigma: f64,
    /// Flights (default: one per start; flight i starts at start i mod n).
    #[arg(long)]
    pub flights: Option<u64>,
    /// Seed of the random draws (ξ, `train` starts).
    #[arg(long, default_value_t = 1_000_003)]
    pub seed: u64,
    /// Write one row per flight (robustness's flights.csv columns, plus the
    /// round trip) to this CSV. `--out` holds flight 0's trajectory.
    #[arg(long)]
    pub flights_out: Option<PathBuf>,
}

/// `glider hil upload`.
#[derive(Debug, Args)]
pub struct UploadArgs {
    #[command(flatten)]
    pub link: PortArgs,
    /// The policy file to send (the controller validates it).
    #[arg(long)]
    pub policy: PathBuf,
}

/// Runs `glider hil`.
///
/// # Errors
/// An unreachable or silent controller, a refused request, a policy the
/// controller does not fly, I/O.
pub fn run(a: HilArgs) -> Result<()> {
    match a.command {
        HilCommand::Fly(f) => fly(f),
        HilCommand::Upload(u) => upload(u),
        HilCommand::Status(p) => {
            let mut c = Client::open(&p)?;
            let s = c.reset()?;
            writeln!(std::io::stdout(), "{}", describe(&s))?;
            Ok(())
        }
    }
}

fn describe(s: &Status) -> String {
    format!(
        "policy CRC {:#010x}, {} bytes ({}){}; steps {}, last step {} DWT cycles; peak stack {} bytes; upload capacity {} bytes",
        s.policy_crc,
        s.policy_len,
        if s.flags & status_flags::UPLOADED != 0 { "uploaded" } else { "embedded" },
        if s.flags & status_flags::FAIL_SAFE != 0 { ", FAIL-SAFE latched" } else { "" },
        s.steps,
        s.last_cycles,
        s.peak_stack,
        s.capacity
    )
}

/// A byte stream to the controller.
trait Port: Read + Write {}
impl<T: Read + Write> Port for T {}

/// The host end of the link: one request, one reply.
struct Client {
    port: Box<dyn Port>,
    name: String,
    seq: u16,
    deframer: Deframer<MAX_FRAME>,
    timeout: Duration,
}

/// Polls the port at this interval while waiting for a reply.
const POLL: Duration = Duration::from_millis(20);
/// Interval between `RESET`s while the controller does not answer.
const RESET_RETRY: Duration = Duration::from_millis(250);

impl Client {
    fn open(p: &PortArgs) -> Result<Self> {
        let timeout = Duration::from_millis(p.timeout_ms.max(1));
        let port: Box<dyn Port> = if let Some(addr) = p.port.strip_prefix("tcp:") {
            // QEMU may not listen yet: retry until the timeout. A socket
            // connected to itself (Linux's TCP self-connect to a free port of
            // the ephemeral range) is no controller: dropped and retried.
            let deadline = Instant::now() + timeout;
            let stream = loop {
                match TcpStream::connect(addr) {
                    Ok(s) if s.local_addr().ok() != s.peer_addr().ok() => break s,
                    Ok(_) if Instant::now() < deadline => std::thread::sleep(POLL),
                    Ok(_) => bail!("cannot connect to {addr} within {} ms", p.timeout_ms),
                    Err(e) if Instant::now() < deadline => {
                        let _ = e;
                        std::thread::sleep(POLL);
                    }
                    Err(e) => {
                        return Err(anyhow!(e)).with_context(|| {
                            format!("cannot connect to {addr} within {} ms", p.timeout_ms)
                        })
                    }
                }
            };
            stream.set_nodelay(true)?;
            stream.set_read_timeout(Some(POLL))?;
            Box::new(stream)
        } else {
            let sp = serialport::new(&p.port, 115_200)
                .data_bits(serialport::DataBits::Eight)
                .parity(serialport::Parity::None)
                .stop_bits(serialport::StopBits::One)
                .flow_control(serialport::FlowControl::None)
                .timeout(POLL)
                .open()
                .with_context(|| format!("cannot open serial port {}", p.port))?;
            Box::new(sp)
        };
        Ok(Self {
            port,
            name: p.port.clone(),
            seq: 0,
            deframer: Deframer::new(),
            timeout,
        })
    }

    /// Sends `msg` with the next sequence number and waits for its reply.
    fn request(&mut self, msg: Message<'_>) -> Result<Message<'static>> {
        self.seq = self.seq.wrapping_add(1);
        self.exchange(self.seq, msg)
    }

    fn exchange(&mut self, seq: u16, msg: Message<'_>) -> Result<Message<'static>> {
        let mut out = [0u8; MAX_FRAME];
        let n = Frame { seq, msg }
            .encode(&mut out)
            .map_err(|e| anyhow!("cannot encode a frame: {e}"))?;
        self.port
            .write_all(&out[..n])
            .and_then(|()| self.port.flush())
            .with_context(|| format!("cannot write to {}", self.name))?;
        let deadline = Instant::now() + self.timeout;
        let mut buf = [0u8; 256];
        loop {
            if Instant::now() >= deadline {
                bail!(
                    "the controller on {} did not answer within {} ms (timed out)",
                    self.name,
                    self.timeout.as_millis()
                );
            }
            let got = match self.port.read(&mut buf) {
                Ok(0) => bail!("the controller on {} closed the link", self.name),
                Ok(k) => k,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::Interrupted
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(e).with_context(|| format!("cannot read {}", self.name)),
            };
            for &b in &buf[..got] {
                let mut scratch = [0u8; MAX_PAYLOAD];
                let frame = match self.deframer.push(b) {
                    None => continue,
                    Some(r) => r.and_then(|c| decode(c, &mut scratch)),
                };
                let frame = frame.map_err(|e| anyhow!("corrupt reply from the controller: {e}"))?;
                let reply = owned(frame.msg)
                    .ok_or_else(|| anyhow!("the controller sent a request frame"))?;
                if frame.seq == 0 && seq != 0 && matches!(reply, Message::Status(_)) {
                    // The answer to a RESET resent while the controller
                    // was booting ([`Client::reset`]): stale, skipped.
                    continue;
                }
                if let Message::Error { code, detail } = reply {
                    bail!(
                        "the controller refused the request: {}",
                        error_text(code, detail)
                    );
                }
                if frame.seq != seq {
                    bail!(
                        "reply numbered {} to request {seq} (the link is out of step)",
                        frame.seq
                    );
                }
                return Ok(reply);
            }
        }
    }

    /// Ends any partial frame, then `RESET` (a new flight, sequence 0),
    /// resent every [`RESET_RETRY`] until the timeout (a controller still
    /// booting drops what arrives before its USART is on; `RESET` is
    /// idempotent).
    fn reset(&mut self) -> Result<Status> {
        let deadline = Instant::now() + self.timeout;
        let timeout = self.timeout;
        self.seq = 0;
        let r = loop {
            self.port
                .write_all(&[0])
                .with_context(|| format!("cannot write to {}", self.name))?;
            self.timeout = RESET_RETRY.min(deadline.saturating_duration_since(Instant::now()));
            let r = self.exchange(0, Message::Reset);
            if r.is_ok() || Instant::now() + POLL >= deadline {
                break r;
            }
            self.deframer.clear();
        };
        self.timeout = timeout;
        match r.map_err(|_| {
            anyhow!(
                "the controller on {} did not answer RESET within {} ms (timed out)",
                self.name,
                timeout.as_millis()
            )
        })? {
            Message::Status(s) => Ok(s),
            m => bail!("unexpected reply to RESET: {m:?}"),
        }
    }
}

fn error_text(code: u8, detail: u32) -> String {
    match ErrorCode::from_u8(code) {
        Some(ErrorCode::PolicyRejected) => policy_rejection(detail).to_string(),
        Some(c @ (ErrorCode::Repeated | ErrorCode::OutOfOrder)) => {
            format!("{} (expected {detail})", c.describe())
        }
        Some(c) => c.describe().to_string(),
        None => format!("unknown error code {code}"),
    }
}

/// A reply with no borrowed data (every controller → host message).
fn owned(m: Message<'_>) -> Option<Message<'static>> {
    Some(match m {
        Message::Torque { tau, mode, cycles } => Message::Torque { tau, mode, cycles },
        Message::Status(s) => Message::Status(s),
        Message::UploadAck { next } => Message::UploadAck { next },
        Message::Accepted { crc, len } => Message::Accepted { crc, len },
        Message::Error { code, detail } => Message::Error { code, detail },
        _ => return None,
    })
}

/// Round-trip times of the control steps.
#[derive(Debug, serde::Serialize)]
struct RoundTrip {
    steps: usize,
    mean_us: f64,
    max_us: f64,
    min_us: f64,
    held: usize,
    fail_safe: usize,
}

/// The starts of `--starts` (`None`: rest at (x0, 0) with θ0).
fn start_states(a: &FlyArgs) -> Result<Option<Vec<glider_core::State<f64>>>> {
    use trainer::robustness::{paper_starts, train_starts, StartSet};
    let Some(spec) = &a.starts else {
        return Ok(None);
    };
    let n = a.flights.unwrap_or(1);
    let set = match spec.as_str() {
        "origin" => StartSet::Fixed(vec![glider_core::origin_start()]),
        "paper" => StartSet::Fixed(paper_starts()),
        "train" => StartSet::Fixed(train_starts(a.seed, n)),
        file => StartSet::from_csv(std::path::Path::new(file))?,
    };
    set.check()?;
    match set {
        StartSet::Fixed(v) => Ok(Some(v)),
        StartSet::Train => unreachable!("train starts are drawn above"),
    }
}

/// One flight across the link: the flight, its round trips, held and
/// fail-safe counts.
fn fly_once(
    c: &mut Client,
    md: &policy_runtime::Metadata,
    start: Option<&glider_core::State<f64>>,
    xi: [f64; 6],
    a: &FlyArgs,
) -> Result<(trainer::flight::eval::Flight, RoundTrip)> {
    let mut times = Vec::new();
    let (mut held, mut fail_safe) = (0, 0);
    let mut link_error = None;
    let mut pilot = |s: &glider_core::State<f32>| -> Result<f32, StateError> {
        let t0 = Instant::now();
        let r = c.request(Message::State([s.x, s.y, s.theta, s.u, s.v, s.w]));
        times.push(t0.elapsed());
        match r {
            Ok(Message::Torque { tau, mode: m, .. }) => {
                if m == mode::HELD {
                    held += 1;
                } else if m == mode::FAIL_SAFE {
                    fail_safe += 1;
                }
                Ok(tau)
            }
            Ok(m) => {
                link_error = Some(anyhow!("unexpected reply to STATE: {m:?}"));
                Err(StateError::NonFiniteAction)
            }
            Err(e) => {
                link_error = Some(e);
                Err(StateError::NonFiniteAction)
            }
        }
    };
    let flight = match start {
        None => fly_with(&mut pilot, md, a.x0, a.theta0, a.precision),
        Some(st) => trainer::flight::eval::fly_with_from(&mut pilot, md, st, xi, a.precision),
    };
    if let Some(e) = link_error {
        return Err(e);
    }
    let f = flight?;
    let us: Vec<f64> = times.iter().map(|d| d.as_secs_f64() * 1e6).collect();
    let rt = RoundTrip {
        steps: us.len(),
        mean_us: us.iter().sum::<f64>() / us.len().max(1) as f64,
        max_us: us.iter().copied().fold(0.0, f64::max),
        min_us: us.iter().copied().fold(f64::INFINITY, f64::min),
        held,
        fail_safe,
    };
    Ok((f, rt))
}

/// A row of `--flights-out`.
#[derive(serde::Serialize)]
struct FlightRow {
    flight: u64,
    xi_a: f64,
    xi_b: f64,
    xi_mu: f64,
    xi_nu: f64,
    xi_ct: f64,
    xi_cr: f64,
    x0: f64,
    y0: f64,
    theta0: f64,
    u0: f64,
    v0: f64,
    w0: f64,
    x_t: f64,
    theta_t_deg: f64,
    t: f64,
    e: f64,
    outcome: String,
    steps: u32,
    round_trip_mean_us: f64,
    round_trip_max_us: f64,
}

fn fly(a: FlyArgs) -> Result<()> {
    // The one rule of every command (`--force`, trainer::fsio), checked
    // before the link is opened.
    if let Some(out) = &a.out {
        trainer::fsio::check_output(out)?;
        trainer::fsio::check_output(&trainer::flight::meta::sidecar_path(out))?;
    }
    if let Some(out) = &a.flights_out {
        trainer::fsio::check_output(out)?;
    }
    if !(a.sigma.is_finite() && (0.0..=10.0).contains(&a.sigma)) {
        bail!("--sigma must be in [0, 10], got {}", a.sigma);
    }
    if a.flights == Some(0) {
        bail!("--flights must be at least 1");
    }
    let starts = start_states(&a)?;
    if starts.is_none() && (a.flights.is_some_and(|n| n > 1) || a.sigma != 0.0) {
        bail!("--flights and --sigma need --starts");
    }
    let bytes = read_policy(&a.policy)?;
    let view = PolicyView::from_bytes(bytes.as_bytes()).map_err(EvalError::Decode)?;
    let md = *view.metadata();
    let want = policy_crc(bytes.as_bytes());
    let mut c = Client::open(&a.link)?;
    let status = c.reset()?;
    if status.policy_crc != want {
        bail!(
            "the controller flies the policy with CRC {:#010x}, not {} ({want:#010x}); \
             send it with `glider hil upload`",
            status.policy_crc,
            a.policy.display()
        );
    }
    let n = match &starts {
        None => 1,
        Some(v) => a.flights.unwrap_or(v.len() as u64),
    };
    let mut rows = Vec::new();
    let mut first = None;
    let mut all_us = Vec::new();
    for i in 0..n {
        let start = starts.as_ref().map(|v| v[(i % v.len() as u64) as usize]);
        let xi: [f64; 6] = {
            use rand::SeedableRng;
            // Flight i's own stream.
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.seed);
            rng.set_stream(i);
            std::array::from_fn(|_| trainer::common::randomize::lognormal_factor(&mut rng, a.sigma))
        };
        if i > 0 {
            c.reset()?;
        }
        let (f, rt) = fly_once(&mut c, &md, start.as_ref(), xi, &a)?;
        all_us.push((
            rt.mean_us * rt.steps as f64,
            rt.steps,
            rt.max_us,
            rt.min_us,
            rt.held,
            rt.fail_safe,
        ));
        let s0 = start.unwrap_or(glider_core::State {
            x: a.x0,
            theta: trainer::flight::trajectory::reduce_theta0(a.theta0),
            ..glider_core::State::default()
        });
        rows.push(FlightRow {
            flight: i,
            xi_a: xi[0],
            xi_b: xi[1],
            xi_mu: xi[2],
            xi_nu: xi[3],
            xi_ct: xi[4],
            xi_cr: xi[5],
            x0: s0.x,
            y0: s0.y,
            theta0: s0.theta,
            u0: s0.u,
            v0: s0.v,
            w0: s0.w,
            x_t: f.x_t,
            theta_t_deg: f.theta_t_deg,
            t: f.t,
            e: f.e,
            outcome: f.outcome.clone(),
            steps: f.steps,
            round_trip_mean_us: rt.mean_us,
            round_trip_max_us: rt.max_us,
        });
        if first.is_none() {
            first = Some((f, rt));
        }
    }
    let (f, mut rt) = first.ok_or_else(|| anyhow!("no flight"))?;
    if n > 1 {
        let steps: usize = all_us.iter().map(|x| x.1).sum();
        rt = RoundTrip {
            steps,
            mean_us: all_us.iter().map(|x| x.0).sum::<f64>() / steps.max(1) as f64,
            max_us: all_us.iter().map(|x| x.2).fold(0.0, f64::max),
            min_us: all_us.iter().map(|x| x.3).fold(f64::INFINITY, f64::min),
            held: all_us.iter().map(|x| x.4).sum(),
            fail_safe: all_us.iter().map(|x| x.5).sum(),
        };
    }
    if let Some(out) = &a.flights_out {
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in &rows {
            w.serialize(r)?;
        }
        let bytes = w.into_inner().map_err(|e| anyhow!("flights CSV: {e}"))?;
        trainer::fsio::write_output(out, &bytes)?;
        trainer::fsio::wrote(out);
    }
    if let Some(out) = &a.out {
        let meta = FlightMeta::of_policy(&md, a.precision, "glider hil fly", &a.policy);
        write_trajectory(out, &f.rows, &meta)?;
        trainer::fsio::wrote(out);
        trainer::fsio::wrote(&trainer::flight::meta::sidecar_path(out));
    }
    let mut stdout = std::io::stdout();
    if n > 1 && !a.json {
        let landed = rows.iter().filter(|r| r.outcome == "landed").count();
        writeln!(
            stdout,
            "{n} flights across the link: {landed} landed; flight 0 below"
        )?;
    }
    if a.json {
        let v = serde_json::json!({ "flight": f, "round_trip": rt, "flights": n });
        writeln!(stdout, "{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        writeln!(
            stdout,
            "{}: x_T = {:.4}, θ_T = {:.3}°, T = {:.3}, E = {:.4}",
            f.outcome, f.x_t, f.theta_t_deg, f.t, f.e
        )?;
        writeln!(
            stdout,
            "round trip per control step over {}: mean {:.0} µs, min {:.0} µs, max {:.0} µs; {} held, {} fail-safe",
            a.link.port, rt.mean_us, rt.min_us, rt.max_us, rt.held, rt.fail_safe
        )?;
    }
    Ok(())
}

fn upload(a: UploadArgs) -> Result<()> {
    // Sent as it is: the controller validates it (a corrupt file is refused
    // there, with the decoder's reason).
    let bytes = trainer::fsio::read_regular(&a.policy, trainer::fsio::MAX_POLICY_BYTES)?;
    let crc = policy_crc(&bytes);
    let mut c = Client::open(&a.link)?;
    let status = c.reset()?;
    if bytes.len() as u64 > u64::from(status.capacity) {
        bail!(
            "{} is {} bytes; the controller takes at most {}",
            a.policy.display(),
            bytes.len(),
            status.capacity
        );
    }
    let len = u32::try_from(bytes.len()).context("policy file too large")?;
    c.request(Message::UploadBegin { len })?;
    for (i, chunk) in bytes.chunks(MAX_CHUNK).enumerate() {
        let offset = (i * MAX_CHUNK) as u32;
        match c.request(Message::UploadChunk {
            offset,
            data: chunk,
        })? {
            Message::UploadAck { next } if next as usize == i * MAX_CHUNK + chunk.len() => {}
            m => bail!("unexpected reply to an upload chunk: {m:?}"),
        }
    }
    match c
        .request(Message::UploadCommit { crc })
        .context("upload refused; the controller keeps flying its old policy")?
    {
        Message::Accepted { crc: got, len: n } if got == crc && n == len => {
            writeln!(
                std::io::stdout(),
                "accepted: {} ({n} bytes, CRC {got:#010x}) flies from now on",
                a.policy.display()
            )?;
            Ok(())
        }
        m => bail!("unexpected reply to the upload commit: {m:?}"),
    }
}

//! `glider hil` against the STM32F405 firmware (`firmware/stm32f405`) on
//! QEMU's netduinoplus2, USART1 on a TCP socket: the flight across the link
//! equals `glider eval --precision f32` bit for bit for both committed
//! policies; uploads (valid, corrupt, truncated); the controller's answers
//! to corrupt, truncated, repeated and out-of-order frames and to refused
//! states; a silent link times out.
//!
//! The QEMU tests are skipped, with the reason printed, where
//! qemu-system-arm is missing (CI installs it, scripts/test.sh).

mod common;
use common::glider;
use glider_link::{
    cobs, decode, mode, Deframer, ErrorCode, Frame, Message, MAX_FRAME, MAX_PAYLOAD,
};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("trainer lies in the workspace")
        .to_path_buf()
}

fn policy(name: &str) -> PathBuf {
    root().join("policies").join(name)
}

const TIME: &str = "time-b0.1-r200.policy";
const ENERGY: &str = "energy-b0.1-r200.policy";

fn qemu_present(test: &str) -> bool {
    let ok = Command::new("qemu-system-arm")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("SKIPPED {test}: qemu-system-arm not found (apt-get install -y qemu-system-arm)");
    }
    ok
}

/// Builds the firmware once (release, the committed time policy embedded).
fn firmware() -> &'static Path {
    static ELF: OnceLock<PathBuf> = OnceLock::new();
    ELF.get_or_init(|| {
        let target = root().join("target").join("firmware-stm32f405");
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(root().join("firmware").join("stm32f405"))
            .args(["build", "--release", "--quiet", "--target-dir"])
            .arg(&target);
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
        let out = cmd.output().expect("run cargo for the firmware");
        assert!(
            out.status.success(),
            "firmware build failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        target
            .join("thumbv7em-none-eabihf")
            .join("release")
            .join("glider-firmware-stm32f405")
    })
}

/// QEMU running the firmware, killed on drop.
struct Qemu {
    child: Child,
    port: u16,
}

impl Qemu {
    fn start() -> Self {
        let elf = firmware();
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let child = Command::new("qemu-system-arm")
            .args([
                "-machine",
                "netduinoplus2",
                "-nographic",
                "-monitor",
                "none",
            ])
            .arg("-serial")
            .arg(format!(
                "tcp:127.0.0.1:{port},server=on,wait=off,nodelay=on"
            ))
            .arg("-kernel")
            .arg(elf)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start qemu-system-arm");
        Self { child, port }
    }

    fn addr(&self) -> String {
        format!("tcp:127.0.0.1:{}", self.port)
    }
}

impl Drop for Qemu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn tmp(name: &str) -> PathBuf {
    let d = root()
        .join("target")
        .join("hil-tests")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create the test directory");
    d
}

/// Flies `name` across the link and checks the CSV against `glider eval
/// --precision f32`'s, byte for byte.
fn fly_equals_eval(q: &Qemu, dir: &Path, name: &str, tag: &str) {
    let p = policy(name);
    let p = p.to_str().unwrap();
    let hil = dir.join(format!("hil-{name}-{tag}.csv"));
    let eval = dir.join(format!("eval-{name}-{tag}.csv"));
    let out = ok(&glider(&[
        "hil",
        "fly",
        "--port",
        &q.addr(),
        "--policy",
        p,
        "--timeout-ms",
        "10000",
        "--out",
        hil.to_str().unwrap(),
    ]));
    ok(&glider(&[
        "eval",
        "--policy",
        p,
        "--precision",
        "f32",
        "--out",
        eval.to_str().unwrap(),
    ]));
    let (a, b) = (std::fs::read(&hil).unwrap(), std::fs::read(&eval).unwrap());
    assert!(a.len() > 1000);
    assert!(
        a == b,
        "{name}: the flight across the link differs from glider eval"
    );
    assert!(out.contains("round trip per control step"), "{out}");
    eprintln!("{name} ({tag}): {}", out.trim());
}

fn upload(q: &Qemu, path: &Path) -> Output {
    glider(&[
        "hil",
        "upload",
        "--port",
        &q.addr(),
        "--policy",
        path.to_str().unwrap(),
        "--timeout-ms",
        "10000",
    ])
}

#[test]
fn both_committed_policies_fly_across_the_link_bit_for_bit() {
    if !qemu_present("both_committed_policies_fly_across_the_link_bit_for_bit") {
        return;
    }
    let q = Qemu::start();
    let dir = tmp("fly");
    // The embedded policy, then the other one uploaded.
    fly_equals_eval(&q, &dir, TIME, "embedded");
    let out = ok(&upload(&q, &policy(ENERGY)));
    assert!(out.starts_with("accepted:"), "{out}");
    let status = ok(&glider(&["hil", "status", "--port", &q.addr()]));
    assert!(status.contains("(uploaded)"), "{status}");
    fly_equals_eval(&q, &dir, ENERGY, "uploaded");
    // And back: the spare buffer is reused.
    ok(&upload(&q, &policy(TIME)));
    fly_equals_eval(&q, &dir, TIME, "uploaded");
}

#[test]
fn a_corrupt_or_truncated_upload_is_refused_and_the_old_policy_flies_on() {
    if !qemu_present("a_corrupt_or_truncated_upload_is_refused_and_the_old_policy_flies_on") {
        return;
    }
    let q = Qemu::start();
    let dir = tmp("corrupt");
    let good = std::fs::read(policy(ENERGY)).unwrap();
    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x10;
    let bad = dir.join("flipped.policy");
    std::fs::write(&bad, &flipped).unwrap();
    let short = dir.join("short.policy");
    std::fs::write(&short, &good[..good.len() - 1000]).unwrap();
    for (path, why) in [
        (&bad, "policy file checksum mismatch"),
        (&short, "policy file is truncated"),
    ] {
        let o = upload(&q, path);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.starts_with("error:") && err.contains(why), "{err}");
        assert!(o.stdout.is_empty());
    }
    let status = ok(&glider(&["hil", "status", "--port", &q.addr()]));
    assert!(status.contains("(embedded)"), "{status}");
    fly_equals_eval(&q, &dir, TIME, "after-refusals");
}

/// A raw connection to the controller.
struct Raw {
    s: TcpStream,
    d: Deframer<MAX_FRAME>,
}

impl Raw {
    /// Connects to QEMU's socket, retrying while it starts. A connection to
    /// itself (Linux's TCP self-connect when the port is in the ephemeral
    /// range and nothing listens yet) is dropped and retried.
    fn connect(q: &Qemu) -> Self {
        let deadline = Instant::now() + Duration::from_secs(20);
        let s = loop {
            match TcpStream::connect(("127.0.0.1", q.port)) {
                Ok(s) if s.local_addr().ok() != s.peer_addr().ok() => break s,
                Ok(_) => {}
                Err(e) if Instant::now() >= deadline => panic!("connect: {e}"),
                Err(_) => {}
            }
            assert!(Instant::now() < deadline, "no connection to QEMU");
            std::thread::sleep(Duration::from_millis(20));
        };
        s.set_read_timeout(Some(Duration::from_millis(300)))
            .unwrap();
        s.set_nodelay(true).unwrap();
        Self {
            s,
            d: Deframer::new(),
        }
    }

    fn send_raw(&mut self, bytes: &[u8]) {
        self.s.write_all(bytes).unwrap();
    }

    fn send(&mut self, seq: u16, msg: Message<'_>) {
        let mut out = [0u8; MAX_FRAME];
        let n = Frame { seq, msg }.encode(&mut out).unwrap();
        self.send_raw(&out[..n]);
    }

    /// The next reply (seq, kind, body as a Message), `None` on timeout.
    fn recv(&mut self) -> Option<(u16, Message<'static>)> {
        let mut b = [0u8; 1];
        loop {
            match self.s.read(&mut b) {
                Ok(1) => {}
                _ => return None,
            }
            if let Some(r) = self.d.push(b[0]) {
                let mut scratch = [0u8; MAX_PAYLOAD];
                let f = decode(r.unwrap(), &mut scratch).unwrap();
                let m = match f.msg {
                    Message::Torque { tau, mode, cycles } => Message::Torque { tau, mode, cycles },
                    Message::Status(s) => Message::Status(s),
                    Message::Error { code, detail } => Message::Error { code, detail },
                    Message::UploadAck { next } => Message::UploadAck { next },
                    m => panic!("unexpected {m:?}"),
                };
                return Some((f.seq, m));
            }
        }
    }

    /// Sends `RESET` until the controller answers (it may still be booting).
    /// A connection QEMU closes while it starts (a broken pipe, an end of
    /// stream) is opened again.
    fn reset(&mut self, q: &Qemu) {
        let deadline = Instant::now() + Duration::from_secs(30);
        while Instant::now() < deadline {
            let mut out = [0u8; MAX_FRAME];
            let n = Frame {
                seq: 0,
                msg: Message::Reset,
            }
            .encode(&mut out)
            .unwrap();
            let sent = self
                .s
                .write_all(&[0])
                .and_then(|()| self.s.write_all(&out[..n]));
            if sent.is_err() {
                *self = Self::connect(q);
                continue;
            }
            if let Some((0, Message::Status(_))) = self.recv() {
                return;
            }
        }
        panic!("no answer to RESET");
    }

    fn expect_error(&mut self, code: ErrorCode) -> u32 {
        match self.recv() {
            Some((_, Message::Error { code: c, detail })) if c == code as u8 => detail,
            r => panic!("expected {code:?}, got {r:?}"),
        }
    }

    fn expect_torque(&mut self, seq: u16) -> (f32, u8) {
        match self.recv() {
            Some((s, Message::Torque { tau, mode, .. })) if s == seq => (tau, mode),
            r => panic!("expected a torque for {seq}, got {r:?}"),
        }
    }
}

/// The wire bytes of a `STATE` frame whose payload byte `flip` has a bit
/// flipped after the CRC was computed.
fn corrupted_state(seq: u16, state: [f32; 6], flip: usize) -> Vec<u8> {
    let mut p = vec![1u8, glider_link::kind::STATE];
    p.extend_from_slice(&seq.to_le_bytes());
    for v in state {
        p.extend_from_slice(&v.to_le_bytes());
    }
    let crc = policy_runtime::crc32(&p);
    p.extend_from_slice(&crc.to_le_bytes());
    p[flip] ^= 0x04;
    let mut out = vec![0u8; MAX_FRAME];
    let n = cobs::encode(&p, &mut out).unwrap();
    out.truncate(n);
    out.push(0);
    out
}

/// The serial-port path of `glider hil` (the `serialport` crate): QEMU's
/// USART1 on a pseudo-terminal.
#[test]
fn the_flight_over_a_serial_port_equals_eval() {
    if !qemu_present("the_flight_over_a_serial_port_equals_eval") {
        return;
    }
    use std::io::BufRead;
    let mut child = Command::new("qemu-system-arm")
        .args([
            "-machine",
            "netduinoplus2",
            "-nographic",
            "-monitor",
            "none",
        ])
        .args(["-serial", "pty", "-kernel"])
        .arg(firmware())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start qemu-system-arm");
    // "char device redirected to /dev/pts/N (label serial0)", on stdout or
    // stderr depending on the version.
    let (tx, rx) = std::sync::mpsc::channel();
    let out = child.stdout.take().unwrap();
    let err = child.stderr.take().unwrap();
    for stream in [
        Box::new(out) as Box<dyn Read + Send>,
        Box::new(err) as Box<dyn Read + Send>,
    ] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stream)
                .lines()
                .map_while(Result::ok)
            {
                if let Some(i) = line.find("/dev/pts/") {
                    let pty: String = line[i..]
                        .chars()
                        .take_while(|c| !c.is_whitespace())
                        .collect();
                    let _ = tx.send(pty);
                }
            }
        });
    }
    let pty = rx.recv_timeout(Duration::from_secs(20));
    let r = std::panic::catch_unwind(|| {
        let pty = pty.expect("QEMU names its pty");
        let dir = tmp("pty");
        let hil = dir.join("hil.csv");
        let eval = dir.join("eval.csv");
        let p = policy(TIME);
        ok(&glider(&[
            "hil",
            "fly",
            "--port",
            &pty,
            "--policy",
            p.to_str().unwrap(),
            "--timeout-ms",
            "10000",
            "--out",
            hil.to_str().unwrap(),
        ]));
        ok(&glider(&[
            "eval",
            "--policy",
            p.to_str().unwrap(),
            "--precision",
            "f32",
            "--out",
            eval.to_str().unwrap(),
        ]));
        assert!(std::fs::read(&hil).unwrap() == std::fs::read(&eval).unwrap());
    });
    let _ = child.kill();
    let _ = child.wait();
    if let Err(e) = r {
        std::panic::resume_unwind(e);
    }
}

#[test]
fn bad_frames_get_error_frames_and_refused_states_hold_then_fail_safe() {
    if !qemu_present("bad_frames_get_error_frames_and_refused_states_hold_then_fail_safe") {
        return;
    }
    let q = Qemu::start();
    let mut r = Raw::connect(&q);
    r.reset(&q);
    let s = [10.0, -3.0, 0.3, 1.2, -0.4, 0.05];
    // A corrupted state frame: an error, never a torque.
    r.send_raw(&corrupted_state(1, s, 10));
    r.expect_error(ErrorCode::Crc);
    // A truncated one (its tail lost before the next delimiter).
    let mut out = [0u8; MAX_FRAME];
    let n = Frame {
        seq: 1,
        msg: Message::State(s),
    }
    .encode(&mut out)
    .unwrap();
    r.send_raw(&out[..n / 2]);
    r.send_raw(&[0]);
    match r.recv() {
        Some((_, Message::Error { code, .. })) => assert!(
            [ErrorCode::Crc, ErrorCode::Framing, ErrorCode::Short]
                .iter()
                .any(|&c| c as u8 == code),
            "code {code}"
        ),
        x => panic!("expected an error for a truncated frame, got {x:?}"),
    }
    // The intact frame, with the same number: refusals did not advance it.
    r.send(1, Message::State(s));
    let (tau1, m) = r.expect_torque(1);
    assert_eq!(m, mode::COMPUTED);
    assert!(tau1.is_finite() && tau1.abs() <= 1.0);
    // Repeated and out of order: errors naming the expected number.
    r.send(1, Message::State(s));
    assert_eq!(r.expect_error(ErrorCode::Repeated), 2);
    r.send(5, Message::State(s));
    assert_eq!(r.expect_error(ErrorCode::OutOfOrder), 2);
    // A controller → host type sent to the controller.
    r.send(2, Message::UploadAck { next: 0 });
    r.expect_error(ErrorCode::UnknownType);
    // Refused states: the last torque held three times, the fourth latches
    // the fail-safe (torque 0), which stays until RESET.
    let nan = [10.0, -3.0, 0.3, f32::NAN, -0.4, 0.05];
    for seq in 2..=4 {
        r.send(seq, Message::State(nan));
        let (tau, m) = r.expect_torque(seq);
        assert_eq!((tau.to_bits(), m), (tau1.to_bits(), mode::HELD));
    }
    r.send(5, Message::State([1e7, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert_eq!(r.expect_torque(5), (0.0, mode::FAIL_SAFE));
    r.send(6, Message::State(s));
    assert_eq!(r.expect_torque(6), (0.0, mode::FAIL_SAFE));
    r.reset(&q);
    r.send(1, Message::State(s));
    let (tau, m) = r.expect_torque(1);
    assert_eq!((tau.to_bits(), m), (tau1.to_bits(), mode::COMPUTED));
    // An upload chunk out of place is refused; the policy is unchanged.
    r.send(
        2,
        Message::UploadChunk {
            offset: 0,
            data: &[1, 2, 3],
        },
    );
    r.expect_error(ErrorCode::UploadNotStarted);
    r.send(3, Message::UploadBegin { len: 1 << 20 });
    r.expect_error(ErrorCode::UploadTooLarge);
    // An upload cut short, a chunk out of place, a commit before the end:
    // refused, and the embedded policy still flies (same torque).
    r.send(4, Message::UploadBegin { len: 1000 });
    assert_eq!(r.recv(), Some((4, Message::UploadAck { next: 0 })));
    let chunk = [7u8; 100];
    r.send(
        5,
        Message::UploadChunk {
            offset: 0,
            data: &chunk,
        },
    );
    assert_eq!(r.recv(), Some((5, Message::UploadAck { next: 100 })));
    r.send(
        6,
        Message::UploadChunk {
            offset: 300,
            data: &chunk,
        },
    );
    assert_eq!(r.expect_error(ErrorCode::UploadOffset), 100);
    r.send(7, Message::UploadCommit { crc: 0 });
    assert_eq!(r.expect_error(ErrorCode::UploadIncomplete), 100);
    r.send(8, Message::State(s));
    let (tau, m) = r.expect_torque(8);
    assert_eq!((tau.to_bits(), m), (tau1.to_bits(), mode::COMPUTED));
}

#[test]
fn a_silent_link_times_out_with_exit_2_and_no_output() {
    // A listener that accepts and never answers.
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    let hold = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        let mut sink = [0u8; 256];
        // Swallow what arrives until the client goes away.
        while matches!(s.read(&mut sink), Ok(n) if n > 0) {}
    });
    let dir = tmp("timeout");
    let csv = dir.join("flight.csv");
    let t0 = Instant::now();
    let o = glider(&[
        "hil",
        "fly",
        "--port",
        &format!("tcp:127.0.0.1:{port}"),
        "--policy",
        policy(TIME).to_str().unwrap(),
        "--timeout-ms",
        "400",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error:") && err.contains("timed out"),
        "{err}"
    );
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "no output file"
    );
    assert!(t0.elapsed() < Duration::from_secs(10));
    hold.join().unwrap();
}

#[test]
fn several_starts_with_model_noise_fly_as_the_host_flies_them() {
    if !qemu_present("several_starts_with_model_noise_fly_as_the_host_flies_them") {
        return;
    }
    let q = Qemu::start();
    let dir = tmp("starts");
    let rows = dir.join("flights.csv");
    let out = ok(&glider(&[
        "hil",
        "fly",
        "--port",
        &q.addr(),
        "--policy",
        policy(TIME).to_str().unwrap(),
        "--timeout-ms",
        "10000",
        "--starts",
        "paper",
        "--flights",
        "2",
        "--sigma",
        "0.2",
        "--flights-out",
        rows.to_str().unwrap(),
    ]));
    assert!(out.starts_with("2 flights across the link"), "{out}");
    let bytes = trainer::flight::eval::read_policy(&policy(TIME)).unwrap();
    let mut r = csv::Reader::from_path(&rows).unwrap();
    let head = r.headers().unwrap().clone();
    let col = |rec: &csv::StringRecord, name: &str| -> f64 {
        let i = head.iter().position(|h| h == name).unwrap();
        rec[i].parse().unwrap()
    };
    let mut n = 0;
    for rec in r.records() {
        let rec = rec.unwrap();
        let xi = ["xi_a", "xi_b", "xi_mu", "xi_nu", "xi_ct", "xi_cr"].map(|c| col(&rec, c));
        assert!(xi.iter().any(|&x| x != 1.0), "σ = 0.2 draws ξ ≠ 1");
        let start = glider_core::State {
            x: col(&rec, "x0"),
            y: col(&rec, "y0"),
            theta: col(&rec, "theta0"),
            u: col(&rec, "u0"),
            v: col(&rec, "v0"),
            w: col(&rec, "w0"),
        };
        let host = trainer::flight::eval::fly_from(
            bytes.as_bytes(),
            &start,
            xi,
            trainer::flight::eval::Precision::F32,
        )
        .unwrap();
        for (name, v) in [("x_t", host.x_t), ("t", host.t), ("e", host.e)] {
            assert_eq!(col(&rec, name).to_bits(), v.to_bits(), "flight {n}: {name}");
        }
        n += 1;
    }
    assert_eq!(n, 2);
}

#[test]
fn an_existing_output_is_refused_before_the_link_is_opened() {
    let dir = tmp("exists");
    let csv = dir.join("flight.csv");
    std::fs::write(&csv, b"keep me").unwrap();
    // Port 1 on the loopback: nothing listens; the refusal comes first.
    let o = glider(&[
        "hil",
        "fly",
        "--port",
        "tcp:127.0.0.1:1",
        "--policy",
        policy(TIME).to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error:") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(&csv).unwrap(), b"keep me");
}

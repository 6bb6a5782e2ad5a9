//! Issue 18: a damaged run directory is refused, never silently resumed;
//! inputs that are not regular files or are too large are refused (no
//! hang); argument checks happen before anything is created; OS errors are
//! reported once.
mod common;
use common::{glider, tmp};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs glider, killing it if it takes longer than `limit` (a hang).
fn glider_within(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_glider"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run glider");
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            child.kill().ok();
            child.wait().ok();
            panic!("{args:?} hangs (killed after {limit:?})");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

const TINY: &str = "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\ncheckpoint_every = 4\nthreads = 1\n";

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// One `error:` line, exit code 2, containing `needle`.
fn refused(o: &Output, needle: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "expected a refusal: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains(needle), "expected {needle:?} in {err}");
    err
}

/// A finished tiny run in `dir` (policy `dir/p.policy`).
fn tiny_run(d: &Path, dir: &Path, steps: &str) {
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let o = glider(&[
        "train",
        "--config",
        &s(&cfg),
        "--steps",
        steps,
        "--run-dir",
        &s(dir),
        "--out",
        &s(&dir.join("p.policy")),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn resume(dir: &Path, steps: &str) -> Output {
    glider(&[
        "train",
        "--resume",
        &s(dir),
        "--steps",
        steps,
        "--out",
        &s(&dir.join("q.policy")),
    ])
}

#[test]
fn a_damaged_checkpoint_is_refused_naming_the_file() {
    let d = tmp("ckpt");
    let run = d.join("run");
    tiny_run(&d, &run, "1200");
    let ckpt = run.join("checkpoint.bin");
    let good = std::fs::read(&ckpt).unwrap();
    let mut damaged: Vec<(String, Vec<u8>)> = Vec::new();
    // Single-byte flips spread over the body (main resumed 40 of 40).
    for k in 1..=12 {
        let mut b = good.clone();
        let i = 26 + (b.len() - 27) * k / 13;
        b[i] ^= 0x5a;
        damaged.push((format!("flip at {i}"), b));
    }
    let mut b = good.clone();
    b.extend_from_slice(&[0, 0, 0, 0]);
    damaged.push(("4 appended bytes".into(), b));
    damaged.push(("truncated".into(), good[..good.len() - 100].to_vec()));
    damaged.push(("header only".into(), good[..20].to_vec()));
    for (what, bytes) in damaged {
        std::fs::write(&ckpt, &bytes).unwrap();
        let o = resume(&run, "1300");
        let err = refused(&o, &s(&ckpt));
        assert!(
            err.contains("refused") || err.contains("Racer checkpoint"),
            "{what}: {err}"
        );
        assert!(
            !run.join("q.policy").exists(),
            "{what}: a policy was exported"
        );
    }
    // The intact checkpoint resumes.
    std::fs::write(&ckpt, &good).unwrap();
    let o = resume(&run, "1300");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_damaged_run_json_names_the_file_and_a_cut_csv_line_is_dropped() {
    let d = tmp("runjson");
    let run = d.join("run");
    tiny_run(&d, &run, "1200");
    let run_json = run.join("run.json");
    let good = std::fs::read(&run_json).unwrap();
    // A kill during an in-place write (main) left 0 bytes; main then said
    // "EOF while parsing a value at line 1 column 0", naming no file.
    std::fs::write(&run_json, b"").unwrap();
    refused(&resume(&run, "1300"), "run.json");
    std::fs::write(&run_json, &good).unwrap();

    // A line cut short by a kill, in its first field: "12" of episode 12xx
    // parses as episode 12 and main kept it.
    let csv = run.join("episodes.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows = text.lines().count() - 1;
    std::fs::write(&csv, format!("{text}1")).unwrap();
    let inode = |p: &Path| std::os::unix::fs::MetadataExt::ino(&std::fs::metadata(p).unwrap());
    let before = inode(&csv);
    let o = resume(&run, "6000");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The kept rows replaced the file by a rename (main truncated it in
    // place, and a kill during that write lost the rows).
    assert_ne!(inode(&csv), before, "episodes.csv was rewritten in place");
    let after = std::fs::read_to_string(&csv).unwrap();
    assert!(after.starts_with(&text), "rows before the checkpoint kept");
    for line in after.lines().skip(1) {
        assert_eq!(line.split(',').count(), 8, "whole rows only: {line:?}");
    }
    assert!(after.lines().count() - 1 > rows);
    // No temporary file is left in the run directory.
    for e in std::fs::read_dir(&run).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.ends_with(".tmp"), "{name} left behind");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn argument_checks_come_before_any_file_is_created() {
    let d = tmp("args");
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let run = d.join("run");
    let out = d.join("out/p.policy");
    let base = |extra: &[&str]| -> Output {
        let mut a = vec![
            "train".to_string(),
            "--config".into(),
            s(&cfg),
            "--run-dir".into(),
            s(&run),
            "--out".into(),
            s(&out),
        ];
        a.extend(extra.iter().map(|x| x.to_string()));
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        glider(&a)
    };
    refused(&base(&["--steps", "0"]), "--steps");
    refused(&base(&["--minutes", "0"]), "--minutes");
    refused(&base(&["--minutes", "NaN"]), "--minutes");
    assert!(!run.exists(), "a refused command left a run directory");
    assert!(!d.join("out").exists());
    // Config sizes before allocation (main aborted with a backtrace, exit
    // 134), and 9 hidden layers (main failed after the warm-up).
    for (text, needle) in [
        ("hidden = [100000000, 100000000]\n", "hidden"),
        ("hidden = [8, 8, 8, 8, 8, 8, 8, 8, 8]\n", "at most 8 layers"),
        ("substeps = 1\n", "substeps"),
        ("hidden = [4096, 4096, 4096]\n", "network parameters"),
        ("warmup_steps = 20000\n", "training would not start"),
    ] {
        let c = d.join("big.toml");
        std::fs::write(&c, text).unwrap();
        let o = glider(&[
            "train",
            "--config",
            &s(&c),
            "--run-dir",
            &s(&run),
            "--steps",
            "20000",
        ]);
        refused(&o, needle);
        assert!(!run.exists());
    }
    // An unwritable --out is found before training, not after it.
    std::fs::write(d.join("file"), "x").unwrap();
    for bad in [d.join("file/p.policy"), d.clone()] {
        let start = Instant::now();
        let o = glider(&[
            "train",
            "--config",
            &s(&cfg),
            "--run-dir",
            &s(&run),
            "--out",
            &s(&bad),
        ]);
        refused(&o, &s(&bad));
        assert!(start.elapsed() < Duration::from_secs(5));
        assert!(!run.exists());
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn devices_fifos_and_huge_files_are_refused_without_hanging() {
    let d = tmp("inputs");
    let fifo = d.join("fifo");
    let ok = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(ok.success());
    let limit = Duration::from_secs(10);
    for input in ["/dev/zero".to_string(), s(&fifo)] {
        refused(
            &glider_within(&["eval", "--policy", &input], limit),
            "not a regular file",
        );
        refused(
            &glider_within(
                &[
                    "simulate",
                    "--torques",
                    &input,
                    "--out",
                    &s(&d.join("t.csv")),
                ],
                limit,
            ),
            "not a regular file",
        );
        refused(
            &glider_within(
                &["train", "--config", &input, "--run-dir", &s(&d.join("r"))],
                limit,
            ),
            "not a regular file",
        );
        refused(
            &glider_within(
                &["plot", "--training", &input, "--out", &s(&d.join("p.svg"))],
                limit,
            ),
            "not a regular file",
        );
    }
    // A config beyond its 1 MiB limit.
    let big = d.join("big.toml");
    std::fs::write(&big, vec![b'#'; (1 << 20) + 1]).unwrap();
    refused(
        &glider(&["train", "--config", &s(&big), "--run-dir", &s(&d.join("r"))]),
        "limit",
    );
    assert!(!d.join("r").exists());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn os_errors_are_reported_once() {
    let d = tmp("os");
    let missing = s(&d.join("missing"));
    let cases: Vec<Vec<String>> = vec![
        vec!["eval".into(), "--policy".into(), missing.clone()],
        vec![
            "simulate".into(),
            "--torques".into(),
            missing.clone(),
            "--out".into(),
            s(&d.join("t.csv")),
        ],
        vec!["train".into(), "--config".into(), missing.clone()],
        vec![
            "plot".into(),
            "--trajectory".into(),
            missing.clone(),
            "--out".into(),
            s(&d.join("p.svg")),
        ],
        vec!["study".into(), "--run".into(), missing.clone()],
    ];
    for a in cases {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let o = glider(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        assert_eq!(
            err.matches("os error 2").count(),
            1,
            "{a:?}: the OS error once: {err}"
        );
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn eval_refuses_impossible_starts_and_reduces_theta0() {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../policies/time-b0.1-r200.policy"
    );
    for x0 in ["1e308", "-1e308", "NaN", "250"] {
        refused(&glider(&["eval", "--policy", p, "--x0", x0]), "x0");
    }
    refused(
        &glider(&["eval", "--policy", p, "--theta0", "inf"]),
        "theta0",
    );
    // θ0 = 0.3 + 2π·1592 ≈ 1.0e4: in f32, main's θ stopped changing. It is
    // reduced modulo 2π on input, so it flies as 0.3 + 2πk reduced does.
    let big = 0.3 + 2.0 * std::f64::consts::PI * 1592.0;
    let reduced = trainer::flight::trajectory::reduce_theta0(big);
    assert!((reduced - 0.3).abs() < 1e-9, "{reduced}");
    let json = |theta0: f64| -> serde_json::Value {
        let t = format!("{theta0}");
        let o = glider(&[
            "eval",
            "--policy",
            p,
            "--theta0",
            &t,
            "--precision",
            "f32",
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let a = json(big);
    let b = json(reduced);
    assert_eq!(a["x_t"], b["x_t"]);
    assert_eq!(a["outcome"], "landed");
    // Within ±2π the angle is kept bit for bit.
    assert_eq!(
        trainer::flight::trajectory::reduce_theta0(-6.0).to_bits(),
        (-6.0f64).to_bits()
    );

    // A policy whose Δt makes a flight without end (1e-9: main ran with
    // memory growing ≈ 3 MB/s) or a landing at x_T = 2.5e20 (1e6), or whose
    // scale ignores an input: refused at once.
    let d = tmp("evalvalues");
    let bytes = policy_runtime::AlignedBytes::read(p).unwrap();
    let view = policy_runtime::PolicyView::from_bytes(bytes.as_bytes()).unwrap();
    let good = policy_runtime::PolicySpec::from_view(&view);
    type Edit = fn(&mut policy_runtime::PolicySpec);
    let edits: [(Edit, &str); 3] = [
        (|s| s.metadata.dt = 1e-9, "dt"),
        (|s| s.metadata.dt = 1e6, "dt"),
        (|s| s.scale[3] = 0.0, "scale 3"),
    ];
    for (i, (edit, needle)) in edits.into_iter().enumerate() {
        let mut spec = good.clone();
        edit(&mut spec);
        let f = d.join(format!("{i}.policy"));
        std::fs::write(&f, policy_runtime::encode(&spec).unwrap()).unwrap();
        let o = glider_within(&["eval", "--policy", &s(&f)], Duration::from_secs(10));
        refused(&o, needle);
    }
    std::fs::remove_dir_all(&d).ok();
}

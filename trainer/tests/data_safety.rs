//! A user's work is never lost: the default output stays out of
//! `policies/`, a run directory is owned by one training, logs must match
//! their checkpoint, a foreign checkpoint is refused, and SIGINT writes a
//! checkpoint before exiting 130.

mod common;
use common::{glider_in, snapshot, stderr, tiny_config, tmp};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A finished tiny run in `d/D` (policy `D/p.policy`), seed `seed`.
fn tiny_run(d: &Path, run: &str, seed: &str) {
    tiny_config(d);
    let out = format!("{run}/p.policy");
    let o = glider_in(
        d,
        &[
            "train",
            "--config",
            "tiny.toml",
            "--steps",
            "3000",
            "--threads",
            "1",
            "--seed",
            seed,
            "--run-dir",
            run,
            "--out",
            &out,
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn the_default_output_is_in_the_run_directory_and_is_not_overwritten() {
    let d = tmp("default-out");
    tiny_config(&d);
    let args = [
        "train",
        "--config",
        "tiny.toml",
        "--steps",
        "3000",
        "--threads",
        "1",
    ];
    let o = glider_in(&d, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let policy = d.join("runs/time-b0.1-r200-s1/time-b0.1-r200.policy");
    assert!(policy.is_file());
    assert!(!d.join("policies").exists(), "nothing lands in policies/");
    let err = stderr(&o);
    for f in ["time-b0.1-r200.policy", "time-b0.1-r200.json"] {
        assert!(
            err.contains(&format!("wrote runs/time-b0.1-r200-s1/{f}")),
            "{err}"
        );
    }
    // The same command again is refused and changes nothing.
    let before = snapshot(&d);
    let o = glider_in(&d, &args);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(snapshot(&d), before);
    // --force starts the run over.
    let mut forced = vec!["--force"];
    forced.extend(args);
    let o = glider_in(&d, &forced);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_fresh_training_into_a_run_directory_is_refused_and_resume_may_replace_its_own_export() {
    let d = tmp("fresh-into-run");
    tiny_run(&d, "D", "7");
    let before = snapshot(&d);
    let o = glider_in(
        &d,
        &[
            "train",
            "--config",
            "tiny.toml",
            "--steps",
            "3000",
            "--run-dir",
            "D",
            "--out",
            "q.policy",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--resume D"), "{}", stderr(&o));
    assert_eq!(snapshot(&d), before, "nothing changed");
    // Resumes D to `steps`, exporting to `out` (the run's own by default).
    let resume = |steps: &str, out: Option<&str>| {
        let mut args = vec!["train", "--resume", "D", "--steps", steps];
        args.extend(out.map(|o| ["--out", o]).into_iter().flatten());
        glider_in(&d, &args)
    };
    // The run's own export may be replaced by its resume.
    let o = resume("6000", None);
    assert!(o.status.success(), "{}", stderr(&o));
    // A file the user put there instead is not.
    std::fs::write(d.join("D/p.policy"), "mine").unwrap();
    let o = resume("9000", None);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(std::fs::read(d.join("D/p.policy")).unwrap(), b"mine");
    // Nor another valid policy file (every one of them has the same CRC-32,
    // 0x2144DF1C, as its last four bytes are the CRC-32 of the rest).
    let other = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/energy-b0.1-r200.policy"),
    )
    .unwrap();
    assert_eq!(crc32fast::hash(&other), 0x2144_DF1C);
    std::fs::write(d.join("D/p.policy"), &other).unwrap();
    let o = resume("9000", None);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read(d.join("D/p.policy")).unwrap(), other);
    // Nor a report of the user's beside a new --out (the resume writes
    // NAME.json too), nor the run's own report once the user edited it.
    std::fs::write(d.join("mine.json"), "{}").unwrap();
    let o = resume("9000", Some("mine.policy"));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("mine.json"), "{}", stderr(&o));
    assert!(!d.join("mine.policy").exists());
    assert_eq!(std::fs::read(d.join("mine.json")).unwrap(), b"{}");
    let o = resume("9000", Some("ok.policy"));
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(d.join("ok.json"), "{\"edited\": true}").unwrap();
    let o = resume("9000", Some("ok.policy"));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(d.join("ok.json")).unwrap(),
        b"{\"edited\": true}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_damaged_log_or_a_foreign_checkpoint_is_refused_and_nothing_is_deleted() {
    let d = tmp("damaged");
    tiny_run(&d, "D", "7");
    tiny_run(&d, "E", "8");
    let ep = d.join("D/episodes.csv");
    let good = std::fs::read_to_string(&ep).unwrap();
    let lines: Vec<&str> = good.lines().collect();
    assert!(lines.len() > 6);
    let garbled = good.replacen(&format!("\n{}", lines[4]), &format!("\nx{}", lines[4]), 1);
    let header_only = format!("{}\n", lines[0]);
    let deleted: String = lines
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != 3)
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    let truncated = good[..good.len() / 2].to_string();
    for (case, text) in [
        ("garbled", &garbled),
        ("header only", &header_only),
        ("line deleted", &deleted),
        ("truncated", &truncated),
    ] {
        std::fs::write(&ep, text).unwrap();
        let before = snapshot(&d);
        let o = glider_in(
            &d,
            &[
                "train",
                "--resume",
                "D",
                "--steps",
                "6000",
                "--out",
                "D/q.policy",
            ],
        );
        assert_eq!(o.status.code(), Some(2), "{case}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("does not match the run's checkpoint"),
            "{case}: {}",
            stderr(&o)
        );
        assert_eq!(snapshot(&d), before, "{case}: the resume changed files");
    }
    std::fs::write(&ep, &good).unwrap();
    // A checkpoint copied from another run.
    std::fs::copy(d.join("E/checkpoint.bin"), d.join("D/checkpoint.bin")).unwrap();
    let before = snapshot(&d);
    let o = glider_in(
        &d,
        &[
            "train",
            "--resume",
            "D",
            "--steps",
            "6000",
            "--out",
            "D/q.policy",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("from another run is refused"),
        "{}",
        stderr(&o)
    );
    assert_eq!(snapshot(&d), before);
    std::fs::remove_dir_all(&d).ok();
}

fn spawn_long(d: &Path, seed: &str) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_glider"))
        .args([
            "train",
            "--config",
            "tiny.toml",
            "--steps",
            "50000000",
            "--threads",
            "1",
            "--seed",
            seed,
            "--run-dir",
            "D",
            "--out",
            "D/p.policy",
        ])
        .current_dir(d)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until `p` exists (at most 60 s).
fn wait_for(p: &Path) {
    let t = Instant::now();
    while !p.exists() {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "{} never appeared",
            p.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn one_training_owns_a_run_directory_and_sigint_checkpoints() {
    let d = tmp("owned");
    tiny_config(&d);
    let first = spawn_long(&d, "7");
    wait_for(&d.join("D/checkpoint.bin"));
    let o = glider_in(
        &d,
        &[
            "train",
            "--config",
            "tiny.toml",
            "--steps",
            "20000",
            "--threads",
            "1",
            "--seed",
            "8",
            "--run-dir",
            "D",
            "--out",
            "D/p.policy",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("in use by another training") && err.contains(&format!("PID {}", first.id())),
        "{err}"
    );
    let o = glider_in(&d, &["train", "--resume", "D"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "a resume while it runs is refused too"
    );
    // SIGINT: the episode finishes, the checkpoint and logs are written, exit 130.
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: a signal to our own child process.
    assert_eq!(unsafe { libc::kill(first.id() as i32, libc::SIGINT) }, 0);
    let out = first.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("resume with: glider train --resume D"),
        "{err}"
    );
    let n = |line: &str| -> u64 {
        line.split("after episode ")
            .nth(1)
            .unwrap()
            .split(':')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let episodes = n(err.lines().find(|l| l.contains("after episode")).unwrap());
    let rows = std::fs::read_to_string(d.join("D/episodes.csv"))
        .unwrap()
        .lines()
        .count() as u64
        - 1;
    assert_eq!(rows, episodes, "every finished episode is in the log");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("D/run.json")).unwrap()).unwrap();
    assert!(run["run_id"].as_str().is_some_and(|s| s.len() == 32));
    // The interrupted run resumes from where it stopped, its log kept whole.
    let o = glider_in(&d, &["train", "--resume", "D", "--steps", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let after = std::fs::read_to_string(d.join("D/episodes.csv"))
        .unwrap()
        .lines()
        .count() as u64
        - 1;
    assert_eq!(after, episodes);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_huge_or_padded_checkpoint_is_refused_from_its_header() {
    use trainer::algos::racer::Racer;
    use trainer::common::Algorithm;
    let d = tmp("ckpt-header");
    tiny_run(&d, "D", "7");
    let good = std::fs::read(d.join("D/checkpoint.bin")).unwrap();
    // An 8 GiB file (sparse) with a valid header: refused by the header's
    // body length before the body is read, in well under a second.
    let huge = d.join("huge.bin");
    std::fs::write(&huge, &good[..trainer::common::checkpoint::HEADER_LEN]).unwrap();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&huge)
        .unwrap()
        .set_len(8 << 30)
        .unwrap();
    let t = Instant::now();
    let e = Racer::load(&huge).unwrap_err().to_string();
    assert!(e.contains("truncated or appended"), "{e}");
    assert!(
        t.elapsed() < Duration::from_secs(5),
        "read the body: {:?}",
        t.elapsed()
    );
    // The padding of the algorithm's name (byte 21 for `racer`) is checked.
    let mut padded = good.clone();
    padded[21] = b'x';
    let p = d.join("padded.bin");
    std::fs::write(&p, &padded).unwrap();
    let e = Racer::load(&p).unwrap_err().to_string();
    assert!(e.contains("padding"), "{e}");
    // And every header byte is under the CRC: the run id's first byte.
    let mut id = good.clone();
    id[22] ^= 1;
    std::fs::write(&p, &id).unwrap();
    let e = Racer::load(&p).unwrap_err().to_string();
    assert!(e.contains("CRC-32 mismatch"), "{e}");
    assert!(Racer::load(&d.join("D/checkpoint.bin")).is_ok());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_memory_larger_than_2_pow_24_is_refused() {
    let d = tmp("memory");
    std::fs::write(d.join("big.toml"), "memory_size = 1099511627776\n").unwrap();
    let before = snapshot(&d);
    let o = glider_in(&d, &["train", "--config", "big.toml", "--steps", "3000"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("memory_size"), "{}", stderr(&o));
    assert_eq!(snapshot(&d), before);
    std::fs::remove_dir_all(&d).ok();
}

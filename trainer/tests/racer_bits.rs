//! Racer's bits, pinned: two short `glider train` runs whose exported policy
//! file and `episodes.csv` must hash to the values recorded with the
//! trainer before the algorithm-agnostic layout (issue 14), with the
//! features added since switched off (no validation set, an evaluation
//! every episode, the nominal model: the settings of that time). The
//! merged issue-12 trainer (validation set, `--randomize-model`) gives
//! the same bits with them off. A change that
//! alters Racer's arithmetic, its random draws or its logs fails here; if
//! such a change is deliberate, re-record the digests and say so.
use std::path::PathBuf;
use std::process::Command;

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

const TINY: &str = "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\ncheckpoint_every = 4\nvalidation_starts = 0\n";

fn run(name: &str, extra: &[&str]) -> (u64, u64) {
    let d = std::env::temp_dir().join(format!("glider-bits-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    // The policy's name is its file stem: `p`, as when the digests were taken.
    let out: PathBuf = d.join("p.policy");
    let mut args = vec![
        "train".to_string(),
        "--config".into(),
        cfg.display().to_string(),
        "--steps".into(),
        "3000".into(),
        "--out".into(),
        out.display().to_string(),
        "--run-dir".into(),
        d.join("run").display().to_string(),
        "--eval-every".into(),
        "1".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let o = Command::new(env!("CARGO_BIN_EXE_glider"))
        .args(&args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let policy = fnv1a(&std::fs::read(&out).unwrap());
    let episodes = fnv1a(&std::fs::read(d.join("run/episodes.csv")).unwrap());
    std::fs::remove_dir_all(&d).ok();
    (policy, episodes)
}

#[test]
fn racer_runs_reproduce_the_recorded_bits() {
    // Time task, 2 threads, keep-best.
    assert_eq!(
        run("t2", &["--keep-best"]),
        (0x6ad9_0ae8_8d37_aef8, 0xe00b_31af_3193_e87e),
        "time, 2 threads, --keep-best"
    );
    // Energy task, 1 thread, last network.
    assert_eq!(
        run("e1", &["--threads", "1", "--objective", "energy"]),
        (0x846e_b7c7_6ae4_902e, 0xf212_e5b7_9598_732f),
        "energy, 1 thread"
    );
}

//! Issue 18: a training run killed (SIGKILL) at random times, during its
//! run-directory writes and right after its checkpoints, and stopped by the
//! fault hook of `trainer::fsio::write_atomic` inside its writes (half-written
//! temporary file; complete but not renamed), then resumed, ends with exactly
//! the bits of the uninterrupted run: the policy file, `episodes.csv` and
//! `evals.csv` (its wall-clock column aside).

mod common;
use common::tmp;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

const CONFIG: &str = "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\ncheckpoint_every = 1\nthreads = 1\n";
// Long enough that the run outlasts the kills and aborts below also on an
// idle machine (with 80000 it sometimes finished after 3 of the 4 aborts the
// test asserts, 2 runs out of 3 in the issue-16 worktree).
const STEPS: &str = "240000";

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// `glider train` of the run in `dir` (fresh, or resumed from its
/// checkpoint), with `fault` as `GLIDER_FAULT_WRITE` (the fault hook of
/// `trainer::fsio::write_atomic`) if given.
fn train(cfg: &Path, dir: &Path, fault: Option<&str>) -> Child {
    let out = s(&dir.join("p.policy"));
    let mut c = Command::new(env!("CARGO_BIN_EXE_glider"));
    c.env_remove("GLIDER_FAULT_WRITE");
    if let Some(f) = fault {
        c.env("GLIDER_FAULT_WRITE", f);
    }
    if dir.join("checkpoint.bin").exists() {
        c.args([
            "train",
            "--resume",
            &s(dir),
            "--steps",
            STEPS,
            "--out",
            &out,
        ]);
    } else {
        c.args([
            "train",
            "--config",
            &s(cfg),
            "--steps",
            STEPS,
            "--run-dir",
            &s(dir),
            "--out",
            &out,
        ]);
    }
    c.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn glider")
}

/// The temporary files of the atomic writes of a run directory.
const TEMPS: [&str; 5] = [
    ".checkpoint.bin.tmp",
    ".run.json.tmp",
    ".episodes.csv.tmp",
    ".evals.csv.tmp",
    ".p.policy.tmp",
];

/// Whether the atomic write through temporary file `name` is in progress
/// in `dir`, begun since `since` (one left by an earlier kill does not
/// count).
fn writing(dir: &Path, name: &str, since: SystemTime) -> bool {
    mtime(&dir.join(name)).is_some_and(|t| t >= since)
}

fn mtime(p: &Path) -> Option<SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

/// Deterministic pseudo-random numbers (SplitMix64).
struct Rng(u64);
impl Rng {
    fn below(&mut self, n: u64) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (z ^ (z >> 31)) % n
    }
}

/// evals.csv without its wall-clock column (index 3).
fn evals_without_wall(p: &Path) -> String {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(3);
            f.join(",") + "\n"
        })
        .collect()
}

#[test]
fn kills_at_random_times_and_at_every_kind_of_write_resume_to_the_same_bits() {
    let d = tmp("main");
    let cfg = d.join("k.toml");
    std::fs::write(&cfg, CONFIG).unwrap();
    let whole = d.join("whole");
    let o = train(&cfg, &whole, None).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let run = d.join("killed");
    std::fs::create_dir_all(&run).unwrap();
    let mut rng = Rng(0x18);
    let start = Instant::now();
    let (mut kills, mut at_write, mut after_ckpt, mut random, mut aborts) = (0, 0, 0, 0, 0);
    let mut finished = false;
    let mut seen_writes = std::collections::BTreeSet::new();
    let mut phases = std::collections::BTreeSet::new();
    for attempt in 0..80 {
        // Mode 0: SIGKILL at a random time; 1: SIGKILL while a temporary
        // file of an atomic write exists (the write in progress, or between
        // fsync and rename); 2: SIGKILL right after a new checkpoint appeared;
        // 3: the fault hook aborts the process inside its k-th atomic write.
        let mode = attempt % 4;
        let phase = if attempt % 8 == 3 { "h" } else { "r" };
        let fault = format!("{}:{phase}", 1 + rng.below(6));
        let since = SystemTime::now();
        let mut child = train(&cfg, &run, (mode == 3).then_some(fault.as_str()));
        let began = Instant::now();
        let ckpt = run.join("checkpoint.bin");
        let ckpt0 = mtime(&ckpt);
        let delay = Duration::from_millis(rng.below(400));
        let target = TEMPS[(attempt / 4) % TEMPS.len()];
        let skip = rng.below(3);
        let mut sightings = 0;
        let mut at_target = false;
        let killed = loop {
            if child.try_wait().unwrap().is_some() {
                break false;
            }
            let fire = match mode {
                0 => began.elapsed() >= delay,
                1 if writing(&run, target, since) => {
                    // The k-th poll that sees it (a little later each time).
                    sightings += 1;
                    let go = sightings > skip;
                    if go {
                        seen_writes.insert(target);
                        at_target = true;
                    }
                    go
                }
                // Not seen in time: a kill at a random time instead.
                1 => began.elapsed() >= Duration::from_millis(800),
                2 => mtime(&ckpt) != ckpt0 && mtime(&ckpt).is_some(),
                // The hook stops the child itself.
                _ => false,
            };
            if fire || began.elapsed() > Duration::from_secs(10) {
                child.kill().unwrap();
                break true;
            }
            std::thread::sleep(Duration::from_micros(200));
        };
        let o = child.wait_with_output().unwrap();
        if killed {
            kills += 1;
            match mode {
                1 if at_target => at_write += 1,
                2 => after_ckpt += 1,
                _ => random += 1,
            }
        } else if mode == 3 && o.status.code().is_none() {
            // Aborted by the hook (a signal, no exit code).
            kills += 1;
            aborts += 1;
            phases.insert(phase);
        } else {
            assert!(
                o.status.success(),
                "attempt {attempt}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            finished = true;
            break;
        }
        if kills >= 36 || start.elapsed() > Duration::from_secs(45) {
            break;
        }
    }
    if !finished {
        let o = train(&cfg, &run, None).wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    eprintln!(
        "{kills} stops: SIGKILL {random} at random times, {at_write} during atomic writes of \
         {seen_writes:?}, {after_ckpt} right after a checkpoint; {aborts} aborts inside an atomic \
         write (phases {phases:?}); {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert!(kills >= 10, "only {kills} kills");
    // Robust on any disk: a new checkpoint stays visible for a whole
    // episode, and the hook hits both phases of a write. (SIGKILLs timed to
    // land inside a write depend on the disk's speed and are not asserted.)
    assert!(after_ckpt >= 3, "{after_ckpt} kills after a checkpoint");
    assert!(phases.len() == 2 && aborts >= 4, "{phases:?} {aborts}");

    let a = std::fs::read(whole.join("p.policy")).unwrap();
    let b = std::fs::read(run.join("p.policy")).unwrap();
    assert!(
        a == b,
        "the killed-and-resumed policy differs from the uninterrupted one"
    );
    assert_eq!(
        std::fs::read_to_string(whole.join("episodes.csv")).unwrap(),
        std::fs::read_to_string(run.join("episodes.csv")).unwrap(),
        "episodes.csv differs"
    );
    assert_eq!(
        evals_without_wall(&whole.join("evals.csv")),
        evals_without_wall(&run.join("evals.csv")),
        "evals.csv differs"
    );
    std::fs::remove_dir_all(&d).ok();
}

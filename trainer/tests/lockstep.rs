//! Racer's lockstep schedule (`lockstep = true`, `racer/lockstep.rs`): the
//! same bits on 1 and 2 threads, a schedule of its own (not the sequential
//! one's bits), resume equal to the uninterrupted run, training that still
//! moves the landings toward x_G, and its settings checked before anything
//! runs.

mod common;
use common::tmp;
use trainer::algos::racer::{Config, Racer};
use trainer::common::Algorithm;
use trainer::common::Shared;

fn tiny(lockstep: bool, threads: usize) -> Config {
    Config {
        shared: Shared {
            hidden: vec![16, 16],
            warmup_steps: 1024,
            substeps: 10,
            threads,
            validation_starts: 0,
            ..Shared::default()
        },
        batch_size: 32,
        memory_size: Some(1 << 14),
        lockstep,
        ..Config::default()
    }
}

/// The run after `episodes` episodes, and its landings.
fn train(cfg: Config, episodes: u64) -> (Racer, Vec<f64>) {
    let mut r = Racer::new(cfg).unwrap();
    let mut xs = Vec::new();
    while r.episodes < episodes {
        xs.push(r.run_episode().unwrap().x_t);
    }
    assert!(r.grad_steps > 0, "the test must cover updates");
    (r, xs)
}

/// The checkpoint bytes of a run, its thread count set to 1 (the one field
/// in which runs on 1 and 2 threads may differ).
fn bytes(mut r: Racer, name: &str) -> Vec<u8> {
    let d = tmp(name);
    r.cfg.shared.threads = 1;
    r.save(&d.join("c.bin")).unwrap();
    let b = std::fs::read(d.join("c.bin")).unwrap();
    std::fs::remove_dir_all(&d).ok();
    b
}

#[test]
fn one_and_two_threads_give_the_same_bits() {
    let (one, x1) = train(tiny(true, 1), 40);
    let (two, x2) = train(tiny(true, 2), 40);
    assert_eq!(x1, x2, "landings differ between 1 and 2 threads");
    let (again, _) = train(tiny(true, 2), 40);
    let (one, two, again) = (bytes(one, "1"), bytes(two, "2"), bytes(again, "2b"));
    assert!(one == two, "the states after 1 and 2 threads differ");
    assert!(again == two, "two runs of one seed differ");
}

#[test]
fn lockstep_is_a_schedule_of_its_own() {
    let (_, seq) = train(tiny(false, 1), 40);
    let (_, lock) = train(tiny(true, 1), 40);
    // Identical until training starts (the warm-up uses the initial network
    // and the same draws), different after.
    let warm = seq.iter().zip(&lock).take_while(|(a, b)| a == b).count();
    assert!(warm > 0, "the warm-up episodes should agree");
    assert!(
        seq != lock,
        "the lockstep schedule gave the sequential bits"
    );
}

#[test]
fn resume_equals_uninterrupted() {
    let d = tmp("resume");
    let cfg = tiny(true, 2);
    let mut whole = Racer::new(cfg.clone()).unwrap();
    while whole.episodes < 30 {
        whole.run_episode().unwrap();
    }
    whole.save(&d.join("whole.bin")).unwrap();
    let mut part = Racer::new(cfg).unwrap();
    while part.episodes < 17 {
        part.run_episode().unwrap();
    }
    assert!(part.grad_steps > 0, "the checkpoint must be mid-training");
    part.save(&d.join("half.bin")).unwrap();
    let mut resumed = Racer::load(&d.join("half.bin")).unwrap();
    while resumed.episodes < 30 {
        resumed.run_episode().unwrap();
    }
    resumed.save(&d.join("resumed.bin")).unwrap();
    assert!(
        std::fs::read(d.join("whole.bin")).unwrap()
            == std::fs::read(d.join("resumed.bin")).unwrap(),
        "the resumed state differs from the uninterrupted one"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn lockstep_training_moves_the_landings_toward_the_target() {
    // racer_training.rs's smoke settings. Measured (mean |x_T − 100| per
    // 100 episodes, seeds 1–10, last block): sequential 83 ± 15, lockstep
    // 87 ± 15 (this seed: 110, 92, 84).
    let cfg = Config {
        shared: Shared {
            seed: 3,
            ..tiny(true, 2).shared
        },
        gamma: Some(1.0),
        learning_rate: 1e-3,
        memory_size: Some(1 << 15),
        ..tiny(true, 2)
    };
    let mut r = Racer::new(cfg).unwrap();
    let mut err = Vec::new();
    while err.len() < 300 {
        err.push((r.run_episode().unwrap().x_t - 100.0).abs());
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (first, last) = (mean(&err[..100]), mean(&err[200..]));
    assert!(
        last < first - 15.0,
        "mean |x_T − 100| first 100 episodes {first:.1}, last 100 {last:.1}"
    );
}

#[test]
fn lockstep_settings_are_checked() {
    for (cfg, want) in [
        (
            Config {
                lockstep_split: 1.0,
                ..tiny(true, 1)
            },
            "lockstep_split",
        ),
        (
            Config {
                updates_per_step: 2.0,
                ..tiny(true, 1)
            },
            "updates_per_step",
        ),
        (
            Config {
                shared: Shared {
                    threads: 4,
                    ..tiny(true, 4).shared
                },
                ..tiny(true, 4)
            },
            "1 or 2 threads",
        ),
    ] {
        let e = Racer::new(cfg).unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
    }
    // The sequential schedule ignores the split.
    assert!(Racer::new(Config {
        lockstep_split: 7.0,
        ..tiny(false, 1)
    })
    .is_ok());
}

#[test]
fn the_lockstep_flag_sets_the_schedule_and_only_for_racer() {
    let d = tmp("cli");
    let cfg = d.join("tiny.toml");
    std::fs::write(
        &cfg,
        "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\nvalidation_starts = 0\n",
    )
    .unwrap();
    let glider = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_glider"))
            .args(args)
            .output()
            .unwrap()
    };
    let run = d.join("run");
    let o = glider(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--lockstep",
        "--threads",
        "2",
        "--steps",
        "2000",
        "--out",
        d.join("p.policy").to_str().unwrap(),
        "--run-dir",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let recorded = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(recorded.contains("lockstep = true"), "{recorded}");
    let o = glider(&["train", "--algo", "ppo", "--lockstep", "--steps", "10"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--lockstep is a setting of racer, not of ppo"),
        "{err}"
    );
    std::fs::remove_dir_all(&d).ok();
}

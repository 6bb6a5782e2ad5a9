//! NAF and PPO beside Racer (paper section 4, Fig. 7): each one's smoke
//! training moves the landings towards x_G on a fixed seed, resume equals
//! uninterrupted bit for bit, one algorithm's checkpoint is refused by
//! another with a clear message, and `glider train` refuses an unknown
//! `--algo` or another algorithm's config field before anything runs.
mod common;
use common::{glider, tmp};
use std::path::PathBuf;
use trainer::algos::{naf, ppo, racer};
use trainer::common::Algorithm;
use trainer::common::Shared;

fn naf_tiny(seed: u64) -> naf::Config {
    naf::Config {
        shared: Shared {
            seed,
            hidden: vec![16, 16],
            warmup_steps: 1024,
            substeps: 10,
            threads: 1,
            ..Shared::default()
        },
        batch_size: 32,
        memory_size: 1 << 15,
        gamma: 1.0,
        ..naf::Config::default()
    }
}

fn ppo_tiny(seed: u64) -> ppo::Config {
    ppo::Config {
        shared: Shared {
            seed,
            hidden: vec![16, 16],
            warmup_steps: 1024,
            substeps: 10,
            threads: 1,
            ..Shared::default()
        },
        gamma: 1.0,
        ..ppo::Config::default()
    }
}

/// Mean |x_T − 100| of episodes `lo..hi` of a run of `steps` environment steps.
fn landings<A: Algorithm>(cfg: A::Config, steps: u64) -> Vec<f64> {
    let mut a = A::new(cfg).unwrap();
    let mut xs = Vec::new();
    while a.counters().env_steps < steps {
        xs.push((a.run_episode().unwrap().x_t - 100.0).abs());
    }
    xs
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn naf_smoke_training_moves_landings_towards_the_target() {
    // Measured: mean |x_T − 100| per 50 episodes 85, 88, 87, 78, 94, …,
    // 52, 38, 58, 65, 56, 44, 48, 40, 35, 51, 43, 46, 48, 49 (erratic, as in
    // the paper's Fig. 7b).
    let xs = landings::<naf::Naf>(naf_tiny(1), 300_000);
    let (first, last) = (mean(&xs[..200]), mean(&xs[xs.len() - 200..]));
    eprintln!(
        "NAF: {} episodes, first 200 {first:.1}, last 200 {last:.1}",
        xs.len()
    );
    assert!(last < first - 20.0, "first {first}, last {last}");
}

#[test]
fn ppo_smoke_training_moves_landings_towards_the_target() {
    // Measured: mean |x_T − 100| per 50 episodes 87, 42, 19, 11, 8, 10, …
    let xs = landings::<ppo::Ppo>(ppo_tiny(1), 120_000);
    let (first, later) = (mean(&xs[..50]), mean(&xs[100..xs.len().min(300)]));
    eprintln!(
        "PPO: {} episodes, first 50 {first:.1}, episodes 101–300 {later:.1}",
        xs.len()
    );
    assert!(later < first - 20.0, "first {first}, later {later}");
}

/// Runs `episodes` episodes whole, and `half` + checkpoint + load + the rest;
/// the two final checkpoints must be the same bytes.
fn resume_equals_uninterrupted<A: Algorithm>(cfg: A::Config, half: u64, episodes: u64) {
    let d = tmp(A::NAME);
    let run = |a: &mut A, n: u64| {
        while a.counters().episodes < n {
            a.run_episode().unwrap();
        }
    };
    let mut whole = A::new(cfg.clone()).unwrap();
    run(&mut whole, episodes);
    assert!(
        whole.counters().grad_steps > 0,
        "the test must cover updates"
    );
    whole.save(&d.join("whole.bin")).unwrap();
    let mut part = A::new(cfg).unwrap();
    run(&mut part, half);
    assert!(
        part.counters().grad_steps > 0,
        "the checkpoint must be mid-training"
    );
    part.save(&d.join("half.bin")).unwrap();
    let mut resumed = A::load(&d.join("half.bin")).unwrap();
    run(&mut resumed, episodes);
    resumed.save(&d.join("resumed.bin")).unwrap();
    let (a, b) = (
        std::fs::read(d.join("whole.bin")).unwrap(),
        std::fs::read(d.join("resumed.bin")).unwrap(),
    );
    assert!(
        a == b,
        "{}: the resumed state differs from the uninterrupted one",
        A::NAME
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn naf_resume_equals_uninterrupted() {
    resume_equals_uninterrupted::<naf::Naf>(
        naf::Config {
            shared: Shared {
                threads: 2,
                ..naf_tiny(3).shared
            },
            ..naf_tiny(3)
        },
        10,
        16,
    );
}

#[test]
fn ppo_resume_equals_uninterrupted() {
    // 1024-step warm-up, then a 512-step batch per update: the halves fall
    // mid-batch.
    let cfg = ppo::Config {
        shared: Shared {
            threads: 2,
            ..ppo_tiny(3).shared
        },
        rollout_steps: 512,
        ..ppo_tiny(3)
    };
    resume_equals_uninterrupted::<ppo::Ppo>(cfg, 12, 19);
}

#[test]
fn a_checkpoint_of_another_algorithm_is_refused() {
    let d = tmp("cross");
    let p = d.join("racer.bin");
    let r = racer::Racer::new(racer::Config {
        shared: Shared {
            hidden: vec![8],
            warmup_steps: 512,
            substeps: 10,
            threads: 1,
            ..Shared::default()
        },
        batch_size: 16,
        memory_size: Some(4096),
        ..racer::Config::default()
    })
    .unwrap();
    r.save(&p).unwrap();
    let e = naf::Naf::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("holds a racer run, not naf") && e.contains("racer.bin"),
        "{e}"
    );
    let e = ppo::Ppo::load(&p).unwrap_err().to_string();
    assert!(e.contains("holds a racer run, not ppo"), "{e}");
    assert!(racer::Racer::load(&p).is_ok());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn unknown_algo_and_foreign_fields_are_refused_up_front() {
    let d = tmp("cli");
    let out = d.join("p.policy").display().to_string();
    let run_dir = d.join("run").display().to_string();
    let refused = |args: &[&str], needle: &str| {
        let o = glider(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with("error:") && err.contains(needle),
            "{args:?}: {err}"
        );
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    };
    refused(
        &[
            "train",
            "--algo",
            "sac",
            "--out",
            &out,
            "--run-dir",
            &run_dir,
        ],
        "sac",
    );
    let cfg = d.join("racer-field.toml");
    std::fs::write(&cfg, "refer_c = 2.0\n").unwrap();
    let c = cfg.display().to_string();
    for algo in ["naf", "ppo"] {
        refused(
            &[
                "train",
                "--algo",
                algo,
                "--config",
                &c,
                "--out",
                &out,
                "--run-dir",
                &run_dir,
            ],
            &format!("`refer_c` is a setting of racer, not of {algo}"),
        );
    }
    let naf_cfg = d.join("naf-field.toml");
    std::fs::write(&naf_cfg, "polyak = 0.01\n").unwrap();
    refused(
        &[
            "train",
            "--config",
            &naf_cfg.display().to_string(),
            "--out",
            &out,
            "--run-dir",
            &run_dir,
        ],
        "`polyak` is a setting of naf, not of racer",
    );
    let named = d.join("named.toml");
    std::fs::write(&named, "algo = \"naf\"\n").unwrap();
    refused(
        &[
            "train",
            "--algo",
            "ppo",
            "--config",
            &named.display().to_string(),
            "--out",
            &out,
        ],
        "--algo ppo differs",
    );
    assert!(!PathBuf::from(&out).exists() && !PathBuf::from(&run_dir).exists());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn each_algorithm_trains_through_the_cli_and_resumes_bit_for_bit() {
    for (algo, extra) in [
        ("naf", "batch_size = 16\nmemory_size = 4096\n"),
        ("ppo", "rollout_steps = 512\nminibatch_size = 64\n"),
    ] {
        let d = tmp(&format!("cli-{algo}"));
        let cfg = d.join("c.toml");
        std::fs::write(
            &cfg,
            format!("algo = \"{algo}\"\nhidden = [8, 8]\nwarmup_steps = 512\nsubsteps = 10\ncheckpoint_every = 4\n{extra}"),
        )
        .unwrap();
        let c = cfg.display().to_string();
        std::fs::create_dir_all(d.join("a")).unwrap();
        std::fs::create_dir_all(d.join("b")).unwrap();
        let train = |out: &str, dir: &str, steps: &str| {
            let o = glider(&[
                "train",
                "--config",
                &c,
                "--steps",
                steps,
                "--out",
                out,
                "--run-dir",
                dir,
                "--keep-best",
            ]);
            assert!(
                o.status.success(),
                "{algo}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        };
        let (wa, wd) = (d.join("a/p.policy"), d.join("whole"));
        train(&wa.display().to_string(), &wd.display().to_string(), "3000");
        let (pa, pd) = (d.join("b/p.policy"), d.join("part"));
        train(&pa.display().to_string(), &pd.display().to_string(), "1500");
        let o = glider(&[
            "train",
            "--resume",
            &pd.display().to_string(),
            "--steps",
            "3000",
        ]);
        assert!(
            o.status.success(),
            "{algo}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(
            std::fs::read(&wa).unwrap() == std::fs::read(&pa).unwrap(),
            "{algo}: policies differ"
        );
        assert_eq!(
            std::fs::read_to_string(wd.join("episodes.csv")).unwrap(),
            std::fs::read_to_string(pd.join("episodes.csv")).unwrap(),
            "{algo}: episode logs differ"
        );
        let recorded = std::fs::read_to_string(wd.join("config.toml")).unwrap();
        assert!(
            recorded.starts_with(&format!("algo = \"{algo}\"\n")),
            "{recorded}"
        );
        // Resuming with another --algo is refused.
        let o = glider(&[
            "train",
            "--resume",
            &pd.display().to_string(),
            "--algo",
            "racer",
        ]);
        assert_eq!(o.status.code(), Some(2));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(&format!("differs from the run's {algo}"))
        );
        std::fs::remove_dir_all(&d).ok();
    }
}

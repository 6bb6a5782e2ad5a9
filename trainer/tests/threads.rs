//! The thread count picked by measurement (`threads = 0`, `glider train
//! --threads auto`): the pick rule, the measurement's shape, and a run that
//! picks its count recording it and giving the bits of a run given that
//! count by hand; an algorithm that cannot measure refuses it.
mod common;
use common::{glider, tmp};
use std::path::Path;
use trainer::algos::racer::{gradient_rates, Config};
use trainer::common::run::{pick_threads, THREAD_GAIN};
use trainer::common::Shared;

const TINY: &str = "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\nvalidation_starts = 4\n";

#[test]
fn the_pick_takes_more_threads_only_where_they_pay() {
    assert_eq!(pick_threads(&[]), 1);
    assert_eq!(pick_threads(&[1000.0]), 1);
    // A gain under THREAD_GAIN is noise: keep the core.
    assert_eq!(pick_threads(&[1000.0, 1000.0 * THREAD_GAIN * 0.99]), 1);
    assert_eq!(pick_threads(&[1000.0, 1000.0 * THREAD_GAIN * 1.01]), 2);
    assert_eq!(pick_threads(&[1000.0, 800.0]), 1);
    // The third thread must beat the second, not just the first.
    assert_eq!(pick_threads(&[1000.0, 1300.0, 1320.0]), 2);
    assert_eq!(pick_threads(&[1000.0, 1300.0, 1500.0]), 3);
    assert_eq!(pick_threads(&[1000.0, 1040.0, 1300.0]), 3);
    // Each count is measured against the one kept so far, not its neighbour.
    assert_eq!(pick_threads(&[1000.0, 1040.0, 1080.0]), 3);
    // Non-finite or non-positive rates never win.
    assert_eq!(pick_threads(&[1000.0, f64::NAN, f64::INFINITY]), 1);
    assert_eq!(pick_threads(&[f64::NAN, 10.0]), 2);
    assert_eq!(pick_threads(&[0.0, -5.0]), 1);
}

#[test]
fn the_measurement_covers_the_counts_the_config_allows() {
    let small = Config {
        shared: Shared {
            hidden: vec![8, 8],
            ..Shared::default()
        },
        batch_size: 16,
        ..Config::default()
    };
    let r = gradient_rates(&small, 2).unwrap();
    assert_eq!(r.len(), 2);
    assert!(r.iter().all(|v| v.is_finite() && *v > 0.0), "{r:?}");
    // Capped by the batch and by the lockstep schedule's two threads.
    let one = Config {
        shared: Shared {
            warmup_steps: 1,
            ..small.shared.clone()
        },
        batch_size: 1,
        ..small.clone()
    };
    assert_eq!(gradient_rates(&one, 4).unwrap().len(), 1);
    let lock = Config {
        lockstep: true,
        ..small.clone()
    };
    assert_eq!(gradient_rates(&lock, 4).unwrap().len(), 2);
    assert_eq!(gradient_rates(&small, 0).unwrap().len(), 1);
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn threads_of(config_toml: &str) -> usize {
    config_toml
        .lines()
        .find_map(|l| l.strip_prefix("threads = "))
        .expect("threads in config.toml")
        .parse()
        .unwrap()
}

#[test]
fn an_auto_run_records_its_count_and_equals_that_count_by_hand() {
    let d = tmp("auto");
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let cfg = cfg.display().to_string();
    std::fs::create_dir_all(d.join("a")).unwrap();
    std::fs::create_dir_all(d.join("b")).unwrap();
    let auto_out = d.join("a/p.policy").display().to_string();
    let auto_dir = d.join("auto").display().to_string();
    let o = glider(&[
        "train",
        "--config",
        &cfg,
        "--threads",
        "auto",
        "--steps",
        "800",
        "--out",
        &auto_out,
        "--run-dir",
        &auto_dir,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("threads auto: gradient steps 1 thread"),
        "{err}"
    );
    let n = threads_of(&read(&d.join("auto/config.toml")));
    assert!(n >= 1, "picked {n}");
    let run: serde_json::Value = serde_json::from_str(&read(&d.join("auto/run.json"))).unwrap();
    let pick = &run["thread_pick"];
    assert_eq!(pick["threads"], n, "{pick}");
    let rates = pick["rates"].as_array().expect("rates");
    assert!(!rates.is_empty() && rates.len() <= pick["cpus"].as_u64().unwrap() as usize);
    assert!(
        rates.iter().all(|r| r.as_f64().is_some_and(|r| r > 0.0)),
        "{pick}"
    );

    // `--threads auto` on a resume keeps the run's count.
    let o = glider(&[
        "train",
        "--resume",
        &auto_dir,
        "--threads",
        "auto",
        "--steps",
        "1600",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // The same run with the picked count given by hand: the same bits.
    let hand_out = d.join("b/p.policy").display().to_string();
    let hand_dir = d.join("hand").display().to_string();
    let ns = n.to_string();
    let o = glider(&[
        "train",
        "--config",
        &cfg,
        "--threads",
        &ns,
        "--steps",
        "1600",
        "--out",
        &hand_out,
        "--run-dir",
        &hand_dir,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        std::fs::read(&auto_out).unwrap() == std::fs::read(&hand_out).unwrap(),
        "the auto run's policy differs from the run with threads = {n}"
    );
    assert_eq!(
        read(&d.join("auto/episodes.csv")),
        read(&d.join("hand/episodes.csv"))
    );
    assert!(!read(&d.join("hand/run.json")).contains("thread_pick"));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn auto_is_refused_where_it_cannot_be_measured() {
    let d = tmp("refuse");
    let out = d.join("p.policy").display().to_string();
    let o = glider(&["train", "--algo", "naf", "--threads", "auto", "--out", &out]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("not supported by naf"), "{err}");
    let o = glider(&["train", "--threads", "many", "--out", &out]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("thread count or `auto`"), "{err}");
    // A nonsense config is refused before anything is measured or written.
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "learning_rate = -1.0\n").unwrap();
    let bad = bad.display().to_string();
    let o = glider(&[
        "train",
        "--config",
        &bad,
        "--threads",
        "auto",
        "--out",
        &out,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("learning_rate"), "{err}");
    assert!(!Path::new(&out).exists());
    std::fs::remove_dir_all(&d).ok();
}

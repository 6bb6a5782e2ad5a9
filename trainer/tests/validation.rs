//! Issue 12, parts 2 and 3: the validation set of training (fixed,
//! deterministic, from the training start distribution, disjoint from the
//! test set of `glider robustness --starts train`) and `glider train
//! --randomize-model SIGMA` (σ = 0 is the nominal run bit for bit; the
//! models drawn are a function of the seed and the episode only; bad σ
//! refused).
mod common;
use common::{glider, tmp};
use std::path::{Path, PathBuf};
use trainer::algos::racer::{Config, Racer};
use trainer::common::randomize::episode_factors;
use trainer::common::validation::{validation_set, DEFAULT_VALIDATION_SEED, TEST_SEED};
use trainer::common::Algorithm;
use trainer::common::Shared;
use trainer::robustness::{train_starts, Condition, StartSet, Study};

fn s(p: &Path) -> String {
    p.display().to_string()
}

const TINY: &str = "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\nthreads = 1\n";

#[test]
fn the_validation_set_is_fixed_drawn_from_training_starts_and_apart_from_the_test_set() {
    let cfg = Config::default();
    assert_eq!(cfg.shared.validation_starts, 32);
    let set = validation_set(&cfg);
    assert_eq!(set.len(), 32);
    // Fixed: a function of the validation seed only, not of the training seed.
    assert_eq!(set, validation_set(&cfg));
    let other_seed = Config {
        shared: Shared {
            seed: 77,
            ..Shared::default()
        },
        ..Config::default()
    };
    assert_eq!(set, validation_set(&other_seed));
    let other_val = Config {
        shared: Shared {
            validation_seed: DEFAULT_VALIDATION_SEED + 1,
            ..Shared::default()
        },
        ..Config::default()
    };
    assert_ne!(set, validation_set(&other_val));
    // From the training distribution: x0 in [−10, 10), y0 = 0, θ0 in
    // [−π, π), u, v in [−0.1, 0.1), w = 0; the nominal model; and spread
    // (both signs of x0 and θ0 occur).
    for v in &set {
        let st = v.state;
        assert!((-10.0..10.0).contains(&st.x), "{st:?}");
        assert!(st.y == 0.0 && st.w == 0.0);
        assert!(st.theta.abs() <= std::f64::consts::PI);
        assert!(st.u.abs() <= 0.1 && st.v.abs() <= 0.1);
        assert_eq!(v.xi, [1.0; 6]);
    }
    assert!(set.iter().any(|v| v.state.x < -5.0) && set.iter().any(|v| v.state.x > 5.0));
    assert!(set.iter().any(|v| v.state.theta < -2.0) && set.iter().any(|v| v.state.theta > 2.0));
    // The test set is what `glider robustness --starts train` flies.
    let policy =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../policies/time-b0.1-r200.policy");
    let bytes = trainer::flight::eval::read_policy(&policy).unwrap();
    let study = Study {
        conditions: vec![Condition::model_noise(0.0)],
        flights: 5,
        starts: StartSet::Train,
        seed: TEST_SEED,
        precision: trainer::flight::eval::Precision::F64,
    };
    let r = trainer::robustness::run(bytes.as_bytes(), &study, &|| {}).unwrap();
    let test = train_starts(TEST_SEED, 10_000);
    for (rec, st) in r.flights.iter().zip(&test) {
        assert_eq!(
            [rec.x0, rec.y0, rec.theta0, rec.u0, rec.v0, rec.w0],
            [st.x, st.y, st.theta, st.u, st.v, st.w]
        );
    }
    // Disjoint: no validation start is any of the 10^4 test starts, nor
    // shares its x0 or θ0 with one.
    for v in &set {
        assert!(
            test.iter()
                .all(|t| t.x != v.state.x && t.theta != v.state.theta),
            "validation start {:?} is in the test set",
            v.state
        );
    }
    // A run refuses the test set's seed, or its own training seed, as the
    // validation seed.
    for bad in [
        Config {
            shared: Shared {
                validation_seed: TEST_SEED,
                ..Shared::default()
            },
            ..Config::default()
        },
        Config {
            shared: Shared {
                seed: 9,
                validation_seed: 9,
                ..Shared::default()
            },
            ..Config::default()
        },
    ] {
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("validation_seed"), "{e}");
    }
}

#[test]
fn randomised_models_depend_on_seed_and_episode_only() {
    let cfg = Config {
        shared: Shared {
            randomize_model: 0.2,
            ..Shared::default()
        },
        ..Config::default()
    };
    let a = episode_factors(&cfg, 17);
    assert_eq!(a, episode_factors(&cfg, 17));
    assert_ne!(a, episode_factors(&cfg, 18));
    assert!(a.iter().all(|&x| x > 0.0 && x != 1.0), "{a:?}");
    // Not a function of the thread count.
    let two = Config {
        shared: Shared {
            threads: 1,
            ..cfg.shared.clone()
        },
        ..cfg.clone()
    };
    assert_eq!(a, episode_factors(&two, 17));
    // Mean 1 and standard deviation σ over 2000 episodes × 6 factors (the
    // distribution itself is tested in tests/robustness.rs): within 5
    // standard errors.
    let xs: Vec<f64> = (0..2000).flat_map(|k| episode_factors(&cfg, k)).collect();
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let sd = (xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n).sqrt();
    assert!((mean - 1.0).abs() < 5.0 * 0.2 / n.sqrt(), "{mean}");
    assert!((sd - 0.2).abs() < 0.01, "{sd}");
    // σ = 0: exactly the nominal body, nothing drawn.
    let nominal = Config::default();
    assert_eq!(episode_factors(&nominal, 17), [1.0; 6]);
    assert_eq!(
        trainer::common::randomize::episode_body(&nominal, 17).unwrap(),
        nominal.body().unwrap()
    );
    // The first episode of a randomised run flies another body than the
    // nominal run's, from the same start.
    let mut r0 = Racer::new(Config {
        shared: Shared {
            substeps: 10,
            ..Shared::default()
        },
        ..Config::default()
    })
    .unwrap();
    let mut r1 = Racer::new(Config {
        shared: Shared {
            substeps: 10,
            randomize_model: 0.2,
            ..Shared::default()
        },
        ..Config::default()
    })
    .unwrap();
    let (e0, e1) = (r0.run_episode().unwrap(), r1.run_episode().unwrap());
    assert_ne!(e0.x_t, e1.x_t);
}

/// The policy file of `glider train --config TINY --seed 5 --steps 8000`
/// as the trainer wrote it before `--randomize-model` and the validation
/// set existed (FNV-1a 64 of the file's 720 bytes, 8,173 steps, no
/// `--keep-best`). (Not the file's CRC-32: the file ends with the CRC-32 of
/// what precedes it, so that of the whole file is the same for every file.)
const NOMINAL_POLICY_FNV: u64 = 0x880a_fd37_3b4d_4f12;

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

#[test]
fn randomize_model_zero_is_the_nominal_run_bit_for_bit() {
    let d = tmp("zero");
    let cfg = d.join("t.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let cfg = s(&cfg);
    for (name, extra) in [("absent", None), ("zero", Some("0"))] {
        let run = d.join(name);
        let out = s(&run.join("p.policy"));
        let mut args = vec![
            "train", "--config", &cfg, "--seed", "5", "--steps", "8000", "--out", &out,
        ];
        let rd = s(&run);
        args.extend(["--run-dir", &rd]);
        if let Some(x) = extra {
            args.extend(["--randomize-model", x]);
        }
        let o = glider(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let bytes = std::fs::read(&out).unwrap();
        assert_eq!(
            fnv1a(&bytes),
            NOMINAL_POLICY_FNV,
            "{name}: not the nominal run's policy"
        );
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_randomised_run_resumed_equals_the_uninterrupted_one() {
    let d = tmp("resume");
    let cfg = d.join("t.toml");
    std::fs::write(&cfg, format!("{TINY}checkpoint_every = 3\n")).unwrap();
    let train = |run: &Path, steps: &str| {
        let o = glider(&[
            "train",
            "--config",
            &s(&cfg),
            "--seed",
            "5",
            "--randomize-model",
            "0.3",
            "--keep-best",
            "--steps",
            steps,
            "--run-dir",
            &s(run),
            "--out",
            &s(&run.join("p.policy")),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let whole = d.join("whole");
    train(&whole, "9000");
    let split = d.join("split");
    train(&split, "4000");
    let o = glider(&[
        "train",
        "--resume",
        &s(&split),
        "--steps",
        "9000",
        "--out",
        &s(&split.join("p.policy")),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(read(&whole.join("p.policy")), read(&split.join("p.policy")));
    assert_eq!(
        read(&whole.join("episodes.csv")),
        read(&split.join("episodes.csv"))
    );
    // The randomised run is not the nominal one.
    assert_ne!(fnv1a(&read(&whole.join("p.policy"))), NOMINAL_POLICY_FNV);
    // evals.csv: the origin columns kept, the validation columns after them.
    let evals = std::fs::read_to_string(whole.join("evals.csv")).unwrap();
    let header = evals.lines().next().unwrap();
    assert!(
        header.starts_with(
            "episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E,val_flights,"
        ),
        "{header}"
    );
    let row = evals.lines().nth(1).unwrap();
    assert_eq!(row.split(',').count(), header.split(',').count());
    assert_eq!(row.split(',').nth(9), Some("32"));
    // The JSON report has the validation and test-set figures.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("p.json")).unwrap()).unwrap();
    assert_eq!(json["validation"]["flights"], 32);
    assert_eq!(json["test"]["seed"], TEST_SEED);
    assert_eq!(json["test"]["summary"]["flights"], 1000);
    assert_eq!(json["config"]["randomize_model"], 0.3);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn bad_sigma_gives_one_error_line_exit_2_and_nothing_on_disk() {
    let d = tmp("bad");
    for sigma in ["-0.1", "NaN", "inf", "11", "x"] {
        let run = d.join(format!("run-{sigma}"));
        let out = d.join(format!("p-{sigma}.policy"));
        let o = glider(&[
            "train",
            "--randomize-model",
            sigma,
            "--run-dir",
            &s(&run),
            "--out",
            &s(&out),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{sigma}: {err}");
        assert_eq!(
            err.lines().filter(|l| l.starts_with("error:")).count(),
            1,
            "{sigma}: {err}"
        );
        assert!(err.contains("randomize-model"), "{sigma}: {err}");
        assert!(!run.exists() && !out.exists(), "{sigma}: left output");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn evaluations_are_the_same_on_one_and_two_threads() {
    let mut r = Racer::new(Config {
        shared: Shared {
            hidden: vec![8, 8],
            warmup_steps: 512,
            substeps: 10,
            threads: 1,
            ..Shared::default()
        },
        batch_size: 16,
        memory_size: Some(4096),
        ..Config::default()
    })
    .unwrap();
    while r.grad_steps < 200 {
        r.run_episode().unwrap();
    }
    let set = validation_set(&r.cfg);
    assert!(set.len() > 8, "the test needs a set to split");
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            trainer::common::run::evaluate(&r, trainer::flight::eval::Precision::F64, &set)
        })
        .unwrap()
    };
    let (o1, v1) = on(1);
    let (o2, v2) = on(2);
    assert_eq!(o1, o2);
    assert_eq!(format!("{v1:?}"), format!("{v2:?}"));
    assert_eq!(v1.flights as usize, set.len());
}

#[test]
fn the_confirmation_set_is_disjoint_and_leaves_the_validation_set_alone() {
    use trainer::common::validation::confirmation_set;
    let plain = Config::default();
    assert!(confirmation_set(&plain).is_empty());
    let cfg = Config {
        shared: Shared {
            validation_confirm: 96,
            ..Shared::default()
        },
        ..Config::default()
    };
    let (val, conf) = (validation_set(&cfg), confirmation_set(&cfg));
    assert_eq!(val, validation_set(&plain), "the validation set moved");
    assert_eq!(conf.len(), 96);
    assert_eq!(conf, confirmation_set(&cfg), "not fixed");
    for c in &conf {
        assert!(val.iter().all(|v| v.state.x != c.state.x), "shared start");
        assert!((-10.0..10.0).contains(&c.state.x));
    }
    // Without a validation set there is nothing to confirm.
    let e = Config {
        shared: Shared {
            validation_starts: 0,
            validation_confirm: 8,
            ..Shared::default()
        },
        ..Config::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(e.contains("validation_confirm"), "{e}");
}

#[test]
fn confirmation_misses_rank_the_networks_perfect_on_the_validation_set() {
    use trainer::common::validation::{score, score_confirmed, ValidationSummary};
    use trainer::flight::eval::{Flight, Precision};
    let flight = |x_t: f64, theta: f64, t: f64| Flight {
        outcome: "landed".into(),
        x_t,
        theta_t_deg: theta,
        t,
        e: 1.0,
        steps: 0,
        precision: Precision::F64,
        x0: 0.0,
        theta0: 0.0,
        rows: Vec::new(),
    };
    let summary = |flights: u32, ok: u32, mean_t: f64| ValidationSummary {
        flights,
        landed: flights,
        within_1: ok,
        within_1_5deg: ok,
        within_0_1_1deg: 0,
        within_0_01_0_5deg: 0,
        mean_t,
        mean_e: 1.0,
        mean_err: 0.5,
    };
    let origin_ok = flight(100.0, 45.0, 120.0);
    let origin_off = flight(100.5, 45.0, 120.0);
    // Two networks perfect on 32 starts: the cheaper one confirms worse.
    let lucky = score_confirmed(
        &origin_ok,
        &summary(32, 32, 115.0),
        Some(&summary(96, 88, 116.0)),
        false,
    );
    let sound = score_confirmed(
        &origin_ok,
        &summary(32, 32, 119.0),
        Some(&summary(96, 95, 119.0)),
        false,
    );
    assert!(sound < lucky, "{sound:?} {lucky:?}");
    // Without a confirmation the cheaper one wins, as before.
    assert!(
        score(&origin_ok, &summary(32, 32, 115.0), false)
            < score(&origin_ok, &summary(32, 32, 119.0), false)
    );
    // A validation miss still outweighs everything after it.
    let missed = score(&origin_ok, &summary(32, 31, 100.0), false);
    assert!(lucky < missed);
    // The origin flight ranks before the confirmation (the paper's figure).
    let off = score_confirmed(
        &origin_off,
        &summary(32, 32, 119.0),
        Some(&summary(96, 96, 119.0)),
        false,
    );
    assert!(lucky < off);
    // Only a network with no validation miss is confirmed, and only with a
    // confirmation set.
    use trainer::common::validation::needs_confirmation;
    assert!(needs_confirmation(&summary(32, 32, 1.0), 96));
    assert!(!needs_confirmation(&summary(32, 31, 1.0), 96));
    assert!(!needs_confirmation(&summary(32, 32, 1.0), 0));
    assert!(!needs_confirmation(&summary(0, 0, 1.0), 96));
    // A confirmation of nothing is no confirmation.
    assert_eq!(
        score(&origin_ok, &summary(32, 32, 115.0), false),
        score_confirmed(&origin_ok, &summary(32, 32, 115.0), None, false)
    );
}

#[test]
fn a_run_with_a_confirmation_set_logs_and_reports_it() {
    let d = tmp("confirm");
    let cfg = d.join("tiny.toml");
    std::fs::write(
        &cfg,
        "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\nvalidation_starts = 2\nvalidation_confirm = 6\n",
    )
    .unwrap();
    let out = d.join("p.policy");
    let run = d.join("run");
    let o = glider(&[
        "train",
        "--config",
        &s(&cfg),
        "--steps",
        "4000",
        "--eval-every",
        "1",
        "--keep-best",
        "--out",
        &s(&out),
        "--run-dir",
        &s(&run),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = trainer::study::read_evals(&run.join("evals.csv")).unwrap();
    assert!(!rows.is_empty());
    for r in &rows {
        let perfect = r.val_flights > 0 && r.val_within_1_5deg == r.val_flights;
        assert_eq!(r.conf_flights, if perfect { 6 } else { 0 }, "{r:?}");
        assert!(r.conf_within_1_5deg <= r.conf_flights);
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.with_extension("json")).unwrap())
            .unwrap();
    assert_eq!(report["confirmation"]["flights"], 6);
    assert_eq!(report["validation"]["flights"], 2);
    std::fs::remove_dir_all(&d).ok();
}

/// Skipping the validation flights that cannot change the selection (the
/// default; `--eval-all` flies them all): the same training, the same
/// selected network and the same origin flights, the validation columns
/// left empty only where the origin flight missed 0.1 and 1° after a best
/// network perfect on the validation set and within them from the origin.
#[test]
fn skipped_validation_flights_select_the_same_network() {
    let d = tmp("skip");
    let cfg = d.join("t.toml");
    // The committed precise time policy perches from every start: the
    // first evaluation (inside the warmup) sets a perfect best at once,
    // then the gradient steps move the actor off the tolerance.
    std::fs::write(
        &cfg,
        "hidden = [64, 64, 64]\nbatch_size = 16\nwarmup_steps = 1024\nmemory_size = 4096\nvalidation_starts = 4\nthreads = 1\nlearning_rate = 0.001\n",
    )
    .unwrap();
    let src =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/time-b0.1-r200-precise.policy");
    let train = |name: &str, steps: &str, extra: &[&str]| {
        let run = d.join(name);
        let mut args = vec![
            "train".to_string(),
            "--config".into(),
            s(&cfg),
            "--seed".into(),
            "3".into(),
            "--init-policy".into(),
            s(&src),
            "--eval-every".into(),
            "1".into(),
            "--keep-best".into(),
            "--steps".into(),
            steps.into(),
            "--run-dir".into(),
            s(&run),
            "--out".into(),
            s(&run.join("p.policy")),
        ];
        args.extend(extra.iter().map(|x| x.to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = glider(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        run
    };
    let all = train("all", "6000", &["--eval-all"]);
    let skip = train("skip", "6000", &[]);
    let read = |p: PathBuf| std::fs::read(p).unwrap();
    assert_eq!(read(all.join("p.policy")), read(skip.join("p.policy")));
    assert_eq!(
        read(all.join("episodes.csv")),
        read(skip.join("episodes.csv"))
    );
    let run_json = |r: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(r.join("run.json")).unwrap()).unwrap()
    };
    assert_eq!(run_json(&all)["best"], run_json(&skip)["best"]);
    assert_eq!(run_json(&all)["best"]["score"]["misses"], 0);
    let ra = trainer::study::read_evals(&all.join("evals.csv")).unwrap();
    let rs = trainer::study::read_evals(&skip.join("evals.csv")).unwrap();
    assert_eq!(ra.len(), rs.len());
    // The loaded policy's own flights (no gradient step yet) set a best
    // perfect on the validation set and within the tolerance at once.
    assert!(
        rs[0].lands_within(0.1, 1.0) && rs[0].val_within_1_5deg == 4,
        "{:?}",
        rs[0]
    );
    let mut skipped = 0;
    for (a, b) in ra.iter().zip(&rs) {
        assert_eq!(
            (a.episode, &a.outcome, a.x_t, a.theta_t_deg, a.t, a.e),
            (b.episode, &b.outcome, b.x_t, b.theta_t_deg, b.t, b.e)
        );
        assert_eq!(a.val_flights, 4);
        // From then on the validation flights are flown exactly where the
        // origin flight is within the tolerance, and give the same counts.
        assert_eq!(b.val_flights > 0, b.lands_within(0.1, 1.0), "{b:?}");
        if b.val_flights == 0 {
            skipped += 1;
        } else {
            assert_eq!(
                (
                    a.val_within_1_5deg,
                    a.val_within_0_1_1deg,
                    a.val_mean_t.to_bits()
                ),
                (
                    b.val_within_1_5deg,
                    b.val_within_0_1_1deg,
                    b.val_mean_t.to_bits()
                )
            );
        }
    }
    assert!(skipped > 0, "no evaluation skipped its validation flights");
    assert_eq!(run_json(&skip)["perfect_since"], rs[0].episode);
    // Resumed halfway, the same rows (the wall-clock aside) and network.
    let half = train("half", "3000", &[]);
    let o = glider(&[
        "train",
        "--resume",
        &s(&half),
        "--steps",
        "6000",
        "--out",
        &s(&half.join("p.policy")),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rh = trainer::study::read_evals(&half.join("evals.csv")).unwrap();
    let no_wall = |v: &[trainer::study::EvalRow]| {
        v.iter()
            .map(|r| {
                let mut r = r.clone();
                r.wall_s = 0.0;
                format!("{r:?}")
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(no_wall(&rs), no_wall(&rh));
    assert_eq!(read(skip.join("p.policy")), read(half.join("p.policy")));
    std::fs::remove_dir_all(&d).ok();
}

/// `--select-origin-precise` asks the origin flight for the paper's 0.01 and
/// 0.5°: run.json records it, the best network's origin flight lands there,
/// no network that also does and perches from every validation start has a
/// lower validation mean T, and once such a best exists the validation
/// flights are flown exactly where the origin flight lands at that
/// precision (a network that lands only within 0.1 and 1° cannot replace it).
#[test]
fn select_origin_precise_keeps_an_origin_flight_at_the_papers_precision() {
    let d = tmp("origin-precise");
    let cfg = d.join("t.toml");
    std::fs::write(
        &cfg,
        "hidden = [64, 64, 64]\nbatch_size = 16\nwarmup_steps = 1024\nmemory_size = 4096\nvalidation_starts = 4\nthreads = 1\nlearning_rate = 0.0003\ngamma = 1.0\nprecision_weight = 5.0\n",
    )
    .unwrap();
    // Lands within 0.0024 and 0.012° from the origin.
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../results/optimum/attempts/time-g1-precision/time-g1.policy");
    let run = d.join("run");
    let o = glider(&[
        "train",
        "--config",
        &s(&cfg),
        "--seed",
        "3",
        "--init-policy",
        &s(&src),
        "--eval-every",
        "1",
        "--keep-best",
        "--select-origin-precise",
        "--steps",
        "8000",
        "--run-dir",
        &s(&run),
        "--out",
        &s(&run.join("p.policy")),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["select_origin_precise"], true);
    assert_eq!(info["best"]["score"]["origin"], 0);
    let rows = trainer::study::read_evals(&run.join("evals.csv")).unwrap();
    let precise = |r: &trainer::study::EvalRow| r.lands_within(0.01, 0.5);
    assert!(
        precise(&rows[0]) && rows[0].val_within_1_5deg == 4,
        "{:?}",
        rows[0]
    );
    let best = rows
        .iter()
        .find(|r| Some(r.episode) == info["best"]["episode"].as_u64())
        .unwrap();
    assert!(precise(best), "{best:?}");
    let loose = rows
        .iter()
        .filter(|r| r.lands_within(0.1, 1.0) && !precise(r))
        .count();
    assert!(
        loose > 0,
        "no network left the paper's precision: the test shows nothing"
    );
    for r in &rows[1..] {
        assert_eq!(r.val_flights > 0, precise(r), "{r:?}");
        if r.val_within_1_5deg == 4 {
            assert!(r.val_mean_t >= best.val_mean_t, "{r:?} beats {best:?}");
        }
    }
    // A resume keeps the selection and may not change it.
    let o = glider(&["train", "--resume", &s(&run), "--select-origin-precise"]);
    assert_eq!(o.status.code(), Some(2));
    std::fs::remove_dir_all(&d).ok();
}

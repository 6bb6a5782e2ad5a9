//! `glider robustness`: the noise draw, equality with `glider eval`,
//! thread-count determinism, and clear refusals of bad input.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::Command;
use trainer::common::randomize::lognormal_factor;
use trainer::flight::eval::{fly, read_policy, Precision};
use trainer::robustness::{run, Condition, StartSet, Study};

fn policy() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../policies/time-b0.1-r200.policy")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-robust-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn lognormal_factor_has_mean_one_and_std_sigma() {
    let n = 100_000;
    for (k, sigma) in [0.1f64, 0.2, 0.4].into_iter().enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(77 + k as u64);
        let xs: Vec<f64> = (0..n).map(|_| lognormal_factor(&mut rng, sigma)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        // Mean: 5 standard errors (σ/√n). Std: 2% (its standard error is
        // below 0.4% at σ = 0.4 for a log-normal's kurtosis).
        let tol = 5.0 * sigma / (n as f64).sqrt();
        assert!((mean - 1.0).abs() < tol, "σ = {sigma}: mean {mean}");
        assert!((sd / sigma - 1.0).abs() < 0.02, "σ = {sigma}: sd {sd}");
        assert!(xs.iter().all(|&x| x > 0.0));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    assert_eq!(lognormal_factor(&mut rng, 0.0), 1.0);
}

fn study(
    conditions: Vec<Condition>,
    flights: u64,
    starts: StartSet,
    precision: Precision,
) -> Study {
    Study {
        conditions,
        flights,
        starts,
        seed: 99,
        precision,
    }
}

#[test]
fn nominal_origin_flights_are_glider_eval_bit_for_bit() {
    let bytes = read_policy(&policy()).unwrap();
    for precision in [Precision::F64, Precision::F32] {
        let s = study(
            vec![Condition::model_noise(0.0)],
            3,
            StartSet::Fixed(vec![glider_core::origin_start()]),
            precision,
        );
        let r = run(bytes.as_bytes(), &s, &|| {}).unwrap();
        let e = fly(bytes.as_bytes(), 0.0, 0.0, precision).unwrap();
        assert_eq!(r.flights.len(), 3);
        for f in &r.flights {
            assert_eq!(f.x_t.to_bits(), e.x_t.to_bits(), "{precision:?}");
            assert_eq!(f.theta_t_deg.to_bits(), e.theta_t_deg.to_bits());
            assert_eq!(f.t.to_bits(), e.t.to_bits());
            assert_eq!(f.e.to_bits(), e.e.to_bits());
            assert_eq!(f.outcome, e.outcome);
        }
        // The nominal path has one point per interval start and the end.
        assert_eq!(r.nominal_paths[0].len(), e.rows.len());
    }
}

#[test]
fn flights_do_not_depend_on_the_thread_count() {
    let bytes = read_policy(&policy()).unwrap();
    let conditions = vec![
        Condition::model_noise(0.2),
        Condition {
            name: "obs-noise=0.05".into(),
            obs_noise: 0.05,
            ..Condition::model_noise(0.0)
        },
        Condition {
            name: "delay=1".into(),
            delay: 1,
            ..Condition::model_noise(0.0)
        },
        Condition {
            name: "quantize=4".into(),
            quantize_bits: 4,
            ..Condition::model_noise(0.0)
        },
    ];
    let s = study(conditions, 6, StartSet::Train, Precision::F32);
    let with = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run(bytes.as_bytes(), &s, &|| {}).unwrap())
    };
    let (one, two) = (with(1), with(2));
    assert_eq!(one.flights, two.flights);
    assert_eq!(one.envelopes, two.envelopes);
    // The draws are real: ξ differ between flights, starts too.
    let f = &one.flights;
    assert_ne!(f[0].xi_a, f[1].xi_a);
    assert_ne!(f[0].x0, f[1].x0);
    // Every disturbance changes the flight from the same start.
    let nominal = run(
        bytes.as_bytes(),
        &study(
            vec![Condition::model_noise(0.0)],
            1,
            StartSet::Fixed(vec![glider_core::origin_start()]),
            Precision::F32,
        ),
        &|| {},
    )
    .unwrap();
    for c in s.conditions.iter().skip(1) {
        let r = run(
            bytes.as_bytes(),
            &study(
                vec![c.clone()],
                1,
                StartSet::Fixed(vec![glider_core::origin_start()]),
                Precision::F32,
            ),
            &|| {},
        )
        .unwrap();
        assert_ne!(r.flights[0].x_t, nominal.flights[0].x_t, "{}", c.name);
    }
}

fn glider(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_glider"))
        .arg("robustness")
        .args(args)
        .output()
        .unwrap()
}

fn assert_refused(args: &[&str], out: &Path, needle: &str) {
    let o = glider(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    assert!(err.starts_with("error:"), "{err}");
    assert!(err.contains(needle), "{args:?}: {err} lacks {needle:?}");
    assert!(!out.exists(), "{args:?} left {}", out.display());
}

#[test]
fn bad_input_is_refused_before_anything_is_written() {
    let p = policy();
    let p = p.to_str().unwrap();
    let out = tmp("never");
    let o = out.to_str().unwrap();
    assert_refused(
        &["--policy", p, "--sigma", "-0.1", "--out", o],
        &out,
        "sigma",
    );
    assert_refused(
        &["--policy", p, "--sigma", "NaN", "--out", o],
        &out,
        "sigma",
    );
    assert_refused(
        &["--policy", p, "--flights", "0", "--out", o],
        &out,
        "flights",
    );
    assert_refused(
        &["--policy", p, "--threads", "0", "--out", o],
        &out,
        "threads",
    );
    assert_refused(
        &["--policy", p, "--quantize", "1", "--out", o],
        &out,
        "quantize",
    );
    let missing = tmp("no-such-starts.csv");
    assert_refused(
        &[
            "--policy",
            p,
            "--starts",
            missing.to_str().unwrap(),
            "--out",
            o,
        ],
        &out,
        "start file",
    );
    let below = tmp("below.csv");
    std::fs::write(&below, "x,y,theta,u,v,w\n0,0,0,0,0,0\n10,-55,0,0,0,0\n").unwrap();
    assert_refused(
        &[
            "--policy",
            p,
            "--starts",
            below.to_str().unwrap(),
            "--out",
            o,
        ],
        &out,
        "start 1",
    );
    let fifo = tmp("starts.fifo");
    let _ = std::fs::remove_file(&fifo);
    if Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        assert_refused(
            &[
                "--policy",
                p,
                "--starts",
                fifo.to_str().unwrap(),
                "--out",
                o,
            ],
            &out,
            "not a regular file",
        );
    }
    let bad_policy = tmp("bad.policy");
    std::fs::write(&bad_policy, b"not a policy").unwrap();
    assert_refused(
        &["--policy", bad_policy.to_str().unwrap(), "--out", o],
        &out,
        "policy",
    );
}

#[test]
fn cli_writes_every_output() {
    let out = tmp("ok");
    let _ = std::fs::remove_dir_all(&out);
    let starts = tmp("starts.csv");
    std::fs::write(&starts, "x,y,theta,u,v,w\n0,0,0,0,0,0\n-10,0,0.5,0,0,0\n").unwrap();
    let o = glider(&[
        "--policy",
        policy().to_str().unwrap(),
        "--sigma",
        "0,0.1",
        "--flights",
        "4",
        "--starts",
        starts.to_str().unwrap(),
        "--delay",
        "1",
        "--threads",
        "2",
        "--png",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "flights.csv",
        "summary.json",
        "summary.md",
        "envelopes.svg",
        "starts.svg",
        "landings.svg",
        "envelopes.png",
        "starts.png",
        "landings.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("flights.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 4);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let conds = summary["conditions"].as_array().unwrap();
    assert_eq!(conds.len(), 3);
    // The nominal condition from both starts (the origin, and the edge of
    // the training range x0 ∈ [−10, 10]; the committed policy of issue 20
    // lands 1.5 short from x0 = −20) lands near the target.
    assert_eq!(conds[0]["x_within_1"].as_f64(), Some(1.0));
    assert_eq!(conds[2]["condition"]["name"], "delay=1");
    // The starts figure holds one trajectory per distinct start.
    let svg = std::fs::read_to_string(out.join("starts.svg")).unwrap();
    assert!(svg.matches("<polyline").count() >= 2);
    // A second run into the same, now full, directory is refused.
    let again = glider(&[
        "--policy",
        policy().to_str().unwrap(),
        "--flights",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(2));
    assert!(out.join("flights.csv").is_file());
}

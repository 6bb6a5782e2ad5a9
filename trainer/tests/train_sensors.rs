//! `glider train --sensors FILE.toml`: training with the state estimator in
//! the loop — deterministic, recorded in the run and kept by a resume,
//! different from training on the true state, and a bad file refused.

mod common;
use common::{glider, snapshot, stderr, tmp, TINY};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// [`TINY`] with 4 validation starts, so that the evaluations fly from the
/// sensors too.
fn config(dir: &Path) -> PathBuf {
    let p = dir.join("tiny.toml");
    let text = TINY.replace("validation_starts = 0", "validation_starts = 4");
    std::fs::write(&p, text).unwrap();
    p
}

fn train(dir: &Path, name: &str, sensors: Option<&str>, steps: &str) -> (PathBuf, PathBuf) {
    let cfg = config(dir);
    let run = dir.join(name);
    // The same file name for every run: the policy file records it.
    let out = dir.join(format!("{name}-out")).join("p.policy");
    let mut args = vec![
        "train".to_string(),
        "--config".into(),
        s(&cfg),
        "--steps".into(),
        steps.into(),
        "--eval-every".into(),
        "2".into(),
        "--run-dir".into(),
        s(&run),
        "--out".into(),
        s(&out),
    ];
    if let Some(f) = sensors {
        args.push("--sensors".into());
        args.push(s(&root().join(f)));
    }
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = glider(&a);
    assert!(o.status.success(), "{}", stderr(&o));
    (run, out)
}

#[test]
fn a_sensor_run_is_deterministic_kept_by_resume_and_not_the_true_state_run() {
    let dir = tmp("train-sensors");
    let nominal = Some("configs/sensors/nominal.toml");
    let (run_a, a) = train(&dir, "a", nominal, "3000");
    let (_, b) = train(&dir, "b", nominal, "3000");
    let (_, plain) = train(&dir, "plain", None, "3000");
    let bytes = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(bytes(&a), bytes(&b), "same seed and sensors, same bits");
    assert_ne!(
        bytes(&a),
        bytes(&plain),
        "the estimator changes what is learnt"
    );

    // The run records its sensor set; the report names it and the flight
    // from the origin fed the estimate.
    let info: serde_json::Value = serde_json::from_slice(&bytes(&run_a.join("run.json"))).unwrap();
    assert_eq!(info["sensors"]["fix_period"], 4, "{info}");
    let report: serde_json::Value =
        serde_json::from_slice(&bytes(&a.with_extension("json"))).unwrap();
    assert_eq!(report["sensors"]["fix_noise"], 0.2);
    assert!(report["eval_sensors"]["x_t"].is_number(), "{report}");
    // The config itself does not carry it (config.toml is a run's without).
    let toml = std::fs::read_to_string(run_a.join("config.toml")).unwrap();
    assert!(!toml.contains("sensors"), "{toml}");

    // Stopped early and resumed, the run keeps flying from its sensors:
    // the same bits as the uninterrupted run.
    let (run_c, c) = train(&dir, "c", nominal, "1500");
    let o = glider(&["train", "--resume", &s(&run_c), "--steps", "3000"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        bytes(&c),
        bytes(&a),
        "a resumed sensor run is the uninterrupted one"
    );
}

#[test]
fn a_bad_sensor_file_is_refused_before_anything_is_written() {
    let dir = tmp("train-sensors-bad");
    let cfg = config(&dir);
    std::fs::write(dir.join("bad.toml"), "gyro_noise = -1.0\n").unwrap();
    std::fs::write(
        dir.join("neg.toml"),
        "gyro_noise = -1.0\ngyro_bias_walk = 0.0\ngyro_bias_init = 0.0\naccel_noise = 0.1\n\
         fix_noise = 0.1\nfix_period = 2\n",
    )
    .unwrap();
    let before = snapshot(&dir);
    for (file, says) in [
        ("bad.toml", "does not parse"),
        ("neg.toml", "gyro_noise must be in (0, 10]"),
        ("missing.toml", "missing.toml"),
    ] {
        let o = glider(&[
            "train",
            "--config",
            &s(&cfg),
            "--sensors",
            &s(&dir.join(file)),
            "--run-dir",
            &s(&dir.join("run")),
            "--out",
            &s(&dir.join("p.policy")),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{file}: {err}");
        assert!(
            err.starts_with("error:") && err.contains(says),
            "{file}: {err}"
        );
    }
    assert_eq!(snapshot(&dir), before, "a refused run writes nothing");
}

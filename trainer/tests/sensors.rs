//! `glider robustness --sensors FILE.toml`: flights from the sensor model,
//! fed raw or through the estimator, and the refusal of bad files.

use std::path::PathBuf;
use std::process::Command;
use trainer::flight::eval::{read_policy, Precision};
use trainer::robustness::report::summarise;
use trainer::robustness::sensors::{Feed, SensorCondition, SensorSpec};
use trainer::robustness::{run, Condition, StartSet, Study};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-sensors-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn condition(feed: Feed) -> Condition {
    let file = root().join("configs/sensors/nominal.toml");
    Condition {
        name: format!("sensors=nominal/{}", feed.short()),
        sensors: Some(SensorCondition {
            file: file.display().to_string(),
            spec: SensorSpec::load(&file).unwrap(),
            feed,
        }),
        ..Condition::model_noise(0.0)
    }
}

/// 40 flights from training starts at the nominal sensor set: with the
/// estimator the time policy lands within 1 and perches within 5° in at
/// least 36; on the raw readings in at most 20 (measured over 1000 flights
/// in results/estimation: 100 % and 1 %). The flights are the same on 1 and
/// 2 threads.
#[test]
fn the_estimator_flies_where_raw_readings_do_not() {
    let bytes = read_policy(&root().join("policies/time-b0.1-r200.policy")).unwrap();
    let study = Study {
        conditions: vec![condition(Feed::Raw), condition(Feed::Estimator)],
        flights: 40,
        starts: StartSet::Train,
        seed: 1_000_003,
        precision: Precision::F64,
    };
    let fly = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run(bytes.as_bytes(), &study, &|| {}).unwrap())
    };
    let r = fly(2);
    assert_eq!(r.flights, fly(1).flights);
    let raw = summarise(0, &study.conditions[0], &r.flights);
    let ekf = summarise(1, &study.conditions[1], &r.flights);
    assert!(
        ekf.both_1_and_5deg >= 0.9,
        "estimator: {}",
        ekf.both_1_and_5deg
    );
    assert!(raw.both_1_and_5deg <= 0.5, "raw: {}", raw.both_1_and_5deg);
}

/// A bad `--sensors` file: one `error:` line naming it, exit code 2, and
/// no output directory.
#[test]
fn a_bad_sensor_file_is_one_error_line_and_exit_2() {
    let nominal = std::fs::read_to_string(root().join("configs/sensors/nominal.toml")).unwrap();
    let cases = [
        (
            "unknown",
            format!("{nominal}\nbogus = 1\n"),
            "unknown field `bogus`",
        ),
        (
            "negative",
            nominal.replace("fix_noise = 0.2", "fix_noise = -0.2"),
            "fix_noise",
        ),
        (
            "missing",
            "gyro_noise = 1e-4\n".to_string(),
            "missing field",
        ),
        ("notoml", "gyro_noise = = 1\n".to_string(), "does not parse"),
        (
            "nan",
            nominal.replace("accel_noise = 2.5e-3", "accel_noise = nan"),
            "accel_noise",
        ),
    ];
    for (name, text, want) in cases {
        let file = tmp(&format!("{name}.toml"));
        std::fs::write(&file, text).unwrap();
        let out = tmp(&format!("out-{name}"));
        let o = Command::new(env!("CARGO_BIN_EXE_glider"))
            .args(["robustness", "--flights", "2", "--policy"])
            .arg(root().join("policies/time-b0.1-r200.policy"))
            .arg("--sensors")
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{name}: {err}");
        assert!(lines[0].starts_with("error: "), "{name}: {err}");
        assert!(lines[0].contains(want), "{name}: {err}");
        assert!(
            lines[0].contains(&*file.display().to_string()),
            "{name}: {err}"
        );
        assert!(!out.exists(), "{name}: wrote {}", out.display());
    }
}

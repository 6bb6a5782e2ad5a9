//! `glider simulate`: CSV contract, summary line, clear errors.

use std::path::PathBuf;
use std::process::Command;

fn glider() -> Command {
    Command::new(env!("CARGO_BIN_EXE_glider"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../glider-core/tests/data/golden")
        .join(name)
}

#[test]
fn passive_flight_csv_matches_golden() {
    let out = tmp("passive.csv");
    let o = glider()
        .args([
            "simulate", "--beta", "0.1", "--rho", "200", "--theta0", "0.1", "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let line = String::from_utf8(o.stdout).unwrap();
    assert!(line.starts_with("outcome=landed T=60.151955"), "{line}");
    let csv = std::fs::read_to_string(&out).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "t,x,y,theta,u,v,w,tau");
    let ours: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let gold: Vec<Vec<f64>> = std::fs::read_to_string(golden("passive_b0.1_r200_theta0_0.1.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(ours.len(), gold.len());
    for (a, b) in ours.iter().zip(&gold) {
        assert_eq!(a.len(), 8);
        for i in 0..7 {
            assert!((a[i] - b[i]).abs() < 1e-6, "{a:?} vs {b:?}");
        }
        assert_eq!(a[7], 0.0);
    }
}

#[test]
fn torques_file_schedule_and_f32() {
    let f = tmp("taus.txt");
    std::fs::write(&f, "0.5\n-0.5\n\n# comment\n0.25\n").unwrap();
    let out = tmp("sched.csv");
    let o = glider()
        .args(["simulate", "--precision", "f32", "--torques"])
        .arg(&f)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(&out).unwrap();
    let taus: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(&taus[..4], &[0.5, -0.5, 0.25, 0.25]);
    assert!(taus[4..].iter().all(|&t| t == 0.25));
    let t: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    for (k, tk) in t[..t.len() - 1].iter().enumerate() {
        assert_eq!(*tk, 0.5 * k as f64);
    }
    assert!(t[t.len() - 1] > t[t.len() - 2] && t[t.len() - 1] <= t[t.len() - 2] + 0.5);
}

fn fails_with(args: &[&str], msg: &str) {
    let out = tmp(&format!("bad-{}.csv", msg.len()));
    let _ = std::fs::remove_file(&out);
    let o = glider().args(args).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{args:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(msg), "{args:?}: {err}");
    assert!(!out.exists(), "partial CSV left behind");
}

#[test]
fn bad_arguments_give_one_clear_error_and_no_csv() {
    fails_with(
        &["simulate", "--beta", "0"],
        "invalid beta = 0: must be positive",
    );
    fails_with(
        &["simulate", "--beta", "2"],
        "invalid beta = 2: must lie in (0, 1]",
    );
    fails_with(
        &["simulate", "--rho", "-1"],
        "invalid rho* = -1: must be positive",
    );
    fails_with(&["simulate", "--substeps", "0"], "invalid substeps = 0");
    fails_with(
        &["simulate", "--torques", "/nonexistent/t.txt"],
        "cannot read torques file /nonexistent/t.txt",
    );
    let f = tmp("bad7.txt");
    std::fs::write(&f, "0\n0\n0\n0\n0\n0\nzero\n0\n").unwrap();
    let path = f.to_str().unwrap().to_string();
    fails_with(
        &["simulate", "--torques", &path],
        "line 7: \"zero\" is not a finite number",
    );
    fails_with(
        &["simulate", "--torque", "nan"],
        "torque NaN is not a finite number",
    );
}

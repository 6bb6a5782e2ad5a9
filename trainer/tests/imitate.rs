//! `glider imitate`: a committed `glider oc` solution (results/oc/energy)
//! replayed through the training simulation lands where the solver says,
//! the fit is deterministic and learns it, and bad demonstrations are
//! refused with nothing written.

mod common;
use common::{glider, snapshot, stderr, tmp};
use std::path::{Path, PathBuf};
use trainer::algos::racer::Config;
use trainer::imitate::{fit, load_demo, ImitateConfig, ImitateError};

/// The energy optimum of (0.1, 200) from the origin, as `glider oc` wrote it.
fn energy_optimum() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../results/oc/energy")
}

fn energy_config() -> Config {
    let mut c = Config::default();
    c.shared.objective = glider_core::Objective::Energy;
    c
}

/// A copy of the committed solution in `dir` with `edit` applied to its
/// summary.json text.
fn edited_copy(dir: &Path, edit: impl Fn(&str) -> String) -> PathBuf {
    let src = energy_optimum();
    std::fs::create_dir_all(dir).unwrap();
    let s = std::fs::read_to_string(src.join("summary.json")).unwrap();
    std::fs::write(dir.join("summary.json"), edit(&s)).unwrap();
    std::fs::copy(src.join("torques.txt"), dir.join("torques.txt")).unwrap();
    dir.to_path_buf()
}

#[test]
fn the_replayed_optimum_lands_where_the_solver_says() {
    let d = load_demo(&energy_config(), &energy_optimum()).unwrap();
    let r = &d.replay;
    assert_eq!(r.outcome, "landed");
    assert!((r.x_t - 100.0).abs() < 1e-3, "x_T {}", r.x_t);
    assert!(
        (r.theta_t_deg - 45.0).abs() < 0.05,
        "theta_T {}",
        r.theta_t_deg
    );
    assert!(
        (r.e - r.oc_e).abs() < 1e-4 * r.oc_e,
        "E {} vs {}",
        r.e,
        r.oc_e
    );
    assert!((r.t - r.oc_t).abs() < 1e-3, "T {} vs {}", r.t, r.oc_t);
    assert_eq!(d.obs.len(), d.action.len());
    assert_eq!(d.obs.len(), r.steps);
    // a = atanh(τ): the first action squashes back to the first torque.
    let tau0: f64 = std::fs::read_to_string(energy_optimum().join("torques.txt"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((policy_runtime::squash(d.action[0]) as f64 - tau0).abs() < 1e-6);
}

#[test]
fn the_fit_learns_the_demonstration_and_repeats_its_bits() {
    let demo = load_demo(&energy_config(), &energy_optimum()).unwrap();
    let settings = ImitateConfig {
        epochs: 200,
        ..ImitateConfig::default()
    };
    let a = fit(std::slice::from_ref(&demo), &[16, 16], &settings, |_, _| {}).unwrap();
    let b = fit(std::slice::from_ref(&demo), &[16, 16], &settings, |_, _| {}).unwrap();
    assert_eq!(a.net.params, b.net.params, "same seed, same bits");
    assert_eq!(a.loss.len(), 200);
    let (first, last) = (a.loss[0], *a.loss.last().unwrap());
    assert!(last < first / 10.0, "mse {first} -> {last}");
    let c = fit(
        std::slice::from_ref(&demo),
        &[16, 16],
        &ImitateConfig {
            seed: 2,
            ..settings.clone()
        },
        |_, _| {},
    )
    .unwrap();
    assert_ne!(a.net.params, c.net.params, "another seed, other weights");
}

#[test]
fn demonstrations_of_another_problem_are_refused() {
    let d = tmp("imitate-refused");
    let time = Config::default();
    let e = load_demo(&time, &energy_optimum()).unwrap_err();
    assert!(matches!(e, ImitateError::Mismatch { .. }), "{e}");
    assert!(e.to_string().contains("energy task"), "{e}");

    let body = edited_copy(&d.join("body"), |s| {
        s.replace("\"beta\": 0.1", "\"beta\": 0.2")
    });
    let e = load_demo(&energy_config(), &body).unwrap_err();
    assert!(e.to_string().contains("beta 0.2"), "{e}");

    let failed = edited_copy(&d.join("failed"), |s| {
        s.replace("Solve_Succeeded", "Maximum_Iterations_Exceeded")
    });
    let e = load_demo(&energy_config(), &failed).unwrap_err();
    assert!(e.to_string().contains("did not converge"), "{e}");

    let bad = edited_copy(&d.join("bad-torque"), |s| s.to_string());
    std::fs::write(bad.join("torques.txt"), "0.1\nabc\n").unwrap();
    let e = load_demo(&energy_config(), &bad).unwrap_err();
    assert!(e.to_string().contains("line 2"), "{e}");
    std::fs::write(bad.join("torques.txt"), "0.1\n1.5\n").unwrap();
    let e = load_demo(&energy_config(), &bad).unwrap_err();
    assert!(
        e.to_string().contains("torque 2 (1.5) is outside [-1, 1]"),
        "{e}"
    );
}

#[test]
fn the_command_writes_a_policy_that_flies_and_refuses_to_overwrite() {
    let d = tmp("imitate-cli");
    let cfg = d.join("energy.toml");
    std::fs::write(&cfg, "objective = \"energy\"\nhidden = [16, 16]\n").unwrap();
    let out = d.join("bc.policy");
    let demo = energy_optimum();
    let args = [
        "imitate",
        "--demos",
        demo.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--epochs",
        "20",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = glider(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("bc.json")).unwrap()).unwrap();
    assert_eq!(report["demos"].as_array().unwrap().len(), 1);
    assert_eq!(report["validation"]["flights"], 32);
    let o = glider(&["eval", "--policy", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));

    // Run again: both outputs exist, nothing is replaced.
    let before = snapshot(&d);
    let o = glider(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(before, snapshot(&d));

    // A directory with no solution in it.
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = glider(&[
        "imitate",
        "--demos",
        empty.to_str().unwrap(),
        "--out",
        d.join("other.policy").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("neither a glider oc solution"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("other.policy").exists());
}

//! The committed training configs (`configs/*.toml`, the presets the README
//! names, and `results/speed/configs/*.toml`, the studies' reproduce lines):
//! each one `glider train` accepts, and the run it starts records every
//! field the file sets with the file's value (so a typo or a renamed field
//! would be refused or lost, not silently ignored).
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tomls(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

fn table(path: &Path) -> toml::Table {
    let text = std::fs::read_to_string(path).unwrap();
    text.parse()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Whether the run's value `run` is the file's `file` (integers exactly,
/// floats to f32 precision: some fields are f32 and are written back
/// widened).
fn same(file: &toml::Value, run: &toml::Value) -> bool {
    let num = |v: &toml::Value| match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    };
    match (file, run) {
        (toml::Value::Integer(a), toml::Value::Integer(b)) => a == b,
        _ => match (num(file), num(run)) {
            (Some(a), Some(b)) => (a - b).abs() <= 1e-6 * a.abs().max(1e-30),
            _ => file == run,
        },
    }
}

fn check(path: &Path, scratch: &Path) {
    let name = path.file_stem().unwrap().to_string_lossy().into_owned();
    let dir = scratch.join(&name);
    let out = dir.join("p.policy");
    let file = table(path);
    assert!(!file.is_empty(), "{} sets nothing", path.display());
    let warmup = file
        .get("warmup_steps")
        .and_then(|v| v.as_integer())
        .unwrap_or(trainer::algos::racer::Config::default().warmup_steps as i64);
    let steps = (warmup + 256).to_string();
    let o = Command::new(env!("CARGO_BIN_EXE_glider"))
        .args(["train", "--config"])
        .arg(path)
        .args(["--steps", &steps, "--out"])
        .arg(&out)
        .arg("--run-dir")
        .arg(&dir)
        .output()
        .expect("run glider");
    assert!(
        o.status.success(),
        "{}: {}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let run = table(&dir.join("config.toml"));
    for (key, value) in &file {
        let got = run
            .get(key)
            .unwrap_or_else(|| panic!("{}: {key} not in the run's config", path.display()));
        assert!(
            same(value, got),
            "{}: {key} = {value} in the file, {got} in the run",
            path.display()
        );
    }
    assert!(out.exists(), "{}: no policy written", path.display());
}

#[test]
fn every_committed_config_trains_with_what_it_sets() {
    let scratch = std::env::temp_dir().join(format!("glider-configs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let presets = tomls(&repo().join("configs"));
    let names: Vec<String> = presets
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for want in ["time-fast.toml", "energy-fast.toml"] {
        assert!(names.iter().any(|n| n == want), "configs/{want} missing");
    }
    let studies = tomls(&repo().join("results/speed/configs"));
    assert!(
        studies.len() >= 10,
        "results/speed/configs: {}",
        studies.len()
    );
    for p in presets.iter().chain(&studies) {
        check(p, &scratch);
    }
    let _ = std::fs::remove_dir_all(&scratch);
}

#[test]
fn the_presets_name_their_objective() {
    for (file, objective) in [("time-fast.toml", "time"), ("energy-fast.toml", "energy")] {
        let t = table(&repo().join("configs").join(file));
        assert_eq!(
            t.get("objective").and_then(|v| v.as_str()),
            Some(objective),
            "configs/{file}"
        );
    }
}

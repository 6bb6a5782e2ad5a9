//! The committed training configs (`configs/*.toml`, the presets the README
//! names, and `results/speed/configs/*.toml`, the studies' reproduce lines):
//! each one `glider train` accepts, and the run it starts records every
//! field the file sets with the file's value (so a typo or a renamed field
//! would be refused or lost, not silently ignored).
use glider_core::Objective;
use std::path::{Path, PathBuf};
use std::process::Command;
use trainer::algos::{naf, ppo, racer};
use trainer::common::Shared;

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
        .unwrap_or(trainer::algos::racer::Config::default().shared.warmup_steps as i64);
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

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Settings off their defaults in both parts of a config.
fn shared() -> Shared {
    Shared {
        objective: Objective::Energy,
        seed: 7,
        hidden: vec![8, 9],
        terminal_weight: Some(3.0),
        warmup_steps: 999,
        threads: 1,
        precision_width_theta: 1.5,
        ..Shared::default()
    }
}

/// The configs as checkpoints encode them and `config.toml` writes them
/// (FNV-1a 64 of the postcard bytes, with their length, and of the TOML
/// text): the values recorded with the flat configs from before `Shared`
/// was nested in them, so that checkpoints and run directories written
/// before still load, and the fields keep their order.
#[test]
fn configs_encode_and_write_as_the_flat_configs_did() {
    let racer = racer::Config {
        shared: shared(),
        gamma: Some(0.5),
        lockstep: true,
        ..racer::Config::default()
    };
    let naf = naf::Config {
        shared: shared(),
        polyak: 0.01,
        ..naf::Config::default()
    };
    let ppo = ppo::Config {
        shared: shared(),
        epochs: 3,
        ..ppo::Config::default()
    };
    let bytes = |b: Vec<u8>| (fnv1a(&b), b.len());
    let text = |t: String| fnv1a(t.as_bytes());
    for (name, got, want) in [
        (
            "racer",
            bytes(postcard::to_allocvec(&racer).unwrap()),
            (0xf60c_1029_c0ad_96a1, 193),
        ),
        (
            "racer default",
            bytes(postcard::to_allocvec(&racer::Config::default()).unwrap()),
            (0x5196_75e8_9fbe_5b7e, 178),
        ),
        (
            "naf",
            bytes(postcard::to_allocvec(&naf).unwrap()),
            (0x71f4_de76_7140_6c98, 135),
        ),
        (
            "naf default",
            bytes(postcard::to_allocvec(&naf::Config::default()).unwrap()),
            (0x6721_ff8f_72e9_b77a, 128),
        ),
        (
            "ppo",
            bytes(postcard::to_allocvec(&ppo).unwrap()),
            (0x6302_747b_af97_8d7a, 139),
        ),
        (
            "ppo default",
            bytes(postcard::to_allocvec(&ppo::Config::default()).unwrap()),
            (0x8da9_15b7_78ba_d33b, 132),
        ),
    ] {
        assert_eq!(got, want, "{name}: postcard bytes");
    }
    for (name, got, want) in [
        (
            "racer",
            text(toml::to_string(&racer).unwrap()),
            0xd77b_0000_ae79_7663,
        ),
        (
            "naf",
            text(toml::to_string(&naf).unwrap()),
            0xe343_a5cf_1307_82d5,
        ),
        (
            "ppo",
            text(toml::to_string(&ppo).unwrap()),
            0x2a8f_284d_2abb_e8b0,
        ),
    ] {
        assert_eq!(got, want, "{name}: config.toml text");
    }
    // Both ways back.
    let back: racer::Config =
        postcard::from_bytes(&postcard::to_allocvec(&racer).unwrap()).unwrap();
    assert_eq!(back, racer);
    let back: racer::Config = toml::from_str(&toml::to_string(&racer).unwrap()).unwrap();
    assert_eq!(back, racer);
    let back: ppo::Config = toml::from_str(&toml::to_string(&ppo).unwrap()).unwrap();
    assert_eq!(back, ppo);
    let back: naf::Config = postcard::from_bytes(&postcard::to_allocvec(&naf).unwrap()).unwrap();
    assert_eq!(back, naf);
}

/// A TOML table sets any of the fields, shared or not, flat; the rest keep
/// their defaults; a key that is no field is refused by name.
#[test]
fn a_flat_table_sets_either_part_and_an_unknown_key_is_named() {
    let c: racer::Config = toml::from_str("seed = 5\nbatch_size = 32\nhidden = [4]\n").unwrap();
    assert_eq!(
        (c.shared.seed, c.shared.hidden.clone(), c.batch_size),
        (5, vec![4], 32)
    );
    assert_eq!(
        c,
        racer::Config {
            shared: Shared {
                seed: 5,
                hidden: vec![4],
                ..Shared::default()
            },
            batch_size: 32,
            ..racer::Config::default()
        }
    );
    let e = toml::from_str::<racer::Config>("seed = 5\nbatch_sise = 32\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `batch_sise`"), "{e}");
    let e = toml::from_str::<ppo::Config>("polyak = 0.1\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `polyak`"), "{e}");
    let e = toml::from_str::<naf::Config>("seed = \"five\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("seed"), "{e}");
}

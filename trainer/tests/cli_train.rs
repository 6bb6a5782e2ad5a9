//! `glider train` / `glider eval` end to end: refusal of nonsense, resume of
//! a killed run equals the uninterrupted run bit for bit, the exported policy
//! and its evaluation JSON.
mod common;
use common::{glider, tmp};
use std::path::Path;

const TINY: &str = "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\ncheckpoint_every = 4\n";

fn write(path: &Path, text: &str) -> String {
    std::fs::write(path, text).unwrap();
    path.display().to_string()
}

/// `glider train --config CFG --steps STEPS --out OUT --run-dir DIR EXTRA…`,
/// which must succeed.
fn train_ok(cfg: &str, steps: &str, out: &str, run_dir: &str, extra: &[&str]) {
    let mut args = vec![
        "train",
        "--config",
        cfg,
        "--steps",
        steps,
        "--out",
        out,
        "--run-dir",
        run_dir,
    ];
    args.extend_from_slice(extra);
    let o = glider(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn refused(args: &[&str], needle: &str) {
    let o = glider(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: expected {needle:?} in {err}"
    );
}

#[test]
fn nonsense_is_refused_up_front() {
    let d = tmp("refuse");
    let out = d.join("p.policy").display().to_string();
    let lr = write(&d.join("lr.toml"), "learning_rate = -0.001\n");
    refused(&["train", "--config", &lr, "--out", &out], "learning_rate");
    let b = write(
        &d.join("b.toml"),
        "batch_size = 512\nmemory_size = 256\nwarmup_steps = 256\n",
    );
    refused(&["train", "--config", &b, "--out", &out], "batch_size");
    let u = write(&d.join("u.toml"), "learnign_rate = 0.1\n");
    refused(&["train", "--config", &u, "--out", &out], "unknown field");
    refused(
        &["train", "--objective", "distance", "--out", &out],
        "distance",
    );
    refused(&["train", "--rho", "-3", "--out", &out], "rho");
    for k in ["0", "-20", "nan", "1e5"] {
        let t = write(&d.join("k.toml"), &format!("terminal_weight = {k}\n"));
        refused(&["train", "--config", &t, "--out", &out], "terminal_weight");
        refused(
            &["train", "--terminal-weight", k, "--out", &out],
            "terminal_weight",
        );
    }
    for w in ["0", "-1", "inf", "1e4"] {
        let t = write(&d.join("w.toml"), &format!("cost_weight = {w}\n"));
        refused(&["train", "--config", &t, "--out", &out], "cost_weight");
        refused(&["train", "--cost-weight", w, "--out", &out], "cost_weight");
    }
    for k in ["0", "-5", "nan", "1e5"] {
        let t = write(&d.join("p.toml"), &format!("precision_weight = {k}\n"));
        refused(
            &["train", "--config", &t, "--out", &out],
            "precision_weight",
        );
        refused(
            &["train", "--precision-weight", k, "--out", &out],
            "precision_weight",
        );
    }
    for (field, v) in [
        ("precision_width_x", "0"),
        ("precision_width_x", "inf"),
        ("precision_width_theta", "-1"),
        ("precision_width_theta", "200"),
    ] {
        let t = write(&d.join("pw.toml"), &format!("{field} = {v}\n"));
        refused(&["train", "--config", &t, "--out", &out], field);
    }
    assert!(!Path::new(&out).exists());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn resume_of_a_killed_run_equals_the_uninterrupted_run() {
    let d = tmp("resume");
    let cfg = write(&d.join("tiny.toml"), TINY);
    std::fs::create_dir_all(d.join("a")).unwrap();
    std::fs::create_dir_all(d.join("b")).unwrap();
    // Same file name (the name is stored in the policy), different folders.
    let whole = d.join("a/p.policy").display().to_string();
    let whole_dir = d.join("whole").display().to_string();
    train_ok(&cfg, "3000", &whole, &whole_dir, &[]);
    // The run's config records the settings the objective chose.
    let recorded = std::fs::read_to_string(d.join("whole/config.toml")).unwrap();
    for line in ["gamma = 0.99", "memory_size = 4096", "threads = 2"] {
        assert!(recorded.lines().any(|l| l == line), "{line} in {recorded}");
    }

    // A run stopped early, with an episode written after its last checkpoint
    // (as a kill would leave it), then resumed.
    let part = d.join("b/p.policy").display().to_string();
    let part_dir = d.join("part");
    let pd = part_dir.display().to_string();
    let o = glider(&[
        "train",
        "--config",
        &cfg,
        "--steps",
        "1500",
        "--out",
        &part,
        "--run-dir",
        &pd,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = part_dir.join("episodes.csv");
    let mut text = std::fs::read_to_string(&csv).unwrap();
    let n = text.lines().count() - 1;
    text.push_str(&format!("{},1,2,3,4,5,6,landed\n", n + 1));
    std::fs::write(&csv, text).unwrap();
    let o = glider(&["train", "--resume", &pd, "--steps", "3000"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let a = std::fs::read(&whole).unwrap();
    let b = std::fs::read(&part).unwrap();
    assert!(
        a == b,
        "the resumed policy file differs from the uninterrupted one"
    );
    let ea = std::fs::read_to_string(d.join("whole/episodes.csv")).unwrap();
    let eb = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(ea, eb, "episode logs differ");

    // The evaluation JSON beside the policy and `glider eval` agree.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("a/p.json")).unwrap()).unwrap();
    let o = glider(&["eval", "--policy", &whole, "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in ["outcome", "x_t", "theta_t_deg", "t", "e"] {
        assert_eq!(json["eval_f64"][k], ev[k], "{k}");
    }
    let o = glider(&["eval", "--policy", &whole, "--precision", "f32", "--json"]);
    let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["eval_f32"]["x_t"], ev["x_t"]);
    std::fs::remove_dir_all(&d).ok();
}

/// `--init-policy`: the loaded actor flies exactly the source policy's
/// flight before any gradient step; a seed gives the same bits twice; a
/// network of other widths, a damaged file, an algorithm without the
/// feature and a resume are refused with one error.
#[test]
fn init_policy_starts_from_the_files_actor() {
    let d = tmp("init");
    let cfg = write(&d.join("tiny.toml"), TINY);
    let src = d.join("src.policy").display().to_string();
    let src_dir = d.join("src").display().to_string();
    train_ok(&cfg, "3000", &src, &src_dir, &[]);
    let src_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("src.json")).unwrap()).unwrap();
    let warm = |name: &str| {
        // The same file name (it is stored in the policy), other folders.
        std::fs::create_dir_all(d.join(name)).unwrap();
        let out = d.join(name).join("p.policy").display().to_string();
        let run = d.join(name).join("run").display().to_string();
        let extra = ["--seed", "7", "--eval-every", "1", "--init-policy", &src];
        train_ok(&cfg, "1500", &out, &run, &extra);
        std::fs::read(&out).unwrap()
    };
    let a = warm("w1");
    assert_eq!(a, warm("w2"), "same seed and init policy, same bits");
    // The first evaluation (after episode 1, inside the 512 warmup steps, no
    // gradient step yet) is the source policy's flight, bit for bit.
    let evals = std::fs::read_to_string(d.join("w1/run/evals.csv")).unwrap();
    let head: Vec<&str> = evals.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = evals.lines().nth(1).unwrap().split(',').collect();
    let col = |k: &str| row[head.iter().position(|h| *h == k).unwrap()];
    assert_eq!(col("episode"), "1");
    assert_eq!(col("grad_steps"), "0");
    for (csv, json) in [
        ("x_T", "x_t"),
        ("theta_T", "theta_t_deg"),
        ("T", "t"),
        ("E", "e"),
    ] {
        let got: f64 = col(csv).parse().unwrap();
        assert_eq!(
            got,
            src_json["eval_f64"][json].as_f64().unwrap(),
            "{csv} of the loaded actor"
        );
    }
    let run_json = std::fs::read_to_string(d.join("w1/run/run.json")).unwrap();
    assert!(run_json.contains("\"init_policy\""), "{run_json}");
    // Later gradient steps move it: the exported policy differs from the source.
    assert_ne!(a, std::fs::read(&src).unwrap());
    let out = d.join("x.policy").display().to_string();
    let wide = write(&d.join("wide.toml"), &TINY.replace("[8, 8]", "[8, 4]"));
    refused(
        &[
            "train",
            "--config",
            &wide,
            "--init-policy",
            &src,
            "--out",
            &out,
        ],
        "set `hidden` to match",
    );
    let junk = write(&d.join("junk.policy"), "not a policy");
    refused(
        &[
            "train",
            "--config",
            &cfg,
            "--init-policy",
            &junk,
            "--out",
            &out,
        ],
        "junk.policy",
    );
    refused(
        &[
            "train",
            "--algo",
            "ppo",
            "--init-policy",
            &src,
            "--out",
            &out,
        ],
        "cannot start from a policy file",
    );
    refused(
        &["train", "--resume", &src_dir, "--init-policy", &src],
        "--init-policy",
    );
    assert!(!Path::new(&out).exists());
    std::fs::remove_dir_all(&d).ok();
}

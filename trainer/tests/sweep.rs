//! Issue 13: `glider sweep` — plan contents and cell indexing, a killed cell
//! resuming to the uninterrupted cell's bits, collect on a directory with
//! missing and failed cells, bad input (the flight-pattern classifier:
//! `sweep_pattern.rs`; the fallbacks: `sweep_fallback.rs`; optimal control:
//! `sweep_oc.rs`).
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};
use trainer::sweep::plan::{Objective, Plan, PAPER_BETA, PAPER_RHO};

const TINY: &str = "hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\ncheckpoint_every = 1\n";

/// A fresh temporary directory, removed when the test passes (kept for a
/// look when it fails).
struct Tmp(PathBuf);

impl std::ops::Deref for Tmp {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Tmp {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn tmp(name: &str) -> Tmp {
    let d = std::env::temp_dir().join(format!("glider-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Tmp(d)
}

fn glider(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_glider"));
    c.args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_CPUS_PER_TASK")
        .env("GLIDER_SWEEP_NO_PROGRESS", "1");
    c
}

fn ok(args: &[&str]) -> String {
    let o = glider(args).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// One `error:` line, exit code 2, containing `needle`.
fn refused(o: Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].contains(needle), "expected {needle:?} in {err}");
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// `glider sweep plan --dir OTHER FLAG FILE` is refused naming `needle`,
/// and creates nothing.
fn plan_refused(other: &Path, flag: &str, file: &Path, needle: &str) {
    refused(
        glider(&["sweep", "plan", "--dir", &s(other), flag, &s(file)])
            .output()
            .unwrap(),
        needle,
    );
    assert!(!other.exists());
}

/// `dir/plan.toml` with `from` replaced by `to` fails to load, naming `needle`.
fn hand_edit_refused(dir: &Path, from: &str, to: &str, needle: &str) {
    let text = std::fs::read_to_string(dir.join("plan.toml")).unwrap();
    assert!(text.contains(from), "{from} in {text}");
    std::fs::write(dir.join("plan.toml"), text.replace(from, to)).unwrap();
    let e = Plan::load(dir).unwrap_err().to_string();
    assert!(e.contains(needle), "{e}");
}

/// A tiny plan in `dir`: time, β 0.1, the given ρ*, `steps` per cell.
fn tiny_plan(d: &Path, dir: &Path, rho: &str, steps: &str) {
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    ok(&[
        "sweep",
        "plan",
        "--dir",
        &s(dir),
        "--rho",
        rho,
        "--beta",
        "0.1",
        "--objectives",
        "time",
        "--steps",
        steps,
        "--config",
        &s(&cfg),
    ]);
}

#[test]
fn plan_contents_and_cell_indexing() {
    let d = tmp("plan");
    let dir = d.join("p");
    let out = ok(&[
        "sweep",
        "plan",
        "--dir",
        &s(&dir),
        "--rho",
        "25,50",
        "--beta",
        "0.1,0.2,0.4",
        "--objectives",
        "time,energy",
        "--seeds",
        "1,2",
        "--steps",
        "50000",
    ]);
    assert!(out.contains("24 cells"), "{out}");
    let plan = Plan::load(&dir).unwrap();
    assert_eq!(plan.cells.len(), 2 * 3 * 2 * 2);
    // Index = ((objective · 3 + β) · 2 + ρ*) · 2 + seed.
    for (o, obj) in [Objective::Time, Objective::Energy].iter().enumerate() {
        for (b, beta) in [0.1, 0.2, 0.4].iter().enumerate() {
            for (r, rho) in [25.0, 50.0].iter().enumerate() {
                for (k, seed) in [1u64, 2].iter().enumerate() {
                    let i = ((o * 3 + b) * 2 + r) * 2 + k;
                    let c = &plan.cells[i];
                    assert_eq!(
                        (c.index, c.objective, c.beta, c.rho, c.seed),
                        (i, *obj, *beta, *rho, *seed)
                    );
                    assert_eq!(c.run_dir, format!("cells/{}", c.name));
                    assert!(dir.join("cells").is_dir());
                }
            }
        }
    }
    let c = &plan.cells[17];
    assert_eq!(c.name, "017-energy-b0.2-r25-s2");
    let want: Vec<String> = [
        "train",
        "--objective",
        "energy",
        "--beta",
        "0.2",
        "--rho",
        "25",
        "--seed",
        "2",
        "--keep-best",
        "--run-dir",
        "cells/017-energy-b0.2-r25-s2",
        "--out",
        "cells/017-energy-b0.2-r25-s2/017-energy-b0.2-r25-s2.policy",
        "--steps",
        "50000",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    assert_eq!(c.args, want);
    // The same plan again is a no-op; another plan in the same directory is refused.
    assert!(ok(&[
        "sweep",
        "plan",
        "--dir",
        &s(&dir),
        "--rho",
        "25,50",
        "--beta",
        "0.1,0.2,0.4",
        "--seeds",
        "1,2",
        "--steps",
        "50000"
    ])
    .contains("unchanged"));
    refused(
        glider(&["sweep", "plan", "--dir", &s(&dir), "--steps", "50000"])
            .output()
            .unwrap(),
        "holds another plan",
    );
    // Defaults: the paper's grid, both objectives, seed 1: 60 cells.
    let paper = d.join("paper");
    assert!(ok(&["sweep", "plan", "--dir", &s(&paper)]).contains("60 cells"));
    let p = Plan::load(&paper).unwrap();
    assert_eq!(p.grid.rho, PAPER_RHO.to_vec());
    assert_eq!(p.grid.beta, PAPER_BETA.to_vec());
    assert_eq!(p.cells[59].name, "059-energy-b0.4-r800-s1");
    assert_eq!(p.cells[30].objective, Objective::Energy);
    assert!(p
        .cells
        .iter()
        .all(|c| !c.args.iter().any(|a| a == "--steps")));
}

#[test]
fn per_objective_configs() {
    let d = tmp("objcfg");
    let dir = d.join("p");
    let common = d.join("common.toml");
    let energy = d.join("energy.toml");
    std::fs::write(&common, "hidden = [16, 16]\n").unwrap();
    std::fs::write(&energy, "gamma = 0.99\nmemory_size = 131072\n").unwrap();
    let args = |extra: &[&str]| {
        let mut v = vec![
            "sweep".to_string(),
            "plan".into(),
            "--dir".into(),
            s(&dir),
            "--rho".into(),
            "100,200".into(),
            "--beta".into(),
            "0.1".into(),
            "--steps".into(),
            "50000".into(),
        ];
        v.extend(extra.iter().map(|a| a.to_string()));
        v
    };
    let energy_only = args(&["--energy-config", &s(&energy)]);
    let refs: Vec<&str> = energy_only.iter().map(String::as_str).collect();
    ok(&refs);
    let plan = Plan::load(&dir).unwrap();
    // The time cells train with the defaults, the energy cells with their copy.
    let config_of = |i: usize| {
        trainer::sweep::plan::flag_value(&plan.cells[i].args, "--config").map(str::to_string)
    };
    assert_eq!(plan.cells[1].objective, Objective::Time);
    assert_eq!(config_of(1), None);
    assert_eq!(plan.cells[2].objective, Objective::Energy);
    assert_eq!(config_of(2).as_deref(), Some("config-energy.toml"));
    assert_eq!(
        std::fs::read_to_string(dir.join("config-energy.toml")).unwrap(),
        "gamma = 0.99\nmemory_size = 131072\n"
    );
    assert!(!dir.join("config.toml").exists());
    assert!(ok(&refs).contains("unchanged"));
    // The same plan with another energy config is another plan.
    std::fs::write(&energy, "gamma = 0.98\n").unwrap();
    refused(glider(&refs).output().unwrap(), "holds another plan");
    // A common config for the rest: the time cells take it, the energy
    // cells keep their own.
    std::fs::remove_dir_all(&dir).unwrap();
    let both = args(&["--config", &s(&common), "--energy-config", &s(&energy)]);
    let refs: Vec<&str> = both.iter().map(String::as_str).collect();
    ok(&refs);
    let plan = Plan::load(&dir).unwrap();
    let config_of = |i: usize| {
        trainer::sweep::plan::flag_value(&plan.cells[i].args, "--config").map(str::to_string)
    };
    assert_eq!(config_of(0).as_deref(), Some("config.toml"));
    assert_eq!(config_of(3).as_deref(), Some("config-energy.toml"));
    // A bad per-objective config is refused before anything is written.
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "gamma = 2.0\n").unwrap();
    let other = d.join("q");
    plan_refused(&other, "--time-config", &bad, "bad.toml");
    // A hand-edited plan whose energy config leaves the sweep directory.
    hand_edit_refused(
        &dir,
        "energy_config = \"config-energy.toml\"",
        "energy_config = \"../energy.toml\"",
        "energy_config",
    );
}

/// `--init-policy`: the file is copied into the sweep directory, every
/// cell's fresh args name the copy and its resume args drop it; a file that
/// is not a policy is refused before anything is written; a hand-edited
/// path outside the directory is refused.
#[test]
fn init_policy_is_copied_and_passed_to_fresh_cells() {
    let d = tmp("init");
    let dir = d.join("p");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/time-b0.1-r100.policy");
    let args = [
        "sweep",
        "plan",
        "--dir",
        &s(&dir),
        "--rho",
        "400,800",
        "--beta",
        "0.2",
        "--objectives",
        "time",
        "--steps",
        "50000",
        "--init-policy",
        &s(&src),
    ];
    ok(&args);
    assert_eq!(
        std::fs::read(dir.join("init.policy")).unwrap(),
        std::fs::read(&src).unwrap()
    );
    let plan = Plan::load(&dir).unwrap();
    assert_eq!(plan.budget.init_policy.as_deref(), Some("init.policy"));
    for c in &plan.cells {
        assert_eq!(
            trainer::sweep::plan::flag_value(&c.args, "--init-policy"),
            Some("init.policy")
        );
        let resume = trainer::sweep::cell::resume_args(c);
        assert!(
            !resume
                .iter()
                .any(|a| a == "--init-policy" || a == "init.policy"),
            "{resume:?}"
        );
    }
    assert!(ok(&args).contains("unchanged"));
    let junk = d.join("junk.policy");
    std::fs::write(&junk, "not a policy").unwrap();
    let other = d.join("q");
    plan_refused(&other, "--init-policy", &junk, "junk.policy");
    hand_edit_refused(
        &dir,
        "init_policy = \"init.policy\"",
        "init_policy = \"/tmp/x.policy\"",
        "init_policy",
    );
}

#[test]
fn bad_input_is_one_error_line_and_exit_2() {
    let d = tmp("bad");
    let nowhere = d.join("nothing");
    let n = s(&nowhere);
    for (args, needle) in [
        (
            vec!["--objectives", "time,speed"],
            "unknown objective \"speed\"",
        ),
        (vec!["--rho", ""], "empty grid"),
        (vec!["--beta", "0.1,"], "empty value"),
        (vec!["--beta", "0.1,-1"], "finite and positive"),
        (vec!["--rho", "25,25"], "repeats"),
        (vec!["--steps", "100"], "warmup_steps"),
    ] {
        let mut a = vec!["sweep", "plan", "--dir", &n];
        a.extend(args);
        refused(glider(&a).output().unwrap(), needle);
        assert!(!nowhere.exists(), "{a:?} left {n} behind");
    }
    let bad_cfg = d.join("bad.toml");
    std::fs::write(&bad_cfg, "learnign_rate = 0.1\n").unwrap();
    refused(
        glider(&["sweep", "plan", "--dir", &n, "--config", &s(&bad_cfg)])
            .output()
            .unwrap(),
        "learnign_rate",
    );
    assert!(!nowhere.exists());

    let dir = d.join("p");
    tiny_plan(&d, &dir, "100,200", "2000");
    let dd = s(&dir);
    refused(
        glider(&["sweep", "cell", "--dir", &dd, "--index", "2"])
            .output()
            .unwrap(),
        "out of range",
    );
    refused(
        glider(&["sweep", "cell", "--dir", &dd]).output().unwrap(),
        "SLURM_ARRAY_TASK_ID",
    );
    refused(
        glider(&["sweep", "cell", "--dir", &dd])
            .env("SLURM_ARRAY_TASK_ID", "x")
            .output()
            .unwrap(),
        "SLURM_ARRAY_TASK_ID",
    );
    refused(
        glider(&["sweep", "run", "--dir", &dd, "--jobs", "0"])
            .output()
            .unwrap(),
        "--jobs",
    );
    refused(
        glider(&["sweep", "slurm", "--dir", &dd, "--time", "90:00"])
            .output()
            .unwrap(),
        "--time",
    );
    refused(
        glider(&["sweep", "collect", "--dir", &n]).output().unwrap(),
        "plan.toml",
    );
    // Hand-edited plans.
    let plan_toml = dir.join("plan.toml");
    let good = std::fs::read_to_string(&plan_toml).unwrap();
    for (edit, needle) in [
        ("this is not toml [[[".to_string(), "does not parse"),
        (
            good.replace("index = 1", "index = 7"),
            "index 7 is not its position 1",
        ),
        (
            good.replace("run_dir = \"cells/001", "run_dir = \"../001"),
            "run_dir",
        ),
        (
            good.replacen("\"--beta\", \"0.1\"", "\"--beta\", \"0.3\"", 1),
            "--beta 0.1",
        ),
        (good.replace("version = 1", "version = 9"), "version 9"),
        (
            good.replace("objective = \"time\"", "objective = \"speed\""),
            "does not parse",
        ),
        (
            good.replace("[grid]", "bogus = 1\n[grid]"),
            "does not parse",
        ),
    ] {
        std::fs::write(&plan_toml, &edit).unwrap();
        for sub in [
            &["sweep", "cell", "--dir", &dd, "--index", "0"][..],
            &["sweep", "run", "--dir", &dd],
            &["sweep", "collect", "--dir", &dd],
        ] {
            refused(glider(sub).output().unwrap(), needle);
        }
    }
    std::fs::write(&plan_toml, &good).unwrap();
    assert!(
        !dir.join("cells/000-time-b0.1-r100-s1").exists(),
        "a refused cell left its run directory"
    );
}

fn mtime(p: &Path) -> Option<SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

#[test]
fn a_killed_cell_resumes_to_the_bits_of_an_uninterrupted_one() {
    let d = tmp("kill");
    let steps = "120000";
    let (whole, killed) = (d.join("whole"), d.join("killed"));
    tiny_plan(&d, &whole, "200", steps);
    tiny_plan(&d, &killed, "200", steps);
    let name = "000-time-b0.1-r200-s1";
    let policy = |dir: &Path| dir.join(format!("cells/{name}/{name}.policy"));
    let cell = |dir: &Path| {
        let mut c = glider(&[
            "sweep",
            "cell",
            "--dir",
            &s(dir),
            "--index",
            "0",
            "--threads",
            "1",
        ]);
        c.stdout(Stdio::piped()).stderr(Stdio::piped());
        c
    };
    assert!(String::from_utf8_lossy(&cell(&whole).output().unwrap().stdout).contains("trained"));

    // Kill the runner (SIGKILL) twice after checkpoints have appeared; its
    // training dies with it.
    let ckpt = killed.join(format!("cells/{name}/checkpoint.bin"));
    let mut kills = 0;
    for _ in 0..2 {
        let t0 = mtime(&ckpt);
        let mut child = cell(&killed).spawn().unwrap();
        let began = Instant::now();
        loop {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            let m = mtime(&ckpt);
            if m.is_some() && m != t0 && began.elapsed() > Duration::from_millis(300) {
                child.kill().unwrap();
                kills += 1;
                break;
            }
            assert!(began.elapsed() < Duration::from_secs(60), "no checkpoint");
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = child.wait();
    }
    assert!(kills >= 1, "the cell finished before it could be killed");
    assert!(
        !policy(&killed).exists(),
        "killed before the end, yet a policy"
    );
    // Run it again (the dying training may hold the lock a moment longer).
    let began = Instant::now();
    let o = loop {
        let o = cell(&killed).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        if o.status.success()
            || !err.contains("another process")
            || began.elapsed() > Duration::from_secs(10)
        {
            break o;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("resumed and finished"),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        std::fs::read(policy(&whole)).unwrap(),
        std::fs::read(policy(&killed)).unwrap()
    );
    let csv = |dir: &Path| std::fs::read(dir.join(format!("cells/{name}/episodes.csv"))).unwrap();
    assert_eq!(csv(&whole), csv(&killed));
    // A finished cell is a no-op.
    let before = mtime(&policy(&killed));
    assert!(
        String::from_utf8_lossy(&cell(&killed).output().unwrap().stdout)
            .contains("already finished")
    );
    assert_eq!(before, mtime(&policy(&killed)));
}

#[test]
fn a_killed_local_run_resumes_and_the_slurm_scripts_are_an_afterok_array() {
    let d = tmp("run");
    let (whole, killed) = (d.join("whole"), d.join("killed"));
    tiny_plan(&d, &whole, "100,200", "120000");
    tiny_plan(&d, &killed, "100,200", "120000");
    let run = |dir: &Path| {
        glider(&[
            "sweep",
            "run",
            "--dir",
            &s(dir),
            "--jobs",
            "2",
            "--cores",
            "2",
            "--no-fallbacks",
        ])
    };
    ok(&[
        "sweep",
        "run",
        "--dir",
        &s(&whole),
        "--jobs",
        "2",
        "--cores",
        "2",
        "--no-fallbacks",
    ]);
    let names = ["000-time-b0.1-r100-s1", "001-time-b0.1-r200-s1"];
    let ckpts: Vec<PathBuf> = names
        .iter()
        .map(|n| killed.join(format!("cells/{n}/checkpoint.bin")))
        .collect();
    let mut child = run(&killed)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let began = Instant::now();
    while !ckpts.iter().all(|c| c.exists()) && child.try_wait().unwrap().is_none() {
        assert!(began.elapsed() < Duration::from_secs(60), "no checkpoints");
        std::thread::sleep(Duration::from_millis(5));
    }
    let was_running = child.try_wait().unwrap().is_none();
    child.kill().unwrap();
    let _ = child.wait();
    assert!(was_running, "the run finished before it could be killed");
    let began = Instant::now();
    let o = loop {
        let o = run(&killed).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        if o.status.success()
            || !err.contains("another process")
            || began.elapsed() > Duration::from_secs(10)
        {
            break o;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for n in names {
        let p = |dir: &Path| std::fs::read(dir.join(format!("cells/{n}/{n}.policy"))).unwrap();
        assert_eq!(p(&whole), p(&killed), "{n}");
        let log = std::fs::read_to_string(killed.join(format!("cells/{n}/train.log"))).unwrap();
        assert!(log.contains("(resumed)"), "{n} did not resume: {log}");
    }
    // Finished: nothing to run.
    assert!(
        ok(&["sweep", "run", "--dir", &s(&killed), "--no-fallbacks"])
            .contains("2 of 2 cells finished (0 this run)")
    );

    let out = ok(&[
        "sweep",
        "slurm",
        "--dir",
        &s(&whole),
        "--partition",
        "cpu",
        "--time",
        "00:30:00",
        "--cpus-per-task",
        "4",
        "--max-parallel",
        "1",
    ]);
    let sweep = std::fs::read_to_string(whole.join("sweep.sbatch")).unwrap();
    let collect = std::fs::read_to_string(whole.join("collect.sbatch")).unwrap();
    for want in [
        "#SBATCH --array=0-1%1\n",
        "#SBATCH --cpus-per-task=4\n",
        "#SBATCH --time=00:30:00\n",
        "#SBATCH --partition=cpu\n",
        "logs/sweep_%A_%a.out",
        "sweep cell --dir",
        "--requeue",
    ] {
        assert!(
            sweep.contains(want),
            "sweep.sbatch lacks {want:?}:\n{sweep}"
        );
    }
    assert!(collect.contains("sweep collect --dir"), "{collect}");
    assert!(whole.join("logs").is_dir());
    assert!(
        out.contains("jid=$(sbatch --parsable")
            && out.contains("fjid=$(sbatch --parsable --dependency=afterany:${jid%%;*}")
            && out.contains("sbatch --dependency=afterok:${fjid%%;*}"),
        "{out}"
    );
    let fb = std::fs::read_to_string(whole.join("fallback.sbatch")).unwrap();
    for want in [
        "sweep run --dir",
        "--jobs 1",
        "#SBATCH --time=1-00:00:00\n",
        "#SBATCH --cpus-per-task=4\n",
    ] {
        assert!(fb.contains(want), "fallback.sbatch lacks {want:?}:\n{fb}");
    }
    // The optimal control of the 2 time cells (2 problems; no energy
    // cell, so no bounded one): an array after the training, collect after it.
    let oc = std::fs::read_to_string(whole.join("oc.sbatch")).unwrap();
    for want in [
        "#SBATCH --array=0-1%1\n",
        "sweep oc --dir",
        "--index slurm",
        "logs/oc_%A_%a.out",
    ] {
        assert!(oc.contains(want), "oc.sbatch lacks {want:?}:\n{oc}");
    }
    assert!(
        out.contains("ojid=$(sbatch --parsable --dependency=afterok:${fjid%%;*}")
            && out.contains("sbatch --dependency=afterany:${ojid%%;*}"),
        "{out}"
    );
}

#[test]
fn collect_reports_missing_and_failed_cells() {
    let d = tmp("collect");
    let dir = d.join("p");
    tiny_plan(&d, &dir, "100,200,400,800", "20000");
    let dd = s(&dir);
    ok(&[
        "sweep",
        "cell",
        "--dir",
        &dd,
        "--index",
        "0",
        "--threads",
        "1",
    ]);
    // Cell 1's training fails: its policy path is a directory.
    let c1 = "001-time-b0.1-r200-s1";
    std::fs::create_dir_all(dir.join(format!("cells/{c1}/{c1}.policy"))).unwrap();
    let o = glider(&["sweep", "cell", "--dir", &dd, "--index", "1"])
        .output()
        .unwrap();
    refused(o, "glider train failed");
    assert!(dir.join(format!("cells/{c1}/failed.json")).is_file());
    // Cell 2 never ran; cell 3 "finished" with a damaged policy.
    let c3 = "003-time-b0.1-r800-s1";
    std::fs::create_dir_all(dir.join(format!("cells/{c3}"))).unwrap();
    std::fs::write(dir.join(format!("cells/{c3}/{c3}.policy")), b"not a policy").unwrap();
    std::fs::write(dir.join(format!("cells/{c3}/{c3}.json")), b"{}").unwrap();
    let out = ok(&["sweep", "collect", "--dir", &dd, "--held-out-flights", "5"]);
    assert!(
        out.contains("1 of 4 cells finished") && out.contains("1 not finished, 2 failed"),
        "{out}"
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let cells = j["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 4);
    let st: Vec<&str> = cells
        .iter()
        .map(|c| c["status"].as_str().unwrap())
        .collect();
    assert_eq!(st, ["finished", "failed", "pending", "failed"]);
    for k in [
        "objective",
        "beta",
        "rho",
        "seed",
        "within_tolerance",
        "x_T",
        "theta_T",
        "T",
        "E",
        "pattern",
    ] {
        assert!(
            cells[0].get(k).is_some_and(|v| !v.is_null()),
            "cell 0 lacks {k}"
        );
    }
    assert_eq!(cells[0]["held_out"]["flights"], 5);
    assert!(cells[1]["error"].as_str().unwrap().contains("exit code 2"));
    assert!(cells[3]["error"].as_str().unwrap().contains("cannot fly"));
    assert_eq!(j["missing"][0], "002-time-b0.1-r400-s1");
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(
        md.contains("Failed (2)") && md.contains("Not finished (1)"),
        "{md}"
    );
    assert!(std::fs::read_to_string(dir.join("phase.svg"))
        .unwrap()
        .starts_with("<svg"));
    assert!(dir.join("cells/000-time-b0.1-r100-s1/flight.svg").is_file());
}

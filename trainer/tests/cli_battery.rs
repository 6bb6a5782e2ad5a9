//! The command line's one voice, table-driven: every subcommand given bad
//! values, existing outputs, directories for files, missing inputs and
//! FIFOs answers one `error:` line, exits 2, and leaves the directory it ran
//! in exactly as it was (no file created, changed or removed).

mod common;
use common::{glider_in, snapshot, stderr, tiny_config, tmp};
use std::path::Path;

fn committed(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../policies")
        .join(name)
}

/// The directory every case runs in: a text file, an empty directory, a
/// FIFO, a damaged policy, a valid policy, a tiny config, and a finished
/// trajectory CSV.
fn arena(name: &str) -> std::path::PathBuf {
    let d = tmp(name);
    std::fs::write(d.join("existing.txt"), "a user's file\n").unwrap();
    std::fs::create_dir_all(d.join("dir")).unwrap();
    let fifo = std::process::Command::new("mkfifo")
        .arg(d.join("fifo"))
        .status()
        .unwrap();
    assert!(fifo.success(), "mkfifo");
    std::fs::write(d.join("bad.policy"), b"GLPF not really").unwrap();
    std::fs::copy(committed("time-b0.1-r200.policy"), d.join("good.policy")).unwrap();
    tiny_config(&d);
    std::fs::write(
        d.join("traj.csv"),
        "t,x,y,theta,u,v,w,tau\n0,0,0,0,0,0,0,0\n0.5,0.1,-0.1,0.01,0.1,-0.1,0.01,0\n",
    )
    .unwrap();
    d
}

/// (case, arguments): each must be refused.
const CASES: &[(&str, &[&str])] = &[
    // train
    ("train negative steps", &["train", "--steps", "-5"]),
    ("train zero steps", &["train", "--steps", "0"]),
    ("train negative minutes", &["train", "--minutes", "-1"]),
    ("train NaN minutes", &["train", "--minutes", "nan"]),
    ("train zero eval-every", &["train", "--eval-every", "0"]),
    ("train negative seed", &["train", "--seed", "-1"]),
    ("train negative beta", &["train", "--beta", "-0.1"]),
    (
        "train existing out",
        &[
            "train",
            "--config",
            "tiny.toml",
            "--steps",
            "3000",
            "--out",
            "existing.txt",
        ],
    ),
    (
        "train out is a directory",
        &[
            "train",
            "--config",
            "tiny.toml",
            "--steps",
            "3000",
            "--out",
            "dir",
        ],
    ),
    (
        "train run dir is a file",
        &[
            "train",
            "--config",
            "tiny.toml",
            "--steps",
            "3000",
            "--run-dir",
            "existing.txt",
            "--out",
            "new.policy",
        ],
    ),
    ("train missing config", &["train", "--config", "nope.toml"]),
    ("train FIFO config", &["train", "--config", "fifo"]),
    ("train resume missing", &["train", "--resume", "nope"]),
    (
        "train resume without checkpoint",
        &["train", "--resume", "dir"],
    ),
    ("train unknown algo", &["train", "--algo", "dqn"]),
    // eval
    ("eval missing policy", &["eval", "--policy", "nope.policy"]),
    ("eval damaged policy", &["eval", "--policy", "bad.policy"]),
    ("eval FIFO policy", &["eval", "--policy", "fifo"]),
    ("eval directory policy", &["eval", "--policy", "dir"]),
    (
        "eval existing out",
        &["eval", "--policy", "good.policy", "--out", "existing.txt"],
    ),
    (
        "eval out is a directory",
        &["eval", "--policy", "good.policy", "--out", "dir"],
    ),
    (
        "eval x0 out of bounds",
        &["eval", "--policy", "good.policy", "--x0", "500"],
    ),
    (
        "eval NaN theta0",
        &["eval", "--policy", "good.policy", "--theta0", "nan"],
    ),
    // simulate
    (
        "simulate existing out",
        &["simulate", "--out", "existing.txt"],
    ),
    ("simulate out is a FIFO", &["simulate", "--out", "fifo"]),
    (
        "simulate torque out of range",
        &["simulate", "--torque", "5", "--out", "new.csv"],
    ),
    (
        "simulate x0 out of bounds",
        &["simulate", "--x0", "-100", "--out", "new.csv"],
    ),
    (
        "simulate negative beta",
        &["simulate", "--beta", "-0.1", "--out", "new.csv"],
    ),
    (
        "simulate FIFO torques",
        &["simulate", "--torques", "fifo", "--out", "new.csv"],
    ),
    (
        "simulate missing parent is fine but out dir",
        &["simulate", "--out", "dir"],
    ),
    // export
    (
        "export existing out",
        &[
            "export",
            "--policy",
            "good.policy",
            "--format",
            "c",
            "--out",
            "existing.txt",
        ],
    ),
    (
        "export damaged policy",
        &[
            "export",
            "--policy",
            "bad.policy",
            "--format",
            "c",
            "--out",
            "p.h",
        ],
    ),
    (
        "export out is a directory",
        &[
            "export",
            "--policy",
            "good.policy",
            "--format",
            "rust",
            "--out",
            "dir",
        ],
    ),
    // plot
    (
        "plot zero window",
        &[
            "plot",
            "--training",
            "traj.csv",
            "--window",
            "0",
            "--out",
            "f.svg",
        ],
    ),
    (
        "plot existing out",
        &["plot", "--trajectory", "traj.csv", "--out", "existing.txt"],
    ),
    (
        "plot unknown format",
        &["plot", "--trajectory", "traj.csv", "--out", "f.gif"],
    ),
    (
        "plot missing input",
        &["plot", "--trajectory", "nope.csv", "--out", "f.svg"],
    ),
    // robustness
    (
        "robustness zero quantize",
        &[
            "robustness",
            "--policy",
            "good.policy",
            "--quantize",
            "0",
            "--out",
            "r",
        ],
    ),
    (
        "robustness existing out",
        &[
            "robustness",
            "--policy",
            "good.policy",
            "--flights",
            "2",
            "--out",
            "existing.txt",
        ],
    ),
    (
        "robustness missing starts",
        &[
            "robustness",
            "--policy",
            "good.policy",
            "--starts",
            "nope.csv",
            "--out",
            "r",
        ],
    ),
    (
        "robustness damaged policy",
        &["robustness", "--policy", "bad.policy", "--out", "r"],
    ),
    // study
    (
        "study existing json",
        &["study", "--json", "existing.txt", "dir"],
    ),
    // outputs whose parent is a file
    (
        "simulate parent is a file",
        &["simulate", "--out", "existing.txt/x.csv"],
    ),
    (
        "eval parent is a file",
        &[
            "eval",
            "--policy",
            "good.policy",
            "--out",
            "existing.txt/x.csv",
        ],
    ),
    (
        "export parent is a file",
        &[
            "export",
            "--policy",
            "good.policy",
            "--format",
            "c",
            "--out",
            "existing.txt/p.h",
        ],
    ),
    // sweep and oc
    ("sweep run missing dir", &["sweep", "run", "--dir", "nope"]),
    (
        "sweep collect on a file",
        &["sweep", "collect", "--dir", "existing.txt"],
    ),
    ("oc without a guess", &["oc", "--out", "o"]),
    ("oc negative beta", &["oc", "--beta", "-0.1", "--out", "o"]),
    // the parser itself
    ("unknown flag", &["eval", "--frobnicate"]),
    ("unknown subcommand", &["fly"]),
];

#[test]
fn every_bad_input_is_one_error_line_exit_2_and_nothing_changes() {
    let d = arena("battery");
    let before = snapshot(&d);
    let mut failures = Vec::new();
    for (case, args) in CASES {
        let o = glider_in(&d, args);
        let err = stderr(&o);
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        let one_error = lines.len() == 1 && lines[0].starts_with("error: ");
        if o.status.code() != Some(2) || !one_error {
            failures.push(format!(
                "{case}: exit {:?}, stderr {err:?}",
                o.status.code()
            ));
        }
        if snapshot(&d) != before {
            failures.push(format!("{case}: the directory changed"));
            // Restore, so that the next case starts from the same state.
            std::fs::remove_dir_all(&d).unwrap();
            let again = arena("battery");
            assert_eq!(again, d);
        }
    }
    std::fs::remove_dir_all(&d).ok();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn an_os_error_is_said_once() {
    let d = arena("os-once");
    let o = glider_in(
        &d,
        &[
            "robustness",
            "--policy",
            "good.policy",
            "--starts",
            "nope.csv",
            "--out",
            "r",
        ],
    );
    let err = stderr(&o);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let o = glider_in(&d, &["eval", "--policy", "nope.policy"]);
    let err = stderr(&o);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn force_overwrites_and_every_output_is_named() {
    let d = arena("force");
    let o = glider_in(&d, &["--force", "simulate", "--out", "existing.txt"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(d.join("existing.txt")).unwrap();
    assert!(text.starts_with("t,x,y,theta"), "{text}");
    let err = stderr(&o);
    assert!(
        err.contains("wrote existing.txt") && err.contains("wrote existing.meta.json"),
        "{err}"
    );
    // --force after the subcommand works the same.
    let o = glider_in(
        &d,
        &[
            "export",
            "--policy",
            "good.policy",
            "--format",
            "c",
            "--out",
            "existing.txt",
            "--force",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("wrote existing.txt"));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn simulate_reduces_a_huge_theta0_as_eval_does() {
    let d = tmp("theta0");
    let o = glider_in(
        &d,
        &[
            "simulate",
            "--precision",
            "f32",
            "--theta0",
            "1e4",
            "--out",
            "a.csv",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let reduced = trainer::flight::trajectory::reduce_theta0(1e4);
    let o = glider_in(
        &d,
        &[
            "simulate",
            "--precision",
            "f32",
            "--theta0",
            &format!("{reduced:?}"),
            "--out",
            "b.csv",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let a = std::fs::read_to_string(d.join("a.csv")).unwrap();
    let b = std::fs::read_to_string(d.join("b.csv")).unwrap();
    // The flight from θ0 = 10^4 is the flight from its reduction (not one
    // with θ frozen by f32 rounding at 10^4).
    assert_eq!(a, b);
    std::fs::remove_dir_all(&d).ok();
}

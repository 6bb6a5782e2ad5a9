//! `glider study` and trainer::study: time to the figure, medians, curves,
//! read from constructed run directories.

mod common;
use common::glider;
use std::path::{Path, PathBuf};
use trainer::study::{learning_curve, summarize, Figure};

fn run_dir(
    name: &str,
    objective: &str,
    seed: u64,
    evals: &[(u64, f64, &str, f64, f64, f64, f64)],
) -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-study-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(
        d.join("config.toml"),
        format!("objective = \"{objective}\"\nseed = {seed}\n"),
    )
    .unwrap();
    let mut s = String::from("episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E\n");
    for (ep, wall, out, x, th, t, e) in evals {
        s += &format!(
            "{ep},{},{},{wall},{out},{x},{th},{t},{e}\n",
            ep * 200,
            ep * 190
        );
    }
    std::fs::write(d.join("evals.csv"), s).unwrap();
    let mut s = String::from("episode,env_steps,x_T,theta_T,T,E,return,outcome\n");
    for ep in 1..=25u64 {
        // Blocks of 10: landings at 100 ± 4, 100 ± 2, then 100 ± 1 (one out of bounds).
        let dx = match ep {
            1..=10 => 4.0,
            11..=20 => 2.0,
            _ => 1.0,
        };
        let (x, out) = if ep == 23 {
            (-50.5, "out_of_bounds")
        } else {
            (100.0 + if ep % 2 == 0 { dx } else { -dx }, "landed")
        };
        s += &format!("{ep},{},{x},40,120,3,10,{out}\n", ep * 200);
    }
    std::fs::write(d.join("episodes.csv"), s).unwrap();
    d
}

/// Each test passes its own `tag`: tests run in parallel and must not write
/// each other's directories.
fn time_runs(tag: &str) -> Vec<PathBuf> {
    vec![
        // Lands within tolerance at 50 s but T = 125; meets T ≤ 121 at 90 s.
        run_dir(
            &format!("{tag}-t1"),
            "time",
            1,
            &[
                (10, 20.0, "landed", 80.0, 10.0, 100.0, 5.0),
                (20, 50.0, "landed", 100.05, 45.5, 125.0, 9.0),
                (30, 90.0, "landed", 99.95, 44.2, 120.5, 9.0),
                (40, 130.0, "landed", 100.2, 45.0, 119.0, 9.0),
                (50, 170.0, "landed", 100.01, 45.1, 118.0, 9.0),
            ],
        ),
        run_dir(
            &format!("{tag}-t2"),
            "time",
            2,
            &[
                (10, 30.0, "out_of_bounds", 200.1, 0.0, 300.0, 5.0),
                (20, 60.0, "landed", 100.0, 45.0, 121.0, 9.0),
            ],
        ),
        run_dir(
            &format!("{tag}-t3"),
            "time",
            3,
            &[(10, 40.0, "landed", 100.0, 47.0, 110.0, 9.0)],
        ),
    ]
}

#[test]
fn first_hits_best_and_curve() {
    let runs = time_runs("hits");
    let s = summarize(&runs[0], Figure::for_objective, 10).unwrap();
    assert_eq!(
        s.figure,
        Figure {
            dx: 0.1,
            dtheta_deg: 1.0,
            max_cost: 121.0,
            min_val_share: 0.0,
        }
    );
    assert_eq!(s.seed, 1);
    assert_eq!(s.first_landing.as_ref().unwrap().episode, 20);
    assert_eq!(s.first_figure.as_ref().unwrap().episode, 30);
    assert_eq!(s.first_figure.as_ref().unwrap().wall_s, 90.0);
    // 119 at episode 40 misses x by 0.2; the best within tolerance is 118.
    assert_eq!(s.best.as_ref().unwrap().t, 118.0);
    assert_eq!(s.episodes, 25);
    let c: Vec<(u64, f64, usize)> = s
        .curve
        .iter()
        .map(|p| (p.episode, p.mean_abs_dx, p.landings))
        .collect();
    assert_eq!(c, vec![(10, 4.0, 10), (20, 2.0, 10), (25, 1.0, 4)]);
    // Exactly at the bound counts (T = 121); a perch 2° off does not.
    assert_eq!(
        summarize(&runs[1], Figure::for_objective, 10)
            .unwrap()
            .first_figure
            .unwrap()
            .episode,
        20
    );
    assert!(summarize(&runs[2], Figure::for_objective, 10)
        .unwrap()
        .first_landing
        .is_none());
    let e = run_dir(
        "e1",
        "energy",
        7,
        &[
            (10, 5.0, "landed", 100.0, 45.0, 140.0, 4.6),
            (20, 9.0, "landed", 100.0, 45.0, 140.0, 4.4),
        ],
    );
    let s = summarize(&e, Figure::for_objective, 10).unwrap();
    assert_eq!(s.figure.max_cost, 4.5);
    assert_eq!(s.first_figure.unwrap().episode, 20);
}

/// A run whose evaluations carry validation counts: the origin flight meets
/// the time figure from episode 10 on, but only at episode 30 do all 32
/// validation flights perch (28 of 32 at 20, none flown at 10).
fn validated_run(tag: &str) -> PathBuf {
    let d = run_dir(&format!("{tag}-val"), "time", 5, &[]);
    let mut s = String::from(
        "episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E,\
         val_flights,val_landed,val_within_1,val_within_1_5deg,val_within_0.1_1deg,val_mean_T,\
         val_mean_E,val_mean_err,conf_flights,conf_within_1_5deg\n",
    );
    for (ep, wall, flights, ok, t) in [
        (10u64, 10.0, 0u32, 0u32, 120.0),
        (20, 20.0, 32, 28, 119.0),
        (30, 30.0, 32, 32, 120.5),
        (40, 40.0, 32, 31, 118.0),
    ] {
        s += &format!(
            "{ep},{},{},{wall},landed,100.0,45.0,{t},9.0,{flights},{flights},{ok},{ok},{ok},{t},9.0,0.1,0,0\n",
            ep * 200,
            ep * 190
        );
    }
    std::fs::write(d.join("evals.csv"), s).unwrap();
    d
}

#[test]
fn validation_share_delays_the_figure() {
    let d = validated_run("share");
    let origin = summarize(&d, Figure::for_objective, 10).unwrap();
    assert_eq!(origin.first_figure.unwrap().episode, 10);
    assert_eq!(origin.best.unwrap().t, 118.0);
    let with = |share| {
        summarize(
            &d,
            |o| Figure {
                min_val_share: share,
                ..Figure::for_objective(o)
            },
            10,
        )
        .unwrap()
    };
    // All validation flights: only episode 30 (and the evaluation without
    // validation flights never counts).
    let all = with(1.0);
    assert_eq!(all.first_landing.as_ref().unwrap().episode, 30);
    assert_eq!(all.first_figure.as_ref().unwrap().episode, 30);
    assert_eq!(all.best.as_ref().unwrap().t, 120.5);
    // 28 of 32 = 87.5 % suffices for 0.85 (exactly at the share counts:
    // 31/32 for 31/32).
    assert_eq!(with(0.85).first_figure.unwrap().episode, 20);
    assert_eq!(with(31.0 / 32.0).best.unwrap().t, 118.0);
    // The CLI: flag, report line, refusal of a share outside [0, 1].
    let o = glider(&["study", "--run", s(&d), "--val-share", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("median time to it 30 s") && out.contains("100% of its validation flights"),
        "{out}"
    );
    for bad in ["1.5", "-0.1", "NaN"] {
        let o = glider(&["study", "--run", s(&d), "--val-share", bad]);
        assert_eq!(o.status.code(), Some(2), "{bad}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("--val-share must be between 0 and 1"));
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn study_cli_median_json_svg() {
    let runs = time_runs("cli");
    let json = runs[0].with_file_name(format!("glider-study-{}.json", std::process::id()));
    let svg = json.with_extension("svg");
    let o = glider(&[
        "study",
        "--run",
        s(&runs[0]),
        "--run",
        s(&runs[1]),
        "--run",
        s(&runs[2]),
        "--block",
        "10",
        "--json",
        s(&json),
        "--svg",
        s(&svg),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("figure reached by 2/3 runs; median time to it 90 s"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["reached_figure"], 2);
    assert_eq!(v["median_wall_s_to_figure"], 90.0);
    assert_eq!(v["median_episodes_to_figure"], 30.0);
    assert_eq!(v["runs"][0]["first_figure"]["episode"], 30);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("seed 3"));
    // The landing statistics: 24 landings (episode 23 flew out), of which
    // those of episodes 21–25 (|x_T − 100| = 1) are within ±1; 25 episodes
    // never fill the 100-episode window.
    let l = &v["runs"][0]["landings"];
    assert_eq!(l["last"], 24);
    assert!((l["last_within_1"].as_f64().unwrap() - 4.0 / 24.0).abs() < 1e-12);
    assert!(l["to_rolling_mean"].is_null());
    assert!(out.contains("16.7% of 24"), "{out}");
    // With a looser cost bound run 1 meets it at its first tolerance landing.
    let o = glider(&["study", "--run", s(&runs[0]), "--max-cost", "130"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("median time to it 50 s"));
    // Two of three never reach T ≤ 100: no median.
    let o = glider(&[
        "study",
        "--run",
        s(&runs[0]),
        "--run",
        s(&runs[1]),
        "--run",
        s(&runs[2]),
        "--max-cost",
        "100",
    ]);
    assert!(String::from_utf8_lossy(&o.stdout)
        .contains("figure reached by 0/3 runs; median time to it not reached"));
}

#[test]
fn study_cli_errors() {
    let o = glider(&["study", "--run", "/nonexistent/run"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.starts_with("error: run /nonexistent/run") && err.contains("config.toml"),
        "{err}"
    );
    let runs = time_runs("errors");
    let o = glider(&["study", "--run", s(&runs[0]), "--dx", "-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--dx must be finite and positive"));
    // A damaged evals.csv names the file and line.
    let bad = run_dir("bad", "time", 4, &[(10, 1.0, "landed", 1.0, 1.0, 1.0, 1.0)]);
    std::fs::write(bad.join("evals.csv"), "episode,env_steps,grad_steps,wall_s,outcome,x_T,theta_T,T,E\n10,2000,1900,zz,landed,1,1,1,1\n").unwrap();
    let o = glider(&["study", "--run", s(&bad)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("evals.csv") && err.contains("line: 2") && err.contains("invalid float"),
        "{err}"
    );
    assert!(learning_curve(&bad.join("missing.csv"), 10).is_err());
}

#[test]
fn landings_heat_map_is_drawn_and_refused_without_landings() {
    let runs = time_runs("landings");
    let svg = runs[0]
        .parent()
        .unwrap()
        .join(format!("landings-{}.svg", std::process::id()));
    let _ = std::fs::remove_file(&svg);
    let o = glider(&[
        "study",
        "--run",
        s(&runs[0]),
        "--run",
        s(&runs[1]),
        "--landings-svg",
        s(&svg),
        "--landings-block",
        "2",
        "--landings-episodes",
        "20",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    // One panel per run, x_G marked.
    assert!(
        text.contains("<svg") && text.contains("x_G"),
        "{}",
        &text[..200.min(text.len())]
    );
    assert_eq!(text.matches("seed ").count(), 2, "two panels");
    let o = glider(&["study", "--run", s(&runs[0]), "--landings-svg", "x.pdf"]);
    assert_eq!(o.status.code(), Some(2));
    for flag in ["--landings-block", "--landings-episodes"] {
        let o = glider(&[
            "study",
            "--run",
            s(&runs[0]),
            "--landings-svg",
            s(&svg),
            flag,
            "0",
        ]);
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains(flag));
    }
}

/// Committed results keep their run logs compressed (`episodes.csv.gz`,
/// `evals.csv.gz`): `glider study` reads them as the plain files, a damaged
/// compressed log names the file, and a resume of such a run says to
/// decompress it first.
#[test]
fn compressed_logs_read_as_plain() {
    use std::io::Write as _;
    let plain = time_runs("gz-plain");
    let packed = time_runs("gz-packed");
    for name in ["episodes.csv", "evals.csv"] {
        let p = packed[0].join(name);
        let bytes = std::fs::read(&p).unwrap();
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        enc.write_all(&bytes).unwrap();
        std::fs::write(packed[0].join(format!("{name}.gz")), enc.finish().unwrap()).unwrap();
        std::fs::remove_file(&p).unwrap();
    }
    let summary = |run: &Path, tag: &str| {
        let json = run.with_file_name(format!("glider-study-{}-{tag}.json", std::process::id()));
        let o = glider(&[
            "study",
            "--run",
            s(run),
            "--block",
            "10",
            "--json",
            s(&json),
            "--force",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        // The run's directory name differs; everything measured must not.
        v["runs"][0]["run"] = serde_json::Value::Null;
        v
    };
    assert_eq!(summary(&packed[0], "packed"), summary(&plain[0], "plain"));
    // A truncated compressed log is an error naming it, not a short read.
    let gz = packed[0].join("evals.csv.gz");
    let bytes = std::fs::read(&gz).unwrap();
    std::fs::write(&gz, &bytes[..bytes.len() / 2]).unwrap();
    let o = glider(&["study", "--run", s(&packed[0])]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.starts_with("error:") && err.contains("evals.csv"),
        "{err}"
    );
}

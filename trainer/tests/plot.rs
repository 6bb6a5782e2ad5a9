//! Figures: written from real CSVs; clear errors on bad input.

use std::path::PathBuf;
use trainer::flight::simulate::{simulate, write_csv, Schedule, SimSpec};
use trainer::plot::{learning_curve_svg, trajectory_svg, PlotError};

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-plot-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn trajectory_and_learning_curve_svgs() {
    let d = dir();
    let spec = SimSpec {
        beta: 0.1,
        rho: 200.0,
        x0: 0.0,
        theta0: 0.1,
        schedule: Schedule(vec![0.5, -0.5]),
        substeps: 20,
        unbounded: false,
    };
    let r = simulate::<f64>(&spec).unwrap();
    let rows: Vec<Vec<f64>> = r.rows.iter().map(|r| r.to_vec()).collect();
    let csv = d.join("traj.csv");
    write_csv(&csv, "t,x,y,theta,u,v,w,tau", &rows).unwrap();
    let svg = d.join("traj.svg");
    trajectory_svg(&csv, &svg, "test flight").unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("test flight") && text.contains("polyline"));

    let ep = d.join("episodes.csv");
    let mut s = String::from("episode,env_steps,x_T,theta_T,T,E,return,outcome\n");
    for e in 0..300 {
        let x = 100.0 + 50.0 * (-(e as f64) / 60.0).exp() * if e % 2 == 0 { 1.0 } else { -1.0 };
        s += &format!("{e},{},{x},0.7,120,40,10,landed\n", e * 250);
    }
    std::fs::write(&ep, s).unwrap();
    let curve = d.join("curve.svg");
    learning_curve_svg(&ep, &curve, "curve", 50).unwrap();
    assert!(std::fs::read_to_string(&curve)
        .unwrap()
        .contains("mean |x_T - 100|"));

    std::fs::write(d.join("bad.csv"), "episode,x\n1,2\n").unwrap();
    match learning_curve_svg(&d.join("bad.csv"), &curve, "c", 10) {
        Err(PlotError::MissingColumn { column, .. }) => assert_eq!(column, "x_T"),
        other => panic!("{other:?}"),
    }
    std::fs::write(d.join("empty.csv"), "episode,x_T\n").unwrap();
    assert!(matches!(
        learning_curve_svg(&d.join("empty.csv"), &curve, "c", 10),
        Err(PlotError::Empty(_))
    ));
    assert!(matches!(
        trajectory_svg(&d.join("none.csv"), &svg, "x"),
        Err(PlotError::File(_))
    ));
    // Issue 18: an all-NaN column and a device are refused (main drew an
    // empty figure, and hung on /dev/zero).
    std::fs::write(d.join("nan.csv"), "episode,x_T\n1,NaN\n2,nan\n").unwrap();
    match learning_curve_svg(&d.join("nan.csv"), &curve, "c", 10) {
        Err(PlotError::NoFiniteValue { column, .. }) => assert_eq!(column, "x_T"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        trajectory_svg(std::path::Path::new("/dev/zero"), &svg, "x"),
        Err(PlotError::File(_))
    ));
}

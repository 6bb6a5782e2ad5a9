//! `glider plot --style paper` (the paper's Fig. 2) and PNG output: the
//! SVG's elements are checked, not only that a file was written.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use trainer::plot::colour::{diverging, torque_limit};
use trainer::plot::flight::{branch_rows, passive_branch, snapshot_rows, Body, Trajectory};
use trainer::plot::paper::ELLIPSE_POINTS;

fn glider() -> Command {
    Command::new(env!("CARGO_BIN_EXE_glider"))
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("glider-paper-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Standard output and the `wrote …` line on standard error.
    String::from_utf8(o.stdout.clone()).unwrap() + &String::from_utf8_lossy(&o.stderr)
}

/// A polygon of the SVG: its fill colour and its points.
struct Poly {
    fill: (u8, u8, u8),
    pts: Vec<(f64, f64)>,
}

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    Some(&tag[i..i + tag[i..].find('"')?])
}

fn tags<'a>(svg: &'a str, name: &str) -> Vec<&'a str> {
    let open = format!("<{name} ");
    svg.match_indices(&open)
        .map(|(i, _)| &svg[i..i + svg[i..].find("/>").unwrap()])
        .collect()
}

fn points(s: &str) -> Vec<(f64, f64)> {
    s.split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

fn hex(s: &str) -> (u8, u8, u8) {
    let v = |i: usize| u8::from_str_radix(&s[i..i + 2], 16).unwrap();
    (v(1), v(3), v(5))
}

/// The snapshots: the polygons with an ellipse's number of points.
fn ellipses(svg: &str) -> Vec<Poly> {
    tags(svg, "polygon")
        .into_iter()
        .map(|t| Poly {
            fill: hex(attr(t, "fill").unwrap()),
            pts: points(attr(t, "points").unwrap()),
        })
        .filter(|p| p.pts.len() == ELLIPSE_POINTS)
        .collect()
}

fn svg_size(svg: &str) -> (u32, u32) {
    let t = tags(svg, "svg")
        .into_iter()
        .next()
        .map(|t| t.to_string())
        .unwrap_or_else(|| svg[..svg.find('>').unwrap()].to_string());
    (
        attr(&t, "width").unwrap().parse().unwrap(),
        attr(&t, "height").unwrap().parse().unwrap(),
    )
}

/// Width, height and RGB pixels of a PNG.
fn png_pixels(path: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut rd = dec.read_info().unwrap();
    let mut buf = vec![0; rd.output_buffer_size()];
    let info = rd.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// A short constructed flight: 9 rows marching right and down, the body
/// turning a quarter turn every two rows, torques from −1 to 1.
fn constructed(path: &Path) -> Vec<[f64; 8]> {
    let taus = [-1.0, -0.75, -0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0];
    let mut s = String::from("t,x,y,theta,u,v,w,tau\n");
    let mut rows = Vec::new();
    for (k, &tau) in taus.iter().enumerate() {
        let r = [
            0.5 * k as f64,
            3.0 * k as f64,
            -(k as f64),
            std::f64::consts::FRAC_PI_4 * k as f64,
            0.5,
            -0.2,
            0.3,
            tau,
        ];
        let line: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
        s += &(line.join(",") + "\n");
        rows.push(r);
    }
    std::fs::write(path, s).unwrap();
    rows
}

#[test]
fn one_ellipse_per_snapshot_with_the_colour_of_its_torque() {
    let d = dir("snap");
    let csv = d.join("flight.csv");
    let rows = constructed(&csv);
    let beta = 0.3;
    for every in [1usize, 2, 3] {
        let svg = d.join(format!("snap{every}.svg"));
        let out = ok(&glider()
            .args(["plot", "--style", "paper", "--beta", "0.3", "--rho", "50"])
            .args(["--snapshots", &every.to_string(), "--trajectory"])
            .arg(&csv)
            .arg("--out")
            .arg(&svg)
            .output()
            .unwrap());
        let want = snapshot_rows(rows.len(), every);
        assert!(out.contains(&format!("{} snapshots", want.len())), "{out}");
        let text = std::fs::read_to_string(&svg).unwrap();
        let polys = ellipses(&text);
        assert_eq!(polys.len(), want.len(), "every {every}");
        let limit = torque_limit(rows.iter().map(|r| r[7]));
        let mut a_px = Vec::new();
        let mut last_cx = f64::NEG_INFINITY;
        for (p, &i) in polys.iter().zip(&want) {
            let c = diverging(rows[i][7], limit);
            assert_eq!(p.fill, (c.0, c.1, c.2), "row {i}, τ = {}", rows[i][7]);
            // Centre, semi-axes in pixels: the true aspect ratio β.
            let n = p.pts.len() as f64;
            let cx = p.pts.iter().map(|q| q.0).sum::<f64>() / n;
            let cy = p.pts.iter().map(|q| q.1).sum::<f64>() / n;
            let r: Vec<f64> = p
                .pts
                .iter()
                .map(|q| ((q.0 - cx).powi(2) + (q.1 - cy).powi(2)).sqrt())
                .collect();
            let (rmin, rmax) = r
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
            assert!(
                (rmin / rmax - beta).abs() < 0.03,
                "row {i}: aspect {} vs β {beta}",
                rmin / rmax
            );
            // The snapshots go right along the flight (x grows with the row).
            assert!(cx > last_cx);
            last_cx = cx;
            a_px.push(rmax);
        }
        // Equal x–y scale: a body seen at 0°, 45° and 90° has the same
        // length in pixels.
        let (lo, hi) = a_px
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(hi / lo < 1.03, "semi-major axes {a_px:?}");
        // Colours really differ: blue first, red last.
        let (first, last) = (polys[0].fill, polys[polys.len() - 1].fill);
        assert!(first.2 > first.0 && last.0 > last.2);
        // Two dashed vertex tracks are drawn as many short polylines.
        assert!(tags(&text, "polyline").len() > 20);
    }
}

#[test]
fn passive_branches_equal_glider_simulate_with_zero_torque() {
    let d = dir("branch");
    let taus = d.join("taus.txt");
    let sched: String = (0..400)
        .map(|k| if (k / 6) % 2 == 0 { "0.6\n" } else { "-0.4\n" })
        .collect();
    std::fs::write(&taus, sched).unwrap();
    let csv = d.join("flight.csv");
    ok(&glider()
        .args([
            "simulate", "--beta", "0.1", "--rho", "200", "--theta0", "0.2",
        ])
        .args(["--substeps", "20", "--torques"])
        .arg(&taus)
        .arg("--out")
        .arg(&csv)
        .output()
        .unwrap());
    // β, ρ*, substeps come from the sidecar that simulate wrote.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("flight.meta.json")).unwrap())
            .unwrap();
    assert_eq!(meta["beta"], 0.1);
    assert_eq!(meta["rho"], 200.0);
    assert_eq!(meta["substeps"], 20);
    let k = 3;
    let svg = d.join("fig.svg");
    let out = ok(&glider()
        .args([
            "plot",
            "--style",
            "paper",
            "--uv",
            "--passive-branches",
            "3",
        ])
        .arg("--trajectory")
        .arg(&csv)
        .arg("--out")
        .arg(&svg)
        .output()
        .unwrap());
    assert!(out.contains("3 passive branches"), "{out}");
    let f = Trajectory::read(&csv).unwrap();
    let body = Body {
        beta: 0.1,
        rho: 200.0,
        dt: 0.5,
        substeps: 20,
    };
    let starts = branch_rows(f.rows.len(), k);
    assert_eq!(starts.len(), k);
    let text = std::fs::read_to_string(&svg).unwrap();
    let grey: Vec<Vec<(f64, f64)>> = tags(&text, "polyline")
        .into_iter()
        .filter(|t| attr(t, "stroke") == Some("#969696"))
        .map(|t| points(attr(t, "points").unwrap()))
        .collect();
    // One grey line per branch (and one in the legend, two points long).
    let long: Vec<&Vec<(f64, f64)>> = grey.iter().filter(|p| p.len() > 2).collect();
    assert_eq!(long.len(), k, "grey polylines: {}", grey.len());
    for (j, &i) in starts.iter().enumerate() {
        let ours = passive_branch(&f, i, &body).unwrap();
        assert_eq!(long[j].len(), ours.len(), "branch {j} drawn point by point");
        let s = f.state(i);
        let start = format!(
            "{:?},{:?},{:?},{:?},{:?},{:?}",
            s.x, s.y, s.theta, s.u, s.v, s.w
        );
        let b = d.join(format!("branch{j}.csv"));
        let line = ok(&glider()
            .args(["simulate", "--beta", "0.1", "--rho", "200", "--torque", "0"])
            .args([
                "--unbounded",
                "--substeps",
                "20",
                "--start",
                &start,
                "--out",
            ])
            .arg(&b)
            .output()
            .unwrap());
        assert!(line.starts_with("outcome=landed"), "{line}");
        let theirs = Trajectory::read(&b).unwrap();
        assert_eq!(theirs.rows, ours, "branch from row {i}");
        assert!(ours.len() > 2);
        assert!(ours.iter().all(|r| r[7] == 0.0));
        // It starts where the flight was and ends on the ground.
        assert_eq!(&ours[0][1..7], &f.rows[i][1..7]);
        let end = ours.last().unwrap();
        assert!((end[2] - glider_core::ground(end[1])).abs() < 1e-6);
    }
    // The u–v panel: start triangle (a 3-point polygon) and end circle.
    assert_eq!(
        tags(&text, "polygon")
            .iter()
            .filter(|t| points(attr(t, "points").unwrap()).len() == 3)
            .count(),
        1
    );
    assert!(text.contains("u–v, t = "));
}

#[test]
fn png_and_svg_of_the_same_command_have_the_same_size() {
    let d = dir("png");
    let csv = d.join("flight.csv");
    constructed(&csv);
    let ep = d.join("episodes.csv");
    let mut s = String::from("episode,env_steps,x_T,theta_T,T,E,return,outcome\n");
    for e in 0..200 {
        s += &format!(
            "{e},{},{},0.7,120,40,10,landed\n",
            e * 250,
            100.0 + 30.0 / (1.0 + e as f64)
        );
    }
    std::fs::write(&ep, s).unwrap();
    let cases: Vec<Vec<String>> = vec![
        vec![
            "--style",
            "paper",
            "--uv",
            "--beta",
            "0.3",
            "--rho",
            "50",
            "--snapshots",
            "1",
        ],
        vec!["--style", "summary"],
    ]
    .into_iter()
    .map(|v| v.into_iter().map(String::from).collect())
    .collect();
    for (k, args) in cases.iter().enumerate() {
        let mut sizes = Vec::new();
        for ext in ["svg", "png"] {
            let out = d.join(format!("fig{k}.{ext}"));
            ok(&glider()
                .arg("plot")
                .args(args)
                .arg("--trajectory")
                .arg(&csv)
                .arg("--out")
                .arg(&out)
                .output()
                .unwrap());
            sizes.push(out);
        }
        let svg = std::fs::read_to_string(&sizes[0]).unwrap();
        let (w, h, px) = png_pixels(&sizes[1]);
        assert_eq!(svg_size(&svg), (w, h), "case {k}");
        let colours: std::collections::HashSet<(u8, u8, u8)> =
            px.chunks(3).map(|c| (c[0], c[1], c[2])).collect();
        assert!(colours.len() > 8, "case {k}: {} colours", colours.len());
        if k == 0 {
            // The same snapshots, in the same colours, are in the PNG.
            for p in ellipses(&svg) {
                assert!(colours.contains(&p.fill), "{:?} not in the PNG", p.fill);
            }
            // The title is rendered with the embedded font: dark pixels in
            // the title strip.
            let dark = (0..40 * w as usize)
                .filter(|&i| px[3 * i] < 100 && px[3 * i + 1] < 100 && px[3 * i + 2] < 100)
                .count();
            assert!(dark > 50, "title pixels {dark}");
        }
    }
    // The learning curve too.
    let mut sizes = Vec::new();
    for ext in ["svg", "png"] {
        let out = d.join(format!("curve.{ext}"));
        ok(&glider()
            .args(["plot", "--training"])
            .arg(&ep)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap());
        sizes.push(out);
    }
    let (w, h, _) = png_pixels(&sizes[1]);
    assert_eq!(
        svg_size(&std::fs::read_to_string(&sizes[0]).unwrap()),
        (w, h)
    );
}

#[test]
fn bad_input_one_error_line_exit_2_nothing_left_behind() {
    let good_rows = "t,x,y,theta,u,v,w,tau\n0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.5\n0.5,0.1,-0.1,0.1,0.1,0.0,0.1,0.5\n";
    const PAPER: &[&str] = &["--style", "paper", "--beta", "0.1", "--rho", "200"];
    let nan = "t,x,y,theta,u,v,w,tau\n0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.5\n0.5,NaN,-0.1,0.1,0.1,0.0,0.1,0.5\n";
    let inf = "t,x,y,theta,u,v,w,tau\n0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.5\n0.5,0.1,-0.1,0.1,0.1,inf,0.1,0.5\n";
    let header = "t,x,y,theta,u,v,w,tau\n";
    let cases: &[(&str, &str, &[&str], &str)] = &[
        ("no-rows", header, PAPER, "fig.svg"),
        ("no-rows-summary", header, &[], "fig.png"),
        ("nan", nan, PAPER, "fig.png"),
        ("inf-summary", inf, &[], "fig.svg"),
        ("style", good_rows, &["--style", "fancy"], "fig.svg"),
        ("ext-jpg", good_rows, PAPER, "fig.jpg"),
        ("ext-none", good_rows, &[], "fig"),
        ("no-body", good_rows, &["--style", "paper"], "fig.svg"),
        (
            "snapshots-0",
            good_rows,
            &[
                "--style",
                "paper",
                "--snapshots",
                "0",
                "--beta",
                "0.1",
                "--rho",
                "200",
            ],
            "fig.svg",
        ),
        (
            "beta-bad",
            good_rows,
            &["--style", "paper", "--beta", "1.5", "--rho", "200"],
            "fig.svg",
        ),
    ];
    for (name, csv_text, args, out) in cases {
        let d = dir(name);
        let csv = d.join("flight.csv");
        std::fs::write(&csv, csv_text).unwrap();
        let mut cmd = glider();
        cmd.arg("plot").args(*args).arg("--trajectory").arg(&csv);
        let o = cmd.arg("--out").arg(d.join(out)).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert_eq!(
            err.lines().filter(|l| l.starts_with("error:")).count(),
            1,
            "{name}: {err}"
        );
        let left: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(left, vec!["flight.csv".to_string()], "{name}: {err}");
    }
    // A training curve to a .txt is refused the same way.
    let d = dir("curve-txt");
    let ep = d.join("flight.csv");
    std::fs::write(&ep, "episode,x_T\n1,99\n2,101\n").unwrap();
    let o = glider()
        .args(["plot", "--training"])
        .arg(&ep)
        .arg("--out")
        .arg(d.join("c.txt"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
}

#[test]
fn study_learning_curves_as_png_too() {
    let d = dir("curves");
    let series = vec![
        (
            "seed 1".to_string(),
            vec![(0.0, 30.0), (1000.0, 3.0), (2000.0, 0.2)],
        ),
        (
            "seed 2".to_string(),
            vec![(0.0, 20.0), (1000.0, 1.0), (2000.0, 0.05)],
        ),
    ];
    let (svg, png) = (d.join("c.svg"), d.join("c.png"));
    trainer::plot::learning_curves_svg(&series, &svg, "curves", Some(0.1)).unwrap();
    trainer::plot::learning_curves_svg(&series, &png, "curves", Some(0.1)).unwrap();
    let (w, h, _) = png_pixels(&png);
    assert_eq!(svg_size(&std::fs::read_to_string(&svg).unwrap()), (w, h));
    assert!(matches!(
        trainer::plot::learning_curves_svg(&series, &d.join("c.pdf"), "curves", None),
        Err(trainer::plot::PlotError::Extension(_))
    ));
    assert!(!d.join("c.pdf").exists());
}

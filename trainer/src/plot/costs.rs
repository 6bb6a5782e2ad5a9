//! The energy–time plane of one body (the paper's Fig. 5–6 comparison, as
//! numbers): the control energy E against the landing time T of optimal
//! control solutions (`glider oc`'s `summary.json`, one per bound on T) and
//! of policies (their JSON reports, the deterministic flight from the origin,
//! `eval_f64`). The optima, sorted by T, are joined by a line: every landing
//! of the body lies on or above it, so a policy's height over the line at its
//! own T is what it leaves on the table.

use super::render::{msg, render, Figure};
use super::PlotError;
use crate::fsio::{read_text, MAX_CONFIG_BYTES};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Where a point of the plane comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum CostSource {
    /// An optimal-control solution; its bound on T, if any.
    Optimum {
        /// `--t-max` of the solve (`None`: T free).
        t_max: Option<f64>,
    },
    /// A policy's deterministic flight from the origin.
    Policy,
}

/// One (T, E) point.
#[derive(Clone, Debug, PartialEq)]
pub struct CostPoint {
    /// Its label in the figure.
    pub label: String,
    /// Landing time.
    pub t: f64,
    /// Control energy.
    pub e: f64,
    /// What it is.
    pub source: CostSource,
}

fn finite(v: &serde_json::Value, path: &Path, field: &str) -> Result<f64, PlotError> {
    v.as_f64()
        .filter(|x| x.is_finite())
        .ok_or_else(|| PlotError::Input {
            path: path.display().to_string(),
            msg: format!("{field} is missing or not a finite number"),
        })
}

/// Reads one point: a `glider oc` summary (top-level `T`, `E`, `status`,
/// `t_max`; only a converged one) or a policy report (`eval_f64.t`,
/// `eval_f64.e`; only a landed flight). The label is the policy file's stem,
/// or "OC, T free" / "OC, T ≤ B" for an optimum.
///
/// # Errors
/// [`PlotError::File`] for a missing or oversized file, [`PlotError::Input`]
/// for JSON of neither kind, a solve that did not converge or a flight that
/// did not land.
pub fn read_point(path: &Path) -> Result<CostPoint, PlotError> {
    let text = read_text(path, MAX_CONFIG_BYTES)?;
    let bad = |m: String| PlotError::Input {
        path: path.display().to_string(),
        msg: m,
    };
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    if let Some(f) = v.get("eval_f64") {
        if f["outcome"].as_str() != Some("landed") {
            return Err(bad(format!(
                "the policy's flight did not land (outcome {})",
                f["outcome"]
            )));
        }
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        return Ok(CostPoint {
            label: stem,
            t: finite(&f["t"], path, "eval_f64.t")?,
            e: finite(&f["e"], path, "eval_f64.e")?,
            source: CostSource::Policy,
        });
    }
    if v.get("T").is_some() && v.get("status").is_some() {
        let status = v["status"].as_str().unwrap_or("");
        if !matches!(status, "Solve_Succeeded" | "Solved_To_Acceptable_Level") {
            return Err(bad(format!(
                "the solve did not converge (status {status:?})"
            )));
        }
        let t_max = v["t_max"].as_f64();
        let label = t_max.map_or("OC, T free".to_string(), |b| format!("OC, T ≤ {b}"));
        return Ok(CostPoint {
            label,
            t: finite(&v["T"], path, "T")?,
            e: finite(&v["E"], path, "E")?,
            source: CostSource::Optimum { t_max },
        });
    }
    Err(bad(
        "neither a glider oc summary.json (T, E, status) nor a policy report (eval_f64)".into(),
    ))
}

/// Draws `points` into `out` (SVG or PNG by the extension).
///
/// # Errors
/// [`PlotError::Setting`] without any point; [`PlotError`] from drawing or
/// writing.
pub fn costs_svg(points: &[CostPoint], title: &str, out: &Path) -> Result<(), PlotError> {
    if points.is_empty() {
        return Err(PlotError::Setting("--costs: no point to draw".into()));
    }
    render(
        &Costs {
            points,
            title: title.to_string(),
        },
        out,
    )
}

struct Costs<'a> {
    points: &'a [CostPoint],
    title: String,
}

/// A round step for about `n` ticks over `span`.
fn step(span: f64, n: f64) -> f64 {
    let raw = (span / n).max(1e-12);
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
}

impl Figure for Costs<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 620)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let ts: Vec<f64> = self.points.iter().map(|p| p.t).collect();
        let es: Vec<f64> = self.points.iter().map(|p| p.e).collect();
        let (t_lo, t_hi) = ts
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
        let e_hi = es.iter().fold(0.0_f64, |a, v| a.max(*v));
        let dt = step((t_hi - t_lo).max(1.0), 6.0);
        // Room on the left for the optima's labels, which sit left of them.
        let x0 = (t_lo / dt).floor() * dt - 3.0 * dt;
        let x1 = (t_hi / dt).ceil() * dt + 2.0 * dt;
        let de = step(e_hi.max(0.1), 6.0);
        let y1 = (e_hi / de).ceil() * de + de;
        let mut ch = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 20))
            .margin(18)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, 0.0..y1)
            .map_err(msg)?;
        let nx = ((x1 - x0) / dt).round() as usize + 1;
        let ny = (y1 / de).round() as usize + 1;
        ch.configure_mesh()
            .disable_x_mesh()
            .y_labels(ny)
            .x_labels(nx)
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(225, 225, 225))
            .x_desc("landing time T")
            .y_desc("control energy E")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| {
                if de < 1.0 {
                    format!("{v:.1}")
                } else {
                    format!("{v:.0}")
                }
            })
            .draw()
            .map_err(msg)?;
        let blue = RGBColor(30, 90, 180);
        let red = RGBColor(200, 40, 40);
        let mut optima: Vec<&CostPoint> = self
            .points
            .iter()
            .filter(|p| matches!(p.source, CostSource::Optimum { .. }))
            .collect();
        optima.sort_by(|a, b| a.t.total_cmp(&b.t));
        if optima.len() > 1 {
            ch.draw_series(LineSeries::new(
                optima.iter().map(|p| (p.t, p.e)),
                blue.stroke_width(2),
            ))
            .map_err(msg)?
            .label("optimal control (glider oc)")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(2))
            });
        }
        let font = ("sans-serif", 14).into_font();
        // Label boxes placed so far (pixels), starting with every marker, so
        // that no label covers a point or another label.
        let mut taken: Vec<Rect> = self
            .points
            .iter()
            .map(|p| {
                let (x, y) = ch.backend_coord(&(p.t, p.e));
                Rect::around(x, y, 7)
            })
            .collect();
        let mut place =
            |(x, y): (i32, i32), text: &str, prefer_left: bool| -> Result<(i32, i32), String> {
                let (w, h) = root
                    .estimate_text_size(text, &TextStyle::from(font.clone()))
                    .map_err(msg)?;
                let (w, h) = (w as i32, h as i32);
                // Candidate top-left corners: beside the point (left first for
                // the optima, whose line rises to the left), then stepped away
                // from it vertically.
                let mut cands = Vec::new();
                for k in 0..8 {
                    let dy = k * (h + 2);
                    let sides: [(i32, i32); 4] = [
                        (x - 9 - w, y + 7 + dy),
                        (x + 11, y - h / 2 - dy),
                        (x + 11, y + 7 + dy),
                        (x - 9 - w, y - 7 - h - dy),
                    ];
                    if prefer_left {
                        cands.extend(sides);
                    } else {
                        cands.extend([sides[1], sides[2], sides[3], sides[0]]);
                    }
                }
                let (px, py) = root.dim_in_pixel();
                let inside =
                    |r: &Rect| r.x0 >= 0 && r.y0 >= 0 && r.x1 <= px as i32 && r.y1 <= py as i32;
                let pick = cands
                    .iter()
                    .map(|&(cx, cy)| Rect {
                        x0: cx,
                        y0: cy,
                        x1: cx + w,
                        y1: cy + h,
                    })
                    .find(|r| inside(r) && !taken.iter().any(|t| t.overlaps(r)))
                    .unwrap_or(Rect {
                        x0: cands[0].0,
                        y0: cands[0].1,
                        x1: cands[0].0 + w,
                        y1: cands[0].1 + h,
                    });
                taken.push(pick);
                Ok((pick.x0 - x, pick.y0 - y))
            };
        for p in &optima {
            ch.draw_series(std::iter::once(Circle::new((p.t, p.e), 5, blue.filled())))
                .map_err(msg)?;
        }
        for p in &optima {
            let text = format!("{} (T {:.1}, E {:.3})", p.label, p.t, p.e);
            let off = place(ch.backend_coord(&(p.t, p.e)), &text, true)?;
            ch.draw_series(std::iter::once(
                EmptyElement::at((p.t, p.e))
                    + Text::new(
                        text,
                        off,
                        font.clone()
                            .color(&blue)
                            .pos(Pos::new(HPos::Left, VPos::Top)),
                    ),
            ))
            .map_err(msg)?;
        }
        let mut first = true;
        for p in self
            .points
            .iter()
            .filter(|p| p.source == CostSource::Policy)
        {
            let s = ch
                .draw_series(std::iter::once(TriangleMarker::new(
                    (p.t, p.e),
                    7,
                    red.filled(),
                )))
                .map_err(msg)?;
            if first {
                s.label("policy (flight from the origin)")
                    .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, red.filled()));
                first = false;
            }
        }
        for p in self
            .points
            .iter()
            .filter(|p| p.source == CostSource::Policy)
        {
            let text = format!("{} (T {:.1}, E {:.3})", p.label, p.t, p.e);
            let off = place(ch.backend_coord(&(p.t, p.e)), &text, false)?;
            ch.draw_series(std::iter::once(
                EmptyElement::at((p.t, p.e))
                    + Text::new(
                        text,
                        off,
                        font.clone()
                            .color(&red)
                            .pos(Pos::new(HPos::Left, VPos::Top)),
                    ),
            ))
            .map_err(msg)?;
        }
        ch.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(msg)?;
        Ok(())
    }
}

/// A label's or a marker's box in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Rect {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

impl Rect {
    /// The square of half-width `r` around (x, y).
    fn around(x: i32, y: i32, r: i32) -> Self {
        Self {
            x0: x - r,
            y0: y - r,
            x1: x + r,
            y1: y + r,
        }
    }

    fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("glider-costs-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn reads_optima_and_policies_and_refuses_the_rest() {
        let d = scratch("read");
        let oc = write(
            d.as_path(),
            "oc.json",
            r#"{"objective":"energy","T":135.1,"E":0.75,"status":"Solve_Succeeded","t_max":137.0}"#,
        );
        let p = read_point(&oc).unwrap();
        assert_eq!(p.label, "OC, T ≤ 137");
        assert_eq!((p.t, p.e), (135.1, 0.75));
        assert_eq!(p.source, CostSource::Optimum { t_max: Some(137.0) });
        let free = write(
            d.as_path(),
            "free.json",
            r#"{"T":148.0,"E":0.48,"status":"Solve_Succeeded","t_max":null}"#,
        );
        assert_eq!(read_point(&free).unwrap().label, "OC, T free");
        let pol = write(
            d.as_path(),
            "energy-x.json",
            r#"{"eval_f64":{"outcome":"landed","t":134.3,"e":2.0}}"#,
        );
        let p = read_point(&pol).unwrap();
        assert_eq!((p.label.as_str(), p.t, p.e), ("energy-x", 134.3, 2.0));
        let cases = [
            (
                r#"{"T":1,"E":1,"status":"Maximum_Iterations_Exceeded"}"#,
                "did not converge",
            ),
            (
                r#"{"eval_f64":{"outcome":"crashed","t":1,"e":1}}"#,
                "did not land",
            ),
            (r#"{"eval_f64":{"outcome":"landed","t":1}}"#, "eval_f64.e"),
            (r#"{"x":1}"#, "neither"),
            ("not json", "not JSON"),
        ];
        for (i, (text, want)) in cases.iter().enumerate() {
            let f = write(d.as_path(), &format!("bad{i}.json"), text);
            let e = read_point(&f).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn draws_the_plane_and_refuses_nothing_to_draw() {
        let d = scratch("draw");
        let out = d.join("et.svg");
        assert!(costs_svg(&[], "t", &out).is_err());
        assert!(!out.exists());
        let pts = [
            CostPoint {
                label: "OC, T free".into(),
                t: 148.0,
                e: 0.48,
                source: CostSource::Optimum { t_max: None },
            },
            CostPoint {
                label: "OC, T ≤ 131".into(),
                t: 131.0,
                e: 1.0,
                source: CostSource::Optimum { t_max: Some(131.0) },
            },
            CostPoint {
                label: "energy".into(),
                t: 134.3,
                e: 2.0,
                source: CostSource::Policy,
            },
        ];
        costs_svg(&pts, "E against T", &out).unwrap();
        let svg = std::fs::read_to_string(&out).unwrap();
        for want in ["OC, T free", "energy (T 134.3, E 2.000)", "landing time T"] {
            assert!(svg.contains(want), "{want}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }
}

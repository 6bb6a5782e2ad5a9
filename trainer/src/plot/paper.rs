//! The paper's Fig. 2 picture of a flight (`glider plot --style paper`):
//! the x–y plane at equal scale with the body's snapshots as ellipses of its
//! true size and aspect ratio β, filled with the colour of the torque held
//! (blue negative, red positive, a colour bar beside), the two vertex tracks
//! dashed, passive branches (control switched off, τ = 0, flown on through
//! glider-core to the ground) in grey; optionally the u–v plane beside it,
//! coloured by torque, start ▲ and end ●, without the initial transient and
//! the final perching manoeuvre.

use super::colour::{diverging, torque_limit};
use super::flight::{self, Body, Trajectory};
use super::render::{msg, render, Figure, Format};
use super::{range, PlotError};
use crate::flight::meta;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;

/// Points on each snapshot's outline (its `<polygon>` in the SVG).
pub const ELLIPSE_POINTS: usize = 48;
/// States drawn per control interval on the vertex tracks and the u–v curve.
pub const PER_INTERVAL: u32 = 10;
/// Grey of the passive branches.
pub const PASSIVE_GREY: RGBColor = RGBColor(150, 150, 150);

/// What to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperSpec {
    /// Title over the figure.
    pub title: String,
    /// The body (β, ρ*) and how the flight was integrated (Δt, substeps).
    pub body: Body,
    /// A snapshot every this many rows (control intervals), and the last row.
    pub snapshots: usize,
    /// Passive branches from this many evenly spaced rows.
    pub passive_branches: usize,
    /// The u–v panel, with the window of horizontal progress it shows.
    pub uv: Option<(f64, f64)>,
}

/// What was drawn, for the command's report.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperReport {
    /// The rows drawn as snapshots (0-based data rows).
    pub snapshot_rows: Vec<usize>,
    /// The rows the passive branches start from, and each branch's end x.
    pub branches: Vec<(usize, f64)>,
    /// The rows of the u–v panel, if drawn.
    pub uv_rows: Option<Range<usize>>,
    /// Width and height in pixels.
    pub size: (u32, u32),
}

/// The body of a trajectory: β and ρ* from the flags if given, else from
/// the CSV's sidecar (`traj.meta.json`, written by `glider simulate --out`
/// and `glider eval --out`); Δt and substeps from the sidecar, else 0.5 and
/// glider-core's default; `substeps` overrides.
///
/// # Errors
/// A sidecar that cannot be read, or β / ρ* found nowhere.
pub fn resolve_body(
    csv: &Path,
    beta: Option<f64>,
    rho: Option<f64>,
    substeps: Option<u32>,
) -> Result<Body, PlotError> {
    let meta = meta::read(csv)?;
    let side = meta::sidecar_path(csv);
    let missing = |what: &str, flag: &str| {
        PlotError::Setting(format!(
            "the body's {what} is unknown: {} has no sidecar {} (written by `glider simulate --out` \
             and `glider eval --out`); give {flag}",
            csv.display(),
            side.display()
        ))
    };
    let beta = beta
        .or(meta.as_ref().map(|m| m.beta))
        .ok_or_else(|| missing("β", "--beta"))?;
    let rho = rho
        .or(meta.as_ref().map(|m| m.rho))
        .ok_or_else(|| missing("ρ*", "--rho"))?;
    let body = Body {
        beta,
        rho,
        dt: meta.as_ref().map_or(0.5, |m| m.dt),
        substeps: substeps
            .or(meta.as_ref().map(|m| m.substeps))
            .unwrap_or(glider_core::DEFAULT_SUBSTEPS),
    };
    glider_core::Params::<f64>::new(body.beta, body.rho)
        .map_err(|e| PlotError::Setting(format!("body: {e}")))?;
    if body.substeps == 0 || body.substeps > glider_core::integrator::MAX_SUBSTEPS {
        return Err(PlotError::Setting(format!(
            "substeps {} outside 1..={}",
            body.substeps,
            glider_core::integrator::MAX_SUBSTEPS
        )));
    }
    if !(body.dt.is_finite() && body.dt > 0.0) {
        return Err(PlotError::Setting(format!(
            "Δt {} is not positive",
            body.dt
        )));
    }
    Ok(body)
}

/// Draws the paper-style figure of the trajectory `csv` into `out` (`.svg`
/// or `.png`).
///
/// # Errors
/// An output that is neither `.svg` nor `.png`, a bad trajectory (no rows,
/// a non-finite value), bad settings, drawing errors. Nothing is written
/// then.
pub fn paper_figure(csv: &Path, out: &Path, spec: &PaperSpec) -> Result<PaperReport, PlotError> {
    Format::of(out)?;
    if spec.snapshots == 0 {
        return Err(PlotError::Setting("--snapshots must be at least 1".into()));
    }
    if let Some((a, b)) = spec.uv {
        if !(a.is_finite() && b.is_finite() && (0.0..=1.0).contains(&a) && a < b && b <= 1.0) {
            return Err(PlotError::Setting(format!(
                "--uv-window {a},{b}: need 0 ≤ FROM < TO ≤ 1"
            )));
        }
    }
    let f = Trajectory::read(csv)?;
    let fig = PaperFigure::new(&f, spec)?;
    render(&fig, out)?;
    Ok(PaperReport {
        snapshot_rows: fig.snaps.clone(),
        branches: fig
            .branches
            .iter()
            .map(|(i, b)| (*i, b.last().map_or(f64::NAN, |r| r[1])))
            .collect(),
        uv_rows: fig.uv.as_ref().map(|u| u.rows.clone()),
        size: fig.size(),
    })
}

struct UvPanel {
    rows: Range<usize>,
    curve: Vec<(f64, f64, f64)>,
    caption: String,
}

struct PaperFigure<'a> {
    f: &'a Trajectory,
    spec: &'a PaperSpec,
    snaps: Vec<usize>,
    branches: Vec<(usize, Vec<[f64; 8]>)>,
    tracks: [Vec<(f64, f64)>; 2],
    uv: Option<UvPanel>,
    limit: f64,
    xr: Range<f64>,
    yr: Range<f64>,
    xy_h: u32,
}

// Pixel layout of the x–y panel.
const TITLE_H: u32 = 40;
const XY_W: u32 = 1400;
const MARGIN: u32 = 12;
const Y_LABELS: u32 = 60;
const X_LABELS: u32 = 45;
const BAR_W: u32 = 110;
const MIN_PLOT_H: u32 = 240;
const MAX_PLOT_H: u32 = 900;

impl<'a> PaperFigure<'a> {
    fn new(f: &'a Trajectory, spec: &'a PaperSpec) -> Result<Self, PlotError> {
        let n = f.rows.len();
        let body = &spec.body;
        let snaps = flight::snapshot_rows(n, spec.snapshots);
        let mut branches = Vec::new();
        for i in flight::branch_rows(n, spec.passive_branches) {
            branches.push((i, flight::passive_branch(f, i, body)?));
        }
        let dense = flight::dense(f, body, 0..n, PER_INTERVAL)?;
        let mut tracks = [Vec::new(), Vec::new()];
        for (s, _) in &dense {
            let [a, b] = flight::vertices(s);
            tracks[0].push(a);
            tracks[1].push(b);
        }
        let uv = match spec.uv {
            None => None,
            Some((from, to)) => {
                let rows = flight::uv_rows(f, from, to);
                let curve = flight::dense(f, body, rows.clone(), PER_INTERVAL)?
                    .iter()
                    .map(|(s, tau)| (s.u, s.v, *tau))
                    .collect();
                let caption = if rows.is_empty() {
                    "u–v: no rows in the window".to_string()
                } else {
                    format!(
                        "u–v, t = {:.1} to {:.1} ({:.0}%–{:.0}% of the way)",
                        f.rows[rows.start][0],
                        f.rows[rows.end - 1][0],
                        100.0 * from,
                        100.0 * to
                    )
                };
                Some(UvPanel {
                    rows,
                    curve,
                    caption,
                })
            }
        };
        let limit = torque_limit(f.rows.iter().map(|r| r[7]));

        // The frame: the flight with its vertices, the branches, the target.
        let xs = tracks[0]
            .iter()
            .chain(&tracks[1])
            .map(|p| p.0)
            .chain(branches.iter().flat_map(|b| b.1.iter().map(|r| r[1])));
        let ys = tracks[0]
            .iter()
            .chain(&tracks[1])
            .map(|p| p.1)
            .chain(branches.iter().flat_map(|b| b.1.iter().map(|r| r[2])));
        let target_in = f.rows.iter().any(|r| r[1] > 50.0);
        let (tx, ty) = if target_in {
            (vec![100.0], vec![-50.0])
        } else {
            (vec![], vec![])
        };
        let xr = range(xs.chain(tx), 0.03);
        // A flight (or branch) that reaches the ground shows the ground
        // under the whole frame, recess included.
        let last = &f.rows[n - 1];
        let landed = (last[2] - glider_core::ground(last[1])).abs() < 1e-6;
        let samples: usize = if landed || !branches.is_empty() {
            201
        } else {
            0
        };
        let ground = (0..samples)
            .map(|k| glider_core::ground(xr.start + (xr.end - xr.start) * k as f64 / 200.0));
        let yr = range(ys.chain(ty).chain(ground), 0.05);
        let plot_w = (XY_W - 2 * MARGIN - Y_LABELS) as f64;
        let plot_h = (plot_w * (yr.end - yr.start) / (xr.end - xr.start))
            .clamp(MIN_PLOT_H as f64, MAX_PLOT_H as f64)
            .round() as u32;
        let xy_h = plot_h + 2 * MARGIN + X_LABELS;
        Ok(Self {
            f,
            spec,
            snaps,
            branches,
            tracks,
            uv,
            limit,
            xr,
            yr,
            xy_h,
        })
    }

    fn uv_w(&self) -> u32 {
        if self.uv.is_some() {
            self.xy_h.max(420)
        } else {
            0
        }
    }
}

/// Widens `r` about its centre to `span`.
fn widen(r: &Range<f64>, span: f64) -> Range<f64> {
    let c = 0.5 * (r.start + r.end);
    (c - 0.5 * span)..(c + 0.5 * span)
}

impl Figure for PaperFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (XY_W + BAR_W + self.uv_w(), TITLE_H + self.xy_h)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (top, body) = root.split_vertically(TITLE_H);
        top.draw(&Text::new(
            self.spec.title.as_str(),
            (MARGIN as i32, 10),
            ("sans-serif", 22).into_font(),
        ))
        .map_err(msg)?;
        let (xy, rest) = body.split_horizontally(XY_W);
        let (bar, uv) = rest.split_horizontally(BAR_W);
        self.draw_xy(&xy)?;
        self.draw_bar(&bar)?;
        if let Some(p) = &self.uv {
            draw_uv(&uv, p, self.limit)?;
        }
        Ok(())
    }
}

impl PaperFigure<'_> {
    fn draw_xy<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        // Equal scale: measure the plotting area, then widen the range of
        // the axis with room to spare so that one unit is as many pixels
        // along x as along y.
        let (pw, ph) = {
            let probe = ChartBuilder::on(area)
                .margin(MARGIN)
                .x_label_area_size(X_LABELS)
                .y_label_area_size(Y_LABELS)
                .build_cartesian_2d(0.0..1.0, 0.0..1.0)
                .map_err(msg)?;
            let (w, h) = probe.plotting_area().dim_in_pixel();
            (w.max(1) as f64, h.max(1) as f64)
        };
        let (sx, sy) = (self.xr.end - self.xr.start, self.yr.end - self.yr.start);
        let scale = (sx / pw).max(sy / ph);
        let (xr, yr) = (widen(&self.xr, scale * pw), widen(&self.yr, scale * ph));
        let mut ch = ChartBuilder::on(area)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(xr.clone(), yr)
            .map_err(msg)?;
        ch.configure_mesh()
            .disable_mesh()
            .x_desc("x")
            .y_desc("y")
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(msg)?;
        ch.draw_series(LineSeries::new(
            super::ground_points(&xr),
            BLACK.stroke_width(2),
        ))
        .map_err(msg)?
        .label("ground")
        .legend(|(a, b)| PathElement::new(vec![(a, b), (a + 20, b)], BLACK.stroke_width(2)));
        for (k, (_, b)) in self.branches.iter().enumerate() {
            let s = ch
                .draw_series(LineSeries::new(
                    b.iter().map(|r| (r[1], r[2])),
                    PASSIVE_GREY.stroke_width(2),
                ))
                .map_err(msg)?;
            if k == 0 {
                s.label("passive, τ = 0").legend(|(a, b)| {
                    PathElement::new(vec![(a, b), (a + 20, b)], PASSIVE_GREY.stroke_width(2))
                });
            }
        }
        for (k, t) in self.tracks.iter().enumerate() {
            let s = ch
                .draw_series(DashedLineSeries::new(t.iter().copied(), 5, 4, BLACK.into()))
                .map_err(msg)?;
            if k == 0 {
                s.label("vertex tracks").legend(|(a, b)| {
                    EmptyElement::at((a, b))
                        + PathElement::new(vec![(0, 0), (6, 0)], BLACK)
                        + PathElement::new(vec![(10, 0), (16, 0)], BLACK)
                });
            }
        }
        let beta = self.spec.body.beta;
        ch.draw_series(self.snaps.iter().map(|&i| {
            let c = diverging(self.f.rows[i][7], self.limit);
            Polygon::new(
                flight::ellipse(&self.f.state(i), beta, ELLIPSE_POINTS),
                c.filled(),
            )
        }))
        .map_err(msg)?;
        if self.f.rows.iter().any(|r| r[1] > 50.0) {
            // The perched body: major axis at 45° through the target.
            let h = std::f64::consts::FRAC_1_SQRT_2;
            ch.draw_series(std::iter::once(PathElement::new(
                vec![(100.0 - h, -50.0 - h), (100.0 + h, -50.0 + h)],
                RED.stroke_width(2),
            )))
            .map_err(msg)?;
            ch.draw_series(std::iter::once(Circle::new(
                (100.0, -50.0),
                5,
                RED.stroke_width(2),
            )))
            .map_err(msg)?
            .label("target x = 100, θ = 45°")
            .legend(|(a, b)| Circle::new((a + 10, b), 4, RED.stroke_width(2)));
        }
        ch.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(msg)?;
        Ok(())
    }

    fn draw_bar<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let l = self.limit;
        let mut ch = ChartBuilder::on(area)
            .margin_top(MARGIN + 30)
            .margin_bottom(MARGIN + X_LABELS)
            .margin_left(20)
            .margin_right(BAR_W as i32 - 50)
            .build_cartesian_2d(0.0..1.0, -l..l)
            .map_err(msg)?;
        let n = 200;
        ch.draw_series((0..n).map(|k| {
            let (a, b) = (
                -l + 2.0 * l * k as f64 / n as f64,
                -l + 2.0 * l * (k + 1) as f64 / n as f64,
            );
            Rectangle::new([(0.0, a), (1.0, b)], diverging(0.5 * (a + b), l).filled())
        }))
        .map_err(msg)?;
        let font = ("sans-serif", 15).into_font();
        let (bx, by) = area.get_base_pixel();
        for k in 0..=4 {
            let v = -l + 0.5 * l * k as f64;
            let (px, py) = ch.plotting_area().map_coordinate(&(1.0, v));
            let (px, py) = (px - bx, py - by);
            area.draw(&PathElement::new(vec![(px, py), (px + 5, py)], BLACK))
                .map_err(msg)?;
            area.draw(&Text::new(
                format!("{v:.1}"),
                (px + 8, py - 7),
                font.clone(),
            ))
            .map_err(msg)?;
        }
        area.draw(&Text::new(
            "τ",
            (26, MARGIN as i32 + 2),
            ("sans-serif", 22).into_font(),
        ))
        .map_err(msg)?;
        Ok(())
    }
}

fn draw_uv<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &UvPanel,
    limit: f64,
) -> Result<(), String> {
    let ur = range(p.curve.iter().map(|c| c.0), 0.08);
    let vr = range(p.curve.iter().map(|c| c.1), 0.08);
    let mut ch = ChartBuilder::on(area)
        .margin(MARGIN)
        .caption(p.caption.as_str(), ("sans-serif", 16))
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(ur, vr)
        .map_err(msg)?;
    ch.configure_mesh()
        .disable_mesh()
        .x_desc("u")
        .y_desc("v")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(msg)?;
    ch.draw_series(p.curve.windows(2).map(|w| {
        PathElement::new(
            vec![(w[0].0, w[0].1), (w[1].0, w[1].1)],
            diverging(w[0].2, limit).stroke_width(2),
        )
    }))
    .map_err(msg)?;
    if let (Some(a), Some(b)) = (p.curve.first(), p.curve.last()) {
        ch.draw_series(std::iter::once(TriangleMarker::new(
            (a.0, a.1),
            9,
            BLACK.filled(),
        )))
        .map_err(msg)?;
        ch.draw_series(std::iter::once(Circle::new((b.0, b.1), 6, BLACK.filled())))
            .map_err(msg)?;
    }
    Ok(())
}

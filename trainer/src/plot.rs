//! Figures, each as SVG or PNG by the output's extension ([`render`](mod@render)): a
//! flight (x–y path over the ground, angular velocity and torque against
//! time), the paper's Fig. 2 picture of a flight ([`paper`]), a learning
//! curve (training landings against episodes), several learning curves and
//! the energy–time plane of optima and policies ([`costs`]).

pub mod colour;
pub mod costs;
pub mod flight;
pub mod landings;
pub mod paper;
pub mod render;

use plotters::coord::Shift;
use plotters::prelude::*;
use render::{msg, render, Figure};
use std::path::Path;
use thiserror::Error;

/// Errors while reading data for, or drawing, a figure.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The input CSV could not be read or parsed.
    #[error("cannot read {path}: {msg}")]
    Input {
        /// The file.
        path: String,
        /// What went wrong.
        msg: String,
    },
    /// A column the figure needs is missing from the CSV.
    #[error("{path} has no column {column:?} (header: {header})")]
    MissingColumn {
        /// The file.
        path: String,
        /// The missing column.
        column: String,
        /// The header found.
        header: String,
    },
    /// The input is missing, not a regular file, or too large.
    #[error(transparent)]
    File(#[from] crate::fsio::InputError),
    /// The CSV holds no data row.
    #[error("{0} holds no data rows")]
    Empty(String),
    /// A trajectory row holds a value that is not a finite number.
    #[error("{path}, data row {row}: column {column} is not a finite number")]
    NonFinite {
        /// The file.
        path: String,
        /// 1-based data row (the header not counted).
        row: usize,
        /// The column.
        column: String,
    },
    /// The output is neither `.svg` nor `.png`.
    #[error("{0}: the output must end in .svg or .png")]
    Extension(String),
    /// A setting of the figure is out of range.
    #[error("{0}")]
    Setting(String),
    /// A passive branch could not be flown.
    #[error("passive branch from data row {row}: {source}")]
    Branch {
        /// 1-based data row it starts from.
        row: usize,
        /// The simulator's error.
        source: crate::flight::simulate::SimulateError,
    },
    /// The trajectory's sidecar could not be read.
    #[error(transparent)]
    Meta(#[from] crate::flight::meta::MetaError),
    /// A column the figure needs holds no finite number.
    #[error("{path}: column {column:?} holds no finite number")]
    NoFiniteValue {
        /// The file.
        path: String,
        /// The column.
        column: String,
    },
    /// Drawing failed (usually: the output cannot be written).
    #[error("cannot draw {path}: {msg}")]
    Draw {
        /// The output file.
        path: String,
        /// The backend's message.
        msg: String,
    },
}

/// Reads the named columns of a CSV file as numbers (a cell that is not a
/// number becomes NaN, so text columns such as `outcome` can be skipped);
/// a file kept only compressed (`NAME.csv.gz`) is read the same
/// ([`crate::fsio::open_table`]).
///
/// # Errors
/// The file cannot be read (or is not a regular file, or is larger than
/// [`MAX_CSV_BYTES`](crate::fsio::MAX_CSV_BYTES)), a named column is
/// missing, it has no rows, or a named column has no finite value.
pub fn read_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, PlotError> {
    let p = path.display().to_string();
    let input = |msg: String| PlotError::Input {
        path: p.clone(),
        msg,
    };
    let file = crate::fsio::open_table(path, crate::fsio::MAX_CSV_BYTES)?;
    let mut rdr = csv::Reader::from_reader(file);
    let header = rdr.headers().map_err(|e| input(e.to_string()))?.clone();
    let mut idx = Vec::new();
    for n in names {
        match header.iter().position(|h| h == *n) {
            Some(i) => idx.push(i),
            None => {
                return Err(PlotError::MissingColumn {
                    path: p,
                    column: n.to_string(),
                    header: header.iter().collect::<Vec<_>>().join(","),
                })
            }
        }
    }
    let mut cols = vec![Vec::new(); names.len()];
    for rec in rdr.records() {
        let rec = rec.map_err(|e| input(e.to_string()))?;
        for (c, &i) in cols.iter_mut().zip(&idx) {
            c.push(rec.get(i).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN));
        }
    }
    if cols[0].is_empty() {
        return Err(PlotError::Empty(p));
    }
    for (c, n) in cols.iter().zip(names) {
        if !c.iter().any(|v| v.is_finite()) {
            return Err(PlotError::NoFiniteValue {
                path: p,
                column: n.to_string(),
            });
        }
    }
    Ok(cols)
}

/// The range of the finite values of `v`, widened by `pad` times its span
/// on each side (0..1 if none is finite).
pub(crate) fn range(v: impl Iterator<Item = f64>, pad: f64) -> std::ops::Range<f64> {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let span = (hi - lo).max(1e-9);
    (lo - pad * span)..(hi + pad * span)
}

/// The ground y_G(x) at 401 evenly spaced points over `xr`, for drawing.
pub(crate) fn ground_points(xr: &std::ops::Range<f64>) -> Vec<(f64, f64)> {
    (0..=400)
        .map(|i| {
            let g = xr.start + (xr.end - xr.start) * i as f64 / 400.0;
            (g, glider_core::ground(g))
        })
        .collect()
}

/// Draws a flight from a `t,x,y,theta,u,v,w,tau` trajectory CSV (as written
/// by `glider simulate` and `glider eval --out`) into an SVG or PNG (by the
/// extension of `out`): the x–y path over the recessed ground with the
/// target, w(t) and τ(t).
///
/// # Errors
/// Input errors (no rows, a non-finite value), an output that is neither
/// `.svg` nor `.png`, drawing errors.
pub fn trajectory_svg(csv: &Path, out: &Path, title: &str) -> Result<(), PlotError> {
    render::Format::of(out)?;
    let f = flight::Trajectory::read(csv)?;
    render(&SummaryFigure { f: &f, title }, out)
}

struct SummaryFigure<'a> {
    f: &'a flight::Trajectory,
    title: &'a str,
}

impl Figure for SummaryFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 1000)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (t, x, y, w, tau) = (
            self.f.col(0),
            self.f.col(1),
            self.f.col(2),
            self.f.col(6),
            self.f.col(7),
        );
        let root = root.titled(self.title, ("sans-serif", 22)).map_err(msg)?;
        let (top, bottom) = root.split_vertically(520);
        let (mid, low) = bottom.split_vertically(240);

        let xr = range(x.iter().copied().chain([0.0, 100.0]), 0.05);
        let yr = range(y.iter().copied().chain([0.0, -60.0]), 0.05);
        let mut ch = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(xr.clone(), yr)
            .map_err(msg)?;
        ch.configure_mesh()
            .x_desc("x")
            .y_desc("y")
            .draw()
            .map_err(msg)?;
        ch.draw_series(LineSeries::new(ground_points(&xr), BLACK.stroke_width(2)))
            .map_err(msg)?
            .label("ground")
            .legend(|(a, b)| PathElement::new(vec![(a, b), (a + 20, b)], BLACK));
        ch.draw_series(LineSeries::new(
            x.iter().zip(&y).map(|(&a, &b)| (a, b)),
            BLUE.stroke_width(2),
        ))
        .map_err(msg)?
        .label("centre of mass")
        .legend(|(a, b)| PathElement::new(vec![(a, b), (a + 20, b)], BLUE));
        ch.draw_series(std::iter::once(Circle::new(
            (100.0, -50.0),
            5,
            RED.filled(),
        )))
        .map_err(msg)?
        .label("target x_G = 100")
        .legend(|(a, b)| Circle::new((a + 10, b), 4, RED.filled()));
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(msg)?;

        let tr = range(t.iter().copied(), 0.0);
        for (area, data, label, color) in [(&mid, &w, "w", GREEN), (&low, &tau, "tau", RED)] {
            let mut ch = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(35)
                .y_label_area_size(50)
                .build_cartesian_2d(tr.clone(), range(data.iter().copied(), 0.05))
                .map_err(msg)?;
            ch.configure_mesh()
                .x_desc("t")
                .y_desc(label)
                .draw()
                .map_err(msg)?;
            // Torques are held over each interval: draw them as steps.
            let pts: Vec<(f64, f64)> = if label == "tau" {
                t.windows(2)
                    .zip(data.iter())
                    .flat_map(|(tt, &v)| [(tt[0], v), (tt[1], v)])
                    .collect()
            } else {
                t.iter().copied().zip(data.iter().copied()).collect()
            };
            ch.draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(msg)?;
        }
        Ok(())
    }
}

/// Draws a learning curve from a training run's per-episode CSV (columns
/// `episode` and `x_T`) into an SVG or PNG (by the extension of `out`):
/// every stochastic training landing as a dot, and the mean |x_T − 100| of
/// the last `window` episodes on a log scale.
///
/// # Errors
/// Input errors, an output that is neither `.svg` nor `.png`, drawing errors.
pub fn learning_curve_svg(
    csv: &Path,
    out: &Path,
    title: &str,
    window: usize,
) -> Result<(), PlotError> {
    render::Format::of(out)?;
    let c = read_columns(csv, &["episode", "x_T"])?;
    let fig = CurveFigure {
        ep: &c[0],
        xt: &c[1],
        title,
        window,
    };
    render(&fig, out)
}

struct CurveFigure<'a> {
    ep: &'a [f64],
    xt: &'a [f64],
    title: &'a str,
    window: usize,
}

impl Figure for CurveFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 800)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (ep, xt, window) = (self.ep, self.xt, self.window);
        let root = root.titled(self.title, ("sans-serif", 22)).map_err(msg)?;
        let (top, low) = root.split_vertically(400);
        let er = range(ep.iter().copied(), 0.0);
        let mut ch = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(er.clone(), range(xt.iter().copied().chain([100.0]), 0.05))
            .map_err(msg)?;
        ch.configure_mesh()
            .x_desc("episode")
            .y_desc("x_T")
            .draw()
            .map_err(msg)?;
        ch.draw_series(
            ep.iter()
                .zip(xt)
                .filter(|(_, x)| x.is_finite())
                .map(|(&e, &x)| Circle::new((e, x), 1, BLUE.filled())),
        )
        .map_err(msg)?;
        ch.draw_series(LineSeries::new([(er.start, 100.0), (er.end, 100.0)], RED))
            .map_err(msg)?;

        let w = window.max(1);
        let mut mean = Vec::new();
        let mut acc = std::collections::VecDeque::new();
        let mut sum = 0.0;
        for (&e, &x) in ep.iter().zip(xt) {
            if !x.is_finite() {
                continue;
            }
            let d = (x - 100.0).abs().max(1e-6);
            acc.push_back(d);
            sum += d;
            if acc.len() > w {
                sum -= acc.pop_front().unwrap_or(0.0);
            }
            mean.push((e, sum / acc.len() as f64));
        }
        let lo = mean
            .iter()
            .map(|m| m.1)
            .fold(f64::INFINITY, f64::min)
            .max(1e-4);
        let hi = mean
            .iter()
            .map(|m| m.1)
            .fold(0.0f64, f64::max)
            .max(lo * 10.0);
        let mut ch = ChartBuilder::on(&low)
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(er, (lo * 0.8..hi * 1.2).log_scale())
            .map_err(msg)?;
        ch.configure_mesh()
            .x_desc("episode")
            .y_desc(format!("mean |x_T - 100|, last {w}"))
            .draw()
            .map_err(msg)?;
        ch.draw_series(LineSeries::new(mean, BLUE.stroke_width(2)))
            .map_err(msg)?;
        Ok(())
    }
}

/// Palette for several series in one figure.
const SERIES: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draws several learning curves in one SVG or PNG (by the extension of
/// `out`): for each named series of
/// (episode, mean |x_T − 100|) points, a line on a log scale, with a dashed
/// line at `reference` (e.g. the 0.1 landing tolerance) if given.
///
/// # Errors
/// [`PlotError::Empty`] if no series has a finite point; an output that is
/// neither `.svg` nor `.png`; drawing errors.
pub fn learning_curves_svg(
    series: &[(String, Vec<(f64, f64)>)],
    out: &Path,
    title: &str,
    reference: Option<f64>,
) -> Result<(), PlotError> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite() && p.1 > 0.0;
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.1.iter().filter(finite).copied())
        .collect();
    if pts.is_empty() {
        return Err(PlotError::Empty(title.to_string()));
    }
    render::Format::of(out)?;
    let fig = CurvesFigure {
        series,
        pts: &pts,
        title,
        reference,
    };
    render(&fig, out)
}

struct CurvesFigure<'a> {
    series: &'a [(String, Vec<(f64, f64)>)],
    pts: &'a [(f64, f64)],
    title: &'a str,
    reference: Option<f64>,
}

impl Figure for CurvesFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 500)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (series, pts, title, reference) = (self.series, self.pts, self.title, self.reference);
        let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite() && p.1 > 0.0;
        let er = range(pts.iter().map(|p| p.0).chain([0.0]), 0.0);
        let lo = pts
            .iter()
            .map(|p| p.1)
            .chain(reference)
            .fold(f64::INFINITY, f64::min)
            .max(1e-4);
        let hi = pts
            .iter()
            .map(|p| p.1)
            .fold(0.0f64, f64::max)
            .max(lo * 10.0);
        let root = root.titled(title, ("sans-serif", 20)).map_err(msg)?;
        let mut ch = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(er.clone(), (lo * 0.8..hi * 1.2).log_scale())
            .map_err(msg)?;
        ch.configure_mesh()
            .x_desc("episode")
            .y_desc("mean |x_T - 100| of training landings")
            .draw()
            .map_err(msg)?;
        for (k, (name, s)) in series.iter().enumerate() {
            let c = SERIES[k % SERIES.len()];
            ch.draw_series(LineSeries::new(
                s.iter().filter(finite).copied(),
                c.stroke_width(2),
            ))
            .map_err(msg)?
            .label(name.as_str())
            .legend(move |(a, b)| PathElement::new(vec![(a, b), (a + 20, b)], c.stroke_width(2)));
        }
        if let Some(r) = reference {
            ch.draw_series(DashedLineSeries::new(
                [(er.start, r), (er.end, r)],
                6,
                4,
                BLACK.into(),
            ))
            .map_err(msg)?
            .label(format!("{r}"))
            .legend(|(a, b)| PathElement::new(vec![(a, b), (a + 20, b)], BLACK));
        }
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(msg)?;
        Ok(())
    }
}

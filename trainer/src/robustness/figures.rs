//! Figures of a robustness study: the x–y envelopes of the perturbed
//! trajectories (paper Fig. 4b), the trajectories from the starts (Fig. 4a)
//! and a landing scatter x_T against θ_T per condition.

use super::{Condition, FlightRecord, Path2};
use crate::plot::render::{render, Figure};
use crate::plot::PlotError;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Left edge of the envelope's x bins (the task's x_min).
const X_LO: f64 = -50.0;
/// Right edge (the task's x_max).
const X_HI: f64 = 200.0;
/// Bin width in x.
const BIN: f64 = 0.5;

/// The region of the x–y plane that a set of trajectories covers: per x
/// bin of width 0.5 over [−50, 200], the lowest and highest y any of them
/// passes (segments between interval starts linearly interpolated).
#[derive(Clone, Debug, PartialEq)]
pub struct Envelope {
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl Default for Envelope {
    fn default() -> Self {
        Self::new()
    }
}

impl Envelope {
    /// An empty envelope.
    pub fn new() -> Self {
        let n = ((X_HI - X_LO) / BIN) as usize;
        Self {
            lo: vec![f64::INFINITY; n],
            hi: vec![f64::NEG_INFINITY; n],
        }
    }

    fn bin(x: f64) -> Option<usize> {
        if !(X_LO..X_HI).contains(&x) {
            return None;
        }
        Some(((x - X_LO) / BIN) as usize)
    }

    fn mark(&mut self, x: f64, y: f64) {
        if let Some(b) = Self::bin(x) {
            self.lo[b] = self.lo[b].min(y);
            self.hi[b] = self.hi[b].max(y);
        }
    }

    /// Adds one trajectory.
    pub fn add(&mut self, path: &[(f64, f64)]) {
        for w in path.windows(2) {
            let ((x0, y0), (x1, y1)) = (w[0], w[1]);
            if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
                continue;
            }
            let steps = ((x1 - x0).abs() / BIN).ceil().clamp(1.0, 2000.0) as usize;
            for k in 0..=steps {
                let f = k as f64 / steps as f64;
                self.mark(x0 + f * (x1 - x0), y0 + f * (y1 - y0));
            }
        }
        if let [(x, y)] = path {
            self.mark(*x, *y);
        }
    }

    /// The envelope as a closed polygon (upper edge left to right, lower
    /// edge back), in runs of consecutive covered bins.
    pub fn polygons(&self) -> Vec<Vec<(f64, f64)>> {
        let mut out = Vec::new();
        let mut run: Vec<usize> = Vec::new();
        let flush = |run: &mut Vec<usize>, out: &mut Vec<Vec<(f64, f64)>>| {
            if !run.is_empty() {
                let mut poly: Vec<(f64, f64)> = run
                    .iter()
                    .map(|&b| (X_LO + (b as f64 + 0.5) * BIN, self.hi[b]))
                    .collect();
                poly.extend(
                    run.iter()
                        .rev()
                        .map(|&b| (X_LO + (b as f64 + 0.5) * BIN, self.lo[b])),
                );
                out.push(poly);
                run.clear();
            }
        };
        for b in 0..self.lo.len() {
            if self.lo[b].is_finite() {
                run.push(b);
            } else {
                flush(&mut run, &mut out);
            }
        }
        flush(&mut run, &mut out);
        out
    }

    /// Covered (x, y) bounds: (x_min, x_max, y_min, y_max), if any.
    fn bounds(&self) -> Option<(f64, f64, f64, f64)> {
        let covered: Vec<usize> = (0..self.lo.len())
            .filter(|&b| self.lo[b].is_finite())
            .collect();
        let (&first, &last) = (covered.first()?, covered.last()?);
        let ylo = covered
            .iter()
            .map(|&b| self.lo[b])
            .fold(f64::INFINITY, f64::min);
        let yhi = covered
            .iter()
            .map(|&b| self.hi[b])
            .fold(f64::NEG_INFINITY, f64::max);
        Some((
            X_LO + first as f64 * BIN,
            X_LO + (last + 1) as f64 * BIN,
            ylo,
            yhi,
        ))
    }
}

/// The colour of condition σ as in the paper's Fig. 4b (blue 0.1, green
/// 0.2, orange 0.4), others from a palette.
fn colour(c: &Condition, i: usize) -> RGBColor {
    match c.sigma {
        _ if c.is_deterministic() && c.delay == 0 && c.quantize_bits == 0 => RGBColor(0, 0, 0),
        s if (s - 0.1).abs() < 1e-12 => RGBColor(31, 119, 180),
        s if (s - 0.2).abs() < 1e-12 => RGBColor(44, 160, 44),
        s if (s - 0.4).abs() < 1e-12 => RGBColor(255, 127, 14),
        _ => {
            let (r, g, b) = Palette99::pick(i + 3).to_rgba().rgb();
            RGBColor(r, g, b)
        }
    }
}

fn path_bounds(paths: &[&[(f64, f64)]]) -> (f64, f64, f64, f64) {
    let mut b = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in paths.iter().flat_map(|p| p.iter()) {
        if x.is_finite() && y.is_finite() {
            b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
        }
    }
    b
}

/// An x–y chart with axes and mesh covering the bounds `b` = (x_min,
/// x_max, y_min, y_max), widened to the origin, the target and the recess.
fn xy_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    b: (f64, f64, f64, f64),
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, String> {
    let (x0, x1) = (b.0.min(0.0) - 5.0, b.1.max(110.0) + 5.0);
    let (y0, y1) = (b.2.min(-62.0) - 2.0, b.3.max(0.0) + 3.0);
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("x")
        .y_desc("y")
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}

/// Draws the ground y_G(x) over [x0, x1] in `chart`.
fn draw_ground<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x0: f64,
    x1: f64,
) -> Result<(), String> {
    let pts = crate::plot::ground_points(&(x0..x1));
    chart
        .draw_series(LineSeries::new(
            pts,
            RGBColor(120, 120, 120).stroke_width(2),
        ))
        .map_err(|e| e.to_string())?
        .label("ground")
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 16, y)],
                RGBColor(120, 120, 120).stroke_width(2),
            )
        });
    Ok(())
}

/// `envelopes.svg` (or `.png`): per perturbed condition the envelope of
/// its trajectories, the nominal flight on top (paper Fig. 4b).
///
/// # Errors
/// [`PlotError::Draw`] if the file cannot be written.
pub fn envelopes_svg(
    out: &Path,
    conditions: &[Condition],
    envelopes: &[Envelope],
    nominal: &[(f64, f64)],
    title: &str,
) -> Result<(), PlotError> {
    render(
        &EnvelopesFigure {
            conditions,
            envelopes,
            nominal,
            title,
        },
        out,
    )
}

struct EnvelopesFigure<'a> {
    conditions: &'a [Condition],
    envelopes: &'a [Envelope],
    nominal: &'a [(f64, f64)],
    title: &'a str,
}

impl Figure for EnvelopesFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (conditions, envelopes, nominal, title) =
            (self.conditions, self.envelopes, self.nominal, self.title);
        let mut b = path_bounds(&[nominal]);
        for e in envelopes {
            if let Some((x0, x1, y0, y1)) = e.bounds() {
                b = (b.0.min(x0), b.1.max(x1), b.2.min(y0), b.3.max(y1));
            }
        }
        let (x0, x1) = (b.0.min(0.0) - 5.0, b.1.max(110.0) + 5.0);
        {
            let mut chart = xy_chart(root, title, b)?;
            // Widest spread first so that the narrower ones stay visible.
            let mut order: Vec<usize> = (0..conditions.len()).collect();
            order.sort_by(|&a, &b| conditions[b].sigma.total_cmp(&conditions[a].sigma));
            for i in order {
                if conditions[i].is_deterministic()
                    && conditions[i].delay == 0
                    && conditions[i].quantize_bits == 0
                {
                    continue;
                }
                let c = colour(&conditions[i], i);
                let polys = envelopes[i].polygons();
                for (k, poly) in polys.into_iter().enumerate() {
                    let s = chart
                        .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.45).filled())))
                        .map_err(|e| e.to_string())?;
                    if k == 0 {
                        s.label(conditions[i].name.clone()).legend(move |(x, y)| {
                            Rectangle::new([(x, y - 5), (x + 16, y + 5)], c.mix(0.45).filled())
                        });
                    }
                }
            }
            draw_ground(&mut chart, x0, x1)?;
            chart
                .draw_series(LineSeries::new(
                    nominal.iter().copied(),
                    BLACK.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label("nominal")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2))
                });
            chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE.mix(0.85))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| e.to_string())?;
            Ok(())
        }
    }
}

/// `starts.svg`: the nominal trajectories from the distinct starts (paper
/// Fig. 4a).
///
/// # Errors
/// [`PlotError::Draw`] if the file cannot be written.
pub fn starts_svg(out: &Path, paths: &[Path2], title: &str) -> Result<(), PlotError> {
    render(&StartsFigure { paths, title }, out)
}

struct StartsFigure<'a> {
    paths: &'a [Path2],
    title: &'a str,
}

impl Figure for StartsFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (paths, title) = (self.paths, self.title);
        let refs: Vec<&[(f64, f64)]> = paths.iter().map(|p| p.as_slice()).collect();
        let b = path_bounds(&refs);
        let (x0, x1) = (b.0.min(0.0) - 5.0, b.1.max(110.0) + 5.0);
        {
            let mut chart = xy_chart(root, title, b)?;
            for (i, p) in paths.iter().enumerate() {
                let c = Palette99::pick(i);
                chart
                    .draw_series(LineSeries::new(p.iter().copied(), c.stroke_width(1)))
                    .map_err(|e| e.to_string())?;
                if let Some(&s) = p.first() {
                    chart
                        .draw_series(std::iter::once(TriangleMarker::new(s, 5, c.filled())))
                        .map_err(|e| e.to_string())?;
                }
            }
            draw_ground(&mut chart, x0, x1)?;
            Ok(())
        }
    }
}

/// `landings.svg`: x_T against θ_T of the landed flights, one colour per
/// condition (at most 2000 points each, evenly picked), the target marked.
///
/// # Errors
/// [`PlotError::Draw`] if the file cannot be written.
pub fn landings_svg(
    out: &Path,
    conditions: &[Condition],
    flights: &[FlightRecord],
    title: &str,
) -> Result<(), PlotError> {
    render(
        &LandingsFigure {
            conditions,
            flights,
            title,
        },
        out,
    )
}

struct LandingsFigure<'a> {
    conditions: &'a [Condition],
    flights: &'a [FlightRecord],
    title: &'a str,
}

impl Figure for LandingsFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (conditions, flights, title) = (self.conditions, self.flights, self.title);
        let landed = |f: &&FlightRecord| f.outcome == glider_core::Outcome::Landed.name();
        let pts: Vec<&FlightRecord> = flights.iter().filter(landed).collect();
        let (mut xl, mut xh) = (95.0f64, 105.0f64);
        for f in &pts {
            if f.x_t.is_finite() {
                xl = xl.min(f.x_t);
                xh = xh.max(f.x_t);
            }
        }
        {
            let mut chart = ChartBuilder::on(root)
                .caption(title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d((xl - 1.0)..(xh + 1.0), 0.0..360.0)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("x_T")
                .y_desc("θ_T (degrees, wrapped)")
                .draw()
                .map_err(|e| e.to_string())?;
            for (ci, c) in conditions.iter().enumerate() {
                let mine: Vec<&&FlightRecord> = pts.iter().filter(|f| f.condition == ci).collect();
                let every = mine.len().div_ceil(2000).max(1);
                let col = colour(c, ci);
                chart
                    .draw_series(
                        mine.iter()
                            .step_by(every)
                            .map(|f| Circle::new((f.x_t, f.theta_t_deg), 2, col.mix(0.6).filled())),
                    )
                    .map_err(|e| e.to_string())?
                    .label(c.name.clone())
                    .legend(move |(x, y)| Circle::new((x + 8, y), 4, col.filled()));
            }
            chart
                .draw_series(std::iter::once(Cross::new(
                    (100.0, 45.0),
                    8,
                    BLACK.stroke_width(2),
                )))
                .map_err(|e| e.to_string())?
                .label("target (100, 45°)")
                .legend(|(x, y)| Cross::new((x + 8, y), 5, BLACK.stroke_width(2)));
            chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE.mix(0.85))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| e.to_string())?;
            Ok(())
        }
    }
}

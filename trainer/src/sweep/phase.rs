//! `phase.svg`, like the paper's Fig. 3: (a) the time-optimal flight
//! patterns over (ρ*, β) — triangles bounding, squares tumbling, a star
//! mixed, a diamond fluttering (in the legend only when a cell flutters), a
//! cross undetermined — with the line I = ρ*·β = 30 dashed;
//! (b) T of the time-optimal and (c) E of the energy-optimal cells against
//! β, symbols coloured by ρ* as in the paper (filled: the flight lands
//! within 0.1 and 1°; open: it does not).
use super::collect::{CellSummary, Summary};
use super::pattern::Pattern;
use super::plan::Objective;
use crate::plot::render::{msg, render, Figure};
use crate::plot::{range, PlotError};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The boundary the paper finds between bounding and tumbling.
pub const I_BOUNDARY: f64 = 30.0;

/// The paper's colour of ρ* (red 25, orange 50, yellow 100, lime 200,
/// green 400, blue 800); other values grey.
pub fn rho_colour(rho: f64) -> RGBColor {
    const PALETTE: [(f64, RGBColor); 6] = [
        (25.0, RGBColor(220, 30, 30)),
        (50.0, RGBColor(255, 140, 0)),
        (100.0, RGBColor(230, 200, 0)),
        (200.0, RGBColor(140, 220, 0)),
        (400.0, RGBColor(0, 150, 60)),
        (800.0, RGBColor(30, 60, 220)),
    ];
    PALETTE
        .iter()
        .find(|(r, _)| *r == rho)
        .map_or(RGBColor(110, 110, 110), |&(_, c)| c)
}

/// Draws the figure of `s` into `out` (SVG or PNG by the extension).
///
/// # Errors
/// [`PlotError`] from drawing or writing.
pub fn phase_svg(s: &Summary, out: &Path) -> Result<(), PlotError> {
    render(&PhaseFigure { s }, out)
}

struct PhaseFigure<'a> {
    s: &'a Summary,
}

/// A tick label: at most 4 decimals, no trailing zeros.
pub(super) fn tick(v: &f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// The distinct values of `f` over `cells`, ascending: the sweep's grid on
/// one axis, where the figure puts its grid lines and labels.
pub(super) fn grid(cells: &[&CellSummary], f: impl Fn(&CellSummary) -> f64) -> Vec<f64> {
    let mut v: Vec<f64> = cells.iter().map(|c| f(c)).filter(|x| *x > 0.0).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// A log range around the positive values of `v`.
fn log_range(v: impl Iterator<Item = f64> + Clone) -> std::ops::Range<f64> {
    let lo = v.clone().filter(|x| *x > 0.0).fold(f64::INFINITY, f64::min);
    let hi = v.filter(|x| *x > 0.0).fold(0.0, f64::max);
    if !(lo.is_finite() && hi > 0.0) {
        return 0.01..1.0;
    }
    (lo / 1.5)..(hi * 1.5)
}

/// A five-pointed star around (x, y), in pixels.
fn star(x: i32, y: i32) -> Vec<(i32, i32)> {
    (0..10)
        .map(|k| {
            let a = std::f64::consts::PI * (k as f64 / 5.0 - 0.5);
            let r = if k % 2 == 0 { 10.0 } else { 4.0 };
            (x + (r * a.cos()) as i32, y + (r * a.sin()) as i32)
        })
        .collect()
}

fn diamond(x: i32, y: i32) -> Vec<(i32, i32)> {
    vec![(x, y - 8), (x + 7, y), (x, y + 8), (x - 7, y)]
}

fn rhos(cells: &[&CellSummary]) -> Vec<f64> {
    let mut r: Vec<f64> = Vec::new();
    for c in cells {
        if !r.contains(&c.rho) {
            r.push(c.rho);
        }
    }
    r.sort_by(f64::total_cmp);
    r
}

impl PhaseFigure<'_> {
    fn pattern_map<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let cells: Vec<&CellSummary> = self
            .s
            .cells
            .iter()
            .filter(|c| c.objective == Objective::Time)
            .collect();
        let rr = log_range(self.s.cells.iter().map(|c| c.rho));
        // Room below the lowest β for the legend (lower left), so that it
        // covers no cell.
        let br = log_range(self.s.cells.iter().map(|c| c.beta));
        let br = (br.start / 3.5)..br.end;
        let mut ch = ChartBuilder::on(area)
            .caption("(a) time-optimal flight pattern", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(
                rr.clone()
                    .log_scale()
                    .with_key_points(grid(&cells, |c| c.rho)),
                br.clone()
                    .log_scale()
                    .with_key_points(grid(&cells, |c| c.beta)),
            )
            .map_err(msg)?;
        // A grid line and a label at every value of the sweep, no others.
        ch.configure_mesh()
            .x_desc("rho*")
            .y_desc("beta")
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .draw()
            .map_err(msg)?;
        // Legend entries of the symbols (black; the colours are rho*).
        let k = BLACK.filled();
        ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(msg)?
            .label("bounding")
            .legend(move |(a, b)| TriangleMarker::new((a + 10, b), 6, k));
        ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(msg)?
            .label("tumbling")
            .legend(move |(a, b)| Rectangle::new([(a + 5, b - 5), (a + 15, b + 5)], k));
        ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(msg)?
            .label("mixed")
            .legend(move |(a, b)| Polygon::new(star(a + 10, b), k));
        if cells.iter().any(|c| c.pattern == Some(Pattern::Fluttering)) {
            ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(msg)?
                .label("fluttering")
                .legend(move |(a, b)| Polygon::new(diamond(a + 10, b), k));
        }
        ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(msg)?
            .label("not flown (open circle)")
            .legend(move |(a, b)| Circle::new((a + 10, b), 4, BLACK.stroke_width(2)));
        // I = rho* beta = 30: beta = 30 / rho*.
        let line: Vec<(f64, f64)> = (0..=100)
            .map(|i| {
                let r = rr.start * (rr.end / rr.start).powf(i as f64 / 100.0);
                (r, I_BOUNDARY / r)
            })
            .filter(|&(_, b)| b >= br.start && b <= br.end)
            .collect();
        ch.draw_series(DashedLineSeries::new(line, 8, 5, BLACK.stroke_width(2)))
            .map_err(msg)?
            .label("I = rho* beta = 30")
            .legend(|(a, b)| PathElement::new(vec![(a, b), (a + 20, b)], BLACK));
        for c in cells {
            let col = rho_colour(c.rho);
            let (st, fill) = (col.stroke_width(2), col.filled());
            let at = EmptyElement::at((c.rho, c.beta));
            match c.pattern {
                Some(Pattern::Bounding) => {
                    ch.draw_series(std::iter::once(at + TriangleMarker::new((0, 0), 8, fill)))
                }
                Some(Pattern::Tumbling) => ch.draw_series(std::iter::once(
                    at + Rectangle::new([(-6, -6), (6, 6)], fill),
                )),
                Some(Pattern::Mixed) => {
                    ch.draw_series(std::iter::once(at + Polygon::new(star(0, 0), fill)))
                }
                Some(Pattern::Fluttering) => {
                    ch.draw_series(std::iter::once(at + Polygon::new(diamond(0, 0), fill)))
                }
                Some(Pattern::Undetermined) => {
                    ch.draw_series(std::iter::once(at + Cross::new((0, 0), 6, st)))
                }
                // Not flown (not finished or failed): an open circle.
                None => ch.draw_series(std::iter::once(at + Circle::new((0, 0), 4, st))),
            }
            .map_err(msg)?;
        }
        ch.configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(msg)?;
        Ok(())
    }

    fn cost<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        objective: Objective,
        title: &str,
        label: &str,
    ) -> Result<(), String> {
        let cells: Vec<&CellSummary> = self
            .s
            .cells
            .iter()
            .filter(|c| c.objective == objective)
            .collect();
        let val = |c: &CellSummary| match objective {
            Objective::Time => c.t,
            Objective::Energy => c.e,
        };
        let br = log_range(self.s.cells.iter().map(|c| c.beta));
        let yr = range(cells.iter().filter_map(|c| val(c)), 0.08);
        let mut ch = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(br.log_scale().with_key_points(grid(&cells, |c| c.beta)), yr)
            .map_err(msg)?;
        ch.configure_mesh()
            .x_desc("beta")
            .y_desc(label)
            .x_label_formatter(&tick)
            .y_labels(8)
            .max_light_lines(0)
            .draw()
            .map_err(msg)?;
        let series = rhos(&cells);
        for &rho in &series {
            let col = rho_colour(rho);
            let mut pts: Vec<(f64, f64)> = cells
                .iter()
                .filter(|c| c.rho == rho)
                .filter_map(|c| val(c).map(|v| (c.beta, v)))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            ch.draw_series(LineSeries::new(pts.clone(), col.stroke_width(1)))
                .map_err(msg)?;
            // Filled: landed within the tolerance; open: not.
            ch.draw_series(pts.iter().map(|&p| Circle::new(p, 5, col.stroke_width(2))))
                .map_err(msg)?
                .label(format!("rho* = {rho}"))
                .legend(move |(a, b)| Circle::new((a + 10, b), 5, col.filled()));
            ch.draw_series(
                cells
                    .iter()
                    .filter(|c| c.rho == rho && c.within_tolerance == Some(true))
                    .filter_map(|c| val(c).map(|v| Circle::new((c.beta, v), 5, col.filled()))),
            )
            .map_err(msg)?;
        }
        if series.is_empty() {
            return Ok(());
        }
        ch.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(msg)?;
        Ok(())
    }
}

impl Figure for PhaseFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1500, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let panels = root.split_evenly((1, 3));
        self.pattern_map(&panels[0])?;
        self.cost(&panels[1], Objective::Time, "(b) time-optimal T", "T")?;
        self.cost(&panels[2], Objective::Energy, "(c) energy-optimal E", "E")?;
        Ok(())
    }
}

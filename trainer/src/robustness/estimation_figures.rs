//! Figures of flights from sensors: the error of what the policy was fed
//! (raw readings or the filter's state) against the truth over one flight,
//! and its median and 95th percentile over many flights, per state
//! component, on log axes (the raw feed's errors are orders of magnitude
//! above the filter's).

use super::sensors::TraceRow;
use crate::plot::render::{render, Figure};
use crate::plot::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Points (t, value) of a line.
type Series = Vec<(f64, f64)>;

const NAMES: [&str; 6] = ["x", "y", "θ (degrees)", "u", "v", "w"];
const RAW: RGBColor = RGBColor(230, 120, 20);
const EKF: RGBColor = RGBColor(31, 119, 180);
const SIGMA: RGBColor = RGBColor(140, 190, 230);
/// Below this many flights still in the air an interval is not drawn in
/// the envelopes.
const MIN_FLIGHTS: usize = 20;

fn err(r: &TraceRow, i: usize) -> f64 {
    let e = (r.fed[i] - r.truth[i]).abs();
    if i == 2 {
        e.to_degrees()
    } else {
        e
    }
}

fn sd(r: &TraceRow, i: usize) -> f64 {
    if i == 2 {
        r.sd[i].to_degrees()
    } else {
        r.sd[i]
    }
}

/// A log-scale range covering the positive finite values (floor 1e-7).
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (1e-6, 1.0);
    }
    let lo = 10f64.powf(lo.max(1e-7).log10().floor());
    let hi = 10f64.powf(hi.log10().ceil()).max(lo * 10.0);
    (lo, hi)
}

/// The powers of ten from `lo` to `hi` (both powers of ten, as
/// [`log_range`] gives them).
fn decades(lo: f64, hi: f64) -> Vec<f64> {
    let (a, b) = (lo.log10().round() as i32, hi.log10().round() as i32);
    (a..=b).map(|k| 10f64.powi(k)).collect()
}

/// `10⁻³` for 0.001: a decade's label.
fn power_of_ten(v: f64) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let k = v.log10().round() as i32;
    let mut s = String::from("10");
    if k < 0 {
        s.push('⁻');
    }
    for d in k.unsigned_abs().to_string().bytes() {
        s.push(SUP[(d - b'0') as usize]);
    }
    s
}

/// A line series of positive finite points only (a log axis cannot show 0).
fn positive(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    points
        .into_iter()
        .map(|(t, v)| (t, if v.is_finite() { v.max(1e-7) } else { f64::NAN }))
        .filter(|(_, v)| v.is_finite())
        .collect()
}

/// A line in one panel: its points, colour, width and legend label.
struct Line {
    points: Vec<(f64, f64)>,
    colour: RGBColor,
    width: u32,
    label: &'static str,
}

struct Panels<'a> {
    title: &'a str,
    /// Per component, the lines.
    lines: [Vec<Line>; 6],
}

impl Figure for Panels<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 960)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let root = root
            .titled(self.title, ("sans-serif", 22))
            .map_err(|e| e.to_string())?;
        // The legend in a strip of its own, above the panels, so that it
        // covers no data.
        let (strip, body) = root.split_vertically(34);
        let mut x = 70i32;
        for l in &self.lines[0] {
            let style = l.colour.stroke_width(l.width.max(2));
            strip
                .draw(&PathElement::new(vec![(x, 17), (x + 26, 17)], style))
                .map_err(|e| e.to_string())?;
            strip
                .draw(&Text::new(l.label, (x + 32, 9), ("sans-serif", 15)))
                .map_err(|e| e.to_string())?;
            x += 48 + 8 * l.label.chars().count() as i32;
        }
        let areas = body.split_evenly((3, 2));
        let t_max = self
            .lines
            .iter()
            .flatten()
            .flat_map(|l| l.points.iter().map(|p| p.0))
            .fold(1.0f64, f64::max);
        for (i, area) in areas.iter().enumerate() {
            let (lo, hi) = log_range(
                self.lines[i]
                    .iter()
                    .flat_map(|l| l.points.iter().map(|p| p.1)),
            );
            let mut chart = ChartBuilder::on(area)
                .caption(format!("|error| in {}", NAMES[i]), ("sans-serif", 17))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d(
                    0.0..t_max,
                    (lo..hi).log_scale().with_key_points(decades(lo, hi)),
                )
                .map_err(|e| e.to_string())?;
            // A grid line and a label at each decade and each 20 of t, no
            // unlabelled minor lines.
            chart
                .configure_mesh()
                .x_desc("t")
                .x_labels(((t_max / 20.0).floor() as usize + 1).max(2))
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| power_of_ten(*v))
                .max_light_lines(0)
                .draw()
                .map_err(|e| e.to_string())?;
            for l in &self.lines[i] {
                chart
                    .draw_series(LineSeries::new(
                        l.points.iter().copied(),
                        l.colour.stroke_width(l.width),
                    ))
                    .map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    }
}

/// `estimate-vs-truth-NAME.svg`: |fed − truth| of each component over one
/// flight, the raw feed and the filter (same start, same sensor noise),
/// with the filter's own σ.
///
/// # Errors
/// [`PlotError`] if the file cannot be written.
pub fn one_flight(out: &Path, flights: &[Vec<TraceRow>; 2], title: &str) -> Result<(), PlotError> {
    let lines = std::array::from_fn(|i| {
        let series = |rows: &[TraceRow], f: &dyn Fn(&TraceRow) -> f64| {
            positive(rows.iter().map(|r| (r.t, f(r))).collect())
        };
        vec![
            Line {
                points: series(&flights[0], &|r| err(r, i)),
                colour: RAW,
                width: 2,
                label: "raw readings",
            },
            Line {
                points: series(&flights[1], &|r| sd(r, i)),
                colour: SIGMA,
                width: 2,
                label: "filter's σ",
            },
            Line {
                points: series(&flights[1], &|r| err(r, i)),
                colour: EKF,
                width: 2,
                label: "estimator",
            },
        ]
    });
    render(&Panels { title, lines }, out)
}

/// The `q` quantile (nearest rank) of `v`, sorted in place.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[k - 1]
}

/// Per interval, the median and the 95th percentile of |error| in
/// component `i` over the flights still flying (at least [`MIN_FLIGHTS`]).
fn bands(flights: &[Vec<TraceRow>], i: usize) -> (Series, Series) {
    let len = flights.iter().map(Vec::len).max().unwrap_or(0);
    let (mut med, mut p95) = (Vec::new(), Vec::new());
    for k in 0..len {
        let mut v: Vec<f64> = flights
            .iter()
            .filter_map(|f| f.get(k))
            .map(|r| err(r, i))
            .collect();
        if v.len() < MIN_FLIGHTS {
            break;
        }
        let t = flights.iter().find_map(|f| f.get(k)).map_or(0.0, |r| r.t);
        med.push((t, quantile(&mut v, 0.5)));
        p95.push((t, quantile(&mut v, 0.95)));
    }
    (positive(med), positive(p95))
}

/// `error-envelopes-NAME.svg`: per component the median and 95th
/// percentile of |fed − truth| over many flights, raw feed and filter.
///
/// # Errors
/// [`PlotError`] if the file cannot be written.
pub fn error_envelopes(
    out: &Path,
    many: &[(String, Vec<Vec<TraceRow>>); 2],
    title: &str,
) -> Result<(), PlotError> {
    let lines = std::array::from_fn(|i| {
        let (rm, rp) = bands(&many[0].1, i);
        let (em, ep) = bands(&many[1].1, i);
        vec![
            Line {
                points: rp,
                colour: RAW,
                width: 3,
                label: "raw readings, 95th percentile",
            },
            Line {
                points: rm,
                colour: RAW,
                width: 1,
                label: "raw readings, median",
            },
            Line {
                points: ep,
                colour: EKF,
                width: 3,
                label: "estimator, 95th percentile",
            },
            Line {
                points: em,
                colour: EKF,
                width: 1,
                label: "estimator, median",
            },
        ]
    });
    render(&Panels { title, lines }, out)
}

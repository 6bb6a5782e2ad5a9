//! The side-by-side figure of `glider oc --compare` (paper Figs. 5–6): the
//! OC and the policy's flights in the x–y plane over the ground, and their
//! torques against time.

use crate::plot::range;
use crate::plot::PlotError;
use plotters::prelude::*;
use std::path::Path;

/// One flight to draw: its label and its (t, x, y, τ) samples (τ held from
/// each sample to the next).
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend text (e.g. "OC: T = 115.0, E = 100.2").
    pub label: String,
    /// Times.
    pub t: Vec<f64>,
    /// x.
    pub x: Vec<f64>,
    /// y.
    pub y: Vec<f64>,
    /// Torque.
    pub tau: Vec<f64>,
}

/// Draws `curves` (at most 4 colours) into an SVG at `out`.
///
/// # Errors
/// [`PlotError::Draw`] if the file cannot be written.
pub fn compare_svg(curves: &[Curve], out: &Path, title: &str) -> Result<(), PlotError> {
    let de = |e: String| PlotError::Draw {
        path: out.display().to_string(),
        msg: e,
    };
    crate::plot::render::register_fonts()?;
    let colours = [BLUE, RED, GREEN, MAGENTA];
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| de(e.to_string()))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|e| de(e.to_string()))?;
        let (top, low) = root.split_vertically(560);
        let xr = range(
            curves
                .iter()
                .flat_map(|c| c.x.iter().copied())
                .chain([0.0, 100.0]),
            0.05,
        );
        let yr = range(
            curves
                .iter()
                .flat_map(|c| c.y.iter().copied())
                .chain([0.0, -60.0]),
            0.05,
        );
        let mut ch = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(xr.clone(), yr)
            .map_err(|e| de(e.to_string()))?;
        ch.configure_mesh()
            .x_desc("x")
            .y_desc("y")
            .draw()
            .map_err(|e| de(e.to_string()))?;
        ch.draw_series(LineSeries::new(
            crate::plot::ground_points(&xr),
            BLACK.stroke_width(2),
        ))
        .map_err(|e| de(e.to_string()))?
        .label("ground")
        .legend(|(a, b)| PathElement::new(vec![(a, b), (a + 20, b)], BLACK));
        for (c, col) in curves.iter().zip(colours) {
            ch.draw_series(LineSeries::new(
                c.x.iter().zip(&c.y).map(|(&a, &b)| (a, b)),
                col.stroke_width(2),
            ))
            .map_err(|e| de(e.to_string()))?
            .label(c.label.clone())
            .legend(move |(a, b)| PathElement::new(vec![(a, b), (a + 20, b)], col.stroke_width(2)));
        }
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| de(e.to_string()))?;

        let tr = range(curves.iter().flat_map(|c| c.t.iter().copied()), 0.0);
        let mut ch = ChartBuilder::on(&low)
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(tr, -1.1..1.1)
            .map_err(|e| de(e.to_string()))?;
        ch.configure_mesh()
            .x_desc("t")
            .y_desc("tau")
            .draw()
            .map_err(|e| de(e.to_string()))?;
        for (c, col) in curves.iter().zip(colours) {
            let pts: Vec<(f64, f64)> =
                c.t.windows(2)
                    .zip(&c.tau)
                    .flat_map(|(tt, &v)| [(tt[0], v), (tt[1], v)])
                    .collect();
            ch.draw_series(LineSeries::new(pts, col.stroke_width(1)))
                .map_err(|e| de(e.to_string()))?;
        }
        root.present().map_err(|e| de(e.to_string()))?;
    }
    crate::fsio::write_atomic(out, svg.as_bytes()).map_err(|e| de(e.to_string()))
}

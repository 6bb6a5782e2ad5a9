//! `oc-ratio.svg`: the policies against the optimal control of their own
//! problem over (ρ*, β) — a map the paper does not have. Three panels:
//! T / T_oc of the time cells, E / E_oc with T free and E / E_oc no later
//! than the policy's own T of the energy cells; each cell a square coloured
//! by the ratio (log scale from 1, white, to 10 and beyond, dark) with the
//! ratio written in it, "–" where the policy or a valid optimum is missing
//! ("failed" where the cell's solve failed, "missed" where the policy does
//! not land within tolerance).
use super::collect::{CellSummary, Summary};
use super::phase::{grid, tick};
use super::plan::Objective;
use crate::plot::render::{msg, render, Figure};
use crate::plot::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Draws the map of `s` into `out` (SVG or PNG by the extension).
///
/// # Errors
/// [`PlotError`] from drawing or writing.
pub fn oc_ratio_svg(s: &Summary, out: &Path) -> Result<(), PlotError> {
    render(&RatioMap { s }, out)
}

struct RatioMap<'a> {
    s: &'a Summary,
}

/// The colour of a ratio r ≥ 1: white at 1 to dark red at 10 (log).
fn colour(r: f64) -> RGBColor {
    let t = (r.max(1.0).log10()).clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(lerp(255.0, 150.0), lerp(255.0, 20.0), lerp(255.0, 30.0))
}

type Pick = fn(&CellSummary) -> Option<f64>;

impl RatioMap<'_> {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        title: &str,
        objective: Objective,
        pick: Pick,
        own_problem: bool,
    ) -> Result<(), String> {
        let cells: Vec<&CellSummary> = self
            .s
            .cells
            .iter()
            .filter(|c| c.objective == objective)
            .collect();
        let all: Vec<&CellSummary> = self.s.cells.iter().collect();
        let rhos = grid(&all, |c| c.rho);
        let betas = grid(&all, |c| c.beta);
        let (nx, ny) = (rhos.len().max(1), betas.len().max(1));
        let mut ch = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)
            .map_err(msg)?;
        let xs = rhos.clone();
        let ys = betas.clone();
        let label = |vals: &[f64], v: f64| -> String {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < vals.len() {
                tick(&vals[i as usize])
            } else {
                String::new()
            }
        };
        ch.configure_mesh()
            .disable_mesh()
            .x_desc("rho*")
            .y_desc("beta")
            .x_labels(nx)
            .y_labels(ny)
            .x_label_formatter(&|v| label(&xs, *v))
            .y_label_formatter(&|v| label(&ys, *v))
            .draw()
            .map_err(msg)?;
        for c in cells {
            let (Some(i), Some(j)) = (
                rhos.iter().position(|r| *r == c.rho),
                betas.iter().position(|b| *b == c.beta),
            ) else {
                continue;
            };
            let (x, y) = (i as f64, j as f64);
            let r = pick(c);
            let fill = r.map_or(RGBColor(235, 235, 235), colour);
            ch.draw_series(std::iter::once(Rectangle::new(
                [(x - 0.47, y - 0.47), (x + 0.47, y + 0.47)],
                fill.filled(),
            )))
            .map_err(msg)?;
            // A failed solve of the panel's own problem says so, and so does
            // a policy that misses the landing (no comparable cost).
            let failed = r.is_none() && own_problem && c.oc_error.is_some();
            let missed = r.is_none() && !failed && c.within_tolerance == Some(false);
            let none = if failed {
                "failed"
            } else if missed {
                "missed"
            } else {
                "–"
            };
            let text = r.map_or(none.into(), |r| {
                if r < 10.0 {
                    format!("{r:.3}")
                } else {
                    format!("{r:.1}")
                }
            });
            let dark = r.is_some_and(|r| r > 3.0);
            let style = ("sans-serif", 15)
                .into_font()
                .color(if dark { &WHITE } else { &BLACK })
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Center,
                    plotters::style::text_anchor::VPos::Center,
                ));
            ch.draw_series(std::iter::once(Text::new(text, (x, y), style)))
                .map_err(msg)?;
        }
        Ok(())
    }
}

impl Figure for RatioMap<'_> {
    fn size(&self) -> (u32, u32) {
        (1500, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (top, body) = root.split_vertically(40);
        top.draw(&Text::new(
            format!(
                "policy / optimal control of the same problem ({} of {} cells with a valid optimum); 1 = optimal; grey: no ratio (missed: the policy does not land within 0.1 and 1°)",
                self.s.oc_valid, self.s.planned
            ),
            (20, 12),
            ("sans-serif", 18),
        ))
        .map_err(msg)?;
        let panels = body.split_evenly((1, 3));
        self.panel(
            &panels[0],
            "(a) time: T / T_oc",
            Objective::Time,
            |c| c.rl_over_oc,
            true,
        )?;
        self.panel(
            &panels[1],
            "(b) energy: E / E_oc, T free",
            Objective::Energy,
            |c| c.rl_over_oc,
            true,
        )?;
        self.panel(
            &panels[2],
            "(c) energy: E / E_oc, T <= the policy's T",
            Objective::Energy,
            |c| c.rl_over_oc_at_t,
            false,
        )?;
        Ok(())
    }
}

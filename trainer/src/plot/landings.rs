//! Paper Fig. 7: the distribution of the training landing positions x_T
//! against the episode, one heat map per run — the fraction of a block of
//! episodes' landings in each bin of x_T, darker for more, with x_G marked.

use super::render::{msg, render, Figure};
use super::PlotError;
use glider_core::X_GOAL;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Lowest x_T drawn (the task's bound −50).
pub const X_LO: f64 = -50.0;
/// Highest x_T drawn (the task's bound 200).
pub const X_HI: f64 = 200.0;
/// Bins of x_T between [`X_LO`] and [`X_HI`] (2.5 wide).
pub const BINS: usize = 100;

/// One run's landings: a label and (episode, x_T) of its landed episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct RunLandings {
    /// The panel's label (e.g. `racer seed 1`).
    pub label: String,
    /// Episodes seen in the run (the x axis ends there).
    pub episodes: u64,
    /// (episode, x_T) of every landing.
    pub landings: Vec<(u64, f64)>,
}

/// The counts of landings per block of `block` episodes (block k holds
/// episodes k·block + 1 ..= (k + 1)·block) and bin of x_T ([`BINS`] bins
/// over [`X_LO`], [`X_HI`]; landings outside are not counted): `counts[k][b]`.
pub fn histogram(run: &RunLandings, block: u64) -> Vec<[u32; BINS]> {
    let block = block.max(1);
    let blocks = run.episodes.div_ceil(block).max(1) as usize;
    let mut counts = vec![[0u32; BINS]; blocks];
    let width = (X_HI - X_LO) / BINS as f64;
    for &(ep, x) in &run.landings {
        let k = ((ep.max(1) - 1) / block) as usize;
        if k >= blocks || !(X_LO..=X_HI).contains(&x) {
            continue;
        }
        let b = (((x - X_LO) / width) as usize).min(BINS - 1);
        counts[k][b] += 1;
    }
    counts
}

/// Draws the heat maps of `runs` (one panel each, stacked) into `out`
/// (SVG or PNG by the extension).
///
/// # Errors
/// [`PlotError::Empty`] without runs or landings, and the rendering errors.
pub fn landings_heatmap(
    runs: &[RunLandings],
    block: u64,
    out: &Path,
    title: &str,
) -> Result<(), PlotError> {
    if runs.is_empty() || runs.iter().all(|r| r.landings.is_empty()) {
        return Err(PlotError::Empty(title.to_string()));
    }
    super::render::Format::of(out)?;
    let maps: Vec<Vec<[u32; BINS]>> = runs.iter().map(|r| histogram(r, block)).collect();
    render(
        &Heatmaps {
            runs,
            maps: &maps,
            block: block.max(1),
            title,
        },
        out,
    )
}

struct Heatmaps<'a> {
    runs: &'a [RunLandings],
    maps: &'a [Vec<[u32; BINS]>],
    block: u64,
    title: &'a str,
}

/// White to dark blue by `f` in [0, 1].
fn shade(f: f64) -> RGBColor {
    let f = f.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    RGBColor(lerp(255.0, 8.0), lerp(255.0, 48.0), lerp(255.0, 107.0))
}

impl Figure for Heatmaps<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 60 + 220 * self.runs.len() as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let root = root.titled(self.title, ("sans-serif", 20)).map_err(msg)?;
        let panels = root.split_evenly((self.runs.len(), 1));
        let width = (X_HI - X_LO) / BINS as f64;
        for ((run, map), area) in self.runs.iter().zip(self.maps).zip(panels.iter()) {
            let end = (map.len() as u64 * self.block) as f64;
            let mut ch = ChartBuilder::on(area)
                .caption(&run.label, ("sans-serif", 15))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..end.max(1.0), X_LO..X_HI)
                .map_err(msg)?;
            ch.configure_mesh()
                .disable_mesh()
                .x_desc("episode")
                .y_desc("x_T")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.0}"))
                .draw()
                .map_err(msg)?;
            for (k, row) in map.iter().enumerate() {
                let total: u32 = row.iter().sum();
                if total == 0 {
                    continue;
                }
                let (e0, e1) = (
                    (k as u64 * self.block) as f64,
                    ((k as u64 + 1) * self.block) as f64,
                );
                let cells = row
                    .iter()
                    .enumerate()
                    .filter(|(_, &c)| c > 0)
                    .map(|(b, &c)| {
                        // Square root: a few landings off the target stay visible.
                        let f = (c as f64 / total as f64).sqrt();
                        let y0 = X_LO + b as f64 * width;
                        Rectangle::new([(e0, y0), (e1, y0 + width)], shade(f).filled())
                    });
                ch.draw_series(cells).map_err(msg)?;
            }
            ch.draw_series(LineSeries::new(
                [(0.0, X_GOAL), (end, X_GOAL)],
                RED.stroke_width(1),
            ))
            .map_err(msg)?
            .label("x_G")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], RED));
            ch.configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(msg)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landings_fall_in_their_block_and_bin() {
        let run = RunLandings {
            label: "r".into(),
            episodes: 250,
            landings: vec![
                (1, -50.0),
                (100, 100.0),
                (101, 100.1),
                (250, 199.9),
                (7, 300.0),
            ],
        };
        let h = histogram(&run, 100);
        assert_eq!(h.len(), 3);
        assert_eq!(h[0][0], 1, "x = −50 in the first bin");
        assert_eq!(h[0][60], 1, "x = 100 starts bin 60 (−50 + 60·2.5)");
        assert_eq!(h[1][60], 1);
        assert_eq!(h[2][BINS - 1], 1);
        // 300 is beyond the task's bounds: not counted.
        assert_eq!(h.iter().flatten().sum::<u32>(), 4);
    }
}

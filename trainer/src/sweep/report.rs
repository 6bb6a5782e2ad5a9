//! The sweep's report files: `DIR/summary.json` and `DIR/summary.md`
//! ([`collect`]'s table), `DIR/phase.svg` ([`phase_svg`]) and
//! `DIR/oc-ratio.svg` ([`oc_ratio_svg`]). Here, so that
//! collecting the cells and drawing them do not import each other.

use super::collect::{collect, markdown, CollectOptions, Summary};
use super::oc_map::oc_ratio_svg;
use super::phase::phase_svg;
use super::plan::Plan;
use super::SweepError;
use crate::fsio::write_atomic;
use std::path::Path;

/// Runs `collect` and writes `summary.json`, `summary.md`, `phase.svg`
/// and `oc-ratio.svg` into `dir`.
///
/// # Errors
/// Writing the files.
pub fn write_summary(dir: &Path, plan: &Plan, opts: CollectOptions) -> Result<Summary, SweepError> {
    let s = collect(dir, plan, opts);
    let json = dir.join("summary.json");
    let text =
        serde_json::to_string_pretty(&s).map_err(|e| SweepError::Invalid(e.to_string()))? + "\n";
    write_atomic(&json, text.as_bytes()).map_err(|e| SweepError::io(&json, e))?;
    let md = dir.join("summary.md");
    write_atomic(&md, markdown(&s).as_bytes()).map_err(|e| SweepError::io(&md, e))?;
    let svg = dir.join("phase.svg");
    phase_svg(&s, &svg).map_err(|e| SweepError::Invalid(format!("{}: {e}", svg.display())))?;
    let map = dir.join("oc-ratio.svg");
    oc_ratio_svg(&s, &map).map_err(|e| SweepError::Invalid(format!("{}: {e}", map.display())))?;
    Ok(s)
}

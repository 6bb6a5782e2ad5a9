//! `glider sweep run`: every unfinished cell on this machine, J at a time,
//! each with cores / J threads, with one progress line per running cell and
//! an overall bar. Killed, the trainings die with it (see
//! [`super::cell::run_cell`]); run again, it resumes each started cell from
//! its checkpoint and skips the finished ones. Then (unless
//! `--no-fallbacks`) the cells whose policy misses the tolerance are trained
//! again by the built-in fallbacks ([`super::fallback`]).
use super::cell::{progress, run_cell, state, CellState, Ran};
use super::plan::Plan;
use super::SweepError;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// What a local run did.
#[derive(Clone, Debug, Default)]
pub struct RunReport {
    /// Cells that were finished before this run.
    pub already: usize,
    /// Cells this run trained to the end (fresh or resumed).
    pub trained: usize,
    /// Cells that failed, with why.
    pub failed: Vec<String>,
    /// Failed cells skipped (failed in an earlier run).
    pub skipped_failed: Vec<String>,
    /// What the fallbacks did (`None`: not run).
    pub fallbacks: Option<super::fallback::FallbackReport>,
}

/// Options of a local run.
#[derive(Clone, Copy, Debug)]
pub struct RunOptions {
    /// Cells at a time.
    pub jobs: usize,
    /// Cores to share among them.
    pub cores: usize,
    /// Also retry cells that failed in an earlier run.
    pub retry_failed: bool,
    /// Then run the fallbacks of the cells outside the tolerance
    /// ([`super::fallback`]), one training at a time on all the cores.
    pub fallbacks: bool,
}

/// Threads per cell: `cores / jobs`, at least 1 (unless the plan pins them).
pub fn threads_per_cell(plan: &Plan, o: RunOptions) -> usize {
    plan.budget
        .threads
        .unwrap_or((o.cores / o.jobs.max(1)).max(1))
}

/// Runs every unfinished cell of `plan` in `dir` with the `glider`
/// executable `exe`.
///
/// # Errors
/// [`SweepError::Invalid`] for `jobs == 0`; a cell's I/O error. A failed
/// training is reported in [`RunReport::failed`], not an error.
pub fn run_all(
    dir: &Path,
    plan: &Plan,
    exe: &Path,
    o: RunOptions,
) -> Result<RunReport, SweepError> {
    if o.jobs == 0 {
        return Err(SweepError::Invalid("--jobs must be at least 1".into()));
    }
    let threads = threads_per_cell(plan, o);
    let mut report = RunReport::default();
    let mut queue = VecDeque::new();
    for c in &plan.cells {
        match state(dir, c) {
            CellState::Finished => report.already += 1,
            CellState::Failed(why) if !o.retry_failed => {
                report.skipped_failed.push(format!("{}: {why}", c.name))
            }
            _ => queue.push_back(c.index),
        }
    }
    let mp = MultiProgress::new();
    if std::env::var_os("GLIDER_SWEEP_NO_PROGRESS").is_some() {
        mp.set_draw_target(ProgressDrawTarget::hidden());
    }
    let plain = mp.is_hidden();
    let overall = mp.add(ProgressBar::new(plan.cells.len() as u64));
    overall.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} cells finished, {elapsed} | {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    overall.set_position(report.already as u64);
    overall.set_message(format!("{} jobs × {} threads", o.jobs, threads));
    if plain {
        eprintln!(
            "sweep: {} cells, {} finished, {} to run, {} jobs × {} threads",
            plan.cells.len(),
            report.already,
            queue.len(),
            o.jobs,
            threads
        );
    }
    let total_steps = plan.budget.steps;
    let minutes = plan.budget.minutes;
    let cell_style = ProgressStyle::with_template("  {prefix:<32} {bar:20} {pos}/{len} {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    let queue = Mutex::new(queue);
    let running: Mutex<Vec<(usize, ProgressBar)>> = Mutex::new(Vec::new());
    let results: Mutex<Vec<(usize, Result<Ran, SweepError>)>> = Mutex::new(Vec::new());
    let done = AtomicBool::new(false);
    std::thread::scope(|sc| {
        // One thread refreshes the progress lines from the cells' logs.
        sc.spawn(|| {
            while !done.load(Ordering::Relaxed) {
                for (i, bar) in running.lock().map(|g| g.clone()).unwrap_or_default() {
                    if let Some((steps, secs)) = progress(dir, &plan.cells[i]) {
                        if minutes.is_some() && total_steps.is_none() {
                            bar.set_position(secs as u64);
                        } else {
                            bar.set_position(steps);
                        }
                        bar.set_message(format!("{steps} steps, {secs:.0} s"));
                    }
                }
                std::thread::sleep(Duration::from_millis(500));
            }
        });
        let workers: Vec<_> = (0..o.jobs)
            .map(|_| {
                sc.spawn(|| {
                    // The guard is dropped in here, not held while the cell runs.
                    let next = || queue.lock().ok().and_then(|mut q| q.pop_front());
                    while let Some(i) = next() {
                        let c = &plan.cells[i];
                        let len = match (total_steps, minutes) {
                            (None, Some(m)) => (m * 60.0) as u64,
                            (Some(s), _) => s,
                            (None, None) => crate_default_steps(),
                        };
                        let bar = mp.insert_before(&overall, ProgressBar::new(len));
                        bar.set_style(cell_style.clone());
                        bar.set_prefix(c.name.clone());
                        if plain {
                            eprintln!("sweep: cell {} {} starts", i, c.name);
                        }
                        if let Ok(mut r) = running.lock() {
                            r.push((i, bar.clone()));
                        }
                        let r = run_cell(dir, plan, i, threads, exe);
                        if let Ok(mut g) = running.lock() {
                            g.retain(|(j, _)| *j != i);
                        }
                        bar.finish_and_clear();
                        mp.remove(&bar);
                        let line = match &r {
                            Ok(_) => format!("cell {i} {} finished", c.name),
                            Err(e) => format!("cell {i} failed: {e}"),
                        };
                        if r.is_ok() {
                            overall.inc(1);
                        }
                        if plain {
                            eprintln!("sweep: {line}");
                        } else {
                            let _ = mp.println(line);
                        }
                        if let Ok(mut g) = results.lock() {
                            g.push((i, r));
                        }
                    }
                })
            })
            .collect();
        for w in workers {
            let _ = w.join();
        }
        done.store(true, Ordering::Relaxed);
    });
    overall.finish();
    for (i, r) in results.into_inner().unwrap_or_default() {
        match r {
            Ok(Ran::AlreadyFinished) => report.already += 1,
            Ok(_) => report.trained += 1,
            Err(SweepError::Cell { why, .. }) => {
                report.failed.push(format!("{}: {why}", plan.cells[i].name))
            }
            Err(e) => return Err(e),
        }
    }
    if o.fallbacks {
        let threads = plan.budget.threads.unwrap_or(o.cores.max(1));
        let f = super::fallback::run_fallbacks(dir, plan, exe, threads, &mut |c, a| {
            eprintln!(
                "sweep: cell {} {} outside the tolerance: fallback {} (rho* {}, seed {}{})",
                c.index,
                c.name,
                a.name,
                a.rho,
                a.seed,
                a.init_policy
                    .as_ref()
                    .map_or(String::new(), |p| format!(", from {p}"))
            );
        })?;
        report.fallbacks = Some(f);
    }
    Ok(report)
}

/// `glider train`'s default budget when the plan sets none (for the bar).
fn crate_default_steps() -> u64 {
    3_600_000
}

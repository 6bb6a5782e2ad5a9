//! The progress line after each episode ([`Progress`]) and the window of
//! the last 100 landings it reports ([`Landings`]).

use super::checkpointer::Clock;
use super::RunInfo;
use crate::common::{Algorithm, EpisodeSummary};
use glider_core::{Outcome, THETA_GOAL_DEG};
use std::collections::VecDeque;

/// One line of progress, after each episode.
#[derive(Clone, Debug)]
pub struct Progress {
    /// The episode.
    pub episode: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// The run's target.
    pub steps: u64,
    /// Wall-clock seconds, across resumes.
    pub wall_s: f64,
    /// Environment steps per second in this session.
    pub rate: f64,
    /// Mean |x_T − x_G| of the last 100 landings.
    pub mean_dx: f64,
    /// Mean |θ_T − θ_G| (degrees) of the last 100 landings.
    pub mean_dtheta: f64,
    /// The algorithm's status ([`Algorithm::status`]).
    pub status: String,
    /// The best evaluation so far: (episode, validation flights within 1
    /// and 5°, validation flights).
    pub best: Option<(u64, u32, u32)>,
}

impl Progress {
    /// The progress line.
    pub fn message(&self) -> String {
        let best = self.best.map_or(String::new(), |(e, k, n)| {
            format!(" | best: ep {e}, {k}/{n} val within 1 and 5°")
        });
        format!(
            "ep {} | {:.0} steps/s | last 100 landings: |x_T-100| {:.2}, |θ_T-45°| {:.1}° | {}{best}",
            self.episode, self.rate, self.mean_dx, self.mean_dtheta, self.status
        )
    }
}

impl Progress {
    /// The line after episode `episode` of `algo`'s run: `steps0` the
    /// environment steps when this session started, `validation_starts`
    /// the size of the validation set.
    pub(super) fn after<A: Algorithm>(
        algo: &A,
        episode: u64,
        info: &RunInfo,
        clock: &Clock,
        steps0: u64,
        landings: &Landings,
        validation_starts: usize,
    ) -> Self {
        let env_steps = algo.counters().env_steps;
        let (mean_dx, mean_dtheta) = landings.means();
        Progress {
            episode,
            env_steps,
            steps: info.steps,
            wall_s: clock.wall(),
            rate: (env_steps - steps0) as f64 / clock.session().max(1e-9),
            mean_dx,
            mean_dtheta,
            status: algo.status(),
            best: info.best.as_ref().map(|b| {
                let n = validation_starts as u32;
                (b.episode, n - b.score.misses.min(n), n)
            }),
        }
    }
}

/// |x_T − x_G| and |θ_T − θ_G| (degrees) of the last [`Landings::WINDOW`]
/// landings of training episodes.
#[derive(Debug, Default)]
pub(super) struct Landings(VecDeque<(f64, f64)>);

impl Landings {
    /// Landings kept.
    pub(super) const WINDOW: usize = 100;

    /// Adds the episode `s` if it landed.
    pub(super) fn push(&mut self, s: &EpisodeSummary) {
        if s.outcome == Outcome::Landed {
            self.0.push_back((
                (s.x_t - glider_core::X_GOAL).abs(),
                (s.theta_t.to_degrees() - THETA_GOAL_DEG).abs(),
            ));
            if self.0.len() > Self::WINDOW {
                self.0.pop_front();
            }
        }
    }

    /// The means of |x_T − x_G| and |θ_T − θ_G| (0 without landings).
    pub(super) fn means(&self) -> (f64, f64) {
        let n = self.0.len().max(1) as f64;
        let (dx, dth) = self
            .0
            .iter()
            .fold((0.0, 0.0), |(a, b), (x, t)| (a + x, b + t));
        (dx / n, dth / n)
    }
}

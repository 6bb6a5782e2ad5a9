//! Acting in a training episode, as both schedules do it: the network's
//! outputs for an observation, one environment step with the exploring
//! action and what is stored of it, and the end of the episode.

use super::{Racer, StoredEpisode, N_OUTPUTS, OUT_L, OUT_M, OUT_V};
use crate::common::env::{is_terminal, TrainingFlight};
use crate::common::net::Mlp;
use crate::common::standardize::Standardizer;
use crate::common::{truncated_normal, EpisodeSummary, TrainError};
use glider_core::{Outcome, N_FEATURES};
use rand_chacha::ChaCha8Rng;

/// The network's (V, l, m) for one raw observation, as the flight
/// controller computes its action (`None` before training starts).
pub(super) fn outputs_of(
    net: &Mlp,
    norm: Option<&Standardizer>,
    obs: &[f32; N_FEATURES],
) -> Option<[f32; N_OUTPUTS]> {
    let x = net.forward_one(&norm?.apply(obs));
    Some([x[OUT_V], x[OUT_L], x[OUT_M]])
}

/// One environment step of a training episode: the action drawn from
/// N(m(s), σ²) (redrawn beyond 3σ) and the step stored in `st`.
///
/// # Errors
/// [`TrainError::Episode`] if the simulation refuses the step.
pub(super) fn act_step(
    net: &Mlp,
    norm: Option<&Standardizer>,
    sigma: f64,
    rng: &mut ChaCha8Rng,
    flight: &mut TrainingFlight,
    st: &mut StoredEpisode,
) -> Result<Option<Outcome>, TrainError> {
    let obs = flight.observation();
    let (v, l, m) = match outputs_of(net, norm, &obs) {
        Some(o) => (o[0] as f64, o[1] as f64, o[2] as f64),
        None => (0.0, 0.0, 0.0),
    };
    let a = (m + sigma * truncated_normal(rng)) as f32;
    let step = flight.step(a)?;
    let d = a as f64 - m;
    let q = v - 0.5 * super::pos(l) * (d * d - sigma * sigma);
    st.obs.push(obs);
    st.action.push(a);
    st.mu_m.push(m as f32);
    st.mu_s.push(sigma as f32);
    st.reward.push(step.reward as f32);
    st.v.push(v as f32);
    st.q.push(q as f32);
    st.rho.push(1.0);
    Ok(step.outcome)
}

impl StoredEpisode {
    /// An episode with no steps yet.
    pub(super) fn empty() -> Self {
        Self {
            obs: Vec::new(),
            action: Vec::new(),
            mu_m: Vec::new(),
            mu_s: Vec::new(),
            reward: Vec::new(),
            v: Vec::new(),
            q: Vec::new(),
            rho: Vec::new(),
            q_ret: Vec::new(),
            terminal: true,
            v_end: 0.0,
        }
    }
}

impl Racer {
    /// The end of a training episode: its final observation (and V there
    /// after a truncation), the counters, and the episode stored.
    pub(super) fn finish_episode(
        &mut self,
        flight: TrainingFlight,
        mut st: StoredEpisode,
        outcome: Outcome,
    ) -> Result<EpisodeSummary, TrainError> {
        let fin = flight.observation();
        st.obs.push(fin);
        st.terminal = is_terminal(outcome);
        if !st.terminal {
            st.v_end = self.outputs(&fin).map_or(0.0, |o| o[OUT_V]);
        }
        self.episodes += 1;
        let summary = flight.summary(self.episodes, self.env_steps, self.grad_steps, outcome);
        if outcome == Outcome::NonFinite {
            self.dropped += 1;
        } else {
            st.q_ret = vec![0.0; st.action.len()];
            self.store(st);
        }
        Ok(summary)
    }
}

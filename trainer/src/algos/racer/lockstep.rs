//! Acting, and the lockstep schedule that runs acting beside learning.
//!
//! The sequential schedule ([`Racer::run_episode`] with `lockstep = false`)
//! takes, per environment step, the action and then the gradient step; the
//! gradient step ends by refreshing the Retrace targets of the episodes it
//! sampled. The lockstep schedule (`lockstep = true`) runs one *tick* per
//! environment step:
//!
//! 1. serial: draw the batch and copy its samples out of the memory;
//! 2. parallel, on two threads that share only read access to the network:
//!    - learner: the gradient of the first `lockstep_split · B` samples;
//!    - actor: the Retrace refresh of the *previous* tick's batch, the
//!      environment step (with the network as the previous tick left it, as
//!      in the sequential schedule), then the gradient of the rest of the
//!      batch;
//! 3. serial: the parts summed in order, Adam, the new ρ, V, Q stored, β.
//!
//! So a batch reads Retrace targets that miss the refresh of the batch just
//! before it, and nothing else differs from the sequential schedule but the
//! order of the generator's draws (the batch before the action). Every
//! value is computed by the same code in the same order whether the two
//! parts run on two threads or one after the other on one, so a seed gives
//! the same bits for `threads` = 1 or 2, however the threads are scheduled.
//! An episode ends with its last tick's refresh done serially, so a
//! checkpoint (between episodes) holds no pipeline state and resume is exact.

use super::{
    part_gradient, refresh_sampled, Racer, StoredEpisode, Worker, N_OUTPUTS, OUT_L, OUT_M, OUT_V,
};
use crate::common::env::{is_terminal, Flight};
use crate::common::net::Mlp;
use crate::common::standardize::Standardizer;
use crate::common::{truncated_normal, EpisodeSummary, TrainError};
use glider_core::{Outcome, N_FEATURES};
use rand_chacha::ChaCha8Rng;
use std::sync::Mutex;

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
    flight: &mut Flight,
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

/// What the actor thread of a tick owns.
struct ActorSide<'a> {
    memory: &'a mut crate::common::memory::Memory<StoredEpisode>,
    pending: &'a mut Vec<(usize, usize)>,
    rng: &'a mut ChaCha8Rng,
    flight: &'a mut Flight,
    st: &'a mut StoredEpisode,
    worker: &'a mut Worker,
    result: Option<Result<Option<Outcome>, TrainError>>,
}

impl Racer {
    /// The end of a training episode: its final observation (and V there
    /// after a truncation), the counters, and the episode stored.
    pub(super) fn finish_episode(
        &mut self,
        flight: Flight,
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

    /// One training episode in the lockstep schedule (module docs).
    pub(super) fn run_episode_lockstep(&mut self) -> Result<EpisodeSummary, TrainError> {
        let mut flight = Flight::start(&self.cfg, self.episodes, &mut self.rng)?;
        let mut st = StoredEpisode::empty();
        let mut pending: Vec<(usize, usize)> = Vec::new();
        self.ensure_workers();
        let pool = if self.cfg.threads > 1 {
            Some(self.pool(2)?)
        } else {
            None
        };
        let (gamma, lambda) = (self.cfg.gamma(), self.cfg.retrace_lambda);
        let outcome = loop {
            // 1. serial: does this tick train, and on which samples?
            let norm = self.norm.clone();
            let learns = self.learns();
            let train = match &norm {
                Some(n) if learns => {
                    self.grad_credit += self.cfg.updates_per_step;
                    let t = self.grad_credit >= 1.0;
                    if t {
                        self.grad_credit -= 1.0;
                        self.sample_batch(n);
                    }
                    t
                }
                _ => false,
            };
            let k = self.loss_consts();
            let split = self.lockstep_split_index();
            let sigma = self.sigma();
            let scale = self.reward_scale;
            // 2. parallel: the learner's part; the actor's refresh, step, part.
            let step = {
                let net = &self.net;
                let norm = norm.as_ref();
                let batch = &self.batch;
                let (w0, w1) = self.workers.split_at_mut(1);
                let learner = Mutex::new(&mut w0[0]);
                let actor = Mutex::new(ActorSide {
                    memory: &mut self.memory,
                    pending: &mut pending,
                    rng: &mut self.rng,
                    flight: &mut flight,
                    st: &mut st,
                    worker: &mut w1[0],
                    result: None,
                });
                let job = |i: usize| {
                    if i == 0 {
                        if train {
                            let mut w = learner.lock().unwrap_or_else(|e| e.into_inner());
                            part_gradient(net, k, &mut w, &batch[..split]);
                        }
                    } else {
                        let mut a = actor.lock().unwrap_or_else(|e| e.into_inner());
                        let a = &mut *a;
                        refresh_sampled(a.memory, a.pending, scale, gamma, lambda);
                        a.pending.clear();
                        a.result = Some(act_step(net, norm, sigma, a.rng, a.flight, a.st));
                        if train {
                            part_gradient(net, k, a.worker, &batch[split..]);
                        }
                    }
                };
                match &pool {
                    // A panic in a worker is a bug; `run` passes it on.
                    Some(p) => p.run(&job),
                    None => {
                        job(0);
                        job(1);
                    }
                }
                let a = actor.into_inner().unwrap_or_else(|e| e.into_inner());
                a.result.unwrap_or(Ok(None))
            }?;
            // 3. serial: apply the gradient; its refresh is the next tick's.
            self.env_steps += 1;
            if train {
                self.apply_gradient(k.c_max)?;
                pending.clone_from(&self.batch_idx);
                self.end_grad_step();
            }
            if let Some(o) = step {
                break o;
            }
        };
        refresh_sampled(
            &mut self.memory,
            &mut pending,
            self.reward_scale,
            gamma,
            lambda,
        );
        self.finish_episode(flight, st, outcome)
    }
}

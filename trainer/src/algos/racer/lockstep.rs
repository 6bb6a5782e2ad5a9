//! The lockstep schedule that runs acting beside learning (acting itself,
//! shared with the sequential schedule, is in `act.rs`).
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

use super::act::act_step;
use super::{part_gradient, refresh_sampled, Racer, StoredEpisode, Worker};
use crate::common::env::TrainingFlight;
use crate::common::{EpisodeSummary, TrainError};
use glider_core::Outcome;
use rand_chacha::ChaCha8Rng;
use std::sync::Mutex;

/// What the actor thread of a tick owns.
struct ActorSide<'a> {
    memory: &'a mut crate::common::memory::Memory<StoredEpisode>,
    pending: &'a mut Vec<(usize, usize)>,
    rng: &'a mut ChaCha8Rng,
    flight: &'a mut TrainingFlight,
    st: &'a mut StoredEpisode,
    worker: &'a mut Worker,
    result: Option<Result<Option<Outcome>, TrainError>>,
}

impl Racer {
    /// One training episode in the lockstep schedule (module docs).
    pub(super) fn run_episode_lockstep(&mut self) -> Result<EpisodeSummary, TrainError> {
        let mut flight = TrainingFlight::start(&self.cfg, self.episodes, &mut self.rng)?;
        let mut st = StoredEpisode::empty();
        let mut pending: Vec<(usize, usize)> = Vec::new();
        self.ensure_workers();
        let pool = if self.cfg.shared.threads > 1 {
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

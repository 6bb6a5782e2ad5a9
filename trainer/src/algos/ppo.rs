//! Proximal policy optimisation (PPO; Schulman, Wolski, Dhariwal, Radford &
//! Klimov 2017, arXiv:1707.06347) with GAE(λ) (Schulman et al. 2016), the
//! paper's second comparison (section 4, Fig. 7c), top to bottom, as
//! CleanRL's `ppo_continuous_action.py` and Stable-Baselines3 run it.
//!
//! 1. **Policy and value.** Two networks of the shared sizes: the actor maps
//!    the standardised observation to the mean m(s), the critic to V(s);
//!    π(a|s) = N(m(s), σ²) with a learned, state-independent log σ. τ = tanh a.
//! 2. **Warm-up.** The first [`Shared::warmup_steps`](crate::common::Shared::warmup_steps) steps, flown with the
//!    initial policy, give the observation standardisation and the reward
//!    scale 1/√(mean r²), both then frozen (CleanRL normalises with running
//!    statistics; frozen ones keep the exported policy's standardisation
//!    the one it was trained with).
//! 3. **Rollouts** ([`crate::common::rollout`]): whole episodes with the
//!    current policy until at least [`Config::rollout_steps`] steps are held;
//!    GAE(λ) per episode (bootstrap 0 after a terminal state, V(s_T) after a
//!    truncation).
//! 4. **Update** ([`sample_loss`]): [`Config::epochs`] passes over the batch
//!    in shuffled minibatches; advantages normalised per minibatch; the
//!    clipped surrogate −min(ρÂ, clip(ρ, 1 ± ε)Â), the clipped value loss
//!    ½·max((V − R)², (V_old + clip(V − V_old, ±ε) − R)²) times
//!    [`Config::vf_coef`], minus [`Config::ent_coef`] times the entropy; the
//!    gradient's global norm clipped to [`Config::max_grad_norm`]; Adam.
//!    The batch is then discarded (on-policy).

pub mod config;

pub use config::Config;

use crate::common::env::{is_terminal, TrainingFlight};
use crate::common::evaluate::Actor;
use crate::common::net::{Adam, AdamSettings, Mlp, Tape};
use crate::common::rollout::{Rollout, RolloutStep};
use crate::common::standardize::{reward_scale, Standardizer};
use crate::common::{normal, AlgoConfig, Algorithm, Counters, EpisodeSummary, TrainError};
use crate::pool::{chunk, for_each_worker, SpinPool};
use glider_core::N_FEATURES;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One sampled step as the update sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleIn {
    /// m(s) now.
    pub m: f64,
    /// log σ now.
    pub log_std: f64,
    /// V(s) now.
    pub v: f64,
    /// The action taken.
    pub a: f64,
    /// log π_old(a|s).
    pub old_log_prob: f64,
    /// V_old(s).
    pub old_v: f64,
    /// The normalised advantage.
    pub adv: f64,
    /// The value target.
    pub ret: f64,
    /// The clip range ε.
    pub clip: f64,
    /// Weight of the value loss.
    pub vf_coef: f64,
    /// Weight of the entropy bonus.
    pub ent_coef: f64,
}

/// Log-density of N(m, e^{2·log_std}) at a.
pub fn log_prob(a: f64, m: f64, log_std: f64) -> f64 {
    let z = (a - m) / log_std.exp();
    -0.5 * z * z - log_std - 0.5 * (2.0 * std::f64::consts::PI).ln()
}

/// The loss of one sampled step (module docs, point 4) and its gradient
/// with respect to (m, log σ, V): (loss, d_m, d_log_std, d_v).
pub fn sample_loss(x: &SampleIn) -> (f64, f64, f64, f64) {
    let s = x.log_std.exp();
    let d = x.a - x.m;
    let ratio = (log_prob(x.a, x.m, x.log_std) - x.old_log_prob).exp();
    let clipped = ratio.clamp(1.0 - x.clip, 1.0 + x.clip);
    let (pg1, pg2) = (-x.adv * ratio, -x.adv * clipped);
    let pg = pg1.max(pg2);
    // The unclipped term is the max (or both are equal inside the range).
    let d_ratio = if pg1 >= pg2 { -x.adv } else { 0.0 };
    let d_m_pg = d_ratio * ratio * d / (s * s);
    let d_ls_pg = d_ratio * ratio * (d * d / (s * s) - 1.0);
    let dv = x.v - x.old_v;
    let v_clip = x.old_v + dv.clamp(-x.clip, x.clip);
    let (l1, l2) = ((x.v - x.ret).powi(2), (v_clip - x.ret).powi(2));
    let v_loss = 0.5 * l1.max(l2);
    let d_v = if l1 >= l2 {
        x.v - x.ret
    } else if dv.abs() < x.clip {
        v_clip - x.ret
    } else {
        0.0
    };
    let entropy = x.log_std + 0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E).ln();
    let loss = pg + x.vf_coef * v_loss - x.ent_coef * entropy;
    (loss, d_m_pg, d_ls_pg - x.ent_coef, x.vf_coef * d_v)
}

#[derive(Clone, Debug, Default)]
struct Worker {
    actor_tape: Tape,
    critic_tape: Tape,
    x: Vec<f32>,
    d_m: Vec<f32>,
    d_v: Vec<f32>,
    actor_grad: Vec<f32>,
    critic_grad: Vec<f32>,
    d_log_std: f64,
}

/// The state of a PPO run; it serialises whole between episodes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Ppo {
    /// The run's settings.
    pub cfg: Config,
    /// The actor: standardised s → m(s).
    pub actor: Mlp,
    /// The critic: standardised s → V(s).
    pub critic: Mlp,
    /// log σ.
    pub log_std: f32,
    actor_adam: Adam,
    critic_adam: Adam,
    log_std_adam: Adam,
    /// The on-policy batch being gathered.
    pub rollout: Rollout,
    warmup_obs: Vec<[f32; N_FEATURES]>,
    warmup_rewards: Vec<f32>,
    /// Input standardisation, set when training starts.
    pub norm: Option<Standardizer>,
    /// The reward scale, set when training starts.
    pub reward_scale: f64,
    rng: ChaCha8Rng,
    /// Gradient steps (minibatches) taken.
    pub grad_steps: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    #[serde(skip)]
    workers: Vec<Worker>,
    #[serde(skip)]
    pool: Option<Arc<SpinPool>>,
}

impl Ppo {
    /// σ now.
    pub fn sigma(&self) -> f64 {
        (self.log_std as f64).exp()
    }

    fn update(&mut self) -> Result<(), TrainError> {
        let Some(norm) = self.norm.clone() else {
            return Ok(());
        };
        let threads = self.cfg.shared.threads;
        if self.workers.len() != threads {
            self.workers = vec![Worker::default(); threads];
        }
        let n = self.rollout.len();
        let mut order: Vec<usize> = (0..n).collect();
        for _ in 0..self.cfg.epochs {
            // Fisher–Yates with the run's generator.
            for i in (1..n).rev() {
                let j = self.rng.gen_range(0..=i);
                order.swap(i, j);
            }
            for mb in order.chunks(self.cfg.minibatch_size) {
                self.minibatch_step(&norm, mb)?;
            }
        }
        self.rollout.clear();
        Ok(())
    }

    fn minibatch_step(&mut self, norm: &Standardizer, mb: &[usize]) -> Result<(), TrainError> {
        let steps = &self.rollout.steps;
        let k = mb.len() as f64;
        let mean = mb.iter().map(|&i| steps[i].advantage).sum::<f64>() / k;
        let var = mb
            .iter()
            .map(|&i| (steps[i].advantage - mean).powi(2))
            .sum::<f64>()
            / (k - 1.0).max(1.0);
        let inv_std = 1.0 / (var.sqrt() + 1e-8);
        let (actor, critic, cfg, threads) = (
            &self.actor,
            &self.critic,
            &self.cfg,
            self.cfg.shared.threads,
        );
        let log_std = self.log_std as f64;
        let work = |w_k: usize, w: &mut Worker| {
            let part = &mb[chunk(mb.len(), threads, w_k)];
            w.x.clear();
            for &i in part {
                w.x.extend_from_slice(&norm.apply(&steps[i].obs));
            }
            actor.forward(&w.x, part.len(), &mut w.actor_tape);
            critic.forward(&w.x, part.len(), &mut w.critic_tape);
            let (m_out, v_out) = (w.actor_tape.output(), w.critic_tape.output());
            w.d_m.clear();
            w.d_v.clear();
            w.d_log_std = 0.0;
            for (j, &i) in part.iter().enumerate() {
                let st = &steps[i];
                let (_, d_m, d_ls, d_v) = sample_loss(&SampleIn {
                    m: m_out[j] as f64,
                    log_std,
                    v: v_out[j] as f64,
                    a: st.action as f64,
                    old_log_prob: st.log_prob,
                    old_v: st.value,
                    adv: (st.advantage - mean) * inv_std,
                    ret: st.ret,
                    clip: cfg.clip,
                    vf_coef: cfg.vf_coef,
                    ent_coef: cfg.ent_coef,
                });
                w.d_m.push((d_m / k) as f32);
                w.d_v.push((d_v / k) as f32);
                w.d_log_std += d_ls / k;
            }
            w.actor_grad.clear();
            w.actor_grad.resize(actor.params.len(), 0.0);
            w.critic_grad.clear();
            w.critic_grad.resize(critic.params.len(), 0.0);
            let (d_m, d_v) = (std::mem::take(&mut w.d_m), std::mem::take(&mut w.d_v));
            actor.backward(&mut w.actor_tape, &d_m, &mut w.actor_grad);
            critic.backward(&mut w.critic_tape, &d_v, &mut w.critic_grad);
            (w.d_m, w.d_v) = (d_m, d_v);
        };
        for_each_worker(&mut self.pool, &mut self.workers, &work).map_err(TrainError::Threads)?;
        // Sum in worker order, then clip the global norm.
        let (head, tail) = self.workers.split_at_mut(1);
        let h = &mut head[0];
        let mut d_ls = h.d_log_std;
        for w in tail.iter() {
            h.actor_grad
                .iter_mut()
                .zip(&w.actor_grad)
                .for_each(|(g, &x)| *g += x);
            h.critic_grad
                .iter_mut()
                .zip(&w.critic_grad)
                .for_each(|(g, &x)| *g += x);
            d_ls += w.d_log_std;
        }
        let sq = |g: &[f32]| g.iter().map(|&x| x as f64 * x as f64).sum::<f64>();
        let norm2 = (sq(&h.actor_grad) + sq(&h.critic_grad) + d_ls * d_ls).sqrt();
        if !norm2.is_finite() {
            return Err(TrainError::Diverged {
                grad_step: self.grad_steps,
                what: "gradient",
            });
        }
        if norm2 > self.cfg.max_grad_norm {
            let c = self.cfg.max_grad_norm / (norm2 + 1e-6);
            h.actor_grad.iter_mut().for_each(|g| *g *= c as f32);
            h.critic_grad.iter_mut().for_each(|g| *g *= c as f32);
            d_ls *= c;
        }
        let s = AdamSettings {
            lr: self.cfg.learning_rate,
            beta1: 0.9,
            beta2: 0.999,
            eps: self.cfg.adam_eps,
            l2: 0.0,
        };
        self.actor_adam
            .step(&mut self.actor.params, &h.actor_grad, s);
        self.critic_adam
            .step(&mut self.critic.params, &h.critic_grad, s);
        let mut ls = [self.log_std];
        self.log_std_adam.step(&mut ls, &[d_ls as f32], s);
        self.log_std = ls[0];
        if !self.log_std.is_finite()
            || !self
                .actor
                .params
                .iter()
                .chain(&self.critic.params)
                .all(|p| p.is_finite())
        {
            return Err(TrainError::Diverged {
                grad_step: self.grad_steps,
                what: "weight",
            });
        }
        self.grad_steps += 1;
        Ok(())
    }
}

impl Algorithm for Ppo {
    const NAME: &'static str = "ppo";
    type Config = Config;

    fn new(cfg: Config) -> Result<Self, TrainError> {
        cfg.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.shared.seed);
        let sizes = cfg.shared().layer_sizes(1);
        let actor = Mlp::new(&sizes, cfg.output_init_scale, &mut rng);
        let critic = Mlp::new(&sizes, cfg.output_init_scale, &mut rng);
        Ok(Self {
            actor_adam: Adam::new(actor.params.len()),
            critic_adam: Adam::new(critic.params.len()),
            log_std_adam: Adam::new(1),
            log_std: cfg.init_log_std as f32,
            actor,
            critic,
            rollout: Rollout::default(),
            warmup_obs: Vec::new(),
            warmup_rewards: Vec::new(),
            norm: None,
            reward_scale: 1.0,
            rng,
            grad_steps: 0,
            env_steps: 0,
            episodes: 0,
            workers: Vec::new(),
            pool: None,
            cfg,
        })
    }

    fn config(&self) -> &Config {
        &self.cfg
    }

    fn config_mut(&mut self) -> &mut Config {
        &mut self.cfg
    }

    fn run_episode(&mut self) -> Result<EpisodeSummary, TrainError> {
        let mut flight = TrainingFlight::start(&self.cfg, self.episodes, &mut self.rng)?;
        let norm = self.norm.clone();
        let sigma = self.sigma();
        let outcome = loop {
            let obs = flight.observation();
            let (m, v) = match &norm {
                Some(n) => {
                    let x = n.apply(&obs);
                    (
                        self.actor.forward_one(&x)[0] as f64,
                        self.critic.forward_one(&x)[0] as f64,
                    )
                }
                None => (0.0, 0.0),
            };
            let a = (m + sigma * normal(&mut self.rng)) as f32;
            let step = flight.step(a)?;
            self.env_steps += 1;
            if norm.is_some() {
                self.rollout.push(RolloutStep {
                    obs,
                    action: a,
                    log_prob: log_prob(a as f64, m, self.log_std as f64),
                    value: v,
                    reward: self.reward_scale * step.reward as f32 as f64,
                    advantage: 0.0,
                    ret: 0.0,
                });
            } else {
                self.warmup_obs.push(obs);
                self.warmup_rewards.push(step.reward as f32);
            }
            if let Some(o) = step.outcome {
                break o;
            }
        };
        let fin = flight.observation();
        self.episodes += 1;
        match &norm {
            Some(n) => {
                let v_end = if is_terminal(outcome) {
                    0.0
                } else {
                    self.critic.forward_one(&n.apply(&fin))[0] as f64
                };
                self.rollout
                    .finish_episode(v_end, self.cfg.gamma, self.cfg.gae_lambda);
                if self.rollout.len() >= self.cfg.rollout_steps {
                    self.update()?;
                }
            }
            None => {
                self.warmup_obs.push(fin);
                if self.warmup_rewards.len() >= self.cfg.shared.warmup_steps {
                    self.norm = Some(Standardizer::from_observations(self.warmup_obs.iter()));
                    self.reward_scale =
                        reward_scale(self.warmup_rewards.iter(), self.warmup_rewards.len());
                    self.warmup_obs = Vec::new();
                    self.warmup_rewards = Vec::new();
                }
            }
        }
        Ok(flight.summary(self.episodes, self.env_steps, self.grad_steps, outcome))
    }

    fn counters(&self) -> Counters {
        Counters {
            episodes: self.episodes,
            env_steps: self.env_steps,
            grad_steps: self.grad_steps,
        }
    }

    fn actor(&self) -> Option<Actor<'_>> {
        Some(Actor {
            norm: self.norm.as_ref()?,
            net: &self.actor,
            row: 0,
        })
    }

    fn status(&self) -> String {
        format!("σ {:.3}", self.sigma())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> SampleIn {
        SampleIn {
            m: 0.2,
            log_std: -0.4,
            v: 0.5,
            a: 0.45,
            old_log_prob: 0.1,
            old_v: 0.45,
            adv: 1.3,
            ret: 1.1,
            clip: 0.2,
            vf_coef: 0.5,
            ent_coef: 0.01,
        }
    }

    fn check(x: SampleIn) {
        let (_, d_m, d_ls, d_v) = sample_loss(&x);
        let h = 1e-6;
        let fd = |g: &dyn Fn(&mut SampleIn, f64)| {
            let (mut p, mut m) = (x, x);
            g(&mut p, h);
            g(&mut m, -h);
            (sample_loss(&p).0 - sample_loss(&m).0) / (2.0 * h)
        };
        for (name, an, num) in [
            ("m", d_m, fd(&|s, h| s.m += h)),
            ("log_std", d_ls, fd(&|s, h| s.log_std += h)),
            ("v", d_v, fd(&|s, h| s.v += h)),
        ] {
            assert!(
                (an - num).abs() < 1e-6 * (1.0 + num.abs()),
                "{name}: {an} vs {num}"
            );
        }
    }

    #[test]
    fn ppo_loss_gradient_matches_finite_differences() {
        let x = base();
        // Inside the clip range (ratio ≈ 1.2 > 1 + ε would clip; pick the
        // old log-probability so that the ratio is 1.05).
        let inside = SampleIn {
            old_log_prob: log_prob(x.a, x.m, x.log_std) - 1.05f64.ln(),
            ..x
        };
        check(inside);
        // Clipped with a positive advantage: no policy gradient.
        let clipped = SampleIn {
            old_log_prob: log_prob(x.a, x.m, x.log_std) - 1.5f64.ln(),
            ..x
        };
        let (_, d_m, d_ls, _) = sample_loss(&clipped);
        assert_eq!(d_m, 0.0);
        assert!((d_ls + 0.01).abs() < 1e-15, "only the entropy term: {d_ls}");
        check(clipped);
        // A negative advantage above the range keeps the unclipped term.
        check(SampleIn {
            adv: -0.7,
            ..clipped
        });
        // The value clip: V moved beyond ε from V_old, the clipped loss larger.
        check(SampleIn {
            v: 0.9,
            old_v: 0.5,
            ret: 0.2,
            ..inside
        });
        check(SampleIn {
            v: 0.9,
            old_v: 0.5,
            ret: 1.6,
            ..inside
        });
    }
}

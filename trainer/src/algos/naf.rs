//! Normalised advantage functions (NAF; Gu, Lillicrap, Sutskever & Levine,
//! *Continuous deep Q-learning with model-based acceleration*, ICML 2016),
//! the paper's first comparison (section 4, Fig. 7b), top to bottom.
//!
//! 1. **Q.** One network maps the standardised observation s to
//!    (V(s), l(s), μ(s)); Q(s, a) = V(s) + A(s, a) with the quadratic
//!    advantage A = −½·P(s)·(a − μ(s))², P = L·Lᵀ, L = exp(l) (the action
//!    is scalar, so L and P are 1 × 1 and P > 0). The greedy action is
//!    μ(s): the mean is trained only through the critic's gradient of Q,
//!    not by a policy gradient (paper section 4).
//! 2. **Acting** ([`crate::common::env`]): a = μ(s) + σ·z, z a standard
//!    normal redrawn beyond ±3 (Gu et al. used Ornstein–Uhlenbeck noise; here
//!    white noise of a fixed σ, [`Config::noise_std`]); τ = tanh a.
//! 3. **Memory** ([`crate::common::memory`]): whole episodes, oldest out
//!    first; the standardisation is taken from the first
//!    [`Shared::warmup_steps`](crate::common::Shared::warmup_steps) transitions and frozen; rewards are divided
//!    by √(mean r²) over the memory, as for Racer.
//! 4. **Update** ([`sample_loss`]), per sampled transition (s, a, r, s′):
//!    y = r + γ·V′(s′) (V′ of the target network; 0 after a terminal
//!    state), loss ½(y − Q(s, a))²; Adam on the batch mean.
//! 5. **Target network**: θ′ ← τ·θ + (1 − τ)·θ′ after every gradient step
//!    (Polyak averaging, [`Config::polyak`]).
//!
//! The batch can be split over [`Shared::threads`](crate::common::Shared::threads) threads as Racer's is.

pub mod config;

pub use config::Config;

use crate::common::env::{is_terminal, TrainingFlight};
use crate::common::evaluate::Actor;
use crate::common::memory::{Memory, Stored};
use crate::common::net::{Adam, AdamSettings, Mlp, Tape};
use crate::common::standardize::Standardizer;
use crate::common::{
    truncated_normal, AlgoConfig, Algorithm, Counters, EpisodeSummary, TrainError,
};
use crate::pool::{chunk, for_each_worker, SpinPool};
use glider_core::{Outcome, N_FEATURES};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Network outputs: V, l (L = exp l), μ.
pub const N_OUTPUTS: usize = 3;
/// Index of V(s).
pub const OUT_V: usize = 0;
/// Index of l(s).
pub const OUT_L: usize = 1;
/// Index of μ(s) (the exported actor's row).
pub const OUT_MU: usize = 2;
/// |l| is clamped here (P = e^{2l} within e^{±10}); no gradient beyond.
pub const L_CLAMP: f64 = 5.0;

/// One sampled transition as the update sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleIn {
    /// V(s).
    pub v: f64,
    /// l(s).
    pub l: f64,
    /// μ(s).
    pub mu: f64,
    /// The action taken.
    pub a: f64,
    /// The target y = r + γ·V′(s′) (scaled units), held constant.
    pub y: f64,
    /// [`Config::mu_bound`].
    pub mu_bound: f64,
}

/// Q(s, a) = V − ½·e^{2l}·(a − μ)², l clamped to ±[`L_CLAMP`].
pub fn q_value(x: &SampleIn) -> f64 {
    let p = (2.0 * x.l.clamp(-L_CLAMP, L_CLAMP)).exp();
    x.v - 0.5 * p * (x.a - x.mu) * (x.a - x.mu)
}

/// The loss ½(y − Q)² + ½(|μ| − bound)²₊ of one transition and its
/// gradient with respect to (V, l, μ): (loss, d_v, d_l, d_mu).
pub fn sample_loss(x: &SampleIn) -> (f64, f64, f64, f64) {
    let inside = x.l.abs() < L_CLAMP;
    let p = (2.0 * x.l.clamp(-L_CLAMP, L_CLAMP)).exp();
    let d = x.a - x.mu;
    let err = x.y - q_value(x);
    let over = (x.mu.abs() - x.mu_bound).max(0.0);
    // dQ/dV = 1, dQ/dl = −P·d², dQ/dμ = P·d; d loss = −err·dQ.
    let d_l = if inside { err * p * d * d } else { 0.0 };
    let d_mu = -err * p * d + over * x.mu.signum();
    (0.5 * err * err + 0.5 * over * over, -err, d_l, d_mu)
}

/// One stored episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NafEpisode {
    /// Observations s_0..s_{n−1}, then the final s_n.
    pub obs: Vec<[f32; N_FEATURES]>,
    /// Actions a_t.
    pub action: Vec<f32>,
    /// Unscaled rewards r_t.
    pub reward: Vec<f32>,
    /// Whether s_n is terminal rather than truncated.
    pub terminal: bool,
}

impl Stored for NafEpisode {
    fn len(&self) -> usize {
        self.action.len()
    }
    fn observations(&self) -> &[[f32; N_FEATURES]] {
        &self.obs
    }
    fn rewards(&self) -> &[f32] {
        &self.reward
    }
}

#[derive(Clone, Debug, Default)]
struct Worker {
    tape: Tape,
    target_tape: Tape,
    x: Vec<f32>,
    x_next: Vec<f32>,
    d_out: Vec<f32>,
    grad: Vec<f32>,
    loss: f64,
}

/// The state of a NAF run; it serialises whole between episodes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Naf {
    /// The run's settings.
    pub cfg: Config,
    /// The network: standardised s → (V, l, μ).
    pub net: Mlp,
    /// The target network (Polyak average of `net`).
    pub target: Mlp,
    adam: Adam,
    /// Replay memory.
    pub memory: Memory<NafEpisode>,
    /// Input standardisation, set when training starts.
    pub norm: Option<Standardizer>,
    /// 1/√(mean r²) over the memory.
    pub reward_scale: f64,
    rng: ChaCha8Rng,
    grad_credit: f64,
    /// Mean loss of the last gradient step.
    pub last_loss: f64,
    /// Gradient steps taken.
    pub grad_steps: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    #[serde(skip)]
    workers: Vec<Worker>,
    #[serde(skip)]
    batch: Vec<(usize, usize)>,
    #[serde(skip)]
    pool: Option<Arc<SpinPool>>,
}

impl Naf {
    /// The network's (V, l, μ) for one raw observation (`None` before
    /// training starts), through the runtime's kernel: μ is the exported
    /// policy's action bit for bit.
    pub fn outputs(&self, obs: &[f32; N_FEATURES]) -> Option<[f32; N_OUTPUTS]> {
        let norm = self.norm.as_ref()?;
        let y = self.net.forward_one(&norm.apply(obs));
        Some([y[OUT_V], y[OUT_L], y[OUT_MU]])
    }

    /// One gradient step on a batch of transitions, then the target update.
    ///
    /// # Errors
    /// [`TrainError::Diverged`], [`TrainError::Threads`].
    pub fn grad_step(&mut self) -> Result<(), TrainError> {
        let Some(norm) = self.norm.clone() else {
            return Ok(());
        };
        let threads = self.cfg.shared.threads;
        if self.workers.len() != threads {
            self.workers = vec![Worker::default(); threads];
        }
        let b = self.cfg.batch_size;
        self.batch.clear();
        for _ in 0..b {
            let i = self.rng.gen_range(0..self.memory.total);
            self.batch.push(self.memory.locate(i));
        }
        let (net, target, memory, batch) = (&self.net, &self.target, &self.memory, &self.batch);
        let (scale, gamma, inv_b) = (self.reward_scale, self.cfg.gamma, 1.0 / b as f64);
        let mu_bound = self.cfg.mu_bound;
        let work = |k: usize, w: &mut Worker| {
            let part = &batch[chunk(b, threads, k)];
            w.x.clear();
            w.x_next.clear();
            for &(e, t) in part {
                let ep = &memory.episodes[e];
                w.x.extend_from_slice(&norm.apply(&ep.obs[t]));
                w.x_next.extend_from_slice(&norm.apply(&ep.obs[t + 1]));
            }
            net.forward(&w.x, part.len(), &mut w.tape);
            target.forward(&w.x_next, part.len(), &mut w.target_tape);
            let (out, next) = (w.tape.output(), w.target_tape.output());
            w.d_out.clear();
            w.loss = 0.0;
            for (j, &(e, t)) in part.iter().enumerate() {
                let ep = &memory.episodes[e];
                let done = ep.terminal && t + 1 == ep.len();
                let v_next = if done {
                    0.0
                } else {
                    next[j * N_OUTPUTS + OUT_V] as f64
                };
                let o = &out[j * N_OUTPUTS..(j + 1) * N_OUTPUTS];
                let (loss, d_v, d_l, d_mu) = sample_loss(&SampleIn {
                    v: o[OUT_V] as f64,
                    l: o[OUT_L] as f64,
                    mu: o[OUT_MU] as f64,
                    a: ep.action[t] as f64,
                    y: scale * ep.reward[t] as f64 + gamma * v_next,
                    mu_bound,
                });
                w.loss += loss * inv_b;
                let mut d = [0.0f32; N_OUTPUTS];
                d[OUT_V] = (d_v * inv_b) as f32;
                d[OUT_L] = (d_l * inv_b) as f32;
                d[OUT_MU] = (d_mu * inv_b) as f32;
                w.d_out.extend_from_slice(&d);
            }
            w.grad.clear();
            w.grad.resize(net.params.len(), 0.0);
            let d_out = std::mem::take(&mut w.d_out);
            net.backward(&mut w.tape, &d_out, &mut w.grad);
            w.d_out = d_out;
        };
        for_each_worker(&mut self.pool, &mut self.workers, &work).map_err(TrainError::Threads)?;
        let (head, tail) = self.workers.split_at_mut(1);
        let grad = &mut head[0].grad;
        let mut loss = head[0].loss;
        for w in tail.iter() {
            for (g, &h) in grad.iter_mut().zip(&w.grad) {
                *g += h;
            }
            loss += w.loss;
        }
        if !grad.iter().all(|g| g.is_finite()) {
            return Err(TrainError::Diverged {
                grad_step: self.grad_steps,
                what: "gradient",
            });
        }
        let s = AdamSettings {
            lr: self.cfg.learning_rate,
            beta1: self.cfg.adam_beta1,
            beta2: self.cfg.adam_beta2,
            eps: self.cfg.adam_eps,
            l2: self.cfg.l2,
        };
        self.adam.step(&mut self.net.params, grad, s);
        if !self.net.params.iter().all(|p| p.is_finite()) {
            return Err(TrainError::Diverged {
                grad_step: self.grad_steps,
                what: "weight",
            });
        }
        let tau = self.cfg.polyak as f32;
        for (t, &p) in self.target.params.iter_mut().zip(&self.net.params) {
            *t = tau * p + (1.0 - tau) * *t;
        }
        self.last_loss = loss;
        self.grad_steps += 1;
        Ok(())
    }
}

impl Algorithm for Naf {
    const NAME: &'static str = "naf";
    type Config = Config;

    fn new(cfg: Config) -> Result<Self, TrainError> {
        cfg.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.shared.seed);
        let net = Mlp::new(
            &cfg.shared().layer_sizes(N_OUTPUTS),
            cfg.output_init_scale,
            &mut rng,
        );
        Ok(Self {
            adam: Adam::new(net.params.len()),
            target: net.clone(),
            net,
            memory: Memory::default(),
            norm: None,
            reward_scale: 1.0,
            rng,
            grad_credit: 0.0,
            last_loss: 0.0,
            grad_steps: 0,
            env_steps: 0,
            episodes: 0,
            workers: Vec::new(),
            batch: Vec::new(),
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
        let mut ep = NafEpisode {
            obs: Vec::new(),
            action: Vec::new(),
            reward: Vec::new(),
            terminal: true,
        };
        let outcome = loop {
            let obs = flight.observation();
            let mu = self.outputs(&obs).map_or(0.0, |o| o[OUT_MU] as f64);
            let a = (mu + self.cfg.noise_std * truncated_normal(&mut self.rng)) as f32;
            let step = flight.step(a)?;
            ep.obs.push(obs);
            ep.action.push(a);
            ep.reward.push(step.reward as f32);
            self.env_steps += 1;
            if self.norm.is_some() {
                self.grad_credit += self.cfg.updates_per_step;
                while self.grad_credit >= 1.0 {
                    self.grad_credit -= 1.0;
                    self.grad_step()?;
                }
            }
            if let Some(o) = step.outcome {
                break o;
            }
        };
        ep.obs.push(flight.observation());
        ep.terminal = is_terminal(outcome);
        self.episodes += 1;
        let summary = flight.summary(self.episodes, self.env_steps, self.grad_steps, outcome);
        if outcome != Outcome::NonFinite {
            self.memory.push(ep, self.cfg.memory_size);
            if self.norm.is_none()
                && self.memory.warmed_up(
                    self.cfg.shared.warmup_steps,
                    self.cfg.memory_size,
                    self.env_steps,
                )
            {
                self.norm = Some(Standardizer::from_observations(self.memory.observations()));
            }
            self.reward_scale = self.memory.reward_scale();
        }
        Ok(summary)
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
            net: &self.net,
            row: OUT_MU,
        })
    }

    fn status(&self) -> String {
        format!("Q loss {:.4}", self.last_loss)
    }

    fn after_load(&mut self) {
        self.memory.reindex();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn naf_loss_gradient_matches_finite_differences() {
        for x in [
            SampleIn {
                v: 0.3,
                l: 0.4,
                mu: 0.2,
                a: 0.7,
                y: 1.5,
                mu_bound: 2.0,
            },
            SampleIn {
                v: -1.0,
                l: -1.3,
                mu: -0.5,
                a: 0.9,
                y: -2.0,
                mu_bound: 2.0,
            },
            SampleIn {
                v: 0.0,
                l: 2.0,
                mu: 0.1,
                a: 0.05,
                y: 0.3,
                mu_bound: 2.0,
            },
            SampleIn {
                v: 0.2,
                l: 0.1,
                mu: -2.6,
                a: -2.2,
                y: 0.3,
                mu_bound: 2.0,
            },
        ] {
            let (loss, d_v, d_l, d_mu) = sample_loss(&x);
            let f = |x: &SampleIn| sample_loss(x).0;
            let h = 1e-6;
            let fd = |g: &dyn Fn(&mut SampleIn, f64)| {
                let (mut p, mut m) = (x, x);
                g(&mut p, h);
                g(&mut m, -h);
                (f(&p) - f(&m)) / (2.0 * h)
            };
            let over = (x.mu.abs() - 2.0).max(0.0);
            assert!((loss - 0.5 * (x.y - q_value(&x)).powi(2) - 0.5 * over * over).abs() < 1e-15);
            for (an, num) in [
                (d_v, fd(&|s, h| s.v += h)),
                (d_l, fd(&|s, h| s.l += h)),
                (d_mu, fd(&|s, h| s.mu += h)),
            ] {
                assert!((an - num).abs() < 1e-6 * (1.0 + num.abs()), "{an} vs {num}");
            }
        }
        // Beyond the clamp l gets no gradient; Q is maximal at a = μ.
        let x = SampleIn {
            v: 1.0,
            l: 7.0,
            mu: 0.0,
            a: 0.1,
            y: 0.0,
            mu_bound: 2.0,
        };
        assert_eq!(sample_loss(&x).2, 0.0);
        assert_eq!(q_value(&SampleIn { a: 0.0, ..x }), 1.0);
        assert!(q_value(&x) < 1.0);
    }
}

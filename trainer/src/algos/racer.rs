//! Racer with Remember-and-Forget Experience Replay (ReF-ER), top to bottom.
//!
//! Paper section 3.1 (Novati, Mahadevan & Koumoutsakos 2019) and Novati &
//! Koumoutsakos, *Remember and Forget for Experience Replay* (ICML 2019), as
//! the reference code (smarties) runs it for the glider; `docs/reference-settings.md`
//! lists its settings; [`Config`]'s defaults start from them, and
//! `docs/racer-config.md` gives the measurements behind each departure.
//!
//! # The pieces, in the order one training step uses them
//! 1. **Acting.** One network maps the standardised observation s to
//!    (V(s), l(s), m(s)); the policy is π(a|s) = N(m(s), σ²) with one learned
//!    σ (variance = softplus of a parameter). Actions are drawn from π,
//!    redrawn beyond ±3σ; torque τ = tanh a ([`crate::common::env`]). Each
//!    step stores s, a, the behaviour policy μ = (m, σ) and the reward.
//! 2. **Memory** ([`crate::common::memory`]). Whole episodes, oldest removed
//!    first once more than [`Config::memory_size`] transitions are held.
//!    Observations are standardised with the mean and std of the memory when
//!    training starts (after [`Shared::warmup_steps`](crate::common::Shared::warmup_steps) random-policy steps),
//!    then frozen. Rewards are divided by √(mean r²) over the memory.
//! 3. **Q.** Q(s, a) = V(s) − ½·P(s)·((a − m)² − σ²), P = pos(l) > 0: a
//!    quadratic advantage centred on the mean, so E_π(Q) = V.
//! 4. **Retrace** ([`loss::retrace`]; γ = [`Config::gamma`]): Q_ret(t) =
//!    r_t + γ·V(s_{t+1}) + γ·min(1, ρ_{t+1})·(Q_ret(t+1) − Q(s_{t+1}, a_{t+1}));
//!    after a terminal state the bootstrap is 0, after a truncation V(s_T).
//!    V, Q and ρ = π/μ of a step are refreshed each time it is sampled, and
//!    its episode's Q_ret recomputed backwards from there.
//! 5. **Update** ([`loss::sample_loss`]), per sampled step, with
//!    c_max = 1 + C/(1 + a·t): if ρ > c_max or ρ < 1/c_max the step is
//!    far-policy and gives only the gradient of (1 − β)·KL(μ‖π); otherwise
//!    V and l get β·min(1, ρ)·(Q_ret − Q)·∇Q, the policy (m, σ) gets
//!    β·ρ·(Q_ret − V)·∇log π plus the (1 − β)·KL(μ‖π) gradient.
//! 6. **β** ([`loss::update_beta`]): β ← (1 − η)β if the far-policy fraction
//!    of the memory exceeds D, else β ← (1 − η)β + η.
//! 7. **Adam** with L2 added to the gradient, lr/(1 + a·t); one gradient step
//!    (a batch of B sampled steps) per environment step.
//!
//! The batch of one gradient step can be split over [`Shared::threads`](crate::common::Shared::threads)
//! threads (kept for the whole run in a [`crate::pool::SpinPool`]); each
//! computes its part of the gradient, and the parts are summed in thread
//! order, so a seed and a thread count give the same bits on every run.
//! The Retrace refresh of the sampled episodes after the step is split
//! over the same threads, by episode (each episode's targets depend on it
//! alone, so the split changes no bit). With [`Config::lockstep`] the
//! second thread instead takes the environment step and the previous
//! batch's Retrace refresh beside the gradient step, with a share of the
//! batch (`racer/lockstep.rs`; the same bits for 1 or 2 threads). The
//! batch itself (samples copied out of the memory, the gradient of a part,
//! the refresh) is `racer/batch.rs`.

mod act;
mod batch;
mod calibrate;
pub mod config;
mod lockstep;
pub mod loss;

pub use calibrate::gradient_rates;
pub use config::{Config, N_OUTPUTS, OUT_L, OUT_M, OUT_V};

pub use loss::{
    dpos, dsigma_dp, is_far, kl_mu_pi, log_normal, pos, retrace, sample_loss, sigma_of,
    sigma_param_for, softplus, surrogate, update_beta, SampleIn, SampleOut,
};

use crate::common::env::TrainingFlight;
use crate::common::evaluate::Actor;
use crate::common::memory::{Memory, Stored};
use crate::common::net::{Adam, AdamSettings, Mlp};
use crate::common::standardize::Standardizer;
use crate::common::{Algorithm, Counters, EpisodeSummary, TrainError};
use batch::{
    part_bounds, part_gradient, pooled_gradient, pooled_refresh, refresh_sampled, LossConsts,
    Sample, Worker,
};
use glider_core::N_FEATURES;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One stored episode, with the quantities Retrace keeps per step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredEpisode {
    /// Observations s_0..s_{n−1}, then the final s_n.
    pub obs: Vec<[f32; N_FEATURES]>,
    /// Actions a_t.
    pub action: Vec<f32>,
    /// Behaviour mean at t.
    pub mu_m: Vec<f32>,
    /// Behaviour std at t.
    pub mu_s: Vec<f32>,
    /// Unscaled reward r_t.
    pub reward: Vec<f32>,
    /// V(s_t) when last computed.
    pub v: Vec<f32>,
    /// Q(s_t, a_t) when last computed.
    pub q: Vec<f32>,
    /// ρ_t when last computed.
    pub rho: Vec<f32>,
    /// Retrace target of step t (scaled units).
    pub q_ret: Vec<f32>,
    /// Whether s_n is terminal (landed / out of bounds) rather than truncated.
    pub terminal: bool,
    /// V(s_n) when the episode was stored (used after a truncation).
    pub v_end: f32,
}

impl Stored for StoredEpisode {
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

impl StoredEpisode {
    fn refresh(&mut self, scale: f64, gamma: f64, lambda: f64, from: usize) {
        let v_end = if self.terminal {
            0.0
        } else {
            self.v_end as f64
        };
        retrace(
            &self.reward,
            &self.v,
            &self.q,
            &self.rho,
            v_end,
            scale,
            gamma,
            lambda,
            &mut self.q_ret,
            from,
        );
    }
}

/// The state of a Racer run: network, optimiser, memory, generator and
/// counters. It serialises whole (a checkpoint) between episodes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Racer {
    /// The run's settings.
    pub cfg: Config,
    /// The network: standardised s → (V, l, m).
    pub net: Mlp,
    adam: Adam,
    /// The σ parameter (σ = √softplus(p)).
    pub sigma_p: f32,
    sigma_adam: Adam,
    /// ReF-ER β.
    pub beta_ref: f64,
    /// Replay memory.
    pub memory: Memory<StoredEpisode>,
    /// Far-policy transitions in the memory (for the c_max in force).
    pub far: usize,
    /// Input standardisation, set when training starts.
    pub norm: Option<Standardizer>,
    /// 1/√(mean r²) over the memory.
    pub reward_scale: f64,
    rng: ChaCha8Rng,
    grad_credit: f64,
    /// Gradient steps taken.
    pub grad_steps: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Episodes dropped because the simulation went non-finite.
    pub dropped: u64,
    #[serde(skip)]
    workers: Vec<Worker>,
    #[serde(skip)]
    batch_idx: Vec<(usize, usize)>,
    #[serde(skip)]
    batch: Vec<Sample>,
    /// Worker threads for `threads > 1`, kept for the whole run (spawning
    /// threads at every gradient step cost much of what the split saved).
    #[serde(skip)]
    pool: Option<std::sync::Arc<crate::pool::SpinPool>>,
}

impl Racer {
    /// The policy std σ now.
    pub fn sigma(&self) -> f64 {
        sigma_of(self.sigma_p as f64)
    }

    /// The σ cap now ([`Config::sigma_anneal_start`]), if annealing has begun.
    pub fn sigma_cap(&self) -> Option<f64> {
        let start = self.cfg.sigma_anneal_start?;
        if self.env_steps < start {
            return None;
        }
        let halvings = (self.env_steps - start) as f64 / self.cfg.sigma_anneal_halflife;
        Some((self.cfg.sigma_anneal_from * 0.5f64.powf(halvings)).max(self.cfg.sigma_final))
    }

    /// Whether gradient steps are taken: the standardisation is set, at
    /// least [`Shared::warmup_steps`](crate::common::Shared::warmup_steps) environment steps have been taken and
    /// the memory holds an episode. Without `--init-policy` this is exactly
    /// "the standardisation is set" (it is taken from the memory once that
    /// holds the warmup steps); with it the standardisation is the policy
    /// file's from the start, and the loaded policy flies the warmup steps.
    pub fn learns(&self) -> bool {
        self.norm.is_some()
            && self.env_steps >= self.cfg.shared.warmup_steps as u64
            && self.memory.total > 0
    }

    /// c_max now.
    pub fn c_max(&self) -> f64 {
        1.0 + self.cfg.refer_c / (1.0 + self.cfg.anneal_rate * self.grad_steps as f64)
    }

    /// Far-policy fraction of the memory.
    pub fn far_fraction(&self) -> f64 {
        self.far as f64 / self.memory.total.max(1) as f64
    }

    /// The network's (V, l, m) for one raw observation (`None` before
    /// training starts), computed as the flight controller computes its
    /// action: `policy_runtime`'s standardisation and dense-layer kernel, so
    /// that m is, bit for bit, the exported policy's action for this
    /// observation.
    pub fn outputs(&self, obs: &[f32; N_FEATURES]) -> Option<[f32; N_OUTPUTS]> {
        act::outputs_of(&self.net, self.norm.as_ref(), obs)
    }

    /// Gradient parts per step: one per thread, or the lockstep schedule's
    /// two (learner and actor) for any thread count.
    fn parts(&self) -> usize {
        if self.cfg.lockstep {
            2
        } else {
            self.cfg.shared.threads
        }
    }

    fn ensure_workers(&mut self) {
        if self.workers.len() != self.parts() {
            self.workers = vec![Worker::default(); self.parts()];
        }
    }

    /// The run's worker pool of `threads` threads, started on first use.
    fn pool(
        &mut self,
        threads: usize,
    ) -> Result<std::sync::Arc<crate::pool::SpinPool>, TrainError> {
        match &self.pool {
            Some(p) if p.threads() == threads => Ok(p.clone()),
            _ => {
                let p = crate::pool::SpinPool::new(threads).map_err(TrainError::Threads)?;
                let p = std::sync::Arc::new(p);
                self.pool = Some(p.clone());
                Ok(p)
            }
        }
    }

    fn store(&mut self, st: StoredEpisode) {
        self.memory.push(st, self.cfg.memory_size());
        if self.norm.is_none()
            && self.memory.warmed_up(
                self.cfg.shared.warmup_steps,
                self.cfg.memory_size(),
                self.env_steps,
            )
        {
            self.norm = Some(Standardizer::from_observations(self.memory.observations()));
        }
        self.reward_scale = self.memory.reward_scale();
        let (scale, gamma, lambda) = (self.reward_scale, self.cfg.gamma(), self.cfg.retrace_lambda);
        for e in self.memory.episodes.iter_mut() {
            let n = e.len();
            e.refresh(scale, gamma, lambda, n);
        }
        let c_max = self.c_max();
        self.far = self
            .memory
            .episodes
            .iter()
            .flat_map(|e| e.rho.iter())
            .filter(|&&r| is_far(r as f64, c_max))
            .count();
    }

    /// Draws the batch's steps from the memory and copies what the loss
    /// reads of them into `self.batch` (needs the standardisation).
    fn sample_batch(&mut self, norm: &Standardizer) {
        let total = self.memory.total;
        self.batch_idx.clear();
        for _ in 0..self.cfg.batch_size {
            let i = self.rng.gen_range(0..total);
            self.batch_idx.push(self.memory.locate(i));
        }
        self.batch.clear();
        for &(e, t) in &self.batch_idx {
            let ep = &self.memory.episodes[e];
            self.batch.push(Sample {
                x: norm.apply(&ep.obs[t]),
                a: ep.action[t],
                mu_m: ep.mu_m[t],
                mu_s: ep.mu_s[t],
                q_ret: ep.q_ret[t],
            });
        }
    }

    /// What every sample's loss reads besides the sample, now.
    fn loss_consts(&self) -> LossConsts {
        LossConsts {
            c_max: self.c_max(),
            beta: self.beta_ref,
            sigma_p: self.sigma_p as f64,
            inv_b: 1.0 / self.cfg.batch_size as f64,
        }
    }

    /// One gradient step: a batch from the memory, its gradient split over
    /// the threads, Adam, the new ρ, V, Q of the sampled steps and their
    /// episodes' Retrace targets, then β.
    ///
    /// # Errors
    /// [`TrainError::Diverged`] if the gradient or the weights go non-finite.
    pub fn grad_step(&mut self) -> Result<(), TrainError> {
        let Some(norm) = self.norm.clone().filter(|_| self.learns()) else {
            return Ok(());
        };
        self.ensure_workers();
        self.sample_batch(&norm);
        let k = self.loss_consts();
        let b = self.cfg.batch_size;
        let n_threads = self.cfg.shared.threads;
        let pool = if n_threads == 1 || self.cfg.lockstep {
            // The lockstep schedule's two parts, or the whole batch.
            let split = self.cfg.lockstep.then(|| self.lockstep_split_index());
            let bounds = part_bounds(b, self.workers.len(), split);
            for (w, (lo, hi)) in self.workers.iter_mut().zip(bounds) {
                part_gradient(&self.net, k, w, &self.batch[lo..hi]);
            }
            None
        } else {
            let pool = self.pool(n_threads)?;
            let bounds = part_bounds(b, n_threads, None);
            pooled_gradient(&pool, &self.net, k, &mut self.workers, &self.batch, &bounds);
            Some(pool)
        };
        self.apply_gradient(k.c_max)?;
        let (scale, gamma, lambda) = (self.reward_scale, self.cfg.gamma(), self.cfg.retrace_lambda);
        let (memory, idx) = (&mut self.memory, &mut self.batch_idx);
        match pool {
            // On the gradient's threads too: the same bits as one thread's.
            Some(pool) => pooled_refresh(&pool, memory, idx, scale, gamma, lambda),
            None => refresh_sampled(memory, idx, scale, gamma, lambda),
        }
        self.end_grad_step();
        Ok(())
    }

    /// The learner's share of the batch in the lockstep schedule: the first
    /// `lockstep_split · B` samples (at least 1, at most B − 1).
    fn lockstep_split_index(&self) -> usize {
        let b = self.cfg.batch_size;
        ((self.cfg.lockstep_split * b as f64).round() as usize).clamp(1, b.saturating_sub(1).max(1))
    }

    /// Sums the workers' gradient parts in order, takes the Adam steps of
    /// the network and σ, and stores the new ρ, V, Q of the sampled steps
    /// (counting far-policy ones).
    fn apply_gradient(&mut self, c_max: f64) -> Result<(), TrainError> {
        // Sum the parts in thread order (deterministic).
        let (head, tail) = self.workers.split_at_mut(1);
        let grad = &mut head[0].grad;
        let mut d_sigma_p = head[0].d_sigma_p;
        for w in tail.iter() {
            for (g, &h) in grad.iter_mut().zip(&w.grad) {
                *g += h;
            }
            d_sigma_p += w.d_sigma_p;
        }
        if !grad.iter().all(|g| g.is_finite()) || !d_sigma_p.is_finite() {
            return Err(TrainError::Diverged {
                grad_step: self.grad_steps,
                what: "gradient",
            });
        }
        let lr =
            self.cfg.learning_rate / (1.0 + self.cfg.anneal_rate * self.grad_steps as f64) as f32;
        let s = AdamSettings {
            lr,
            beta1: self.cfg.adam_beta1,
            beta2: self.cfg.adam_beta2,
            eps: self.cfg.adam_eps,
            l2: self.cfg.l2,
        };
        self.adam.step(&mut self.net.params, grad, s);
        let mut sp = [self.sigma_p];
        self.sigma_adam
            .step(&mut sp, &[d_sigma_p as f32], AdamSettings { l2: 0.0, ..s });
        self.sigma_p = sp[0];
        if let Some(cap) = self.sigma_cap() {
            let p_cap = sigma_param_for(cap) as f32;
            if self.sigma_p > p_cap {
                self.sigma_p = p_cap;
            }
        }
        if !self.sigma_p.is_finite() || !self.net.params.iter().all(|p| p.is_finite()) {
            return Err(TrainError::Diverged {
                grad_step: self.grad_steps,
                what: "weight",
            });
        }
        // Store the new ρ, V, Q of the sampled steps; count far-policy ones.
        let mut k = 0;
        for w in 0..self.workers.len() {
            for j in 0..self.workers[w].out.len() {
                let r = self.workers[w].out[j];
                let (e, t) = self.batch_idx[k];
                k += 1;
                let ep = &mut self.memory.episodes[e];
                let was_far = is_far(ep.rho[t] as f64, c_max);
                ep.rho[t] = r.rho as f32;
                ep.v[t] = r.v as f32;
                ep.q[t] = r.q as f32;
                let now_far = is_far(ep.rho[t] as f64, c_max);
                match (was_far, now_far) {
                    (false, true) => self.far += 1,
                    (true, false) => self.far = self.far.saturating_sub(1),
                    _ => {}
                }
            }
        }
        Ok(())
    }

    /// β's update from the far-policy fraction, and the step count.
    fn end_grad_step(&mut self) {
        self.beta_ref = update_beta(
            self.beta_ref,
            self.far_fraction(),
            self.cfg.refer_d,
            self.cfg.refer_eta,
        );
        self.grad_steps += 1;
    }
}

impl Algorithm for Racer {
    const NAME: &'static str = "racer";
    type Config = Config;

    fn gradient_rates(cfg: &Config, max_threads: usize) -> Option<Result<Vec<f64>, TrainError>> {
        Some(calibrate::gradient_rates(cfg, max_threads))
    }

    fn new(cfg: Config) -> Result<Self, TrainError> {
        cfg.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.shared.seed);
        let net = Mlp::new(&cfg.layer_sizes(), cfg.output_init_scale, &mut rng);
        let n = net.params.len();
        Ok(Self {
            adam: Adam::new(n),
            sigma_p: sigma_param_for(cfg.init_std) as f32,
            sigma_adam: Adam::new(1),
            beta_ref: 1.0,
            memory: Memory::default(),
            far: 0,
            norm: None,
            reward_scale: 1.0,
            rng,
            grad_credit: 0.0,
            grad_steps: 0,
            env_steps: 0,
            episodes: 0,
            dropped: 0,
            workers: Vec::new(),
            batch_idx: Vec::new(),
            batch: Vec::new(),
            pool: None,
            net,
            cfg,
        })
    }

    fn config(&self) -> &Config {
        &self.cfg
    }

    fn config_mut(&mut self) -> &mut Config {
        &mut self.cfg
    }

    /// Flies one training episode from a random start, with gradient steps
    /// interleaved (once training has started), and stores it.
    fn run_episode(&mut self) -> Result<EpisodeSummary, TrainError> {
        if self.cfg.lockstep {
            return self.run_episode_lockstep();
        }
        let mut flight = TrainingFlight::start(&self.cfg, self.episodes, &mut self.rng)?;
        let mut st = StoredEpisode::empty();
        let outcome = loop {
            let sigma = self.sigma();
            let step = act::act_step(
                &self.net,
                self.norm.as_ref(),
                sigma,
                &mut self.rng,
                &mut flight,
                &mut st,
            )?;
            self.env_steps += 1;
            if self.learns() {
                self.grad_credit += self.cfg.updates_per_step;
                while self.grad_credit >= 1.0 {
                    self.grad_credit -= 1.0;
                    self.grad_step()?;
                }
            }
            if let Some(o) = step {
                break o;
            }
        };
        self.finish_episode(flight, st, outcome)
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
            row: OUT_M,
        })
    }

    fn status(&self) -> String {
        format!("σ {:.3} ReF-ER β {:.3}", self.sigma(), self.beta_ref)
    }

    fn after_load(&mut self) {
        self.memory.reindex();
    }

    fn init_from_policy(&mut self, bytes: &[u8]) -> Result<(), TrainError> {
        if self.episodes > 0 {
            return Err(TrainError::InvalidConfig(
                "--init-policy: only a fresh run starts from a policy file".into(),
            ));
        }
        let norm = crate::common::evaluate::load_actor(&mut self.net, OUT_M, bytes)
            .map_err(|e| TrainError::InvalidConfig(format!("--init-policy: {e}")))?;
        self.norm = Some(norm);
        Ok(())
    }
}

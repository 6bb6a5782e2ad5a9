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
//!    training starts (after [`Config::warmup_steps`] random-policy steps),
//!    then frozen. Rewards are divided by √(mean r²) over the memory.
//! 3. **Q.** Q(s, a) = V(s) − ½·P(s)·((a − m)² − σ²), P = pos(l) > 0: a
//!    quadratic advantage centred on the mean, so E_π[Q] = V.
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
//! The batch of one gradient step can be split over [`Config::threads`]
//! threads (kept for the whole run in a [`crate::pool::SpinPool`]); each
//! computes its part of the gradient, and the parts are summed in thread
//! order, so a seed and a thread count give the same bits on every run.

pub mod config;
pub mod loss;

pub use config::{Config, N_OUTPUTS, OUT_L, OUT_M, OUT_V};

pub use loss::{
    dpos, dsigma_dp, is_far, kl_mu_pi, log_normal, pos, retrace, sample_loss, sigma_of,
    sigma_param_for, softplus, surrogate, update_beta, SampleIn, SampleOut,
};

use crate::common::env::{is_terminal, Flight};
use crate::common::evaluate::Actor;
use crate::common::memory::{Memory, Stored};
use crate::common::net::{Adam, AdamSettings, Mlp, Tape};
use crate::common::standardize::Standardizer;
use crate::common::{truncated_normal, Algorithm, Counters, EpisodeSummary, TrainError};
use glider_core::{Outcome, N_FEATURES};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use crate::common::checkpoint::{CHECKPOINT_MAGIC, CHECKPOINT_VERSION};
pub use crate::common::TrainError as RacerError;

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

#[derive(Clone, Debug, Default)]
struct Worker {
    tape: Tape,
    x: Vec<f32>,
    d_out: Vec<f32>,
    grad: Vec<f32>,
    out: Vec<SampleOut>,
    d_sigma_p: f64,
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
        let norm = self.norm.as_ref()?;
        let x = self.net.forward_one(&norm.apply(obs));
        Some([x[OUT_V], x[OUT_L], x[OUT_M]])
    }

    fn ensure_workers(&mut self) {
        if self.workers.len() != self.cfg.threads {
            self.workers = vec![Worker::default(); self.cfg.threads];
        }
    }

    fn store(&mut self, st: StoredEpisode) {
        self.memory.push(st, self.cfg.memory_size());
        if self.norm.is_none() && self.memory.total >= self.cfg.warmup_steps {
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

    /// One gradient step on a batch sampled from the memory.
    ///
    /// # Errors
    /// [`TrainError::Diverged`] on a non-finite gradient or weight.
    pub fn grad_step(&mut self) -> Result<(), TrainError> {
        let Some(norm) = self.norm.clone() else {
            return Ok(());
        };
        self.ensure_workers();
        let b = self.cfg.batch_size;
        let total = self.memory.total;
        self.batch_idx.clear();
        for _ in 0..b {
            let i = self.rng.gen_range(0..total);
            self.batch_idx.push(self.memory.locate(i));
        }
        let c_max = self.c_max();
        let beta = self.beta_ref;
        let sigma_p = self.sigma_p as f64;
        let n_threads = self.cfg.threads;
        let chunk = b.div_ceil(n_threads);
        let inv_b = 1.0 / b as f64;
        let net = &self.net;
        let memory = &self.memory;
        let idx = &self.batch_idx;
        let work = |w: &mut Worker, part: &[(usize, usize)]| {
            w.x.clear();
            for &(e, t) in part {
                w.x.extend_from_slice(&norm.apply(&memory.episodes[e].obs[t]));
            }
            net.forward(&w.x, part.len(), &mut w.tape);
            let out = w.tape.output();
            w.out.clear();
            w.d_out.clear();
            w.d_sigma_p = 0.0;
            for (k, &(e, t)) in part.iter().enumerate() {
                let ep = &memory.episodes[e];
                let o = &out[k * N_OUTPUTS..(k + 1) * N_OUTPUTS];
                let r = sample_loss(&SampleIn {
                    v: o[OUT_V] as f64,
                    l: o[OUT_L] as f64,
                    m: o[OUT_M] as f64,
                    sigma_p,
                    a: ep.action[t] as f64,
                    mu_m: ep.mu_m[t] as f64,
                    mu_s: ep.mu_s[t] as f64,
                    q_ret: ep.q_ret[t] as f64,
                    beta,
                    c_max,
                });
                let mut d = [0.0f32; N_OUTPUTS];
                d[OUT_V] = (r.d_v * inv_b) as f32;
                d[OUT_L] = (r.d_l * inv_b) as f32;
                d[OUT_M] = (r.d_m * inv_b) as f32;
                w.d_out.extend_from_slice(&d);
                w.d_sigma_p += r.d_sigma_p * inv_b;
                w.out.push(r);
            }
            w.grad.clear();
            w.grad.resize(net.params.len(), 0.0);
            let d_out = std::mem::take(&mut w.d_out);
            net.backward(&mut w.tape, &d_out, &mut w.grad);
            w.d_out = d_out;
        };
        if n_threads == 1 {
            work(&mut self.workers[0], &idx[..]);
        } else {
            let pool = match &self.pool {
                Some(p) if p.threads() == n_threads => p.clone(),
                _ => {
                    let p = crate::pool::SpinPool::new(n_threads).map_err(TrainError::Threads)?;
                    let p = std::sync::Arc::new(p);
                    self.pool = Some(p.clone());
                    p
                }
            };
            let slots: Vec<std::sync::Mutex<&mut Worker>> =
                self.workers.iter_mut().map(std::sync::Mutex::new).collect();
            // A panic in a worker is a bug; `run` passes it on.
            pool.run(&|k| {
                let lo = (k * chunk).min(b);
                let hi = ((k + 1) * chunk).min(b);
                let mut w = slots[k].lock().unwrap_or_else(|e| e.into_inner());
                work(&mut w, &idx[lo..hi]);
            });
        }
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
        // Refresh Retrace of the sampled episodes from the latest sampled step.
        self.batch_idx.sort_unstable_by(|a, b| b.cmp(a));
        let mut last_e = usize::MAX;
        let (scale, gamma, lambda) = (self.reward_scale, self.cfg.gamma(), self.cfg.retrace_lambda);
        for &(e, t) in self.batch_idx.iter() {
            if e != last_e {
                last_e = e;
                self.memory.episodes[e].refresh(scale, gamma, lambda, t);
            }
        }
        self.beta_ref = update_beta(
            self.beta_ref,
            self.far_fraction(),
            self.cfg.refer_d,
            self.cfg.refer_eta,
        );
        self.grad_steps += 1;
        Ok(())
    }
}

impl Algorithm for Racer {
    const NAME: &'static str = "racer";
    type Config = Config;

    fn new(cfg: Config) -> Result<Self, TrainError> {
        cfg.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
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
            pool: None,
            net,
            cfg,
        })
    }

    fn config(&self) -> &Config {
        &self.cfg
    }

    /// Flies one training episode from a random start, with gradient steps
    /// interleaved (once training has started), and stores it.
    fn run_episode(&mut self) -> Result<EpisodeSummary, TrainError> {
        let mut flight = Flight::start(&self.cfg, self.episodes, &mut self.rng)?;
        let mut st = StoredEpisode {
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
        };
        let outcome = loop {
            let obs = flight.observation();
            let sigma = self.sigma();
            let (v, l, m) = match self.outputs(&obs) {
                Some(o) => (o[OUT_V] as f64, o[OUT_L] as f64, o[OUT_M] as f64),
                None => (0.0, 0.0, 0.0),
            };
            let a = (m + sigma * truncated_normal(&mut self.rng)) as f32;
            let step = flight.step(a)?;
            let d = a as f64 - m;
            let q = v - 0.5 * pos(l) * (d * d - sigma * sigma);
            st.obs.push(obs);
            st.action.push(a);
            st.mu_m.push(m as f32);
            st.mu_s.push(sigma as f32);
            st.reward.push(step.reward as f32);
            st.v.push(v as f32);
            st.q.push(q as f32);
            st.rho.push(1.0);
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
            st.q_ret = vec![0.0; st.len()];
            self.store(st);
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
            row: OUT_M,
        })
    }

    fn status(&self) -> String {
        format!("σ {:.3} β {:.3}", self.sigma(), self.beta_ref)
    }

    fn after_load(&mut self) {
        self.memory.reindex();
    }
}

impl Racer {
    /// A fresh run ([`Algorithm::new`]).
    ///
    /// # Errors
    /// [`TrainError::InvalidConfig`].
    pub fn new(cfg: Config) -> Result<Self, TrainError> {
        <Self as Algorithm>::new(cfg)
    }

    /// Flies one training episode ([`Algorithm::run_episode`]).
    ///
    /// # Errors
    /// [`TrainError::Diverged`], [`TrainError::Episode`].
    pub fn run_episode(&mut self) -> Result<EpisodeSummary, TrainError> {
        <Self as Algorithm>::run_episode(self)
    }

    /// Writes a checkpoint ([`Algorithm::save`]).
    ///
    /// # Errors
    /// [`TrainError::Checkpoint`].
    pub fn save(&self, path: &std::path::Path) -> Result<(), TrainError> {
        <Self as Algorithm>::save(self, path)
    }

    /// Reads a checkpoint ([`Algorithm::load`]).
    ///
    /// # Errors
    /// [`TrainError::Checkpoint`] or an invalid config.
    pub fn load(path: &std::path::Path) -> Result<Self, TrainError> {
        <Self as Algorithm>::load(path)
    }
}

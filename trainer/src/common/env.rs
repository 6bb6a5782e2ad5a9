//! One training flight in the environment, as every algorithm flies it:
//! the randomised start ([`glider_core::training_start`]), the controller's
//! observation ([`policy_runtime::observation`]) and squash
//! ([`policy_runtime::squash`]), and the reward of each step. The action
//! noise is the algorithm's; it draws from the run's one generator. With
//! [`Shared::sensors`](crate::common::Shared::sensors) the observation is
//! the extended Kalman filter's estimate from the sensors' readings
//! ([`crate::common::sensors`]), not the true state; the reward, the
//! outcome and the reported T and E stay the true flight's.

use crate::common::sensors::{Feed, SensorFlight};
use crate::common::{AlgoConfig, EpisodeSummary, TrainError};
use glider_core::{
    training_start, wrap_angle, Episode, Outcome, Params, State, TaskConfig, N_FEATURES,
};
use rand::Rng;

/// A training flight in progress.
pub struct TrainingFlight {
    ep: Episode<f64>,
    ret: f64,
    cost_weight: Option<f64>,
    precision: Option<PrecisionBonus>,
    /// The sensors and the filter, and the filter's estimate of the current
    /// state (`--sensors`).
    sensors: Option<(Box<SensorFlight<f64>>, State<f32>)>,
}

impl std::fmt::Debug for TrainingFlight {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrainingFlight")
            .field("ep", &self.ep)
            .field("ret", &self.ret)
            .field("cost_weight", &self.cost_weight)
            .field("precision", &self.precision)
            .field("estimate", &self.sensors.as_ref().map(|s| s.1))
            .finish()
    }
}

/// The sharper landing bonus of the training reward
/// ([`crate::common::Shared::precision_weight`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrecisionBonus {
    /// Weight K_p.
    pub weight: f64,
    /// Width w_x of the x term.
    pub width_x: f64,
    /// Width w_θ of the angle term, in radians.
    pub width_theta: f64,
}

/// The precision bonus K_p·(exp(−(Δx/w_x)²) + exp(−(Δθ/w_θ)²)) of a landing
/// in `s`, with Δx = x_G − x_T and Δθ = θ_G − θ_T (θ_T wrapped into
/// [0, 2π)); the angle term only inside `task`'s perch window, as in the
/// paper's bonus ([`TaskConfig::landing_bonus`]).
pub fn precision_bonus(
    p: &PrecisionBonus,
    task: &TaskConfig<f64>,
    s: &glider_core::State<f64>,
) -> f64 {
    let dx = (task.x_goal - s.x) / p.width_x;
    let mut b = (-(dx * dx)).exp();
    if s.x > task.perch_lo && s.x < task.perch_hi {
        let dth = (task.theta_goal - wrap_angle(s.theta)) / p.width_theta;
        b += (-(dth * dth)).exp();
    }
    p.weight * b
}

/// What one step of a [`TrainingFlight`] gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The (unscaled) reward.
    pub reward: f64,
    /// How the flight ended, if it did.
    pub outcome: Option<Outcome>,
}

impl TrainingFlight {
    /// Episode `episode` (0-based) of a run with `cfg`, from a random start:
    /// four uniform numbers from `rng`. The body is the nominal one, or this
    /// episode's randomised one ([`crate::common::randomize::episode_body`], which
    /// draws nothing from `rng`). With sensors, then the sensors' seed and
    /// the initial estimate's error ([`SensorFlight::new`]; the filter's
    /// model is the nominal body), and the first reading is taken.
    ///
    /// # Errors
    /// [`TrainError::Param`] for an invalid body, [`TrainError::Episode`] for
    /// a refused start.
    pub fn start<C: AlgoConfig, G: Rng>(
        cfg: &C,
        episode: u64,
        rng: &mut G,
    ) -> Result<Self, TrainError> {
        let params: Params<f64> = crate::common::randomize::episode_body(cfg, episode)?;
        let u: [f64; 4] = std::array::from_fn(|_| rng.gen());
        let start = training_start(u);
        Self::from_state(cfg, params, start, rng)
    }

    /// A training flight of the body `params` from `start` (the rest as
    /// [`TrainingFlight::start`]: the run's task and reward; with sensors,
    /// their seed and the initial estimate's error are drawn from `rng`).
    /// `glider imitate` replays demonstrations through it, so that their
    /// observations are the ones a training episode would see.
    ///
    /// # Errors
    /// [`TrainError::Param`] for an invalid estimator body,
    /// [`TrainError::Episode`] for a refused start.
    pub fn from_state<C: AlgoConfig, G: Rng>(
        cfg: &C,
        params: Params<f64>,
        start: State<f64>,
        rng: &mut G,
    ) -> Result<Self, TrainError> {
        let shared = cfg.shared();
        let task: TaskConfig<f64> = shared.task();
        let ep = Episode::new(params, task, start).map_err(TrainError::Episode)?;
        let sensors = match &shared.sensors {
            Some(spec) => {
                let est = Params::<f32>::new(shared.body_beta as f32, shared.body_rho as f32)
                    .map_err(TrainError::Param)?;
                let mut sf =
                    SensorFlight::new(spec, Feed::Estimator, params, est, task.dt, start, rng)
                        .map_err(|m| TrainError::InvalidConfig(format!("sensors: {m}")))?;
                let (fed, _) = sf.observe(&start);
                Some((Box::new(sf), fed))
            }
            None => None,
        };
        Ok(Self {
            ep,
            sensors,
            ret: 0.0,
            cost_weight: shared.cost_weight,
            precision: shared.precision_weight.map(|weight| PrecisionBonus {
                weight,
                width_x: shared.precision_width_x,
                width_theta: shared.precision_width_theta.to_radians(),
            }),
        })
    }

    /// The controller's observation of the current state: what the exported
    /// policy will see in flight, bit for bit (with sensors, of the filter's
    /// estimate).
    pub fn observation(&self) -> [f32; N_FEATURES] {
        match &self.sensors {
            Some((_, fed)) => policy_runtime::observation(fed),
            None => policy_runtime::observation(self.ep.state()),
        }
    }

    /// Holds the torque τ = tanhf(a) (the controller's squash, in f32; the
    /// f64 body holds `τ as f64`) for one control interval.
    ///
    /// # Errors
    /// [`TrainError::Episode`] if the simulation refuses the step.
    pub fn step(&mut self, action: f32) -> Result<Step, TrainError> {
        let tau32 = policy_runtime::squash(action);
        let tau = tau32 as f64;
        let s = self.ep.step_torque(tau).map_err(TrainError::Episode)?;
        if let Some((sf, fed)) = &mut self.sensors {
            sf.held(tau32);
            if s.outcome.is_none() {
                *fed = sf.observe(self.ep.state()).0;
            }
        }
        // The paper's reward carries the cost once; a weight W adds the
        // other W − 1 (without a weight the reward is the task's, bit for bit).
        let mut reward = match self.cost_weight {
            Some(w) if s.outcome != Some(Outcome::NonFinite) => s.reward - (w - 1.0) * s.cost,
            _ => s.reward,
        };
        if let (Some(p), Some(Outcome::Landed)) = (&self.precision, s.outcome) {
            reward += precision_bonus(p, self.ep.task(), self.ep.state());
        }
        self.ret += reward;
        Ok(Step {
            reward,
            outcome: s.outcome,
        })
    }

    /// The summary of the finished flight, episode `episode` of the run.
    pub fn summary(
        &self,
        episode: u64,
        env_steps: u64,
        grad_steps: u64,
        outcome: Outcome,
    ) -> EpisodeSummary {
        let s = self.ep.state();
        EpisodeSummary {
            episode,
            env_steps,
            grad_steps,
            x_t: s.x,
            theta_t: wrap_angle(s.theta),
            t: self.ep.time(),
            e: self.ep.energy(),
            ret: self.ret,
            outcome,
        }
    }
}

/// Whether an episode that ended with `outcome` ended in a terminal state
/// (landed, out of bounds) rather than a truncation (time limit).
pub fn is_terminal(outcome: Outcome) -> bool {
    matches!(outcome, Outcome::Landed | Outcome::OutOfBounds)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algos::racer;
    use glider_core::{Objective, State};
    use rand::SeedableRng;

    fn energy(terminal_weight: Option<f64>) -> racer::Config {
        racer::Config {
            shared: crate::common::Shared {
                objective: Objective::Energy,
                substeps: 10,
                terminal_weight,
                ..crate::common::Shared::default()
            },
            ..racer::Config::default()
        }
    }

    /// Rewards of one flight from the start that `seed` draws, holding
    /// `action`.
    fn rewards(cfg: &racer::Config, seed: u64, action: f32) -> (Vec<f64>, Outcome) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut f = TrainingFlight::start(cfg, 0, &mut rng).unwrap();
        let mut r = Vec::new();
        loop {
            let s = f.step(action).unwrap();
            r.push(s.reward);
            if let Some(o) = s.outcome {
                return (r, o);
            }
        }
    }

    /// The sensors change what the policy sees, not the flight: holding the
    /// same actions, a flight with the nominal sensor set has the same
    /// start, rewards and outcome as without, bit for bit (the sensors draw
    /// from the generator after the start); its observations are the
    /// filter's, off the true state's by no more than the set's noise.
    #[test]
    fn sensors_change_the_observation_only() {
        let spec: crate::common::sensors::SensorSpec = toml::from_str(
            &std::fs::read_to_string(
                std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("../configs/sensors/nominal.toml"),
            )
            .unwrap(),
        )
        .unwrap();
        let plain = energy(None);
        let mut with = energy(None);
        with.shared.sensors = Some(spec);
        let fly = |cfg: &racer::Config| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
            let mut f = TrainingFlight::start(cfg, 0, &mut rng).unwrap();
            let (mut rewards, mut obs, mut truth) = (Vec::new(), Vec::new(), Vec::new());
            loop {
                obs.push(f.observation());
                truth.push(policy_runtime::observation(f.ep.state()));
                let s = f.step(0.3).unwrap();
                rewards.push(s.reward);
                if let Some(o) = s.outcome {
                    return (rewards, o, obs, truth);
                }
            }
        };
        let (r0, o0, obs0, truth0) = fly(&plain);
        let (r1, o1, obs1, truth1) = fly(&with);
        assert_eq!((r0, o0), (r1, o1));
        assert_eq!(truth0, truth1);
        assert_eq!(obs0, truth0);
        assert_ne!(obs1, truth1);
        // The raw features (u, v, w, x, y, cos θ, sin θ): the largest error
        // is the position's, below 1 model unit (5 σ of the fix, 0.2).
        let worst = obs1
            .iter()
            .zip(&truth1)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).abs()))
            .fold(0.0f32, f32::max);
        assert!(worst > 0.0 && worst < 1.0, "largest feature error {worst}");
    }

    /// With γ = 1 the return of a training flight is the paper's objective
    /// up to a constant: Σ r = (|x_G − x_0| − |x_G − x_T|) − cost + landing
    /// bonus (+ the precision bonus, paid on the landing state only). The
    /// progress term is the potential difference Φ(s') − Φ(s), Φ = −|x_G −
    /// x|, so it telescopes whatever the flight; the precision bonus only
    /// ranks landings. Checked on flights of both objectives, constant and
    /// varying torques.
    #[test]
    fn the_undiscounted_return_is_the_papers_cost_plus_a_baseline() {
        for objective in [Objective::Time, Objective::Energy] {
            for (seed, action) in [(3u64, 0.0f32), (5, 0.4), (9, -0.3)] {
                for kp in [None, Some(50.0)] {
                    let cfg = racer::Config {
                        shared: crate::common::Shared {
                            objective,
                            substeps: 10,
                            precision_weight: kp,
                            ..crate::common::Shared::default()
                        },
                        ..racer::Config::default()
                    };
                    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                    let mut f = TrainingFlight::start(&cfg, 0, &mut rng).unwrap();
                    let x0 = f.ep.state().x;
                    let (mut ret, mut k) = (0.0, 0u32);
                    let outcome = loop {
                        // A varying torque: the identity holds for any flight.
                        let a = action + 0.2 * ((k as f32) * 0.37).sin();
                        let st = f.step(a).unwrap();
                        ret += st.reward;
                        k += 1;
                        if let Some(o) = st.outcome {
                            break o;
                        }
                    };
                    let task = *f.ep.task();
                    let s = *f.ep.state();
                    let cost = match objective {
                        Objective::Time => f.ep.time(),
                        Objective::Energy => f.ep.energy(),
                    };
                    let mut want = (task.x_goal - x0).abs() - (task.x_goal - s.x).abs() - cost;
                    if outcome == Outcome::Landed {
                        want += task.landing_bonus(&s);
                        if let Some(p) = &f.precision {
                            want += precision_bonus(p, &task, &s);
                        }
                    }
                    assert!(
                        (ret - want).abs() < 1e-9 * (1.0 + want.abs()),
                        "{objective:?} seed {seed} action {action} kp {kp:?}: {ret} vs {want}"
                    );
                    assert_eq!(ret, f.ret);
                }
            }
        }
    }

    #[test]
    fn terminal_weight_sets_the_training_tasks_landing_bonus() {
        let perch = State {
            x: 100.0,
            y: 0.0,
            theta: core::f64::consts::FRAC_PI_4,
            u: 0.0,
            v: 0.0,
            w: 0.0,
        };
        // The paper's K (20 for energy), or the config's.
        assert_eq!(energy(None).task().landing_bonus(&perch), 40.0);
        assert_eq!(energy(Some(50.0)).task().landing_bonus(&perch), 100.0);
        assert_eq!(energy(Some(50.0)).shared().task().k, 50.0);
        // Everything else of the task is the paper's.
        let (mut a, b) = (energy(None).task(), energy(Some(50.0)).task());
        a.k = b.k;
        assert_eq!(a, b);
    }

    #[test]
    fn terminal_weight_changes_only_the_landing_step() {
        let (paper, o) = rewards(&energy(None), 3, 0.0);
        let (k50, o50) = rewards(&energy(Some(50.0)), 3, 0.0);
        assert_eq!(o, o50);
        assert_eq!(paper.len(), k50.len());
        let n = paper.len() - 1;
        assert_eq!(paper[..n], k50[..n]);
        assert!(k50[n] >= paper[n]);
    }

    #[test]
    fn cost_weight_scales_only_the_running_cost() {
        let with = |w: Option<f64>| racer::Config {
            shared: crate::common::Shared {
                cost_weight: w,
                ..energy(None).shared
            },
            ..energy(None)
        };
        let (paper, o) = rewards(&with(None), 5, 0.4);
        let (one, o1) = rewards(&with(Some(1.0)), 5, 0.4);
        let (two, o2) = rewards(&with(Some(2.0)), 5, 0.4);
        let (four, o4) = rewards(&with(Some(4.0)), 5, 0.4);
        // The flight is the same: only its rewards change.
        assert_eq!((o, paper.len()), (o1, one.len()));
        assert_eq!((o, paper.len()), (o2, two.len()));
        assert_eq!((o, paper.len()), (o4, four.len()));
        // W = 1 is the paper's reward, bit for bit.
        assert_eq!(paper, one);
        // W = 2 takes τ²Δt once more, W = 4 three times more, on every step.
        for i in 0..paper.len() {
            let c = paper[i] - two[i];
            assert!(c > 0.0, "step {i}: τ = tanh(0.4) costs energy, got {c}");
            let c3 = paper[i] - four[i];
            assert!((c3 - 3.0 * c).abs() <= 1e-9 * (1.0 + c3.abs()), "step {i}");
        }
    }

    #[test]
    fn precision_weight_adds_a_sharp_bonus_on_the_landing_step_only() {
        let with = |k: Option<f64>| racer::Config {
            shared: crate::common::Shared {
                precision_weight: k,
                ..energy(None).shared
            },
            ..energy(None)
        };
        let (paper, o) = rewards(&with(None), 3, 0.0);
        let (sharp, o2) = rewards(&with(Some(30.0)), 3, 0.0);
        assert_eq!(o, Outcome::Landed);
        assert_eq!((o, paper.len()), (o2, sharp.len()));
        let n = paper.len() - 1;
        assert_eq!(paper[..n], sharp[..n]);
        // The last step pays exactly the bonus of the landing state.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // (A wide x term, so that this far landing is paid a visible bonus.)
        let wide = racer::Config {
            shared: crate::common::Shared {
                precision_width_x: 100.0,
                ..with(Some(30.0)).shared
            },
            ..with(Some(30.0))
        };
        let (wide_r, _) = rewards(&wide, 3, 0.0);
        let mut f = TrainingFlight::start(&wide, 0, &mut rng).unwrap();
        while f.step(0.0).unwrap().outcome.is_none() {}
        let p = f.precision.unwrap();
        let b = precision_bonus(&p, f.ep.task(), f.ep.state());
        assert!(b > 1.0, "bonus {b}");
        assert_eq!(wide_r[n], paper[n] + b);
        assert_eq!(wide_r[..n], paper[..n]);
        // The bonus itself: 2·K_p at the perch, falling off within the widths.
        let cfg = with(Some(30.0));
        let task = cfg.shared().task();
        let p = PrecisionBonus {
            weight: 30.0,
            width_x: 0.25,
            width_theta: 2.5f64.to_radians(),
        };
        let perch = State {
            x: 100.0,
            y: 0.0,
            theta: core::f64::consts::FRAC_PI_4,
            u: 0.0,
            v: 0.0,
            w: 0.0,
        };
        assert_eq!(precision_bonus(&p, &task, &perch), 60.0);
        let off = State {
            x: 100.25,
            theta: (45.0f64 + 2.5).to_radians(),
            ..perch
        };
        let e = (-1.0f64).exp();
        assert!((precision_bonus(&p, &task, &off) - 60.0 * e).abs() < 1e-12);
        // Outside the perch window only the x term is paid.
        let far = State { x: 80.0, ..perch };
        assert!(precision_bonus(&p, &task, &far) < 1e-100);
    }
}

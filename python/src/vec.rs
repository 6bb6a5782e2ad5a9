//! `n` environments stepped in one call on numpy arrays: the slots run in
//! Rust threads (rayon) with the GIL released, and end episodes are reset
//! as Gymnasium's vector API does (next-step or same-step auto-reset).

use crate::core::{check_action, torque_of, CoreError, Settings, Slot, Start, StepOut};
use crate::{parse_start, py_err};
use glider_core::{Outcome, N_FEATURES};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rayon::prelude::*;

/// Most environments one [`VecEnv`] holds (a bigger request is refused
/// rather than aborting the process when its memory runs out).
pub const MAX_ENVS: usize = 1 << 22;

/// Most threads one [`VecEnv`] starts.
pub const MAX_THREADS: usize = 1024;

/// How an ended episode is restarted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Autoreset {
    /// Gymnasium's default: the step after the end resets (its action is
    /// ignored, reward 0, not terminated or truncated).
    NextStep,
    /// The ending step resets at once and returns the new start's
    /// observation; the final observation is returned beside it.
    SameStep,
}

/// The code of an outcome in the `outcome` array (0: not ended).
fn outcome_code(o: Option<Outcome>) -> i8 {
    match o {
        None => 0,
        Some(Outcome::Landed) => 1,
        Some(Outcome::OutOfBounds) => 2,
        Some(Outcome::TimeLimit) => 3,
        Some(Outcome::NonFinite) => 4,
    }
}

/// One slot's step with its final observation (same-step auto-reset).
#[derive(Clone, Copy)]
struct Out {
    step: StepOut,
    final_obs: Option<[f32; N_FEATURES]>,
}

/// The arrays one vector step returns: observations `(n, 7)` f32, rewards,
/// terminated, truncated, outcome codes (0 none, 1 landed, 2 out of
/// bounds, 3 time limit, 4 non-finite), x_T, θ_T (degrees), T, E (NaN where
/// no episode ended), and the final observations `(n, 7)` of the episodes
/// that ended (same-step mode; NaN rows elsewhere) or `None`.
type PyVecStep<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i8>>,
    [Bound<'py, PyArray1<f64>>; 4],
    Option<Bound<'py, PyArray2<f32>>>,
);

/// `n` glider environments (the core of `glider.VecEnv`).
///
/// `VecEnv(n, objective="time", beta=0.1, rho=200.0, substeps=100,
/// randomize_model=0.0, t_max=None, start="train", seed=0, threads=None,
/// autoreset_mode="next_step", dt=0.5)`. Environment i is seeded with
/// `seed + i`: it is `Env(seed=seed + i)`.
#[pyclass(module = "glider._glider")]
pub struct VecEnv {
    settings: Settings,
    slots: Vec<Slot>,
    /// Slot i ended in the last step and resets in the next (next-step mode).
    pending: Vec<bool>,
    started: bool,
    mode: Autoreset,
    pool: rayon::ThreadPool,
    threads: usize,
}

impl VecEnv {
    fn run<F>(&mut self, py: Python<'_>, f: F) -> Result<Vec<Out>, CoreError>
    where
        F: Fn(usize, &mut Slot, &mut bool, &Settings, Autoreset) -> Result<Out, CoreError>
            + Send
            + Sync,
    {
        let settings = &self.settings;
        let mode = self.mode;
        let slots = &mut self.slots;
        let pending = &mut self.pending;
        let pool = &self.pool;
        let threads = self.threads;
        py.detach(move || {
            if threads <= 1 || slots.len() < 2 {
                slots
                    .iter_mut()
                    .zip(pending.iter_mut())
                    .enumerate()
                    .map(|(i, (s, p))| f(i, s, p, settings, mode))
                    .collect()
            } else {
                let chunk = slots.len().div_ceil(threads);
                pool.install(|| {
                    slots
                        .par_iter_mut()
                        .zip(pending.par_iter_mut())
                        .enumerate()
                        .with_min_len(chunk)
                        .map(|(i, (s, p))| f(i, s, p, settings, mode))
                        .collect()
                })
            }
        })
    }

    fn step_with<'py>(
        &mut self,
        py: Python<'py>,
        values: &PyReadonlyArrayDyn<'py, f64>,
        torque: bool,
    ) -> PyResult<PyVecStep<'py>> {
        if !self.started {
            return Err(PyRuntimeError::new_err(
                "step before reset: call reset() first",
            ));
        }
        let n = self.slots.len();
        let shape = values.shape();
        let ok = matches!(shape, [m] if *m == n) || matches!(shape, [m, 1] if *m == n);
        if !ok {
            return Err(PyValueError::new_err(format!(
                "{} array must have shape ({n},) or ({n}, 1), got {shape:?}",
                if torque { "torque" } else { "action" }
            )));
        }
        let v: Vec<f64> = values.as_array().iter().copied().collect();
        for (i, a) in v.iter().enumerate() {
            check_action(*a).map_err(|e| PyValueError::new_err(format!("environment {i}: {e}")))?;
        }
        let outs = self
            .run(py, |i, slot, pending, settings, mode| {
                if *pending {
                    *pending = false;
                    let obs = slot.reset(settings, settings.default_start)?;
                    return Ok(Out {
                        step: StepOut {
                            obs,
                            reward: 0.0,
                            terminated: false,
                            truncated: false,
                            end: None,
                        },
                        final_obs: None,
                    });
                }
                let tau = if torque { v[i] } else { torque_of(v[i]) };
                let mut step = slot.step_torque(tau)?;
                let mut final_obs = None;
                if step.end.is_some() {
                    match mode {
                        Autoreset::NextStep => *pending = true,
                        Autoreset::SameStep => {
                            final_obs = Some(step.obs);
                            step.obs = slot.reset(settings, settings.default_start)?;
                        }
                    }
                }
                Ok(Out { step, final_obs })
            })
            .map_err(py_err)?;
        let mut obs = Vec::with_capacity(n * N_FEATURES);
        let mut rew = Vec::with_capacity(n);
        let mut term = Vec::with_capacity(n);
        let mut trunc = Vec::with_capacity(n);
        let mut code = Vec::with_capacity(n);
        let mut ends: [Vec<f64>; 4] = std::array::from_fn(|_| Vec::with_capacity(n));
        let mut fin =
            (self.mode == Autoreset::SameStep).then(|| Vec::with_capacity(n * N_FEATURES));
        for o in &outs {
            obs.extend_from_slice(&o.step.obs);
            rew.push(o.step.reward);
            term.push(o.step.terminated);
            trunc.push(o.step.truncated);
            code.push(outcome_code(o.step.end.map(|e| e.outcome)));
            let e = o
                .step
                .end
                .map_or([f64::NAN; 4], |e| [e.x_t, e.theta_t_deg, e.t, e.e]);
            for (col, val) in ends.iter_mut().zip(e) {
                col.push(val);
            }
            if let Some(f) = fin.as_mut() {
                f.extend_from_slice(&o.final_obs.unwrap_or([f32::NAN; N_FEATURES]));
            }
        }
        let to2 = |v: Vec<f32>| -> PyResult<Bound<'py, PyArray2<f32>>> {
            Array2::from_shape_vec((n, N_FEATURES), v)
                .map(|a| a.into_pyarray(py))
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))
        };
        let [a, b, c, d] = ends;
        Ok((
            to2(obs)?,
            rew.into_pyarray(py),
            term.into_pyarray(py),
            trunc.into_pyarray(py),
            code.into_pyarray(py),
            [
                a.into_pyarray(py),
                b.into_pyarray(py),
                c.into_pyarray(py),
                d.into_pyarray(py),
            ],
            fin.map(to2).transpose()?,
        ))
    }
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (n, objective="time", beta=0.1, rho=200.0, substeps=100, randomize_model=0.0, t_max=None, start=None, seed=0, threads=None, autoreset_mode="next_step", dt=0.5))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n: usize,
        objective: &str,
        beta: f64,
        rho: f64,
        substeps: u32,
        randomize_model: f64,
        t_max: Option<f64>,
        start: Option<&Bound<'_, PyAny>>,
        seed: u64,
        threads: Option<usize>,
        autoreset_mode: &str,
        dt: f64,
    ) -> PyResult<Self> {
        if n == 0 || n > MAX_ENVS {
            return Err(PyValueError::new_err(format!(
                "a VecEnv holds 1 to {MAX_ENVS} environments, not {n}"
            )));
        }
        let mode = match autoreset_mode {
            "next_step" => Autoreset::NextStep,
            "same_step" => Autoreset::SameStep,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown autoreset_mode {other:?}: expected \"next_step\" or \"same_step\""
                )))
            }
        };
        let start = parse_start(start, Start::Train)?;
        let settings = Settings::new(
            objective,
            beta,
            rho,
            substeps,
            dt,
            randomize_model,
            t_max,
            start,
        )
        .map_err(py_err)?;
        let threads = match threads {
            Some(t) if t == 0 || t > MAX_THREADS => {
                return Err(PyValueError::new_err(format!(
                    "threads must lie in 1..={MAX_THREADS}, not {t}"
                )))
            }
            Some(t) => t,
            None => std::thread::available_parallelism().map_or(1, |t| t.get()),
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start {threads} threads: {e}")))?;
        Ok(Self {
            settings,
            slots: (0..n)
                .map(|i| Slot::new(seed.wrapping_add(i as u64)))
                .collect(),
            pending: vec![false; n],
            started: false,
            mode,
            pool,
            threads,
        })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// Whether ended episodes reset in the same step (`"same_step"`) or the
    /// next (`"next_step"`).
    #[getter]
    fn autoreset_mode(&self) -> &'static str {
        match self.mode {
            Autoreset::NextStep => "next_step",
            Autoreset::SameStep => "same_step",
        }
    }

    /// Restarts every environment (environment i reseeded with `seed + i`
    /// if `seed` is given) at `start` (one start for all, or an `(n, 6)`
    /// array of states, one per environment); returns the observations
    /// `(n, 7)`.
    #[pyo3(signature = (seed=None, start=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        start: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let n = self.slots.len();
        // One start for all, or one state per environment (an (n, 6) array).
        let starts: Vec<Start> = match start.and_then(|o| o.extract::<Vec<Vec<f64>>>().ok()) {
            Some(rows) => {
                if rows.len() != n {
                    return Err(PyValueError::new_err(format!(
                        "per-environment starts must have shape ({n}, 6), got {} rows",
                        rows.len()
                    )));
                }
                rows.iter()
                    .enumerate()
                    .map(|(i, r)| {
                        <[f64; 6]>::try_from(r.as_slice())
                            .map(Start::State)
                            .map_err(|_| {
                                PyValueError::new_err(format!(
                                    "start {i}: a start state has six numbers (x, y, theta, u, v, w), got {}",
                                    r.len()
                                ))
                            })
                    })
                    .collect::<PyResult<_>>()?
            }
            None => vec![parse_start(start, self.settings.default_start)?; n],
        };
        // All or nothing: reset copies, then commit.
        let mut slots = self.slots.clone();
        let mut obs = Vec::with_capacity(n * N_FEATURES);
        for (i, (s, st)) in slots.iter_mut().zip(&starts).enumerate() {
            if let Some(seed) = seed {
                s.seed(seed.wrapping_add(i as u64));
            }
            let o = s
                .reset(&self.settings, *st)
                .map_err(|e| PyValueError::new_err(format!("environment {i}: {e}")))?;
            obs.extend_from_slice(&o);
        }
        self.slots = slots;
        self.pending.iter_mut().for_each(|p| *p = false);
        self.started = true;
        Array2::from_shape_vec((self.slots.len(), N_FEATURES), obs)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Applies the actions (τ = tanhf(a as f32)), one per environment.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<PyVecStep<'py>> {
        self.step_with(py, &actions, false)
    }

    /// Holds the torques (finite f64), one per environment.
    fn step_torque<'py>(
        &mut self,
        py: Python<'py>,
        torques: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<PyVecStep<'py>> {
        self.step_with(py, &torques, true)
    }

    /// The body states `(n, 6)`: x, y, θ, u, v, w (f64).
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut v = Vec::with_capacity(self.slots.len() * 6);
        for s in &self.slots {
            let ep = s
                .episode()
                .ok_or_else(|| PyRuntimeError::new_err("no episode yet: call reset() first"))?;
            v.extend_from_slice(&ep.state().to_array());
        }
        Array2::from_shape_vec((self.slots.len(), 6), v)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
}

//! # glider (Python)
//!
//! The extension module `glider._glider`: the glider's task as one
//! environment ([`Env`]) or `n` environments stepped in one call
//! ([`VecEnv`], in Rust threads, without the GIL), and the policy file
//! ([`Policy`], [`write_policy`]). The Python package `glider` wraps these
//! in Gymnasium's `Env` and `VectorEnv` classes (`python/glider/`).
//!
//! Nothing here implements the model or the task: glider-core, policy-runtime
//! and the trainer do (`core.rs`). Every error reaches Python as an
//! exception carrying the Rust error's message (`ValueError` for bad input,
//! `OSError` for files, `RuntimeError` for a step out of turn); no Rust
//! code path here panics on data.

mod core;
mod policy;
mod vec;

use crate::core::{CoreError, Settings, Slot, Start, StepOut};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyString;

/// The Python exception of a [`CoreError`].
pub(crate) fn py_err(e: CoreError) -> PyErr {
    match e {
        CoreError::State(m) => PyRuntimeError::new_err(m),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// Parses a start option: `None` (the default start), `"train"`,
/// `"origin"`, or six numbers (x, y, θ, u, v, w).
pub(crate) fn parse_start(obj: Option<&Bound<'_, PyAny>>, default: Start) -> PyResult<Start> {
    let Some(obj) = obj else {
        return Ok(default);
    };
    if obj.is_none() {
        return Ok(default);
    }
    if obj.is_instance_of::<PyString>() {
        let s: String = obj.extract()?;
        return match s.as_str() {
            "train" => Ok(Start::Train),
            "origin" => Ok(Start::Origin),
            other => Err(PyValueError::new_err(format!(
                "unknown start {other:?}: expected \"train\", \"origin\" or six numbers (x, y, theta, u, v, w)"
            ))),
        };
    }
    let v: Vec<f64> = obj.extract().map_err(|_| {
        PyValueError::new_err(
            "start must be \"train\", \"origin\" or six numbers (x, y, theta, u, v, w)",
        )
    })?;
    let s: [f64; 6] = v.as_slice().try_into().map_err(|_| {
        PyValueError::new_err(format!(
            "a start state has six numbers (x, y, theta, u, v, w), got {}",
            v.len()
        ))
    })?;
    Ok(Start::State(s))
}

/// What `step` returns: `(obs, reward, terminated, truncated, end)` where
/// `end` is `None` or `(outcome, x_T, theta_T_deg, T, E)`.
type PyStep<'py> = (
    Bound<'py, PyArray1<f32>>,
    f64,
    bool,
    bool,
    Option<(&'static str, f64, f64, f64, f64)>,
);

fn py_step<'py>(py: Python<'py>, s: StepOut) -> PyStep<'py> {
    (
        s.obs.to_vec().into_pyarray(py),
        s.reward,
        s.terminated,
        s.truncated,
        s.end
            .map(|e| (e.outcome.name(), e.x_t, e.theta_t_deg, e.t, e.e)),
    )
}

/// One glider environment (the core of `glider.PerchEnv`).
///
/// `Env(objective="time", beta=0.1, rho=200.0, substeps=100,
/// randomize_model=0.0, t_max=None, start="train", seed=0, dt=0.5)`.
#[pyclass(module = "glider._glider")]
pub struct Env {
    settings: Settings,
    slot: Slot,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (objective="time", beta=0.1, rho=200.0, substeps=100, randomize_model=0.0, t_max=None, start=None, seed=0, dt=0.5))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        objective: &str,
        beta: f64,
        rho: f64,
        substeps: u32,
        randomize_model: f64,
        t_max: Option<f64>,
        start: Option<&Bound<'_, PyAny>>,
        seed: u64,
        dt: f64,
    ) -> PyResult<Self> {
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
        Ok(Self {
            settings,
            slot: Slot::new(seed),
        })
    }

    /// Reseeds the start generator and the Ψ randomisation's episode count.
    fn seed(&mut self, seed: u64) {
        self.slot.seed(seed);
    }

    /// Starts an episode; returns the observation.
    #[pyo3(signature = (start=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        start: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let start = parse_start(start, self.settings.default_start)?;
        let obs = self.slot.reset(&self.settings, start).map_err(py_err)?;
        Ok(obs.to_vec().into_pyarray(py))
    }

    /// Applies action `a` (τ = tanhf(a as f32)) for one control interval.
    fn step<'py>(&mut self, py: Python<'py>, action: f64) -> PyResult<PyStep<'py>> {
        let s = self.slot.step(action).map_err(py_err)?;
        Ok(py_step(py, s))
    }

    /// Holds torque `tau` (any finite f64) for one control interval.
    fn step_torque<'py>(&mut self, py: Python<'py>, tau: f64) -> PyResult<PyStep<'py>> {
        let s = self.slot.step_torque(tau).map_err(py_err)?;
        Ok(py_step(py, s))
    }

    /// The body state (x, y, θ, u, v, w), f64.
    #[getter]
    fn state(&self) -> PyResult<(f64, f64, f64, f64, f64, f64)> {
        let ep = self
            .slot
            .episode()
            .ok_or_else(|| PyRuntimeError::new_err("no episode yet: call reset() first"))?;
        let s = ep.state();
        Ok((s.x, s.y, s.theta, s.u, s.v, s.w))
    }

    /// Time flown in this episode.
    #[getter]
    fn time(&self) -> f64 {
        self.slot.episode().map_or(0.0, |e| e.time())
    }

    /// Energy spent in this episode.
    #[getter]
    fn energy(&self) -> f64 {
        self.slot.episode().map_or(0.0, |e| e.energy())
    }

    /// Control intervals flown in this episode.
    #[getter]
    fn steps(&self) -> u32 {
        self.slot.episode().map_or(0, |e| e.steps())
    }

    /// The control interval Δt.
    #[getter]
    fn dt(&self) -> f64 {
        self.settings.task().dt
    }

    /// The time limit t_max.
    #[getter]
    fn t_max(&self) -> f64 {
        self.settings.task().t_max
    }
}

/// The extension module.
#[pymodule]
fn _glider(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<vec::VecEnv>()?;
    m.add_class::<policy::Policy>()?;
    m.add_function(wrap_pyfunction!(policy::write_policy, m)?)?;
    m.add("N_FEATURES", glider_core::N_FEATURES)?;
    Ok(())
}

//! Policy files from Python: [`Policy`] decodes and validates one with
//! policy-runtime's decoder and computes the controller's action and
//! torque; [`write_policy`] encodes an MLP given as numpy arrays, checks it
//! with the same decoder, and writes it atomically.

use glider_core::{State, N_FEATURES};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use policy_runtime::{
    check_state, encode, forward_dyn, squash, Activation, AlignedBytes, Arch, DynController,
    Evaluation, Metadata, Objective, PolicySpec, PolicyView, StateError,
};
use pyo3::exceptions::{PyFileExistsError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::{Path, PathBuf};

fn activation_name(a: Activation) -> &'static str {
    match a {
        Activation::Softsign => "softsign",
        Activation::Tanh => "tanh",
        Activation::Relu => "relu",
    }
}

fn parse_activation(name: &str) -> PyResult<Activation> {
    match name {
        "softsign" => Ok(Activation::Softsign),
        "tanh" => Ok(Activation::Tanh),
        "relu" => Ok(Activation::Relu),
        other => Err(PyValueError::new_err(format!(
            "unsupported activation {other:?}: a policy file holds \"softsign\", \"tanh\" or \"relu\" hidden layers"
        ))),
    }
}

fn state_err(e: StateError) -> PyErr {
    PyValueError::new_err(format!("controller refused: {e}"))
}

/// A validated policy file (`glider.Policy`): the controller a flight
/// controller runs, with the same bits (policy-runtime's forward pass,
/// observation and squash).
#[pyclass(module = "glider._glider", frozen)]
pub struct Policy {
    arch: Arch,
    params: Vec<f32>,
    metadata: Metadata,
    name: String,
    bytes: Vec<u8>,
}

impl Policy {
    /// Decodes and validates `bytes` as policy-runtime does for a controller
    /// (7 inputs).
    fn decode(bytes: &[u8], what: &str) -> PyResult<Self> {
        let aligned = AlignedBytes::new(bytes);
        let view = PolicyView::from_bytes(aligned.as_bytes())
            .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
        let ctl = DynController::new(view.clone()).map_err(|_| {
            PyValueError::new_err(format!(
                "{what}: the policy takes {} inputs, the glider controller {N_FEATURES}",
                view.arch().inputs()
            ))
        })?;
        drop(ctl);
        Ok(Self {
            arch: view.arch().clone(),
            params: view.params().to_vec(),
            metadata: *view.metadata(),
            name: view.name().into(),
            bytes: bytes.to_vec(),
        })
    }

    /// The policy mean `a` for a raw observation, as
    /// `Controller::action_from_observation` computes it.
    fn action_obs(&self, obs: &[f32; N_FEATURES]) -> Result<f32, StateError> {
        if obs.iter().any(|v| !v.is_finite()) {
            return Err(StateError::NonFinite);
        }
        if obs.iter().any(|v| v.abs() > policy_runtime::STATE_LIMIT) {
            return Err(StateError::OutOfRange);
        }
        let mut scratch = vec![0.0f32; self.arch.scratch_len()];
        let mut out = vec![0.0f32; self.arch.outputs()];
        // The lengths come from the validated architecture.
        forward_dyn(&self.arch, &self.params, obs, &mut scratch, &mut out)
            .map_err(|_| StateError::NonFiniteAction)?;
        match out.first() {
            Some(a) if a.is_finite() => Ok(*a),
            _ => Err(StateError::NonFiniteAction),
        }
    }

    /// The torque for a body state, as `DynController::torque` computes it
    /// (the state rounded to f32 first).
    fn torque_state(&self, s: &State<f64>) -> Result<f32, StateError> {
        let s32: State<f32> = s.cast();
        check_state(&s32)?;
        self.action_obs(&policy_runtime::observation(&s32))
            .map(squash)
    }
}

fn obs_of(v: &[f32]) -> PyResult<[f32; N_FEATURES]> {
    v.try_into().map_err(|_| {
        PyValueError::new_err(format!(
            "an observation has {N_FEATURES} features (u, v, w, x, y, cos theta, sin theta), got {}",
            v.len()
        ))
    })
}

#[pymethods]
impl Policy {
    /// Reads and validates a policy file (at most 64 MiB, a regular file).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let bytes =
            trainer::fsio::read_regular(&path, trainer::fsio::MAX_POLICY_BYTES).map_err(|e| {
                match &e {
                    trainer::fsio::InputError::Io { cause, .. } => {
                        PyErr::from(std::io::Error::new(cause.kind(), e.to_string()))
                    }
                    _ => PyOSError::new_err(e.to_string()),
                }
            })?;
        Self::decode(&bytes, &path.display().to_string())
    }

    /// Validates policy file bytes.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        Self::decode(data, "policy bytes")
    }

    /// The file's bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.bytes)
    }

    /// The action `a` (policy mean, output 0) for one observation of 7
    /// features (float32; what the environment returns).
    fn act(&self, obs: Vec<f32>) -> PyResult<f32> {
        self.action_obs(&obs_of(&obs)?).map_err(state_err)
    }

    /// The actions for a batch of observations `(n, 7)` float32.
    fn act_batch<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let a = obs.as_array();
        if a.ncols() != N_FEATURES {
            return Err(PyValueError::new_err(format!(
                "observations must have shape (n, {N_FEATURES}), got {:?}",
                a.shape()
            )));
        }
        let mut out = Vec::with_capacity(a.nrows());
        for (i, row) in a.rows().into_iter().enumerate() {
            let o: Vec<f32> = row.iter().copied().collect();
            out.push(self.action_obs(&obs_of(&o)?).map_err(|e| {
                PyValueError::new_err(format!("observation {i}: controller refused: {e}"))
            })?);
        }
        Ok(out.into_pyarray(py))
    }

    /// The torque τ = tanhf(a) for a body state (x, y, θ, u, v, w), as the
    /// flight controller computes it (the state rounded to f32).
    fn torque(&self, state: Vec<f64>) -> PyResult<f32> {
        let s: [f64; 6] = state.as_slice().try_into().map_err(|_| {
            PyValueError::new_err(format!(
                "a state has six numbers (x, y, theta, u, v, w), got {}",
                state.len()
            ))
        })?;
        let st = State {
            x: s[0],
            y: s[1],
            theta: s[2],
            u: s[3],
            v: s[4],
            w: s[5],
        };
        self.torque_state(&st).map_err(state_err)
    }

    /// The policy's name.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// Hidden activation: "softsign", "tanh" or "relu".
    #[getter]
    fn activation(&self) -> &'static str {
        activation_name(self.arch.activation())
    }

    /// Layer sizes: inputs, hidden widths, outputs.
    #[getter]
    fn sizes(&self) -> Vec<usize> {
        let mut v = vec![self.arch.inputs()];
        v.extend(self.arch.hidden().iter().map(|&h| h as usize));
        v.push(self.arch.outputs());
        v
    }

    /// Standardisation means (7, float32).
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.params[..self.arch.inputs()].to_vec().into_pyarray(py)
    }

    /// Standardisation scales (7, float32).
    #[getter]
    fn scale<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let n = self.arch.inputs();
        self.params[n..2 * n].to_vec().into_pyarray(py)
    }

    /// Each dense layer's W `(out, in)` float32, first layer first.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyArray2<f32>>>> {
        self.layers()
            .map(|(w, _, n_in, n_out)| {
                numpy::ndarray::Array2::from_shape_vec((n_out, n_in), w.to_vec())
                    .map(|a| a.into_pyarray(py))
                    .map_err(|e| PyValueError::new_err(e.to_string()))
            })
            .collect()
    }

    /// Each dense layer's bias `(out,)` float32.
    #[getter]
    fn biases<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray1<f32>>> {
        self.layers()
            .map(|(_, b, _, _)| b.to_vec().into_pyarray(py))
            .collect()
    }

    /// The metadata: beta, rho, objective, dt, substeps, seed,
    /// training_steps, eval (None or x_T, theta_T (degrees), T, E).
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.metadata;
        let d = PyDict::new(py);
        d.set_item("beta", m.beta)?;
        d.set_item("rho", m.rho)?;
        d.set_item("objective", m.objective.name())?;
        d.set_item("dt", m.dt)?;
        d.set_item("substeps", m.substeps)?;
        d.set_item("seed", m.seed)?;
        d.set_item("training_steps", m.training_steps)?;
        match m.eval {
            None => d.set_item("eval", py.None())?,
            Some(e) => {
                let ed = PyDict::new(py);
                ed.set_item("x_T", e.x_t)?;
                ed.set_item("theta_T", e.theta_t_deg)?;
                ed.set_item("T", e.t)?;
                ed.set_item("E", e.e)?;
                d.set_item("eval", ed)?;
            }
        }
        Ok(d)
    }
}

impl Policy {
    /// (W, bias, n_in, n_out) of each dense layer.
    fn layers(&self) -> impl Iterator<Item = (&[f32], &[f32], usize, usize)> + '_ {
        let mut rest = &self.params[2 * self.arch.inputs()..];
        self.arch.layers().map(move |(n_in, n_out)| {
            let (w, tail) = rest.split_at((n_in * n_out).min(rest.len()));
            let (b, tail) = tail.split_at(n_out.min(tail.len()));
            rest = tail;
            (w, b, n_in, n_out)
        })
    }
}

/// Rounds `v` to f32, refusing a value that is not finite before or after.
fn to_f32(v: f64, what: &str, index: usize) -> PyResult<f32> {
    let f = v as f32;
    if !v.is_finite() {
        return Err(PyValueError::new_err(format!(
            "{what}[{index}] = {v} is not finite"
        )));
    }
    if !f.is_finite() {
        return Err(PyValueError::new_err(format!(
            "{what}[{index}] = {v} overflows f32 (a policy file holds f32)"
        )));
    }
    Ok(f)
}

/// Writes `bytes` to `path` atomically (`.NAME.tmp` beside it, fsync,
/// rename or link); refuses an existing `path` unless `overwrite`.
fn write_file(path: &Path, bytes: &[u8], overwrite: bool) -> PyResult<()> {
    let io = |e: std::io::Error| -> PyErr {
        PyErr::from(std::io::Error::new(
            e.kind(),
            format!("cannot write {}: {e}", path.display()),
        ))
    };
    if overwrite {
        return trainer::fsio::write_atomic(path, bytes).map_err(io);
    }
    let exists = || {
        PyFileExistsError::new_err(format!(
            "{} exists: pass overwrite=True to replace it",
            path.display()
        ))
    };
    if path.symlink_metadata().is_ok() {
        return Err(exists());
    }
    let tmp = trainer::fsio::temp_path(path);
    let res = (|| {
        use std::io::Write as _;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        // A hard link never replaces an existing file: the check above and
        // the publication are one atomic step.
        std::fs::hard_link(&tmp, path)
    })();
    let _ = std::fs::remove_file(&tmp);
    match res {
        Ok(()) => {
            trainer::fsio::sync_dir(path);
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(exists()),
        Err(e) => Err(io(e)),
    }
}

/// Writes an MLP as a policy file the Rust decoder, the C ABI and the
/// firmware accept, and returns it loaded (`glider.write_policy`; the
/// Python wrapper documents the arguments).
///
/// `weights[l]` has shape `(out, in)`, `biases[l]` shape `(out,)`; the
/// first layer takes the 7 features, the last is the linear output layer
/// (output 0 is the action). Values are rounded to f32. With `evaluate`
/// and no `eval`, the file records `glider eval`'s flight from the origin.
#[pyfunction]
#[pyo3(signature = (path, weights, biases, mean, scale, activation, name, beta, rho, objective, dt, substeps, seed, training_steps, eval, evaluate, overwrite))]
#[allow(clippy::too_many_arguments)]
pub fn write_policy(
    path: PathBuf,
    weights: Vec<PyReadonlyArrayDyn<'_, f64>>,
    biases: Vec<PyReadonlyArrayDyn<'_, f64>>,
    mean: PyReadonlyArrayDyn<'_, f64>,
    scale: PyReadonlyArrayDyn<'_, f64>,
    activation: &str,
    name: &str,
    beta: f64,
    rho: f64,
    objective: &str,
    dt: f64,
    substeps: u32,
    seed: u64,
    training_steps: u64,
    eval: Option<(f64, f64, f64, f64)>,
    evaluate: bool,
    overwrite: bool,
) -> PyResult<Policy> {
    let activation = parse_activation(activation)?;
    let objective: Objective = crate::core::parse_objective(objective)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    if weights.is_empty() {
        return Err(PyValueError::new_err(
            "weights: a policy needs at least one layer",
        ));
    }
    if weights.len() != biases.len() {
        return Err(PyValueError::new_err(format!(
            "{} weight matrices but {} bias vectors",
            weights.len(),
            biases.len()
        )));
    }
    let vec1 = |a: &PyReadonlyArrayDyn<'_, f64>, what: &str, len: usize| -> PyResult<Vec<f32>> {
        if a.shape() != [len] {
            return Err(PyValueError::new_err(format!(
                "{what} must have shape ({len},), got {:?}",
                a.shape()
            )));
        }
        a.as_array()
            .iter()
            .enumerate()
            .map(|(i, &v)| to_f32(v, what, i))
            .collect()
    };
    let mean = vec1(&mean, "mean", N_FEATURES)?;
    let scale = vec1(&scale, "scale", N_FEATURES)?;
    let mut params = Vec::new();
    let mut n_in = N_FEATURES;
    let mut sizes = Vec::new();
    for (l, (w, b)) in weights.iter().zip(&biases).enumerate() {
        let shape = w.shape();
        let [n_out, m] = shape else {
            return Err(PyValueError::new_err(format!(
                "weights[{l}] must be a 2-D (out, in) matrix, got shape {shape:?}"
            )));
        };
        if *m != n_in {
            return Err(PyValueError::new_err(format!(
                "weights[{l}] has shape {shape:?}: it must take {n_in} inputs{}",
                if l == 0 {
                    " (the glider's 7 features)"
                } else {
                    " (the previous layer's outputs)"
                }
            )));
        }
        if *n_out == 0 {
            return Err(PyValueError::new_err(format!(
                "weights[{l}] has no outputs"
            )));
        }
        let what = format!("weights[{l}]");
        for (i, &v) in w.as_array().iter().enumerate() {
            params.push(to_f32(v, &what, i)?);
        }
        params.extend(vec1(b, &format!("biases[{l}]"), *n_out)?);
        n_in = *n_out;
        sizes.push(*n_out);
    }
    let outputs = sizes.pop().unwrap_or(1);
    let hidden: Vec<u32> = sizes
        .iter()
        .map(|&h| {
            u32::try_from(h)
                .map_err(|_| PyValueError::new_err(format!("layer width {h} too large")))
        })
        .collect::<PyResult<_>>()?;
    let arch = Arch::new(
        N_FEATURES as u32,
        &hidden,
        activation,
        u32::try_from(outputs).map_err(|_| PyValueError::new_err("too many outputs"))?,
    )
    .map_err(|e| PyValueError::new_err(format!("invalid architecture: {e}")))?;
    let eval = eval.map(|(x_t, theta_t_deg, t, e)| Evaluation {
        x_t,
        theta_t_deg,
        t,
        e,
    });
    let mut spec = PolicySpec {
        arch,
        mean,
        scale,
        weights: params,
        metadata: Metadata {
            beta,
            rho,
            objective,
            dt,
            substeps,
            seed,
            training_steps,
            eval,
        },
        name: name.into(),
    };
    let refused =
        |e: String| PyValueError::new_err(format!("the policy file would be refused: {e}"));
    let mut bytes = encode(&spec).map_err(|e| refused(e.to_string()))?;
    // The decoder's value checks (scales, magnitudes, overflow bound,
    // metadata bounds): what every reader of the file will check.
    let mut policy = Policy::decode(&bytes, "the policy file would be refused")?;
    if evaluate && spec.metadata.eval.is_none() {
        let f = trainer::flight::eval::fly(
            AlignedBytes::new(&bytes).as_bytes(),
            0.0,
            0.0,
            trainer::flight::eval::Precision::F64,
        )
        .map_err(|e| {
            let mut msg = e.to_string();
            let mut src = std::error::Error::source(&e);
            while let Some(s) = src {
                msg.push_str(&format!(": {s}"));
                src = s.source();
            }
            PyValueError::new_err(format!("the evaluation flight failed: {msg}"))
        })?;
        spec.metadata.eval = Some(f.evaluation());
        bytes = encode(&spec).map_err(|e| refused(e.to_string()))?;
        policy = Policy::decode(&bytes, "the policy file would be refused")?;
    }
    write_file(&path, &bytes, overwrite)?;
    Ok(policy)
}

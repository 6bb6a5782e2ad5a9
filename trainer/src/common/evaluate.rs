//! The exported actor: the policy file's contents for an algorithm's
//! current network, and its deterministic evaluation flights through
//! `policy-runtime`'s forward pass ([`policy_runtime::forward_dyn`]) on the
//! parameter block directly — the bits of the encoded file's controller,
//! without an encode/decode round trip per evaluation.
//!
//! The actor is the network's hidden layers plus the one output row of the
//! policy mean (Racer's and NAF's V and l are training-only; PPO's actor
//! network has one output), with the input standardisation frozen at the
//! start of training.

use crate::common::net::Mlp;
use crate::common::standardize::Standardizer;
use crate::common::{AlgoConfig, Algorithm};
use crate::flight::eval::EvalError;
use policy_runtime::{
    encode, forward_dyn, Activation, AlignedBytes, Arch, Evaluation, Metadata, PolicySpec,
    StateError,
};

/// What an algorithm exports: its standardisation and the network whose
/// output row `row` is the policy mean.
#[derive(Clone, Copy, Debug)]
pub struct Actor<'a> {
    /// The frozen input standardisation.
    pub norm: &'a Standardizer,
    /// The network (hidden layers softsign, output linear).
    pub net: &'a Mlp,
    /// The output row of the policy mean.
    pub row: usize,
}

impl Actor<'_> {
    /// The policy's architecture: the network's hidden layers, one output.
    ///
    /// # Errors
    /// [`EvalError::Arch`].
    pub fn arch(&self) -> Result<Arch, EvalError> {
        let n = self.net.sizes.len();
        let hidden: Vec<u32> = self.net.sizes[1..n - 1].iter().map(|&h| h as u32).collect();
        Arch::new(self.net.sizes[0] as u32, &hidden, Activation::Softsign, 1)
            .map_err(EvalError::Arch)
    }

    /// The dense layers' weights and biases of the policy: every hidden
    /// layer, then row [`Actor::row`] of the output layer.
    pub fn weights(&self) -> Vec<f32> {
        let net = self.net;
        let last = net.n_layers() - 1;
        let mut weights = net.params[..net.layer_offset(last)].to_vec();
        let (w, b) = net.layer(last);
        let n_in = net.sizes[last];
        weights.extend_from_slice(&w[self.row * n_in..(self.row + 1) * n_in]);
        weights.push(b[self.row]);
        weights
    }
}

/// The inverse of [`Actor::weights`]: a policy file's hidden layers, its
/// output row into row `row` of `net`'s output layer (the other rows are
/// left as they are), and its input standardisation, returned. This is how
/// a run starts from another run's policy (`glider train --init-policy`):
/// a neighbouring body's policy as the starting point, a continuation over
/// (ρ*, β).
///
/// # Errors
/// A message naming the mismatch: a file that does not decode, another
/// activation than softsign, more than one output, other inputs or hidden
/// widths than `net`'s.
pub fn load_actor(net: &mut Mlp, row: usize, bytes: &[u8]) -> Result<Standardizer, String> {
    let view = policy_runtime::PolicyView::from_bytes(bytes).map_err(|e| e.to_string())?;
    let arch = view.arch();
    let n = net.sizes.len();
    let hidden: Vec<u32> = net.sizes[1..n - 1].iter().map(|&h| h as u32).collect();
    if arch.activation() != Activation::Softsign {
        return Err(format!(
            "its hidden activation is {:?}, the trainer's networks use softsign",
            arch.activation()
        ));
    }
    if arch.outputs() != 1 {
        return Err(format!("it has {} outputs, a policy has 1", arch.outputs()));
    }
    if arch.inputs() != net.sizes[0] || arch.hidden() != hidden.as_slice() {
        return Err(format!(
            "its network is {}→{:?}, this run's {}→{:?} (set `hidden` to match)",
            arch.inputs(),
            arch.hidden(),
            net.sizes[0],
            hidden
        ));
    }
    let last = net.n_layers() - 1;
    let n_in = net.sizes[last];
    let n_out = net.sizes[last + 1];
    if row >= n_out {
        return Err(format!("output row {row} of a layer of {n_out}"));
    }
    let weights = view.weights();
    let off = net.layer_offset(last);
    // Hidden layers: the same layout. Output layer: W[out][in], then b[out].
    net.params[..off].copy_from_slice(&weights[..off]);
    let (w, b) = weights[off..].split_at(n_in);
    net.params[off + row * n_in..off + (row + 1) * n_in].copy_from_slice(w);
    net.params[off + n_out * n_in + row] = b[0];
    let mut norm = Standardizer {
        mean: [0.0; glider_core::N_FEATURES],
        scale: [1.0; glider_core::N_FEATURES],
    };
    norm.mean.copy_from_slice(view.mean());
    norm.scale.copy_from_slice(view.scale());
    Ok(norm)
}

/// The metadata of a policy trained by `algo` (no evaluation recorded).
pub fn metadata<A: Algorithm>(algo: &A) -> Metadata {
    let s = algo.config().shared();
    Metadata {
        beta: s.body_beta,
        rho: s.body_rho,
        objective: s.objective,
        dt: s.task().dt,
        substeps: s.substeps,
        seed: s.seed,
        training_steps: algo.counters().grad_steps,
        eval: None,
    }
}

/// The policy file's contents for the current network of `algo`.
///
/// # Errors
/// [`EvalError::Untrained`], [`EvalError::Arch`].
pub fn actor_spec<A: Algorithm>(
    algo: &A,
    name: &str,
    eval: Option<Evaluation>,
) -> Result<PolicySpec, EvalError> {
    let actor = algo.actor().ok_or(EvalError::Untrained)?;
    Ok(PolicySpec {
        arch: actor.arch()?,
        mean: actor.norm.mean.to_vec(),
        scale: actor.norm.scale.to_vec(),
        weights: actor.weights(),
        metadata: Metadata {
            eval,
            ..metadata(algo)
        },
        name: name.chars().take(policy_runtime::MAX_NAME_LEN).collect(),
    })
}

/// Encodes `spec` (refusing non-finite weights) into aligned bytes.
///
/// # Errors
/// [`EvalError::Encode`].
pub fn encode_spec(spec: &PolicySpec) -> Result<AlignedBytes, EvalError> {
    let bytes = encode(spec).map_err(EvalError::Encode)?;
    Ok(AlignedBytes::new(&bytes))
}

/// The actor as the runtime runs it: its architecture and parameter block
/// (mean, scale, weights), with the controller's checks around
/// [`forward_dyn`].
#[derive(Clone, Debug)]
pub struct ActorNet {
    arch: Arch,
    params: Vec<f32>,
    scratch: Vec<f32>,
    out: Vec<f32>,
}

impl ActorNet {
    /// The runtime form of `actor`.
    ///
    /// # Errors
    /// [`EvalError::Arch`], [`EvalError::Decode`] for parameters a policy
    /// file may not hold.
    pub fn new(actor: &Actor<'_>) -> Result<Self, EvalError> {
        let arch = actor.arch()?;
        let mut params = actor.norm.mean.to_vec();
        params.extend_from_slice(&actor.norm.scale);
        params.extend_from_slice(&actor.weights());
        // The checks a decoded file passes (finite, bounded, no overflow).
        policy_runtime::check_params(&arch, &params).map_err(EvalError::Decode)?;
        let scratch = vec![0.0; arch.scratch_len()];
        Ok(Self {
            arch,
            params,
            scratch,
            out: vec![0.0; 1],
        })
    }

    /// The torque τ = tanhf(a) of the policy mean a for `state`, as
    /// `policy_runtime::DynController::torque` computes it.
    ///
    /// # Errors
    /// [`StateError`] for a refused state or a non-finite action.
    pub fn torque(&mut self, state: &glider_core::State<f32>) -> Result<f32, StateError> {
        policy_runtime::check_state(state)?;
        let obs = policy_runtime::observation(state);
        if forward_dyn(
            &self.arch,
            &self.params,
            &obs,
            &mut self.scratch,
            &mut self.out,
        )
        .is_err()
        {
            // The lengths are the architecture's (built in `new`).
            return Err(StateError::NonFiniteAction);
        }
        let a = self.out[0];
        if a.is_finite() {
            Ok(policy_runtime::squash(a))
        } else {
            Err(StateError::NonFiniteAction)
        }
    }
}

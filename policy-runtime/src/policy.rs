//! The const-generic policy a flight controller compiles in, and the glider
//! controller built on it.

use glider_core::{State, N_FEATURES};

use crate::control::{observation, squash};

use crate::format::{DecodeError, Metadata};
use crate::mlp::{dense_layer, standardise_into, Activation};
use crate::state::{check_state, StateError};
use crate::view::PolicyView;

/// A validated policy whose sizes are fixed at compile time:
/// `IN → H1 → H2 → H3 → OUT`, where a hidden width of 0 means "no such
/// layer" (zeros only at the end: `Policy<7, 64, 64, 0, 1>` has two hidden
/// layers). See the aliases [`Policy2`] and [`Policy3`].
///
/// Borrows the file's bytes (zero-copy). Once [`Policy::from_bytes`]
/// succeeded, [`Policy::forward`] cannot fail and has no panic path.
#[derive(Clone, Debug)]
pub struct Policy<
    'a,
    const IN: usize,
    const H1: usize,
    const H2: usize,
    const H3: usize,
    const OUT: usize,
> {
    mean: &'a [f32],
    scale: &'a [f32],
    /// W and bias of each layer; the output layer is at index `depth`.
    layers: [&'a [f32]; 4],
    activation: Activation,
    metadata: Metadata,
    name: &'a str,
}

/// A policy with two hidden layers, `IN → H1 → H2 → OUT`.
pub type Policy2<'a, const IN: usize, const H1: usize, const H2: usize, const OUT: usize> =
    Policy<'a, IN, H1, H2, 0, OUT>;

/// A policy with three hidden layers, `IN → H1 → H2 → H3 → OUT`.
pub type Policy3<
    'a,
    const IN: usize,
    const H1: usize,
    const H2: usize,
    const H3: usize,
    const OUT: usize,
> = Policy<'a, IN, H1, H2, H3, OUT>;

impl<'a, const IN: usize, const H1: usize, const H2: usize, const H3: usize, const OUT: usize>
    Policy<'a, IN, H1, H2, H3, OUT>
{
    /// Rejected at compile time: empty input or output, or a hidden layer
    /// after an absent one.
    const SHAPE_OK: () = assert!(
        IN > 0 && OUT > 0 && (H1 > 0 || H2 == 0) && (H2 > 0 || H3 == 0),
        "Policy sizes: IN, OUT > 0 and hidden widths of 0 only at the end"
    );

    /// The hidden widths this type was compiled for (zeros at the end) and
    /// how many are non-zero.
    fn hidden() -> ([usize; 3], usize) {
        let depth = (H1 > 0) as usize + (H2 > 0) as usize + (H3 > 0) as usize;
        ([H1, H2, H3], depth)
    }

    /// Decodes and validates a policy file (see [`PolicyView::from_bytes`])
    /// and checks its architecture against the compiled sizes.
    ///
    /// # Errors
    /// Everything [`PolicyView::from_bytes`] reports, and
    /// [`DecodeError::ArchitectureMismatch`].
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self, DecodeError> {
        Self::from_view(&PolicyView::from_bytes(bytes)?)
    }

    /// A compiled-size policy from an already validated view.
    ///
    /// # Errors
    /// [`DecodeError::ArchitectureMismatch`] if the sizes differ.
    pub fn from_view(view: &PolicyView<'a>) -> Result<Self, DecodeError> {
        #[allow(clippy::let_unit_value)]
        let () = Self::SHAPE_OK;
        let arch = view.arch();
        let (widths, depth) = Self::hidden();
        let hidden = &widths[..depth];
        if arch.inputs() != IN
            || arch.outputs() != OUT
            || arch.hidden().len() != hidden.len()
            || arch
                .hidden()
                .iter()
                .zip(hidden)
                .any(|(&a, &b)| a as usize != b)
        {
            return Err(DecodeError::ArchitectureMismatch);
        }
        let mut layers: [&'a [f32]; 4] = [&[]; 4];
        let mut rest = view.weights();
        for (slot, (n_in, n_out)) in layers.iter_mut().zip(arch.layers()) {
            // In range: the view's parameter count matches its architecture.
            let (layer, tail) = rest.split_at(n_out * (n_in + 1));
            *slot = layer;
            rest = tail;
        }
        Ok(Self {
            mean: view.mean(),
            scale: view.scale(),
            layers,
            activation: arch.activation(),
            metadata: *view.metadata(),
            name: view.name(),
        })
    }

    /// Runs the network on one observation. Standardises the input, then
    /// the hidden layers and the linear output layer, with the same kernel
    /// (and so the same bits) as [`forward_dyn`](crate::forward_dyn).
    pub fn forward(&self, input: &[f32; IN]) -> [f32; OUT] {
        let act = Some(self.activation);
        let mut z = [0.0f32; IN];
        standardise_into(input, self.mean, self.scale, &mut z);
        let mut h1 = [0.0f32; H1];
        let mut h2 = [0.0f32; H2];
        let mut h3 = [0.0f32; H3];
        let mut y = [0.0f32; OUT];
        let [l0, l1, l2, l3] = self.layers;
        if H1 == 0 {
            dense_layer(l0, &z, &mut y, None);
        } else {
            dense_layer(l0, &z, &mut h1, act);
            if H2 == 0 {
                dense_layer(l1, &h1, &mut y, None);
            } else {
                dense_layer(l1, &h1, &mut h2, act);
                if H3 == 0 {
                    dense_layer(l2, &h2, &mut y, None);
                } else {
                    dense_layer(l2, &h2, &mut h3, act);
                    dense_layer(l3, &h3, &mut y, None);
                }
            }
        }
        y
    }

    /// Training and evaluation metadata.
    pub fn metadata(&self) -> &Metadata {
        &self.metadata
    }

    /// The policy's free-text name.
    pub fn name(&self) -> &'a str {
        self.name
    }

    /// Activation of the hidden layers.
    pub fn activation(&self) -> Activation {
        self.activation
    }
}

/// The glider's flight controller: observation from the state by
/// [`glider_core::features`], action `a` = output 0 of the policy (the
/// Gaussian policy's mean), torque `τ = tanh(a)` (`libm::tanhf`).
///
/// `Controller<'a, 64, 64, 0, 1>` flies a 7→64→64→1 policy.
#[derive(Clone, Debug)]
pub struct Controller<'a, const H1: usize, const H2: usize, const H3: usize, const OUT: usize> {
    policy: Policy<'a, N_FEATURES, H1, H2, H3, OUT>,
}

impl<'a, const H1: usize, const H2: usize, const H3: usize, const OUT: usize>
    Controller<'a, H1, H2, H3, OUT>
{
    /// A controller from a validated policy.
    pub fn new(policy: Policy<'a, N_FEATURES, H1, H2, H3, OUT>) -> Self {
        Self { policy }
    }

    /// Decodes and validates a policy file and wraps it.
    ///
    /// # Errors
    /// As [`Policy::from_bytes`].
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self, DecodeError> {
        Policy::from_bytes(bytes).map(Self::new)
    }

    /// The policy flown.
    pub fn policy(&self) -> &Policy<'a, N_FEATURES, H1, H2, H3, OUT> {
        &self.policy
    }

    /// The observation the policy sees: [`observation`](crate::observation)
    /// (`glider_core::features` of the f32 state).
    pub fn observation(state: &State<f32>) -> [f32; N_FEATURES] {
        observation(state)
    }

    /// The policy mean `a` (output 0) for a raw (not yet standardised)
    /// observation, as [`observation`](crate::observation) builds it.
    ///
    /// # Errors
    /// [`StateError::NonFinite`] or [`StateError::OutOfRange`] for an
    /// observation component that is not finite or beyond
    /// ±[`STATE_LIMIT`](crate::STATE_LIMIT); [`StateError::NonFiniteAction`]
    /// as for [`Controller::action`].
    pub fn action_from_observation(&self, obs: &[f32; N_FEATURES]) -> Result<f32, StateError> {
        if obs.iter().any(|v| !v.is_finite()) {
            return Err(StateError::NonFinite);
        }
        if obs.iter().any(|v| libm::fabsf(*v) > crate::STATE_LIMIT) {
            return Err(StateError::OutOfRange);
        }
        let y = self.policy.forward(obs);
        // OUT > 0 is a compile-time property of `Policy`.
        let a = y.first().copied().unwrap_or(f32::NAN);
        if a.is_finite() {
            Ok(a)
        } else {
            Err(StateError::NonFiniteAction)
        }
    }

    /// The torque `τ = squash(a)` for a raw observation.
    ///
    /// # Errors
    /// As [`Controller::action_from_observation`].
    pub fn torque_from_observation(&self, obs: &[f32; N_FEATURES]) -> Result<f32, StateError> {
        self.action_from_observation(obs).map(squash)
    }

    /// The policy mean `a` (output 0) for this state.
    ///
    /// # Errors
    /// [`StateError::NonFinite`] or [`StateError::OutOfRange`] for a state
    /// with a component that is not finite or beyond ±[`STATE_LIMIT`](crate::STATE_LIMIT)
    /// (`crate::STATE_LIMIT`); [`StateError::NonFiniteAction`] if the
    /// action is not finite (unreachable for a validated policy and an
    /// accepted state). No action is computed for a refused state.
    pub fn action(&self, state: &State<f32>) -> Result<f32, StateError> {
        check_state(state)?;
        self.action_from_observation(&observation(state))
    }

    /// The torque `τ = squash(a) = tanhf(a)`, finite and in [−1, 1]
    /// (strictly inside for |a| below ≈ 9, where `tanhf` rounds to ±1).
    ///
    /// # Errors
    /// As [`Controller::action`]: the caller decides what to command
    /// instead (hold the last torque, or zero).
    pub fn torque(&self, state: &State<f32>) -> Result<f32, StateError> {
        self.action(state).map(squash)
    }
}

/// Embeds a policy file in the program image, 4-byte aligned, as a
/// `&'static [u8]` ready for [`Policy::from_bytes`].
///
/// ```ignore
/// static POLICY: &[u8] = policy_runtime::include_policy!("../policy.glpf");
/// let ctl = policy_runtime::Controller::<64, 64, 0, 1>::from_bytes(POLICY)?;
/// ```
///
/// It expands to the usual wrapper:
/// ```
/// #[repr(C, align(4))]
/// struct Aligned<T: ?Sized>(T);
/// static BYTES: &Aligned<[u8]> = &Aligned(*b"GLPF...");
/// let bytes: &'static [u8] = &BYTES.0;
/// assert_eq!(bytes.as_ptr() as usize % 4, 0);
/// ```
#[macro_export]
macro_rules! include_policy {
    ($path:expr) => {{
        #[repr(C, align(4))]
        struct Aligned<T: ?Sized>(T);
        static ALIGNED: &Aligned<[u8]> = &Aligned(*include_bytes!($path));
        &ALIGNED.0
    }};
}

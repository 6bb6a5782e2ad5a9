"""``glider/Perch-v0``: the project's task as a Gymnasium environment."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _glider

#: The names of the 7 observation features (the controller's input).
FEATURES = ("u", "v", "w", "x", "y", "cos_theta", "sin_theta")


def _end_info(end) -> dict[str, Any]:
    if end is None:
        return {}
    outcome, x_t, theta_t, t, e = end
    return {"outcome": outcome, "x_T": x_t, "theta_T": theta_t, "T": t, "E": e}


class PerchEnv(gym.Env):
    """Glide to x = 100 and perch at 45° (Novati et al. 2019, section 3).

    Everything is the Rust code's (glider-core, policy-runtime, trainer): the
    body (eqs. 2.1-2.9, RK4 with ``substeps`` substeps per Δt = 0.5, the ground
    contact located exactly), the rewards, the starts and the observation.

    * observation: ``float32[7]`` = (u, v, w, x, y, cos θ, sin θ), exactly what
      the flight controller feeds the policy (the f64 state rounded to f32,
      then ``cosf``/``sinf``);
    * action: ``float32[1]``, a ∈ ℝ; the body holds τ = tanhf(a) (in f32, as
      the controller computes it) for one Δt;
    * reward: the paper's, r_t = |x_G − x_t| − |x_G − x_{t+1}| − c_t with
      c_t = Δt (time) or τ²Δt (energy), plus K·(exp(−(x_G−x_T)²) +
      exp(−10(θ_G−θ_T)²)) on landing (K = 50 time, 20 energy; the angle term
      only for 95 < x_T < 105); undiscounted (γ = 1 semantics);
    * ``terminated``: ground contact or out of bounds (x < −50 or x > 200);
      ``truncated``: t > t_max (5000);
    * ``info`` at the end: ``outcome``, ``x_T``, ``theta_T`` (degrees, wrapped
      into [0, 360)), ``T``, ``E``;
    * ``reset(seed=...)``: deterministic; the start is the training
      distribution (x0 ~ U(−10, 10), θ0 ~ U(−π, π), u, v ~ U(−0.1, 0.1)), or
      ``options={"start": "origin"}`` (at rest at the origin, the paper's
      evaluation), or ``options={"start": (x, y, θ, u, v, w)}``;
    * ``dt``: the control interval (0.5, the paper's; a policy file records
      the Δt it was trained with, ``Policy.metadata["dt"]``);
    * ``randomize_model=σ``: each episode's closure Ψ = {A, B, μ, ν, C_T, C_R}
      is scaled by log-normal factors (mean 1, std σ), the bodies of
      ``glider train --randomize-model σ --seed SEED`` episode by episode.

    Bad settings (unknown objective, β outside (0, 1], ρ* ≤ 0, ...) and NaN or
    infinite actions raise ``ValueError`` with the Rust error's message.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        objective: str = "time",
        beta: float = 0.1,
        rho: float = 200.0,
        substeps: int = 100,
        randomize_model: float = 0.0,
        t_max: float | None = None,
        start: Any = "train",
        dt: float = 0.5,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError("glider/Perch-v0 has no render modes")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self._core = _glider.Env(
            objective, float(beta), float(rho), int(substeps), float(randomize_model), t_max, start, dt=float(dt)
        )
        self.objective = objective
        self.beta = float(beta)
        self.rho = float(rho)
        self.substeps = int(substeps)
        self.randomize_model = float(randomize_model)
        self.render_mode = None
        self.observation_space = spaces.Box(-np.inf, np.inf, (_glider.N_FEATURES,), np.float32)
        self.action_space = spaces.Box(-np.inf, np.inf, (1,), np.float32)
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._core.seed(int(seed))
        elif not self._seeded:
            self._core.seed(int(self.np_random.integers(0, 2**63)))
        self._seeded = True
        start = None
        if options is not None:
            unknown = set(options) - {"start"}
            if unknown:
                raise ValueError(f"unknown reset options {sorted(unknown)}: only 'start' is known")
            start = options.get("start")
            if isinstance(start, np.ndarray):
                start = start.astype(np.float64).tolist()
        return self._core.reset(start), {}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.size != 1 or a.ndim > 1:
            raise ValueError(f"action must be one number (shape (1,) or ()), got shape {a.shape}")
        obs, reward, terminated, truncated, end = self._core.step(float(a.reshape(())))
        return obs, reward, terminated, truncated, _end_info(end)

    def step_torque(self, tau: float):
        """Holds the torque τ itself (any finite float, held as f64) for one Δt:
        what ``glider simulate --torques`` does."""
        obs, reward, terminated, truncated, end = self._core.step_torque(float(tau))
        return obs, reward, terminated, truncated, _end_info(end)

    @property
    def state(self) -> np.ndarray:
        """The body state (x, y, θ, u, v, w) in f64 (θ not wrapped)."""
        return np.array(self._core.state, dtype=np.float64)

    @property
    def time(self) -> float:
        """Time flown in this episode."""
        return self._core.time

    @property
    def energy(self) -> float:
        """Energy E = Σ τ²·(time held) of this episode."""
        return self._core.energy

    @property
    def dt(self) -> float:
        """The control interval Δt (0.5)."""
        return self._core.dt

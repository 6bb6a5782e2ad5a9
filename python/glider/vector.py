"""``glider.VecEnv``: ``n`` glider environments stepped in one call in Rust."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _glider

#: Outcome codes of the Rust core (0: the episode did not end).
OUTCOMES = (None, "landed", "out_of_bounds", "time_limit", "non_finite")


class VecEnv(VectorEnv):
    """``num_envs`` copies of ``glider/Perch-v0`` stepped together in Rust.

    One ``step(actions)`` call flies every environment for one Δt in Rust
    threads (``threads``, default: all cores) with the GIL released; there is
    no per-environment Python loop. Environment ``i`` is ``PerchEnv`` seeded
    with ``seed + i``: the same starts, bodies, rewards and bits.

    Auto-reset as Gymnasium's vector API: ``autoreset_mode="next_step"``
    (default, ``AutoresetMode.NEXT_STEP``: the step after an episode's end
    resets it, ignores its action and returns reward 0, not terminated) or
    ``"same_step"`` (``AutoresetMode.SAME_STEP``: the ending step returns the
    new start's observation, the final one in ``info["final_obs"]``; the
    convention of Stable-Baselines3's ``VecEnv``).

    ``info`` holds, for the environments whose episode ended in this step,
    ``outcome``, ``x_T``, ``theta_T`` (degrees), ``T`` and ``E`` arrays with
    the masks ``_outcome``, ``_x_T``, ... (Gymnasium's vector info layout).

    Also ``step_torque(torques)``: hold the given torques (any finite f64)
    instead of τ = tanhf(a).
    """

    def __init__(
        self,
        num_envs: int,
        objective: str = "time",
        beta: float = 0.1,
        rho: float = 200.0,
        substeps: int = 100,
        randomize_model: float = 0.0,
        t_max: float | None = None,
        start: Any = "train",
        seed: int | None = None,
        threads: int | None = None,
        autoreset_mode: str | AutoresetMode = "next_step",
        dt: float = 0.5,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError("glider/Perch-v0 has no render modes")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if isinstance(autoreset_mode, AutoresetMode):
            autoreset_mode = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.SAME_STEP: "same_step"}.get(
                autoreset_mode, autoreset_mode.value
            )
        self._base_seed = seed
        self._core = _glider.VecEnv(
            int(num_envs),
            objective,
            float(beta),
            float(rho),
            int(substeps),
            float(randomize_model),
            t_max,
            start,
            0 if seed is None else int(seed),
            threads,
            autoreset_mode,
            dt=float(dt),
        )
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.metadata = {
            "render_modes": [],
            "autoreset_mode": AutoresetMode.NEXT_STEP
            if autoreset_mode == "next_step"
            else AutoresetMode.SAME_STEP,
        }
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (_glider.N_FEATURES,), np.float32)
        self.single_action_space = spaces.Box(-np.inf, np.inf, (1,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = seed is not None

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        """Restarts every environment; ``seed`` reseeds environment i with
        ``seed + i``. ``options={"start": ...}``: ``"train"``, ``"origin"``,
        one state (x, y, θ, u, v, w) for all, or an ``(n, 6)`` array of
        states, one per environment (auto-resets use the default start)."""
        start = None
        if options is not None:
            unknown = set(options) - {"start"}
            if unknown:
                raise ValueError(f"unknown reset options {sorted(unknown)}: only 'start' is known")
            start = options.get("start")
            if isinstance(start, np.ndarray):
                start = start.astype(np.float64).tolist()
        if isinstance(seed, (list, tuple)):
            raise ValueError("VecEnv.reset takes one integer seed (environment i gets seed + i)")
        if seed is None and not self._seeded:
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> np.uint64(1))
        if seed is not None:
            self._seeded = True
            seed = int(seed)
        obs = self._core.reset(seed, start)
        return obs, {}

    def _info(self, outcome, ends, final_obs) -> dict[str, Any]:
        info: dict[str, Any] = {}
        done = outcome != 0
        if done.any():
            info["outcome"] = np.array([OUTCOMES[c] for c in outcome], dtype=object)
            info["_outcome"] = done
            for key, col in zip(("x_T", "theta_T", "T", "E"), ends):
                info[key] = col
                info["_" + key] = done
            if final_obs is not None:
                info["final_obs"] = final_obs
                info["_final_obs"] = done
        return info

    def _actions(self, actions) -> np.ndarray:
        return np.asarray(actions, dtype=np.float64)

    def step(self, actions):
        obs, rew, term, trunc, outcome, ends, final_obs = self._core.step(self._actions(actions))
        return obs, rew, term, trunc, self._info(outcome, ends, final_obs)

    def step_torque(self, torques):
        """Holds ``torques`` (shape (n,) or (n, 1), finite f64) for one Δt."""
        obs, rew, term, trunc, outcome, ends, final_obs = self._core.step_torque(self._actions(torques))
        return obs, rew, term, trunc, self._info(outcome, ends, final_obs)

    @property
    def states(self) -> np.ndarray:
        """Body states ``(n, 6)``: x, y, θ, u, v, w (f64)."""
        return self._core.states

    def close_extras(self, **kwargs: Any) -> None:
        pass

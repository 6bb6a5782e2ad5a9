"""The glider of Novati, Mahadevan & Koumoutsakos (2019) for Python.

A falling elliptical body learns to glide to x = 100 and perch at 45°. This
package is the project's Rust model, task and policy file behind Python:

* ``gymnasium.make("glider/Perch-v0", objective="time", beta=0.1, rho=200)``
  (registered on import) -- :class:`glider.PerchEnv`;
* :class:`glider.VecEnv` -- ``n`` environments stepped in one call in Rust
  threads (a ``gymnasium.vector.VectorEnv``);
* :class:`glider.Policy` -- a validated policy file (``.policy``, GLPF) with
  the flight controller's bits; :func:`glider.write_policy` -- any MLP from
  numpy arrays to a policy file that ``glider eval``, the C ABI and the
  firmware accept.

See ``docs/python.md``.
"""

from ._glider import N_FEATURES, Policy
from .env import PerchEnv
from .vector import VecEnv
from .policy import write_policy

__all__ = ["N_FEATURES", "PerchEnv", "Policy", "VecEnv", "write_policy", "ENV_ID"]

#: The Gymnasium id of the task.
ENV_ID = "glider/Perch-v0"


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="glider.env:PerchEnv",
            vector_entry_point="glider.vector:VecEnv",
            # The task truncates itself at t_max (5000, i.e. 10,000 steps).
            max_episode_steps=None,
        )


_register()

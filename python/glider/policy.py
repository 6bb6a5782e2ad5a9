"""Writing policy files from numpy arrays (``glider.write_policy``)."""

from __future__ import annotations

import os
from typing import Any, Mapping, Sequence

import numpy as np

from . import _glider

_METADATA_KEYS = {"beta", "rho", "objective", "dt", "substeps", "seed", "training_steps", "eval"}
_EVAL_KEYS = ("x_T", "theta_T", "T", "E")


def _array(a: Any, what: str) -> np.ndarray:
    try:
        # torch tensors: .detach().cpu().numpy() first
        if hasattr(a, "detach") and hasattr(a, "cpu"):
            a = a.detach().cpu().numpy()
        return np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: not an array of numbers ({e})") from None


def write_policy(
    path: str | os.PathLike,
    weights: Sequence[Any],
    biases: Sequence[Any],
    mean: Any,
    scale: Any,
    activation: str = "softsign",
    metadata: Mapping[str, Any] | None = None,
    *,
    name: str = "",
    evaluate: bool = True,
    overwrite: bool = False,
) -> _glider.Policy:
    """Writes an MLP to a policy file (GLPF, ``docs/policy-format.md``).

    ``weights[l]`` is layer l's matrix of shape ``(out, in)`` (PyTorch's
    ``nn.Linear.weight`` layout; for a Keras/JAX ``(in, out)`` kernel pass its
    transpose), ``biases[l]`` its ``(out,)`` vector; the first layer takes the
    7 observation features, every hidden layer is followed by ``activation``
    (``"softsign"``, ``"tanh"`` or ``"relu"``), the last layer is linear and its
    output 0 is the action a (τ = tanhf(a)). ``mean`` and ``scale`` standardise
    the observation: the network sees ``(obs - mean) * scale`` (zeros and ones
    for none). Values are rounded to f32.

    ``metadata``: ``beta`` (0.1), ``rho`` (200), ``objective`` ("time"),
    ``dt`` (0.5), ``substeps`` (100), ``seed`` (0), ``training_steps`` (0),
    ``eval`` (None or a dict with x_T, theta_T in degrees, T, E). With
    ``evaluate`` (default) and no ``eval``, the file records the flight
    ``glider eval`` flies from the origin, as ``glider train`` does.

    The file is checked with the Rust decoder's value checks before it is
    written (what the C ABI and the firmware check), then written atomically
    (``.NAME.tmp`` beside it, fsync, then renamed/linked into place). An
    existing file is refused (``FileExistsError``) unless ``overwrite=True``.

    Returns the written policy, loaded (:class:`glider.Policy`).

    Raises ``ValueError`` (with the Rust error's message) for wrong shapes,
    non-finite values, an unsupported activation, an unknown objective or
    metadata field, and anything the decoder would refuse.
    """
    md = dict(metadata or {})
    unknown = set(md) - _METADATA_KEYS
    if unknown:
        raise ValueError(f"unknown metadata fields {sorted(unknown)}: expected {sorted(_METADATA_KEYS)}")
    if isinstance(weights, np.ndarray) or isinstance(biases, np.ndarray):
        raise ValueError("weights and biases are lists of arrays, one per layer")
    ev = md.get("eval")
    if ev is not None:
        missing = [k for k in _EVAL_KEYS if k not in ev]
        if missing or set(ev) - set(_EVAL_KEYS):
            raise ValueError(f"metadata['eval'] needs exactly the fields {list(_EVAL_KEYS)}")
        ev = tuple(float(ev[k]) for k in _EVAL_KEYS)
    if not isinstance(activation, str):
        raise ValueError(f"activation must be a name, got {activation!r}")
    substeps = md.get("substeps", 100)
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or not 1 <= substeps < 2**32:
        raise ValueError(f"metadata['substeps'] must be a positive integer, got {substeps!r}")
    for key in ("seed", "training_steps"):
        v = md.get(key, 0)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v < 2**64:
            raise ValueError(f"metadata[{key!r}] must be an integer in [0, 2^64), got {v!r}")
    return _glider.write_policy(
        os.fspath(path),
        [_array(w, f"weights[{i}]") for i, w in enumerate(weights)],
        [_array(b, f"biases[{i}]") for i, b in enumerate(biases)],
        _array(mean, "mean"),
        _array(scale, "scale"),
        activation,
        str(name),
        float(md.get("beta", 0.1)),
        float(md.get("rho", 200.0)),
        str(md.get("objective", "time")),
        float(md.get("dt", 0.5)),
        int(substeps),
        int(md.get("seed", 0)),
        int(md.get("training_steps", 0)),
        ev,
        bool(evaluate),
        bool(overwrite),
    )

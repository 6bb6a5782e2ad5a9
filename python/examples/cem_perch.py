"""Train a small MLP on glider/Perch-v0 with the cross-entropy method (numpy
only), export it with glider.write_policy, and fly the export with
`glider eval`.

    python python/examples/cem_perch.py                      # the full run
    python python/examples/cem_perch.py --quick              # CI: a few seconds
    python python/examples/cem_perch.py --out cem.policy --generations 60

Each generation samples `--population` networks 7 -> 16 -> 1 (tanh hidden
layer, the policy file's "tanh" activation) from a diagonal Gaussian over
their 145 parameters, flies each from the origin and from `--starts - 1`
training-distribution starts in one glider.VecEnv (all flights in lockstep,
in Rust threads), and refits the Gaussian to the best fifth by mean return
(the paper's undiscounted reward; `--objective`, default energy). The network's actions
are computed in numpy float32 during training; the exported file is then
flown by `glider eval` (the project's controller, bit for bit what the
microcontroller flies) and by the Python env with glider.Policy in the loop,
and the two must agree exactly.

What it reaches (measured on the project's 2-core VM while two other
developers' builds shared it; default settings, seed 0, the energy task):
after 40 generations (3.6 million environment steps, 211 s) the
exported policy glides from the origin to x_T = 102.2 with T = 147.8 and
E = 8.9 (the paper's energy-optimal Racer: x_T = 100, E = 4.3, perched at
45 degrees); it does not perch (theta_T = 271 degrees): the perching angle is
what the paper's Racer learns in ~10^6 steps (`glider train`). With
`--objective time` the same budget lands short (x_T = 76 at T = 96): the time
task's reward for gliding on is nearly cancelled by its time cost, and the
landing bonus at x = 100 is too narrow for CEM to find it. `--quick` (3
generations of 16 networks, a few seconds) only checks the pipeline end to
end.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

import numpy as np

import glider

HIDDEN = 16
# Input standardisation (the policy file's mean and scale): x, y to O(1).
MEAN = np.array([0, 0, 0, 50, -25, 0, 0], dtype=np.float32)
SCALE = np.array([1, 1, 1, 0.02, 0.04, 1, 1], dtype=np.float32)
N_PARAMS = HIDDEN * 7 + HIDDEN + HIDDEN + 1
#: Environment steps flown so far (the training budget).
ENV_STEPS = 0


def unpack(theta: np.ndarray):
    """(W1 (16, 7), b1 (16,), W2 (1, 16), b2 (1,)) of parameter vectors, batched."""
    i = 0
    shapes = [(HIDDEN, 7), (HIDDEN,), (1, HIDDEN), (1,)]
    out = []
    for s in shapes:
        k = int(np.prod(s))
        out.append(theta[..., i : i + k].reshape(theta.shape[:-1] + s))
        i += k
    return out


def actions(theta: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Actions of P networks (P, N_PARAMS) for their observations (P, K, 7)."""
    w1, b1, w2, b2 = (a.astype(np.float32) for a in unpack(theta))
    z = (obs - MEAN) * SCALE
    h = np.tanh(np.einsum("pkj,phj->pkh", z, w1) + b1[:, None, :])
    return (np.einsum("pkh,poh->pko", h, w2) + b2[:, None, :])[..., 0]


def evaluate(theta: np.ndarray, starts: int, seed: int, threads: int | None, objective: str) -> np.ndarray:
    """Mean return of each of the P networks over `starts` flights: from the
    origin and from the training starts of PerchEnv(seed=seed + k), k >= 1
    (the same starts for every network; one VecEnv of P per start)."""
    p = theta.shape[0]
    env = glider.PerchEnv(objective=objective)
    obs = np.zeros((p, starts, 7), dtype=np.float32)
    vecs = []
    for k in range(starts):
        env.reset(seed=seed + k, options={"start": "origin"} if k == 0 else None)
        # t_max 400: a network that hovers is cut off early (truncated).
        v = glider.VecEnv(p, objective=objective, t_max=400.0, start=env.state.tolist(), threads=threads)
        obs[:, k, :], _ = v.reset()
        vecs.append(v)
    ret = np.zeros((p, starts))
    alive = np.ones((p, starts), dtype=bool)
    global ENV_STEPS
    while alive.any():
        ENV_STEPS += int(alive.sum())
        a = actions(theta, obs)
        for k, v in enumerate(vecs):
            if not alive[:, k].any():
                continue
            o, r, te, tr, _ = v.step(np.where(alive[:, k], a[:, k], 0.0))
            ret[:, k] += np.where(alive[:, k], r, 0.0)
            alive[:, k] &= ~(te | tr)
            obs[:, k, :] = o
    return ret.mean(axis=1)


def glider_bin() -> list[str]:
    """How to run the CLI: $GLIDER_BIN, target/release/glider, or cargo run."""
    repo = pathlib.Path(__file__).resolve().parents[2]
    b = os.environ.get("GLIDER_BIN") or str(repo / "target" / "release" / "glider")
    if pathlib.Path(b).is_file():
        return [b]
    return ["cargo", "run", "--quiet", "--release", "-p", "trainer", "--bin", "glider", "--"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--generations", type=int, default=40)
    ap.add_argument("--population", type=int, default=64)
    ap.add_argument("--starts", type=int, default=4, help="flights per network: the origin + training starts")
    ap.add_argument("--objective", choices=["time", "energy"], default="energy")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--out", default="cem.policy")
    ap.add_argument("--quick", action="store_true", help="3 generations of 16 (CI)")
    args = ap.parse_args()
    if args.quick:
        args.generations, args.population, args.starts = 3, 16, 2
    rng = np.random.default_rng(args.seed)
    mu = np.zeros(N_PARAMS)
    sigma = np.full(N_PARAMS, 0.5)
    n_elite = max(2, args.population // 5)
    t0 = time.perf_counter()
    for g in range(args.generations):
        theta = mu + sigma * rng.standard_normal((args.population, N_PARAMS))
        fit = evaluate(theta, args.starts, args.seed + 1000 * g, args.threads, args.objective)
        elite = theta[np.argsort(fit)[-n_elite:]]
        mu = elite.mean(axis=0)
        sigma = elite.std(axis=0) + 0.02
        print(f"generation {g + 1:3d}: best return {fit.max():8.2f}, mean {fit.mean():8.2f}  ({ENV_STEPS} steps, {time.perf_counter() - t0:.0f} s)")
    w1, b1, w2, b2 = unpack(mu)
    out = pathlib.Path(args.out)
    policy = glider.write_policy(
        out,
        [w1, w2],
        [b1, b2],
        MEAN,
        SCALE,
        "tanh",
        {"objective": args.objective, "beta": 0.1, "rho": 200.0, "seed": args.seed,
         "training_steps": args.generations},
        name="cem-example",
        overwrite=True,
    )
    ev = policy.metadata["eval"]
    print(f"wrote {out}: from the origin x_T = {ev['x_T']:.3f}, theta_T = {ev['theta_T']:.2f} deg, T = {ev['T']:.2f}, E = {ev['E']:.2f}")
    # The export flown by the project's controller ...
    r = subprocess.run(glider_bin() + ["eval", "--policy", str(out), "--json"], capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stderr, file=sys.stderr)
        return 1
    cli = json.loads(r.stdout)
    print(f"glider eval: {cli['outcome']}: x_T = {cli['x_t']:.3f}, theta_T = {cli['theta_t_deg']:.2f} deg, T = {cli['t']:.2f}")
    # ... and by the Python env with glider.Policy in the loop: the same bits.
    env = glider.PerchEnv(objective=args.objective)
    obs, _ = env.reset(options={"start": "origin"})
    while True:
        obs, _, term, trunc, info = env.step([policy.act(obs)])
        if term or trunc:
            break
    same = (info["x_T"], info["T"]) == (cli["x_t"], cli["t"])
    print(f"Python env with glider.Policy: x_T = {info['x_T']:.3f}, T = {info['T']:.2f} ({'identical' if same else 'DIFFERENT'})")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())

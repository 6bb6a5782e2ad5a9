"""Environment steps per second: glider.VecEnv (Rust) against a
straightforward numpy implementation of the same step, in the same run.

    python python/bench.py                 # n = 1, 64, 1024; about 1 min
    python python/bench.py --seconds 0.5   # shorter
    python python/bench.py --json out.json

One step = one control interval Δt = 0.5 of every environment: 100 RK4
substeps of eqs. 2.1-2.9 with the ground check after each, the ground contact
located by bisection, the paper's reward, the terminations and the
auto-reset to a training start. The numpy step below is written for this
benchmark only (the package never uses it): the state of all n environments
as arrays of shape (n,), every operation vectorised over them -- the
straightforward port a Python user would write. It is checked against the
Rust step first (the same trajectories to 1e-6 over 20 steps; numpy's float32 tanh is not libm's tanhf, so not bit for bit).

Reported: steps/s (environment steps, n per call) of each, and the ratio,
for VecEnv with 1 thread and with all cores (`--threads`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import sys

import numpy as np

# `python python/bench.py` puts python/ first on sys.path: the package's
# sources there lack the built extension, so import the installed package.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path = [p for p in sys.path if os.path.abspath(p or ".") != _HERE]

import glider  # noqa: E402

BETA, RHO, SUBSTEPS, DT = 0.1, 200.0, 100, 0.5
A, B, MU, NU, CT, CR = 1.4, 1.0, 0.2, 0.2, 1.2, np.pi
I = BETA * RHO
MU_ = I + BETA**2  # mass along u
MV_ = I + 1.0  # mass along v
ROT = 0.25 * (I * (1 + BETA**2) + 0.5 * (1 - BETA**2) ** 2)


class NumpyEnv:
    """n environments of the time task as numpy arrays (benchmark reference)."""

    def __init__(self, n: int, seed: int = 0):
        self.n = n
        self.rng = np.random.default_rng(seed)
        self.s = np.zeros((6, n))
        self.t = np.zeros(n)
        self.reset_mask(np.ones(n, dtype=bool))

    def reset_mask(self, m):
        k = int(m.sum())
        u = self.rng.random((4, k))
        self.s[:, m] = np.stack(
            [-10 + 20 * u[0], np.zeros(k), -np.pi + 2 * np.pi * u[1], -0.1 + 0.2 * u[2], -0.1 + 0.2 * u[3], np.zeros(k)]
        )
        self.t[m] = 0.0

    @staticmethod
    def rhs(s, tau):
        x, y, th, u, v, w = s
        st, ct = np.sin(th), np.cos(th)
        sp2 = u * u + v * v
        sp = np.sqrt(sp2)
        safe = np.where(sp2 > 0, sp, 1.0)
        f = (A * sp - B * (u * u - v * v) / safe) / np.pi
        fu = np.where(sp2 > 0, f * u, 0.0)
        fv = np.where(sp2 > 0, f * v, 0.0)
        uvs = np.where(sp2 > 0, u * v / safe, 0.0)
        gamma = (2 / np.pi) * (CR * w - CT * uvs)
        m = 0.2 * (MU + NU * np.abs(w)) * w
        return np.stack(
            [
                u * ct - v * st,
                u * st + v * ct,
                w,
                (MV_ * v * w - gamma * v - st - fu) / MU_,
                (-(MU_ * u * w) + gamma * u - ct - fv) / MV_,
                (-(1 - BETA**2) * u * v - m + tau) / ROT,
            ]
        )

    @classmethod
    def rk4(cls, s, tau, h):
        k1 = cls.rhs(s, tau)
        k2 = cls.rhs(s + 0.5 * h * k1, tau)
        k3 = cls.rhs(s + 0.5 * h * k2, tau)
        k4 = cls.rhs(s + h * k3, tau)
        return s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    @staticmethod
    def above(s):
        x, y = s[0], s[1]
        return y - (-50 - 0.4 * np.maximum(0, np.minimum(x - 50, 100 - x)))

    def step(self, actions):
        tau = np.tanh(actions.astype(np.float32)).astype(np.float64)
        h = DT / SUBSTEPS
        s = self.s.copy()
        x0 = s[0].copy()
        live = np.ones(self.n, dtype=bool)
        elapsed = np.full(self.n, DT)
        for j in range(SUBSTEPS):
            nxt = self.rk4(s, tau, h)
            hit = live & (self.above(nxt) <= 0)
            if hit.any():
                # Bisection on the step length for the environments that touched.
                idx = np.flatnonzero(hit)
                lo, hi = np.zeros(len(idx)), np.full(len(idx), h)
                hs = nxt[:, idx]
                for _ in range(64):
                    mid = lo + 0.5 * (hi - lo)
                    sm = self.rk4(s[:, idx], tau[idx], mid)
                    below = self.above(sm) <= 0
                    hi = np.where(below, mid, hi)
                    lo = np.where(below, lo, mid)
                    hs = np.where(below, sm, hs)
                nxt[:, idx] = hs
                elapsed[idx] = j * h + hi
                live &= ~hit
            s = np.where(live | hit, nxt, s)
        self.s = s
        self.t += elapsed
        landed = elapsed < DT
        reward = np.abs(100 - x0) - np.abs(100 - s[0]) - elapsed
        dth = np.pi / 4 - np.mod(s[2], 2 * np.pi)
        bonus = np.exp(-((100 - s[0]) ** 2)) + np.where((s[0] > 95) & (s[0] < 105), np.exp(-10 * dth**2), 0.0)
        reward = reward + np.where(landed, 50 * bonus, 0.0)
        out = ~landed & ((s[0] < -50) | (s[0] > 200))
        trunc = ~landed & ~out & (self.t > 5000)
        done = landed | out | trunc
        obs = np.stack([s[3], s[4], s[5], s[0], s[1], np.cos(s[2]), np.sin(s[2])], axis=1).astype(np.float32)
        if done.any():
            self.reset_mask(done)
        return obs, reward, landed | out, trunc


def check_same_step():
    """The numpy step is the Rust step (to 1e-6 over 20 steps from 8 starts)."""
    n = 8
    vec = glider.VecEnv(n, seed=1, threads=1)
    vec.reset()
    ref = NumpyEnv(n)
    ref.s = vec.states.T.copy()
    rng = np.random.default_rng(2)
    for _ in range(20):
        a = rng.normal(0, 1, n).astype(np.float32)
        vec.step(a)
        ref.step(a)
        assert np.allclose(ref.s, vec.states.T, rtol=0, atol=1e-6), "numpy reference differs from the Rust step"


def rate(step, n, seconds, make_actions):
    """Environment steps per second of `step` over about `seconds`."""
    calls, t0 = 0, time.perf_counter()
    while True:
        step(make_actions())
        calls += 1
        el = time.perf_counter() - t0
        if el >= seconds and calls >= 3:
            return calls * n / el


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--seconds", type=float, default=3.0, help="measuring time per entry")
    ap.add_argument("--threads", type=int, default=os.cpu_count(), help="VecEnv threads (besides 1)")
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args()
    check_same_step()
    rng = np.random.default_rng(0)
    rows = []
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; steps/s (environment steps)")
    print(f"{'n':>6} {'numpy':>10} {'Rust 1 thr':>11} {'Rust ' + str(args.threads) + ' thr':>11} {'ratio':>7}")
    for n in args.sizes:
        acts = lambda: rng.normal(0, 1, n).astype(np.float32)  # noqa: E731
        ref = NumpyEnv(n)
        r_np = rate(ref.step, n, args.seconds, acts)
        res = {"n": n, "numpy": r_np}
        for threads in sorted({1, args.threads}):
            vec = glider.VecEnv(n, seed=0, threads=threads)
            vec.reset()
            res[f"rust_{threads}"] = rate(vec.step, n, args.seconds, acts)
        best = max(v for k, v in res.items() if k.startswith("rust_"))
        res["ratio"] = best / r_np
        rows.append(res)
        print(f"{n:>6} {r_np:>10.0f} {res['rust_1']:>11.0f} {res[f'rust_{args.threads}']:>11.0f} {res['ratio']:>6.0f}x")
    np1 = next((r["numpy"] for r in rows if r["n"] == 1), None)
    if np1:
        for r in rows:
            best = max(v for k, v in r.items() if k.startswith("rust_"))
            r["ratio_to_numpy_n1"] = best / np1
        print("VecEnv against the numpy step of one environment (n = 1): "
              + ", ".join(f"n={r['n']}: {r['ratio_to_numpy_n1']:.0f}x" for r in rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()

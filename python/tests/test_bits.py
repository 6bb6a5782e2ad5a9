"""Same bits as the command line: `glider simulate --precision f64` for a
torque sequence, `glider eval` for a committed policy flown with
glider.Policy in the loop."""

import numpy as np
import pytest

import glider
from conftest import ENERGY_POLICY, TIME_POLICY, read_csv, run


def fly_torques(env, torques):
    """Rows t,x,y,theta,u,v,w,tau as `glider simulate` writes them."""
    rows = []
    k = 0
    while True:
        tau = torques[min(k, len(torques) - 1)]
        rows.append([env.time, *env.state, tau])
        _, _, term, trunc, info = env.step_torque(tau)
        k += 1
        if term or trunc:
            rows.append([env.time, *env.state, tau])
            return rows, info


@pytest.mark.parametrize("start", ["origin", "train"])
def test_torque_sequence_matches_simulate_f64(glider_bin, tmp_path, start):
    rng = np.random.default_rng(7)
    torques = [float(t) for t in rng.uniform(-1, 1, 300)]
    f = tmp_path / "torques.txt"
    f.write_text("".join(f"{t!r}\n" for t in torques))
    env = glider.PerchEnv()
    env.reset(seed=11, options={"start": start})
    s0 = env.state
    args = ["simulate", "--precision", "f64", "--torques", f, "--out", tmp_path / "sim.csv"]
    if start == "train":
        args.append("--start=" + ",".join(repr(float(v)) for v in s0))
    run(glider_bin, *args)
    cli = read_csv(tmp_path / "sim.csv")
    rows, info = fly_torques(env, torques)
    assert len(rows) == len(cli)
    # Identical f64 bits, every row (t, the state, the torque).
    assert np.array_equal(np.array(rows), np.array(cli))
    assert info["T"] == cli[-1][0] and info["x_T"] == cli[-1][1]


@pytest.mark.parametrize("policy", [TIME_POLICY, ENERGY_POLICY], ids=["time", "energy"])
def test_policy_flight_matches_glider_eval_csv(glider_bin, tmp_path, policy):
    out = tmp_path / "flight.csv"
    run(glider_bin, "eval", "--policy", policy, "--precision", "f64", "--out", out)
    cli = read_csv(out)
    p = glider.Policy.load(policy)
    md = p.metadata
    env = glider.PerchEnv(
        objective=md["objective"], beta=md["beta"], rho=md["rho"], substeps=md["substeps"], dt=md["dt"]
    )
    obs, _ = env.reset(options={"start": "origin"})
    rows = []
    while True:
        t, state = env.time, env.state
        a = p.act(obs)
        # The controller's torque of this state is tanhf of the same action.
        tau = p.torque(state)
        obs, _, term, trunc, info = env.step(np.array([a], dtype=np.float32))
        rows.append([t, *state, float(tau)])
        if term or trunc:
            rows.append([env.time, *env.state, float(tau)])
            break
    assert len(rows) == len(cli)
    assert np.array_equal(np.array(rows), np.array(cli))
    # The episode's info is the file's stored evaluation, bit for bit.
    ev = md["eval"]
    assert (info["x_T"], info["theta_T"], info["T"], info["E"]) == (ev["x_T"], ev["theta_T"], ev["T"], ev["E"])
    assert info["outcome"] == "landed"

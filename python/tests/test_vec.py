"""glider.VecEnv: one call steps n environments; environment i is
PerchEnv(seed + i) bit for bit, across auto-resets."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import glider


def test_vec_env_equals_single_envs_across_next_step_autoresets():
    n, seed, steps = 5, 40, 400
    rng = np.random.default_rng(0)
    actions = rng.normal(0, 2, (steps, n)).astype(np.float32)
    vec = glider.VecEnv(n, seed=seed, threads=2)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = vec.reset()
    envs = [glider.PerchEnv() for _ in range(n)]
    single = [e.reset(seed=seed + i)[0] for i, e in enumerate(envs)]
    assert np.array_equal(obs, np.array(single))
    pending = [False] * n
    ends = 0
    for t in range(steps):
        o, r, te, tr, info = vec.step(actions[t])
        for i, e in enumerate(envs):
            if pending[i]:
                oi, ri, tei, tri, ii = e.reset()[0], 0.0, False, False, {}
                pending[i] = False
            else:
                oi, ri, tei, tri, ii = e.step(actions[t, i : i + 1])
                pending[i] = tei or tri
            assert np.array_equal(o[i], oi) and r[i] == ri and te[i] == tei and tr[i] == tri
            if ii:
                ends += 1
                assert info["_x_T"][i] and info["x_T"][i] == ii["x_T"] and info["T"][i] == ii["T"]
                assert info["outcome"][i] == ii["outcome"] and info["E"][i] == ii["E"]
            elif "_x_T" in info:
                assert not info["_x_T"][i]
    assert ends >= 5  # several episodes ended and restarted


def test_same_step_autoreset_returns_the_final_observation():
    vec = glider.VecEnv(3, seed=1, autoreset_mode="same_step", start="origin")
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    env = glider.PerchEnv(start="origin")
    vec.reset()
    env.reset(seed=1)
    while True:
        o, r, te, tr, info = vec.step(np.zeros(3))
        oe, re, tee, tre, ie = env.step([0.0])
        assert r[0] == re
        if tee:
            break
        assert np.array_equal(o[0], oe)
    assert te.all() and info["_final_obs"].all()
    assert np.array_equal(info["final_obs"][0], oe)
    # Already restarted at the origin.
    assert np.array_equal(vec.states, np.zeros((3, 6)))
    assert np.array_equal(o[0], env.reset()[0])


def test_make_vec_uses_the_rust_vector_env():
    vec = gym.make_vec("glider/Perch-v0", num_envs=4, vectorization_mode="vector_entry_point", objective="energy")
    assert isinstance(vec.unwrapped, glider.VecEnv)
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (4, 7) and obs.dtype == np.float32
    assert obs in vec.observation_space
    o, r, te, tr, info = vec.step(vec.action_space.sample())
    assert r.shape == (4,) and te.dtype == np.bool_


def test_reset_options_and_torques():
    vec = glider.VecEnv(2)
    vec.reset(seed=0, options={"start": "origin"})
    assert np.array_equal(vec.states, np.zeros((2, 6)))
    vec.step_torque(np.array([0.3, -0.3]))
    s = vec.states
    assert s[0, 2] == -s[1, 2] and s[0, 2] > 0


def test_per_environment_start_states():
    starts = np.array([[0, 0, 0, 0, 0, 0], [5, 1, 0.3, 0.1, 0, 0], [-3, 2, -1, 0, 0.05, 0.01]], dtype=np.float64)
    vec = glider.VecEnv(3)
    obs, _ = vec.reset(seed=0, options={"start": starts})
    assert np.array_equal(vec.states, starts)
    env = glider.PerchEnv()
    for i in range(3):
        assert np.array_equal(obs[i], env.reset(options={"start": starts[i]})[0])
    with pytest.raises(ValueError, match="shape \\(3, 6\\)"):
        vec.reset(options={"start": starts[:2]})
    with pytest.raises(ValueError, match="start 1: .*six numbers"):
        vec.reset(options={"start": [[0] * 6, [0] * 5, [0] * 6]})
    with pytest.raises(ValueError, match="environment 2: .*below the ground"):
        vec.reset(options={"start": [[0] * 6, [0] * 6, [0, -90, 0, 0, 0, 0]]})
    # A refused reset changes nothing.
    assert np.array_equal(vec.states, starts)


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((2, 2)), np.zeros((1, 2)), 0.0])
def test_wrong_shape_action_arrays_raise(bad):
    vec = glider.VecEnv(2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(bad)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_and_inf_actions_raise_and_step_nothing(bad):
    vec = glider.VecEnv(3, threads=2)
    vec.reset(seed=0)
    before = vec.states
    with pytest.raises(ValueError, match="environment 1: action .* not finite"):
        vec.step(np.array([0.0, bad, 0.0]))
    with pytest.raises(ValueError, match="not finite"):
        vec.step_torque(np.array([bad, 0.0, 0.0]))
    assert np.array_equal(vec.states, before)


def test_bad_settings_and_misuse():
    with pytest.raises(ValueError, match="unknown objective"):
        glider.VecEnv(2, objective="fast")
    with pytest.raises(ValueError, match="beta"):
        glider.VecEnv(2, beta=-0.1)
    with pytest.raises(ValueError, match="num_envs"):
        glider.VecEnv(0)
    with pytest.raises(ValueError, match="1 to"):
        glider.VecEnv(10**9)
    with pytest.raises(ValueError, match="threads"):
        glider.VecEnv(2, threads=0)
    with pytest.raises(ValueError, match="threads"):
        glider.VecEnv(2, threads=10**6)
    with pytest.raises(ValueError, match="autoreset_mode"):
        glider.VecEnv(2, autoreset_mode="never")
    with pytest.raises(RuntimeError, match="reset"):
        glider.VecEnv(2).step(np.zeros(2))


def test_thread_count_does_not_change_the_bits():
    out = []
    for threads in (1, 2):
        vec = glider.VecEnv(64, seed=3, threads=threads)
        o, _ = vec.reset()
        acc = [o]
        for t in range(50):
            o, r, *_ = vec.step(np.full(64, 0.2 * np.sin(t)))
            acc += [o, r]
        out.append(acc)
    for a, b in zip(*out):
        assert np.array_equal(a, b)

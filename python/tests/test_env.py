"""glider/Perch-v0: the Gymnasium contract, the task's rules, bad input."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import glider


def test_registered_on_import_and_passes_check_env():
    assert glider.ENV_ID in gym.registry
    env = gym.make("glider/Perch-v0", objective="energy", beta=0.1, rho=200)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the unbounded Box spaces are by design
        check_env(env.unwrapped)
    check_env_default = gym.make("glider/Perch-v0").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(check_env_default)


def test_spaces_and_observation_is_the_controllers():
    env = glider.PerchEnv()
    obs, info = env.reset(seed=3)
    assert info == {}
    assert obs.dtype == np.float32 and obs.shape == (7,)
    x, y, th, u, v, w = env.state
    s32 = np.array([x, y, th, u, v, w], dtype=np.float32)
    # (u, v, w, x, y) are the state rounded to f32; cos, sin of the f32 θ.
    assert np.array_equal(obs[:5], s32[[3, 4, 5, 0, 1]])
    assert abs(obs[5] - np.cos(s32[2])) < 1e-6 and abs(obs[6] - np.sin(s32[2])) < 1e-6


def test_reset_seed_is_deterministic_and_draws_the_training_distribution():
    env = glider.PerchEnv()
    a = [env.reset(seed=5)[0] for _ in range(2)]
    assert np.array_equal(a[0], a[1])
    starts = []
    env.reset(seed=9)
    for _ in range(200):
        env.reset()
        starts.append(env.state)
    s = np.array(starts)
    assert (s[:, 0] >= -10).all() and (s[:, 0] < 10).all()
    assert (s[:, 1] == 0).all() and (s[:, 5] == 0).all()
    assert (np.abs(s[:, 2]) <= np.pi).all()
    assert (np.abs(s[:, 3:5]) <= 0.1).all()
    assert len(np.unique(s[:, 0])) == 200


def test_reset_options_origin_and_a_given_state():
    env = glider.PerchEnv()
    env.reset(seed=1, options={"start": "origin"})
    assert np.array_equal(env.state, np.zeros(6))
    s = [3.0, 1.0, 0.5, 0.1, -0.1, 0.01]
    env.reset(options={"start": s})
    assert np.array_equal(env.state, np.array(s))
    env.reset(options={"start": np.array(s)})
    assert np.array_equal(env.state, np.array(s))
    with pytest.raises(ValueError, match="below the ground"):
        env.reset(options={"start": [0, -80, 0, 0, 0, 0]})
    with pytest.raises(ValueError, match="not finite"):
        env.reset(options={"start": [np.nan, 0, 0, 0, 0, 0]})
    with pytest.raises(ValueError, match="six numbers"):
        env.reset(options={"start": [1, 2]})
    with pytest.raises(ValueError, match="unknown start"):
        env.reset(options={"start": "moon"})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"x0": 1})
    # A refused reset leaves the episode as it was.
    assert np.array_equal(env.state, np.array(s))


def test_episode_end_terminated_info_and_rewards_sum():
    env = glider.PerchEnv()
    env.reset(options={"start": "origin"})
    total, n = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(np.array([0.0], dtype=np.float32))
        total += r
        n += 1
        if term or trunc:
            break
        assert info == {}
    assert term and not trunc
    assert set(info) == {"outcome", "x_T", "theta_T", "T", "E"}
    assert info["outcome"] == "landed"
    # A passive broadside fall: T = 60.196 (glider-core's doctest).
    assert abs(info["T"] - 60.196152) < 1e-5 and info["E"] == 0.0
    assert 0 <= info["theta_T"] < 360
    # γ = 1: the return is the progress minus the time plus the landing bonus.
    K = 50.0
    bonus = K * np.exp(-((100 - info["x_T"]) ** 2))
    assert abs(total - (abs(100 - 0) - abs(100 - info["x_T"]) - info["T"] + bonus)) < 1e-9
    with pytest.raises(RuntimeError, match="already ended"):
        env.step([0.0])


def test_time_limit_truncates():
    env = glider.PerchEnv(t_max=2.0)
    env.reset(options={"start": "origin"})
    for i in range(10):
        _, _, term, trunc, info = env.step([0.0])
        if term or trunc:
            break
    assert trunc and not term and info["outcome"] == "time_limit" and info["T"] == 2.5


def test_out_of_bounds_terminates():
    env = glider.PerchEnv()
    env.reset(options={"start": [199.9, 0, 0, 5.0, 0, 0]})
    _, _, term, trunc, info = env.step([0.0])
    assert term and not trunc and info["outcome"] == "out_of_bounds"


def test_energy_objective_rewards_the_torque():
    a, b = glider.PerchEnv(objective="time"), glider.PerchEnv(objective="energy")
    a.reset(options={"start": "origin"})
    b.reset(options={"start": "origin"})
    _, ra, *_ = a.step([0.5])
    _, rb, *_ = b.step([0.5])
    tau = float(np.tanh(np.float32(0.5)))
    assert abs((rb - ra) - (0.5 - tau * tau * 0.5)) < 1e-6


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"objective": "speed"}, "unknown objective"),
        ({"beta": 0.0}, "beta"),
        ({"beta": -1.0}, "beta"),
        ({"beta": 1.5}, "beta"),
        ({"rho": 0.0}, "rho"),
        ({"rho": float("nan")}, "rho"),
        ({"substeps": 0}, "substeps"),
        ({"randomize_model": -0.1}, "randomize_model"),
        ({"t_max": -1.0}, "t_max"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("inf")}, "dt"),
    ],
)
def test_bad_settings_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        glider.PerchEnv(**kwargs)
    with pytest.raises(ValueError, match=message):
        gym.make("glider/Perch-v0", **kwargs)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_and_inf_actions_raise_and_leave_the_episode_unchanged(bad):
    env = glider.PerchEnv()
    env.reset(seed=2)
    before = env.state
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([bad], dtype=np.float32))
    with pytest.raises(ValueError, match="not finite"):
        env.step_torque(bad)
    assert np.array_equal(env.state, before)
    env.step([0.1])  # still usable


@pytest.mark.parametrize("bad", [np.zeros(2), np.zeros((1, 1)), [], [[0.0, 1.0]]])
def test_wrong_shape_actions_raise(bad):
    env = glider.PerchEnv()
    env.reset(seed=2)
    with pytest.raises(ValueError, match="one number"):
        env.step(bad)


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        glider.PerchEnv().step([0.0])


def test_model_randomisation_is_seeded_and_changes_the_body():
    def flight(env, seed):
        env.reset(seed=seed, options={"start": "origin"})
        while True:
            _, _, term, trunc, info = env.step([0.3])
            if term or trunc:
                return info

    nominal = flight(glider.PerchEnv(), 1)
    r = glider.PerchEnv(randomize_model=0.2)
    a, b = flight(r, 1), flight(r, 1)
    assert a == b
    assert a["T"] != nominal["T"]
    # σ = 0 is the nominal body, bit for bit.
    assert flight(glider.PerchEnv(randomize_model=0.0), 1) == nominal


def test_extreme_finite_input_never_panics():
    env = glider.PerchEnv()
    env.reset(seed=0)
    for a in (1e30, -1e30, 1e-300, -0.0, 3.4e38, 1e308):
        _, r, term, trunc, _ = env.step([a])
        assert np.isfinite(r)
        if term or trunc:
            env.reset()
    # A start that overflows in the first substep ends as non_finite (a
    # truncation), with reward 0, and the env says so instead of crashing.
    env.reset(options={"start": [0, 0, 0, 1e200, 1e200, 1e200]})
    _, r, term, trunc, info = env.step([0.0])
    assert trunc and not term and info["outcome"] == "non_finite" and r == 0.0
    with pytest.raises(RuntimeError):
        env.step([0.0])

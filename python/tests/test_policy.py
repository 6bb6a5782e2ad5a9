"""glider.Policy (the Rust decoder and controller) and glider.write_policy
(numpy arrays to a policy file the Rust decoder and `glider eval` accept)."""

import json
import os

import numpy as np
import pytest

import glider
from conftest import TIME_POLICY, run


def small_mlp(seed=0, sizes=(7, 16, 12, 1)):
    rng = np.random.default_rng(seed)
    ws = [rng.normal(0, 1 / np.sqrt(i), (o, i)) for i, o in zip(sizes[:-1], sizes[1:])]
    bs = [rng.normal(0, 0.1, o) for o in sizes[1:]]
    mean = np.array([0, 0, 0, 30, -20, 0, 0], dtype=np.float64)
    scale = np.array([1, 1, 1, 0.02, 0.05, 1, 1], dtype=np.float64)
    return ws, bs, mean, scale


def test_load_the_committed_policy():
    p = glider.Policy.load(TIME_POLICY)
    assert p.sizes == [7, 64, 64, 64, 1] and p.activation == "softsign"
    md = p.metadata
    assert md["objective"] == "time" and md["beta"] == 0.1 and md["rho"] == 200.0
    env = glider.PerchEnv()
    obs, _ = env.reset(seed=4)
    a = p.act(obs)
    # torque(state) is the controller's: tanhf of the action of the same state.
    tau = p.torque(env.state)
    _, _, _, _, _ = env.step([a])
    assert abs(tau - np.tanh(np.float32(a))) < 1e-6
    batch = p.act_batch(np.stack([obs, obs]))
    assert batch.dtype == np.float32 and (batch == np.float32(a)).all()


def test_the_documented_controller_example_bit_for_bit(tmp_path):
    # docs/policy-format.md, "Worked example of the controller".
    mean = [1, 0, 0, 30, -20, 0, 0]
    scale = [0.5, 2, 4, 0.1, 0.1, 1, 1]
    w1 = [[0.5, -1, 0.25, 1, -0.5, 2, 1.5], [-0.25, 0.75, -1, 0.5, 1, -1.5, 0.5]]
    p = glider.write_policy(tmp_path / "ex.policy", [w1, [[1.5, -2]]], [[0.125, -0.375], [0.0625]], mean, scale)
    state = [31.5, -18.25, 2.1, 1.3, -0.2, 0.15]
    env = glider.PerchEnv()
    obs, _ = env.reset(options={"start": state})
    assert [hex(v) for v in obs.view(np.uint32)] == [
        "0x3fa66666", "0xbe4ccccd", "0x3e19999a", "0x41fc0000", "0xc1920000", "0xbf013d97", "0x3f5cfb4b"
    ]
    assert np.float32(p.act(obs)).view(np.uint32) == 0x3F1F7DDC
    assert np.float32(p.torque(state)).view(np.uint32) == 0x3F0DA009


def test_committed_policy_round_trips_byte_for_byte(tmp_path):
    p = glider.Policy.load(TIME_POLICY)
    out = tmp_path / "copy.policy"
    q = glider.write_policy(out, p.weights, p.biases, p.mean, p.scale, p.activation, p.metadata, name=p.name)
    assert out.read_bytes() == TIME_POLICY.read_bytes() == q.to_bytes()


@pytest.mark.parametrize("activation", ["softsign", "tanh", "relu"])
def test_write_load_and_glider_eval_flies_it(glider_bin, tmp_path, activation):
    ws, bs, mean, scale = small_mlp(1)
    path = tmp_path / f"mine-{activation}.policy"
    md = {"objective": "energy", "beta": 0.1, "rho": 200, "seed": 5, "training_steps": 1234}
    written = glider.write_policy(path, ws, bs, mean, scale, activation, md, name="pytest")
    p = glider.Policy.load(path)
    assert p.sizes == [7, 16, 12, 1] and p.activation == activation and p.name == "pytest"
    for a, b in zip(p.weights, ws):
        assert np.array_equal(a, b.astype(np.float32))
    for a, b in zip(p.biases, bs):
        assert np.array_equal(a, b.astype(np.float32))
    assert np.array_equal(p.mean, mean.astype(np.float32)) and np.array_equal(p.scale, scale.astype(np.float32))
    assert p.metadata["seed"] == 5 and p.metadata["training_steps"] == 1234
    assert written.to_bytes() == path.read_bytes()
    # `glider eval` accepts it and flies what the file records (evaluate=True).
    got = json.loads(run(glider_bin, "eval", "--policy", path, "--json"))
    ev = p.metadata["eval"]
    assert (got["x_t"], got["theta_t_deg"], got["t"], got["e"]) == (ev["x_T"], ev["theta_T"], ev["T"], ev["E"])
    # And the Python env with the policy in the loop flies the same.
    env = glider.PerchEnv(objective="energy")
    obs, _ = env.reset(options={"start": "origin"})
    while True:
        obs, _, term, trunc, info = env.step([p.act(obs)])
        if term or trunc:
            break
    assert (info["x_T"], info["theta_T"], info["T"], info["E"]) == (ev["x_T"], ev["theta_T"], ev["T"], ev["E"])


def test_a_policy_at_another_dt_and_substeps_flies_the_same_in_env_and_cli(glider_bin, tmp_path):
    ws, bs, mean, scale = small_mlp(6)
    md = {"dt": 0.25, "substeps": 40, "beta": 0.2, "rho": 100.0}
    p = glider.write_policy(tmp_path / "dt.policy", ws, bs, mean, scale, "softsign", md)
    got = json.loads(run(glider_bin, "eval", "--policy", tmp_path / "dt.policy", "--json"))
    env = glider.PerchEnv(beta=0.2, rho=100.0, dt=0.25, substeps=40)
    obs, _ = env.reset(options={"start": "origin"})
    while True:
        obs, _, term, trunc, info = env.step([p.act(obs)])
        if term or trunc:
            break
    assert (info["x_T"], info["T"], info["E"]) == (got["x_t"], got["t"], got["e"])
    assert env.dt == 0.25


def test_refuses_to_overwrite_unless_asked(tmp_path):
    ws, bs, mean, scale = small_mlp(2)
    path = tmp_path / "p.policy"
    glider.write_policy(path, ws, bs, mean, scale)
    first = path.read_bytes()
    ws2, bs2, _, _ = small_mlp(3)
    with pytest.raises(FileExistsError, match="overwrite=True"):
        glider.write_policy(path, ws2, bs2, mean, scale)
    assert path.read_bytes() == first
    glider.write_policy(path, ws2, bs2, mean, scale, overwrite=True)
    assert path.read_bytes() != first
    # No temporary file is left behind.
    assert sorted(os.listdir(tmp_path)) == ["p.policy"]


def test_unwritable_directory_raises_os_error(tmp_path):
    ws, bs, mean, scale = small_mlp(2)
    with pytest.raises(OSError, match="cannot write"):
        glider.write_policy(tmp_path / "missing" / "p.policy", ws, bs, mean, scale)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda w, b, m, s: (w[:1] + [w[1].T] + w[2:], b, m, s), "weights\\[1\\] has shape"),
        (lambda w, b, m, s: ([w[0][:, :6]] + w[1:], b, m, s), "7 inputs"),
        (lambda w, b, m, s: (w, b[:-1], m, s), "bias vectors"),
        (lambda w, b, m, s: (w, b[:1] + [b[1][:3]] + b[2:], m, s), "biases\\[1\\] must have shape"),
        (lambda w, b, m, s: ([w[0][0]] + w[1:], b, m, s), "2-D"),
        (lambda w, b, m, s: (w, b, m[:6], s), "mean must have shape"),
        (lambda w, b, m, s: (w, b, m, np.ones((7, 1))), "scale must have shape"),
        (lambda w, b, m, s: ([], [], m, s), "at least one layer"),
        (lambda w, b, m, s: ([np.where(np.arange(w[0].size).reshape(w[0].shape) == 3, np.nan, w[0])] + w[1:], b, m, s), "not finite"),
        (lambda w, b, m, s: (w, b[:1] + [np.full(12, np.inf)] + b[2:], m, s), "not finite"),
        (lambda w, b, m, s: (w, b, m, np.full(7, 1e39)), "overflows f32"),
        (lambda w, b, m, s: (w, b, m, np.zeros(7)), "scale 0 .* not a positive"),
        (lambda w, b, m, s: ([w[0] * 1e7] + w[1:], b, m, s), "would be refused"),
    ],
)
def test_what_the_format_cannot_hold_raises_value_error(tmp_path, change, message):
    w, b, m, s = change(*small_mlp(4))
    path = tmp_path / "bad.policy"
    with pytest.raises(ValueError, match=message):
        glider.write_policy(path, w, b, m, s)
    assert not path.exists() and os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"activation": "sigmoid"}, "unsupported activation"),
        ({"metadata": {"objective": "distance"}}, "unknown objective"),
        ({"metadata": {"beta": 0.0}}, "would be refused"),
        ({"metadata": {"beta": -0.1}}, "would be refused"),
        ({"metadata": {"rho": float("nan")}}, "would be refused"),
        ({"metadata": {"dt": 1e-9}}, "would be refused"),
        ({"metadata": {"substeps": 0}}, "substeps"),
        ({"metadata": {"gamma": 1.0}}, "unknown metadata"),
        ({"metadata": {"eval": {"x_T": 1.0}}}, "eval"),
    ],
)
def test_bad_activation_and_metadata_raise_value_error(tmp_path, kwargs, message):
    ws, bs, mean, scale = small_mlp(5)
    with pytest.raises(ValueError, match=message):
        glider.write_policy(tmp_path / "bad.policy", ws, bs, mean, scale, **kwargs)


def test_unreadable_and_corrupt_files_raise(tmp_path):
    with pytest.raises(FileNotFoundError, match="cannot read"):
        glider.Policy.load(tmp_path / "none.policy")
    with pytest.raises(OSError, match="not a regular file"):
        glider.Policy.load(tmp_path)
    good = TIME_POLICY.read_bytes()
    flipped = bytearray(good)
    flipped[200] ^= 1
    cases = {
        "checksum": bytes(flipped),
        "truncated": good[:100],
        "wrong magic": b"XXXX" + good[4:],
        "follow": good + b"\0",
        "truncated ": b"",
    }
    for message, data in cases.items():
        f = tmp_path / "bad.policy"
        f.write_bytes(data)
        with pytest.raises(ValueError, match=message.strip()):
            glider.Policy.load(f)
        with pytest.raises(ValueError, match=message.strip()):
            glider.Policy.from_bytes(data)


def test_controller_refusals_raise_value_error():
    p = glider.Policy.load(TIME_POLICY)
    with pytest.raises(ValueError, match="not finite"):
        p.torque([np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="not finite"):
        p.act(np.array([np.inf, 0, 0, 0, 0, 1, 0], np.float32))
    with pytest.raises(ValueError, match="outside"):
        p.torque([2e6, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="7 features"):
        p.act(np.zeros(6, np.float32))
    with pytest.raises(ValueError, match="six numbers"):
        p.torque([0, 0, 0])
    with pytest.raises(ValueError, match="shape"):
        p.act_batch(np.zeros((2, 6), np.float32))


def test_damaged_files_never_panic():
    # Random byte flips, truncations and garbage: a ValueError or a valid
    # policy, never a Rust panic (pyo3's PanicException is no ValueError).
    good = TIME_POLICY.read_bytes()
    rng = np.random.default_rng(1)
    for i in range(300):
        data = bytearray(good)
        kind = i % 3
        if kind == 0:
            for _ in range(rng.integers(1, 4)):
                data[rng.integers(0, len(data))] = rng.integers(0, 256)
        elif kind == 1:
            data = data[: rng.integers(0, len(data))]
        else:
            data = bytearray(rng.integers(0, 256, rng.integers(0, 300), dtype=np.uint8).tobytes())
            data[:4] = b"GLPF"
        try:
            p = glider.Policy.from_bytes(bytes(data))
        except ValueError:
            continue
        # Accepted (e.g. a flip in the name that keeps the CRC? not likely): usable.
        p.act(np.zeros(7, np.float32))

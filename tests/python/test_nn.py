"""The MLP compensator from Python: weights, training, data sets, the pid+mlp controller in the
suite, and the Compensation-v0 policy."""

import json
import pickle

import gimbal_gym as gg
import gimbal_gym.envs  # noqa: F401
import numpy as np
import pytest
from gimbal_gym import bench


def test_mlp_json_round_trip_and_predict():
    m = gg.nn.MLP([6, 20, 20, 2], seed=1)
    assert m.sizes == [6, 20, 20, 2] and m.n_params == 6 * 20 + 20 + 20 * 20 + 20 + 20 * 2 + 2
    x = np.random.default_rng(0).normal(size=(5, 6))
    back = gg.nn.MLP.from_json(m.to_json())
    assert back == m and pickle.loads(pickle.dumps(m)) == m
    np.testing.assert_array_equal(back.predict(x), m.predict(x))
    with pytest.raises(ValueError):
        m.predict(np.zeros((3, 5)))
    with pytest.raises(gg.NonFiniteError):
        m.predict(np.full((1, 6), np.nan))
    with pytest.raises(gg.InvalidConfigError):
        gg.nn.MLP.from_json('{"layers": []}')


def test_train_lm_and_adam_on_a_known_function():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (500, 2))
    y = (np.sin(2 * x[:, 0]) * x[:, 1])[:, None]
    m, rep = gg.nn.train(gg.nn.MLP([2, 10, 1]), x, y, method="lm", options={"max_iter": 80, "patience": 20})
    losses = [h["train_loss"] for h in rep["history"]]
    assert all(b < a for a, b in zip(losses, losses[1:]))
    assert np.sqrt(np.mean((m.predict(x) - y) ** 2)) < 0.02
    m2, rep2 = gg.nn.train(
        gg.nn.MLP([2, 10, 1]), x, y, method="adam", options={"epochs": 100, "batch_size": 32, "lr": 0.01}
    )
    assert rep2["best_val_loss"] < rep2["history"][0]["val_loss"]
    with pytest.raises(gg.InvalidConfigError):
        gg.nn.train(m, x, y, method="sgd")
    with pytest.raises(ValueError):
        gg.nn.train(m, x, y[:10])


def test_dataset_deterministic_and_equal_to_env_info():
    x, y = gg.nn.dataset(duration=0.3, coverage_deg=[])
    x2, y2 = gg.nn.dataset(duration=0.3, coverage_deg=[])
    np.testing.assert_array_equal(x, x2)
    np.testing.assert_array_equal(y, y2)
    env = gg.envs.CompensationEnv(episode_steps=300, reference={"fixed": gg.reference.training_sweep(0.3)})
    env.reset(seed=0)
    for k in range(300):
        _, _, _, _, info = env.step(np.zeros(2, np.float32))
        np.testing.assert_array_equal(info["delta_u_true"], y[k])
    assert gg.nn.dataset(duration=0.3)[0].shape == (1200, 6)  # the sweep plus three coverage sweeps


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from gimbal_agents.train_compensator import main

    path = tmp_path_factory.mktemp("mlp") / "compensator.json"
    assert main(["--out", str(path), "--no-progress"]) == 0
    return path


def test_pid_mlp_beats_pid_on_the_reference_sets(trained, tmp_path):
    hist = json.loads((trained.parent / "compensator.history.json").read_text())
    assert hist["iterations"] > 0 and hist["train_s"] > 0
    # the default recipe's file records how to run it: the default input, the tuned PID
    comp = gg.nn.load_compensator(trained)
    assert (comp.nn_input, comp.regime, comp.training["paper_literal"]) == ("desired_inverse", "tuned", False)
    results, _ = bench.run_suite("paper", ["pid", f"pid+mlp:{trained}"], progress=False)
    rows = {(r["reference"], r["axis"], r["controller"]): r["mean_abs_error_deg"] for r in results["cases"]}
    assert hist["residual"] == "measured"
    worse = [
        (s, a, rows[(s, a, "pid+mlp")], rows[(s, a, "pid")])
        for s in ("set1", "set2", "set3", "set4", "set5")
        for a in ("azimuth", "elevation")
        if not rows[(s, a, "pid+mlp")] < rows[(s, a, "pid")]
    ]
    # the paper: "NN-based controller is always better than the cascaded PID"
    assert not worse, worse


def test_compensator_policy_for_the_env(trained):
    mlp = gg.nn.load(trained)
    env = gg.envs.CompensationEnv(reference={"fixed": gg.reference.paper_set(1)}, episode_steps=1000)
    pol = gg.nn.CompensatorPolicy(mlp, env.action_scale)

    def run(policy):
        obs, _ = env.reset(seed=0)
        total = 0.0
        for _ in range(1000):
            obs, r, _, trunc, info = env.step(policy(obs))
            total += info["reward_tracking"]
        return total

    zero = run(lambda o: np.zeros(2, np.float32))
    comp = run(pol)
    assert comp > zero  # less tracking error than the bare PID (the tracking reward term)


def test_the_true_residual_cannot_beat_the_pid_on_the_set5_azimuth():
    """The README's table (python -m gimbal_agents.residual_floor): an exact feedforward model of
    the true residual helps on Set 4 but not on the Set 5 azimuth, where the loop's lag sets the
    error -- the reason the compensator trains on the measured residual."""
    from gimbal_agents.residual_floor import floor

    s4, s5 = floor(4), floor(5)
    for r in (s4, s5):
        assert all(f < 0.01 * d for f, d in zip(r["fit_rms_nm"], r["residual_rms_nm"]))  # the fit is exact
        assert r["exact"][1] < 0.6 * r["paper"][1]  # elevation: the disturbance dominates
    assert s4["exact"][0] < s4["paper"][0]
    assert s5["exact"][0] > s5["paper"][0]
    assert abs(s5["none"][0] - s5["paper"][0]) < 0.01 * s5["paper"][0]  # the disturbance hardly matters there


def test_compensator_policy_reads_the_pid_torque_from_the_observation():
    env = gg.envs.CompensationEnv(reference={"fixed": gg.reference.paper_set(2)}, episode_steps=200, regime="paper")
    pol = gg.nn.CompensatorPolicy(gg.nn.MLP([6, 3, 2]), env.action_scale, nn_input="pid_torque")
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        x = pol.inputs(obs)
        obs, _, _, _, info = env.step(np.zeros(2, np.float32))
        # the observation (before the step) holds the step's u_d / action_scale, as float32: the
        # PID's torque to ~1e-7 N m
        np.testing.assert_allclose(x[0, 4:6], info["u_d"], rtol=1e-6, atol=1e-7)
    with pytest.raises(ValueError, match="nn_input"):
        gg.nn.CompensatorPolicy(gg.nn.MLP([6, 3, 2]), nn_input="torque")


@pytest.mark.parametrize("shape", [(8,), (2, 20), (1, 2, 16), (0,)])
def test_compensator_inputs_refuse_what_is_not_a_compensation_observation(shape):
    with pytest.raises(ValueError, match=r"obs: Compensation-v0 observations"):
        gg.nn.compensator_inputs(np.zeros(shape))


def test_compensator_inputs_name_a_non_finite_element():
    o = np.zeros((3, 24))
    o[2, 5] = np.inf
    with pytest.raises(gg.NonFiniteError, match=r"obs\[2, 5\]"):
        gg.nn.compensator_inputs(o)
    assert gg.nn.compensator_inputs(np.zeros(16)).shape == (1, 6)


@pytest.mark.parametrize("content", [b'{"mlp": "x"}', b"{}", b"\xff\xfe", b'{"mlp": {"layers": NaN}}'])
def test_a_bad_compensator_file_is_named_in_the_error(tmp_path, content):
    path = tmp_path / "bad.json"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="bad.json"):
        gg.nn.load_compensator(path)

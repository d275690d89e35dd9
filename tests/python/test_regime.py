"""Controller regimes: the paper regime's presets, their calibration, their reproduction by
``tune``, and ``regime=`` in the environments."""

from __future__ import annotations

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym import controllers as ctl
from gimbal_gym import reference


def test_presets_and_unknown_names():
    tuned, paper = ctl.preset("pid", "tuned"), ctl.preset("pid", "paper")
    assert tuned == {k: v for k, v in ctl.PID().config.items() if k != "kind"}
    assert paper["feedforward"] is False and paper["azimuth"] != tuned["azimuth"]
    assert ctl.preset("adrc", "paper")["feedforward"] is False
    assert ctl.InverseModel(regime="paper").config["pid"] == paper
    assert ctl.preset("pid_mlp", "paper") == {"pid": paper}
    with pytest.raises(gg.InvalidConfigError, match="regime"):
        ctl.PID(regime="papr")
    with pytest.raises(gg.InvalidConfigError, match="lqr"):
        ctl.preset("lqr", "paper")


def test_config_merges_over_the_regime_preset():
    c = ctl.PID({"azimuth": {"kp": 3.0}}, regime="paper")
    paper = ctl.preset("pid", "paper")
    assert c.config["azimuth"] == {**paper["azimuth"], "kp": 3.0}
    assert c.config["elevation"] == paper["elevation"] and c.config["feedforward"] is False
    with pytest.raises(gg.InvalidConfigError, match="bogus"):
        ctl.PID({"bogus": 1}, regime="paper")


def test_paper_pid_calibration_points():
    """The paper-regime PID reproduces the paper's PID responses within the tolerances its fit
    reaches (see src/control/calibrate.rs): the 5 Hz chirp gain within 1%, the 1 Hz peak within
    5% (4.94 deg for 4.75), the -3 dB frequency within 6%, the elevation (the paper's physical
    set-up) within 3%."""
    cal = {c["id"]: c for c in ctl.calibration(ctl.PID(regime="paper"))}
    assert set(cal) == {"fig16", "fig17a", "fig17a_bw", "fig27_3hz", "fig27_5hz", "fig28"}
    assert cal["fig16"]["paper"] == 4.75 and cal["fig17a"]["paper"] == 0.73 and cal["fig17a_bw"]["paper"] == 5.0
    tol = {"fig17a": 0.01, "fig16": 0.05, "fig17a_bw": 0.06}
    for c in cal.values():
        assert abs(c["ours"] / c["paper"] - 1) < tol.get(c["id"], 0.03), c
    tuned = {c["id"]: c["ours"] for c in ctl.calibration(ctl.PID())}
    assert tuned["fig16"] > 4.99 and tuned["fig17a"] > 0.99  # the tuned PID loses almost nothing


def _zero_action_states(env) -> np.ndarray:
    env.reset(seed=3)
    states = []
    for _ in range(500):
        _, _, _, _, info = env.step(np.zeros(2, np.float32))
        states.append(info["state"])
    return np.array(states)


def test_env_regime_puts_the_paper_pid_inside_compensation():
    fixed = {"fixed": reference.paper_set(1)}
    paper = _zero_action_states(gym.make("gimbal_gym/Compensation-v0", regime="paper", reference=fixed))
    tuned = _zero_action_states(gym.make("gimbal_gym/Compensation-v0", reference=fixed))
    explicit = gym.make("gimbal_gym/Compensation-v0", reference=fixed, controller=ctl.preset("pid", "paper"))
    assert np.array_equal(paper, _zero_action_states(explicit))
    assert not np.array_equal(paper, tuned)
    # the same as the PID controller run in the paper regime on the same plant and noise
    spec = gg.RandomizationSpec.preset("paper")
    run = ctl.run(ctl.PID(regime="paper"), reference.paper_set(1), 0.5, spec=spec, seed=3)
    assert np.array_equal(run["state"], paper)
    with pytest.raises(gg.InvalidConfigError, match="regime"):
        gym.make("gimbal_gym/Compensation-v0", regime="fast")


def test_vector_env_regime_equals_single_envs():
    kw = {"regime": "paper", "randomization": "wide"}
    venv = gym.make_vec("gimbal_gym/Compensation-v0", num_envs=3, vectorization_mode="vector_entry_point", **kw)
    obs, _ = venv.reset(seed=11)
    singles = [gym.make("gimbal_gym/Compensation-v0", **kw) for _ in range(3)]
    sobs = np.stack([e.reset(seed=11 + i)[0] for i, e in enumerate(singles)])
    assert np.array_equal(obs, sobs)
    a = np.full((3, 2), 0.01, np.float32)
    for _ in range(50):
        obs, r, *_ = venv.step(a)
        outs = [e.step(a[i]) for i, e in enumerate(singles)]
    assert np.array_equal(obs, np.stack([o[0] for o in outs]))
    assert np.array_equal(r, np.array([o[1] for o in outs]))


@pytest.mark.slow
def test_tune_reproduces_the_shipped_paper_presets():
    """The documented commands (gimbal-gym tune --regime paper --controller pid|adrc) give the
    shipped presets exactly."""
    pid = ctl.tune("pid", 1500, regime="paper")["config"]  # 8 starts, about 2 minutes
    paper = ctl.preset("pid", "paper")
    assert {k: pid[k] for k in ("azimuth", "elevation", "feedforward")} == {
        k: paper[k] for k in ("azimuth", "elevation", "feedforward")
    }
    adrc = ctl.tune("adrc", 300, regime="paper")["config"]
    shipped = ctl.preset("adrc", "paper")
    assert {k: adrc[k] for k in ("azimuth", "elevation", "feedforward")} == {
        k: shipped[k] for k in ("azimuth", "elevation", "feedforward")
    }

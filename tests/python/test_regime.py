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


def test_paper_pid_meets_the_protocol_targets():
    """The paper-regime PID is the protocol's central member (docs/PROTOCOL.md): it meets every
    admissibility target within its tolerance, and Fig. 16 is reported as the shipped calibration
    says (missed on this plant: the loop that keeps 73% at 5 Hz reaches over 5 deg at 1 Hz). The
    tuned PID misses the bandwidth targets (it keeps the whole 1 deg chirp at 5 Hz)."""
    r = ctl.calibration(ctl.PID(regime="paper"))
    targets = {t["id"]: t for t in r["targets"]}
    protocol = {t["id"]: t for t in ctl.protocol()["targets"]}
    assert set(targets) == set(protocol)
    shipped = ctl.preset("pid", "paper")
    compatible = _shipped_calibration()["fig16_compatible"]
    for tid, t in targets.items():
        assert (t["paper"], t["tolerance"]) == (protocol[tid]["paper"], protocol[tid]["tolerance"])
        assert t["met"] == (t["ours"] is not None and abs(t["ours"] - t["paper"]) <= t["tolerance"])
        if tid != "fig16_pid" or compatible:
            assert t["met"], t
    assert not compatible and targets["fig16_pid"]["ours"] > 5.0
    assert shipped["azimuth"] == shipped["elevation"], "the elevation loop is the azimuth loop per unit inertia"
    tuned = {t["id"]: t for t in ctl.calibration(ctl.PID())["targets"]}
    assert tuned["fig17a_gain"]["ours"] > 0.95 and not tuned["fig17a_gain"]["met"]
    with pytest.raises(ValueError, match="PID"):
        ctl.calibration(ctl.ADRC())
    with pytest.raises(gg.InvalidConfigError, match="elevation"):
        ctl.calibration(ctl.PID(), elevation="square")


def _shipped_calibration() -> dict:
    return ctl.shipped_presets()["pid"]["calibration"]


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
    """The documented command (gimbal-gym tune --regime paper) reruns the protocol's calibration
    and gives the shipped preset file exactly (about a minute)."""
    assert ctl.tune("pid", regime="paper") == ctl.shipped_presets()


def test_tune_adrc_objectives_and_bad_arguments():
    """The ADRC search on the protocol grid: a Reference Set objective is the set's own cost, the
    chosen point lies in the band unless it is a fallback, and bad objectives and bands are named."""
    with pytest.raises(gg.InvalidConfigError, match="objective"):
        ctl.tune_adrc("set6")
    with pytest.raises(gg.InvalidConfigError, match="band_hz"):
        ctl.tune_adrc(band_hz=(5.0, 1.0))
    shipped = _shipped_presets_adrc()
    assert shipped["objective"] == "pulse" and not shipped["fallback"]
    lo, hi = shipped["band_hz"]
    assert lo <= shipped["chosen"]["bandwidth_hz"] <= hi
    assert ctl.preset("adrc", "paper")["azimuth"]["wc"] == shipped["chosen"]["wc"]


def _shipped_presets_adrc() -> dict:
    return ctl.shipped_presets()["adrc"]["tuning"]

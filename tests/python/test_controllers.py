"""Controllers, references and metrics from Python."""

import math

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_gym import controllers as ctl
from gimbal_gym import metrics, reference


def test_classes_and_config():
    for cls, kind in ((ctl.PID, "pid"), (ctl.ADRC, "adrc"), (ctl.InverseModel, "inverse")):
        c = cls()
        assert c.config["kind"] == kind
        assert isinstance(c, ctl.Controller)
    c = ctl.PID({"azimuth": {"kp": 10.0, "kv": 50.0, "ki": 0.0, "kd": 0.0}})
    assert c.config["azimuth"]["kp"] == 10.0
    assert c.config["elevation"] == ctl.PID().config["elevation"]
    with pytest.raises(gg.InvalidConfigError, match="azimuth"):
        ctl.PID({"azimuth": {"kp": -1.0, "kv": 1.0, "ki": 0.0, "kd": 0.0}})
    with pytest.raises(gg.InvalidConfigError):
        ctl.ADRC({"bogus": 1})
    with pytest.raises(gg.InvalidConfigError):
        ctl.make("lqr")


def test_step_with_plant_signals():
    plant = gg.Plant(spec="paper")
    s = plant.reset()
    pid = ctl.PID()
    r = np.array([[0.01, 0.0, 0.0], [0.0, 0.0, 0.0]])
    for _ in range(300):
        u = pid.step(r, s["measured"])
        s = plant.step(u)
    assert abs(s["state"][0] - 0.01) < 1e-3
    with pytest.raises(ValueError):
        pid.step(np.zeros(3), s["measured"])
    with pytest.raises(TypeError):
        pid.step(r, [0, 0])


def test_run_tracks_the_paper_sets():
    out = ctl.run(ctl.PID(), reference.paper_set(1), 2.0, spec="paper")
    assert out["state"].shape == (2000, 4) and out["reference"].shape == (2000, 2, 3)
    err = np.degrees(out["reference"][:, 0, 0] - out["state"][:, 0])
    assert np.max(np.abs(err)) < 0.2
    with pytest.raises(gg.InvalidConfigError, match="duration"):
        ctl.run(ctl.PID(), reference.paper_set(1), -1.0)
    with pytest.raises(gg.InvalidConfigError, match="reference"):
        ctl.run(ctl.PID(), {"azimuth": {"kind": "sine"}, "elevation": {"kind": "constant", "value": 0}}, 1.0)


def test_tune_runs_and_improves_from_its_start():
    r = ctl.tune("adrc", 12)
    assert r["evaluations"] >= 5 and r["cost"] <= r["initial_cost"]
    assert r["config"]["kind"] == "adrc"
    with pytest.raises(gg.InvalidConfigError):
        ctl.tune("inverse", 5)


@pytest.mark.slow
def test_rerunning_the_tuner_reproduces_the_shipped_defaults():
    for name, cls in (("pid", ctl.PID), ("adrc", ctl.ADRC)):
        r = ctl.tune(name)
        default = cls().config
        for axis in ("azimuth", "elevation"):
            for k, v in r["config"][axis].items():
                assert v == pytest.approx(default[axis][k], rel=1e-9), (name, axis, k)


def test_reference_evaluate_matches_finite_differences():
    t = np.linspace(0.0, 3.0, 3001)
    for ref in (
        reference.sine(0.1, 2.0),
        reference.chirp(0.02, 0.0, 20.0, 10.0),
        reference.training_sweep()["elevation"],
        reference.multisine(0.05, 0.5, 3.0),
    ):
        p, v, a = reference.evaluate(ref, t)
        np.testing.assert_allclose(np.gradient(p, t)[5:-5], v[5:-5], rtol=1e-2, atol=2e-3 * np.max(np.abs(v)))
    p, _, _ = reference.evaluate(reference.tuning_pulse()["azimuth"], np.array([0.5, 1.5]))
    np.testing.assert_allclose(p, [math.radians(3), -math.radians(3)])
    with pytest.raises(ValueError):
        reference.paper_set(6)


def test_metrics():
    m = metrics.tracking(np.array([1.0, -2.0, 3.0]))
    assert m["mean_abs"] == 2.0 and m["peak"] == 3.0
    assert metrics.percent_decrease(4.0, 1.0) == 75.0
    # a pure delay of 5 ms has unit gain and a lag of 360 f tau degrees
    ref = reference.chirp(1.0, 0.5, 10.0, 20.0)
    t = np.arange(0, 20, 1e-3)
    y, _, _ = reference.evaluate(ref, t - 0.005)
    fr = metrics.frequency_response(t, y, ref)
    assert fr["bandwidth_hz"] is None
    np.testing.assert_allclose(fr["gain"][2:], 1.0, atol=0.02)
    sel = fr["freq_hz"] > 2
    np.testing.assert_allclose(fr["lag_deg"][sel], 360 * fr["freq_hz"][sel] * 0.005, atol=1.5)

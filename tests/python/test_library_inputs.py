"""Library inputs refused with their name: the metrics' sinusoid arguments and samples, and a
closed-loop run's plant arguments (an adversarial probe of the library API)."""

from __future__ import annotations

import gimbal_gym as gg
import numpy as np
import pytest


@pytest.mark.parametrize(
    "name, kwargs", [("amplitude", {"amplitude": -1.0}), ("freq_hz", {"freq_hz": 0.0}), ("from_s", {"from_s": -1.0})]
)
def test_peak_error_refuses_a_sinusoid_that_is_not_one(name, kwargs):
    t = np.linspace(0, 3, 301)
    r = 0.1 * np.sin(2 * np.pi * t)
    args = {"amplitude": 0.1, "freq_hz": 1.0, "from_s": 1.0, **kwargs}
    with pytest.raises(gg.InvalidConfigError, match=name):
        gg.metrics.peak_error(gg.metrics.PEAK_METRICS[0], t, r, 0.9 * r, **args)
    assert gg.metrics.peak_error(gg.metrics.PEAK_METRICS[0], t, r, 0.9 * r, 0.1, 1.0) is not None


def test_metrics_name_a_non_finite_sample():
    t = np.linspace(0, 2, 50)
    e = np.sin(t)
    e[7] = np.nan
    with pytest.raises(gg.NonFiniteError, match=r"e\[7\]"):
        gg.metrics.peak_outside_edges(t, e, [])
    with pytest.raises(gg.NonFiniteError, match=r"y\[7\]"):
        gg.metrics.reached_amplitude(t, e, 1.0)
    with pytest.raises(ValueError, match="one length"):
        gg.metrics.reached_amplitude(t, e[:10], 1.0)


def test_a_closed_loop_run_refuses_a_spec_beside_a_complete_plant():
    plant = gg.randomize.sample("paper", 0)
    ref = {
        "azimuth": {"kind": "sine", "amplitude": 0.05, "freq_hz": 1},
        "elevation": {"kind": "sine", "amplitude": 0.05, "freq_hz": 1},
    }
    with pytest.raises(gg.InvalidConfigError, match="spec"):
        gg.controllers.run(gg.controllers.make("pid"), ref, 0.01, spec="wide", plant=plant)
    assert len(gg.controllers.run(gg.controllers.make("pid"), ref, 0.01, plant=plant)["t"]) > 0


def test_numpy_bools_are_bools_and_complex_numbers_are_refused_in_configurations():
    # (an API probe: np.bool_ and np.complex128 inside lists and dicts went through __float__)
    with pytest.raises(TypeError, match=r"state\[1\].*complex"):
        gg.dynamics.forward([0, np.complex128(1 + 5j), 0, 0], [0, 0])
    with pytest.raises(gg.InvalidConfigError, match="m_a"):
        gg.Params.default().replace(m_a=np.True_)
    assert gg.reference.chirp(0.1, 0, 1, 1, cosine=np.True_)["cosine"] is True
    assert gg.controllers.PID({"feedforward": np.False_}).config["feedforward"] is False


@pytest.mark.parametrize("bad", [np.array([1j, 3 + 4j, 0]), np.array([True, False, True])], ids=["complex", "bool"])
def test_the_python_metrics_take_real_samples_only(bad):
    t = np.array([0.0, 1.0, 2.0])
    with pytest.raises(TypeError, match="real numbers"):
        gg.metrics.reached_amplitude(t, bad, 1.0)
    with pytest.raises(TypeError, match="real numbers"):
        gg.metrics.peak_outside_edges(t, bad, [])
    with pytest.raises(gg.NonFiniteError) as e:
        gg.metrics.reached_amplitude(t, np.array([0.0, np.nan, 1.0]), 1.0)
    assert e.value.field == "y[1]"  # (as the Rust metrics name it)


def test_a_network_takes_real_inputs_only_and_a_deep_file_is_named(tmp_path):
    mlp = gg.nn.MLP([6, 4, 2], seed=0)
    x = np.ones((1, 6))
    for bad in ([["1"] * 6], [[True] * 6], x + 7j):
        with pytest.raises(TypeError, match="real numbers"):
            mlp.predict(bad)
    deep = tmp_path / "deep.json"
    deep.write_text('{"mlp":' + "[" * 100000 + "]" * 100000 + "}")
    with pytest.raises(ValueError, match="deep.json"):
        gg.nn.load(deep)


def test_a_negative_amplitude_is_a_phase_of_pi_and_a_multisine_needs_a_band():
    # (an API probe: a perfect tracker of sine(-0.5, 2) read as lagging 180 degrees)
    r = gg.reference.sine(-0.5, 2.0)
    t = np.arange(0, 3, 1e-3)
    y, _, _ = gg.reference.evaluate(r, t)
    assert abs(gg.metrics.frequency_response(t, y, r)["lag_deg"][0]) < 1e-9
    with pytest.raises(gg.InvalidConfigError, match="f_high"):  # four components of one frequency
        gg.reference.evaluate(gg.reference.multisine(0.05, 2.0, 2.0, components=4), t)
    one, _, _ = gg.reference.evaluate(gg.reference.multisine(0.05, 2.0, 2.0, components=1), np.arange(0, 10, 1e-3))
    assert abs(np.sqrt(np.mean(one**2)) - 0.05) < 1e-6

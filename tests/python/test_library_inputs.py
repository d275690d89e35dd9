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

"""The metrics: the bandwidth is the lowest -3 dB crossing (or None), the peak error of a
reference with jumps leaves out the jumps but not an overshoot, the reached amplitude of a
sinusoid, and the edges of pulses and steps."""

import math

import numpy as np
import pytest
from gimbal_gym import metrics
from gimbal_gym import reference as refs


def _chirp_response(gain_of_freq):
    """A 1 rad chirp 0 -> 20 Hz in 10 s and a response scaled by ``gain_of_freq(f)``, in phase."""
    ref = refs.chirp(1.0, 0.0, 20.0, 10.0)
    t = np.arange(1, 10_001) * 1e-3
    pos, _, _ = refs.evaluate(ref, t)
    return t, gain_of_freq(2.0 * t) * pos, ref


def test_bandwidth_is_the_lowest_crossing_of_a_gain_that_starts_below():
    # 0.5 up to 4 Hz, 1.0 up to 12 Hz, then 0.3: the old rule reported the crossing near 12 Hz
    t, y, ref = _chirp_response(lambda f: np.where(f < 4.0, 0.5, np.where(f < 12.0, 1.0, 0.3)))
    fr = metrics.frequency_response(t, y, ref, cycles=1.0)
    assert fr["gain"][0] == pytest.approx(0.5, abs=0.02)
    assert fr["bandwidth_hz"] == pytest.approx(fr["freq_hz"][0])
    assert fr["bandwidth_hz"] < 4.0


def test_bandwidth_is_the_first_downward_crossing_and_none_when_not_reached():
    t, y, ref = _chirp_response(lambda f: np.where(f < 6.0, 1.0, np.where(f < 9.0, 0.4, 1.0)))
    bw = metrics.frequency_response(t, y, ref, cycles=1.0)["bandwidth_hz"]
    assert 5.0 < bw < 7.0
    t, y, ref = _chirp_response(lambda f: np.ones_like(f) * 0.8)
    assert metrics.frequency_response(t, y, ref, cycles=1.0)["bandwidth_hz"] is None


def test_edges_of_pulses_and_steps():
    p = refs.pulse(math.radians(3.0), 2.0, 0.5)
    # no edge at t = 0 (it starts high); the one at the end time is in (the last sample is there)
    e = refs.edges(p, 4.0)
    assert [(x.start, x.end) for x in e] == [(1.0, 1.0), (2.0, 2.0), (3.0, 3.0), (4.0, 4.0)]
    assert [round(math.degrees(x.jump), 9) for x in e] == [-6.0, 6.0, -6.0, 6.0]
    assert [x.start for x in refs.edges(p, 3.999)] == [1.0, 2.0, 3.0]
    smooth = refs.edges(refs.pulse(1.0, 2.0, 0.25, rise=0.01), 1.9)  # with a rise the first edge is at 0
    assert [(x.start, x.end, x.jump) for x in smooth] == [(0.0, 0.01, 2.0), (0.5, 0.51, -2.0)]
    s = refs.edges(refs.steps([0.5, 1.0, 1.5, 9.0], [1.0, 1.0, -0.5, 0.0], rise=0.02), 3.0)
    assert [(x.start, x.jump) for x in s] == [(0.5, 1.0), (1.5, -1.5)]  # no change at 1.0, 9.0 is after the end
    assert refs.edges(refs.sine(1.0, 1.0), 3.0) == []


def _step_response(overshoot_deg, t_cross):
    """The error after a +6 deg jump at t = 1 s: 6 deg decaying linearly to 0 at ``t_cross``,
    then a negative lobe of ``overshoot_deg`` lasting 0.1 s, then 0."""
    t = np.arange(1, 3001) * 1e-3
    e = np.zeros_like(t)
    rise = (t >= 1.0) & (t < t_cross)
    e[rise] = 6.0 * (t_cross - t[rise]) / (t_cross - 1.0)
    lobe = (t >= t_cross) & (t < t_cross + 0.1)
    e[lobe] = -overshoot_deg * np.sin(np.pi * (t[lobe] - t_cross) / 0.1)
    return t, e, [refs.Edge(1.0, 1.0, math.radians(6.0))]


def test_peak_outside_edges_leaves_out_the_jump_but_catches_an_overshoot():
    t, e, edges = _step_response(0.8, 1.05)
    assert np.max(np.abs(e)) == pytest.approx(6.0, abs=0.01)  # the plain peak is the jump
    assert metrics.peak_outside_edges(t, e, edges) == pytest.approx(0.8, abs=1e-3)
    # a fast response's overshoot inside the first 100 ms is still caught (a fixed 100 ms window would hide it)
    t, e, edges = _step_response(0.5, 1.02)
    assert metrics.peak_outside_edges(t, e, edges) == pytest.approx(0.5, abs=1e-3)
    fixed_100ms = np.max(np.abs(e[metrics.edge_mask(t, np.full_like(e, 1.0), edges, 0.1)]))
    assert fixed_100ms < 0.5
    # a response that never crosses: counted from the cap (0.25 s) on
    t, e, edges = _step_response(0.0, 1.5)
    assert metrics.peak_outside_edges(t, e, edges) == pytest.approx(6.0 * 0.25 / 0.5, abs=0.02)
    # the sign follows the jump: a downward jump with the mirrored error gives the same
    down = [refs.Edge(1.0, 1.0, -math.radians(6.0))]
    t, e, _ = _step_response(0.8, 1.05)
    assert metrics.peak_outside_edges(t, -e, down) == pytest.approx(0.8, abs=1e-3)
    assert metrics.peak_outside_edges(t, e, []) == pytest.approx(6.0, abs=0.01)
    with pytest.raises(ValueError, match="1-D"):
        metrics.peak_outside_edges(t, e[:-1], edges)


def test_reached_amplitude_after_the_first_period():
    t = np.arange(1, 3001) * 1e-3
    y = 4.7 * np.sin(2 * np.pi * 2.0 * t)
    y[t < 0.5] *= 1.5  # a start-up transient in the first period is left out
    assert metrics.reached_amplitude(t, y, 2.0) == pytest.approx(4.7, abs=1e-3)
    assert metrics.reached_amplitude(t, -y, 2.0) == pytest.approx(4.7, abs=1e-3)
    assert metrics.reached_amplitude(t, y, 0.1) is None  # no sample after t = 10 s
    with pytest.raises(ValueError, match="freq_hz"):
        metrics.reached_amplitude(t, y, 0.0)

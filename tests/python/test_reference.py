"""``gimbal_gym.reference`` against the core's ``src/reference/``: the builders name the core's
fields with its defaults, the paper's references are the paper's, the edges are where the
evaluated reference jumps, and the paper's Tables II-III come from one place."""

import inspect
import math
import re

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_gym import _core
from gimbal_gym import reference as refs
from gimbal_gym.bench import report
from hypothesis import given, settings
from hypothesis import strategies as st

BUILDERS = {
    "sine": refs.sine,
    "cosine": refs.cosine,
    "pulse": refs.pulse,
    "chirp": refs.chirp,
    "sweep": refs.sweep,
    "steps": refs.steps,
    "multisine": refs.multisine,
    "constant": refs.constant,
}


def _required(fn):
    """Values for the parameters of ``fn`` that have no default."""
    values = {"times": [0.5, 1.0], "values": [0.1, -0.1], "components": 3, "seed": 1}
    return {
        n: values.get(n, 0.25)
        for n, p in inspect.signature(fn).parameters.items()
        if p.default is inspect.Parameter.empty
    }


def test_there_is_a_builder_for_every_kind_of_the_core():
    with pytest.raises(gg.InvalidConfigError) as e:
        _core.reference("no_such_kind", {})
    kinds = set(re.findall(r"`(\w+)`", str(e.value).split("expected one of", 1)[1]))
    assert kinds == set(BUILDERS)


@pytest.mark.parametrize("kind", sorted(BUILDERS))
def test_a_builder_names_the_core_fields_with_its_defaults(kind):
    fn = BUILDERS[kind]
    required = _required(fn)
    core = _core.reference(kind, required)  # the core fills in its defaults
    params = inspect.signature(fn).parameters
    assert list(core) == ["kind", *params], "the builder's parameters are the core's fields, in its order"
    for name, p in params.items():
        if p.default is not inspect.Parameter.empty:
            assert core[name] == p.default and type(core[name]) is type(p.default), name
    assert fn(**required) == core
    # the value the builder gives is the one the core reads back
    assert _core.reference(kind, {k: v for k, v in fn(**required).items() if k != "kind"}) == core


def test_builders_check_types_but_leave_ranges_to_evaluate():
    with pytest.raises(gg.InvalidConfigError, match="expected a number"):
        refs.sine("loud", 1.0)
    with pytest.raises(gg.InvalidConfigError, match="freq_hz"):
        _core.reference("sine", {"amplitude": 1.0})
    with pytest.raises(gg.InvalidConfigError, match="kind"):
        _core.reference("sine", {"kind": "cosine", "amplitude": 1.0, "freq_hz": 1.0})
    with pytest.raises(gg.NonFiniteError):
        refs.sine(math.nan, 1.0)
    wild = refs.sine(0.1, 1e200)
    with pytest.raises(gg.InvalidConfigError, match="freq_hz"):
        refs.evaluate(wild, np.zeros(1))
    assert refs.sine(1, 2) == refs.sine(1.0, 2.0)  # the core's types: floats
    assert refs.steps(np.array([0.5]), (0.2,))["times"] == [0.5]


def test_the_paper_references_are_the_papers():
    a5, a1 = math.radians(5.0), math.radians(1.0)
    for k in range(1, 6):
        assert refs.paper_set(k) == {"azimuth": refs.sine(a5, float(k)), "elevation": refs.cosine(a5, float(k))}
    for bad in (0, 6, 1.5, -1):
        with pytest.raises(ValueError, match="1..5"):
            refs.paper_set(bad)
    pulse = refs.pulse(math.radians(3.0), 2.0, 0.5)
    assert refs.tuning_pulse() == {"azimuth": pulse, "elevation": pulse}
    chirp = refs.chirp(a1, 0.0, 20.0, 10.0)
    assert refs.paper_chirp() == {"azimuth": chirp, "elevation": chirp}
    assert refs.paper_fig17b() == {"azimuth": refs.sine(a1, 5.0), "elevation": refs.cosine(a1, 5.0)}
    for d in (None, 0.3, 20.0):
        sweep = refs.training_sweep(d)
        dur = 20.0 if d is None else d
        assert sweep == {
            "azimuth": refs.sweep(math.radians(30.0), a1, 0.5, 5.0, dur),
            "elevation": refs.sweep(math.radians(15.0), a1, 0.5, 5.0, dur, cosine=True),
        }
    with pytest.raises(gg.InvalidConfigError, match="duration"):
        refs.training_sweep(-1.0)
    with pytest.raises(gg.InvalidConfigError, match="tuning_pulse"):
        _core.paper_reference("tables")
    assert set(_core.PAPER_REFERENCES) == {"set", "tuning_pulse", "chirp", "fig17b", "training_sweep"}


def test_the_paper_tables_have_one_home():
    # Tables II and III as printed (azimuth; mean tracking / peak error, % decrease wrt. the PID)
    assert refs.PAPER_TABLES == {
        1: {"pid+mlp": (44.3, 97.65), "adrc": (44.2, 88.13), "inverse": (31.54, 60.57)},
        5: {"pid+mlp": (14.25, 54.5), "adrc": (-246.48, 15.8), "inverse": (31.54, 60.57)},
    }
    assert report.PAPER_TABLES == {
        (f"set{k}", name): cells for k, row in refs.PAPER_TABLES.items() for name, cells in row.items()
    }
    assert {t for t, k, *_ in _core.PAPER_TABLES if k == 1} == {"II"}
    assert {t for t, k, *_ in _core.PAPER_TABLES if k == 5} == {"III"}


def _check_edges(ref, duration):
    """Every edge is a jump of the evaluated reference, and the reference is continuous (within
    its slope) away from them."""
    found = refs.edges(ref, duration)
    assert all(0.0 <= e.start <= duration and e.end >= e.start and e.jump != 0 for e in found)
    eps = 1e-9
    for e in found:
        before, _, _ = refs.evaluate(ref, np.array([e.start - eps]))
        after, _, _ = refs.evaluate(ref, np.array([max(e.end, e.start + eps)]))
        assert after[0] - before[0] == pytest.approx(e.jump, abs=1e-6)
    # between the edges (and their ramps) the reference moves only slowly
    t = np.linspace(0.0, duration, 20_001)
    pos, vel, _ = refs.evaluate(ref, t)
    step = np.abs(np.diff(pos))
    near = np.zeros(t.size - 1, dtype=bool)
    for e in found:
        near |= (t[1:] >= e.start - 1e-12) & (t[:-1] <= e.end + 1e-12)
    slope = np.maximum(np.abs(vel[1:]), np.abs(vel[:-1])) * np.diff(t) + 1e-12
    assert np.all(step[~near] <= slope[~near] * 1.01 + 1e-12)
    return found


@settings(max_examples=40, deadline=None)
@given(
    amplitude=st.floats(0.01, 1.0),
    period=st.floats(0.2, 3.0),
    duty=st.floats(0.1, 0.9),
    rise=st.sampled_from([0.0, 0.01, 0.05]),
    duration=st.floats(0.0, 8.0),
)
def test_pulse_edges_are_where_the_pulse_jumps(amplitude, period, duty, rise, duration):
    rise = min(rise, 0.5 * min(duty, 1 - duty) * period)
    found = _check_edges(refs.pulse(amplitude, period, duty, rise), duration)
    # one edge per change of level in [0, duration]: two per period, none at 0 without a rise
    starts = [k * period for k in range(int(duration / period) + 2)] + [
        (k + duty) * period for k in range(int(duration / period) + 2)
    ]
    expected = sorted(s for s in starts if s <= duration and (rise > 0 or s > 0))
    assert [e.start for e in found] == expected


@settings(max_examples=40, deadline=None)
@given(
    levels=st.lists(st.sampled_from([0.0, 0.1, -0.2, 0.3]), min_size=1, max_size=6),
    duration=st.floats(0.0, 4.0),
)
def test_steps_edges_are_its_level_changes(levels, duration):
    times = [0.5 * (i + 1) for i in range(len(levels))]
    found = _check_edges(refs.steps(times, levels, rise=0.02), duration)
    prev, expected = 0.0, []
    for t0, v in zip(times, levels):
        if v != prev and t0 <= duration:
            expected.append((t0, v - prev))
        prev = v
    assert [(e.start, e.jump) for e in found] == expected


def test_edges_refuse_what_they_cannot_list():
    with pytest.raises(gg.InvalidConfigError, match="duty"):
        refs.edges(refs.pulse(0.1, 1.0, 1.5), 2.0)
    with pytest.raises(gg.InvalidConfigError, match="edges"):
        refs.edges(refs.pulse(0.1, 1e-3, 0.5), 1e5)
    assert refs.edges(refs.multisine(0.1, 0.5, 3.0), 5.0) == []

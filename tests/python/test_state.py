"""``Controller`` and ``Plant`` pickle their state, not a log of their calls: the pickle and the
memory stay flat however long they run, a copy taken mid-run (sensor noise, LuGre friction and
cable hysteresis on) continues bitwise as the original, and a corrupt or foreign state is refused
with a clear error that leaves the object as it was, never a panic."""

import copy
import json
import os
import pickle

import gimbal_gym as gg
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

CURVE = {"viscous": 0.001, "coulomb": 0.02, "stiction": 0.03, "stribeck_velocity": 0.05}
LUGRE = {"model": "lugre", **CURVE, "sigma0": 100.0, "sigma1": 0.5}
CABLE = {"stiffness": 0.01, "neutral": 0.02, "hysteresis": 0.004, "transition": 0.01}
REF = np.array([[0.05, 0.0, 0.0], [0.02, 0.0, 0.0]])


def rough_plant(seed=5):
    """A plant with gyro noise, LuGre friction and cables on both joints, the paper's
    disturbances, and a moving base."""
    cfg = gg.Plant().config
    cfg["sensors"].update(gyro_noise=2e-3, gyro_bias=[1e-3, -2e-3, 5e-4])
    cfg["disturbance"].update(
        paper_scale=1.0, friction={"yaw": LUGRE, "pitch": LUGRE}, cable={"yaw": CABLE, "pitch": CABLE}
    )
    cfg["base_motion"]["rate"] = {
        "kind": "sines",
        "components": [{"amplitude": [0.05, 0.03, 0.02], "freq_hz": 1.3, "phase": [0.0, 0.5, 1.0]}],
    }
    return gg.Plant(plant=cfg, seed=seed)


def controllers():
    mlp = json.loads(gg.nn.MLP([6, 8, 2], seed=3).to_json())
    return [
        gg.controllers.PID(),
        gg.controllers.ADRC(),
        gg.controllers.InverseModel(),
        gg.controllers.Controller("pid_mlp", {"mlp": mlp}),
        gg.controllers.PID({"feedforward": False}, regime="paper"),
    ]


def _measured(sig):
    return {k: sig["measured"][k] for k in ("angles", "rates", "acc")}


def _bits(v):
    """Every bit of a plant's signals (nested dicts of arrays, floats, flags and None)."""
    if isinstance(v, dict):
        return {k: _bits(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return (v.dtype.str, v.shape, v.tobytes())
    return repr(v)


def _same(a, b):
    assert _bits(a) == _bits(b)


def _loop(ctrl, plant, sig, k0, n):
    out = []
    for k in range(k0, k0 + n):
        u = ctrl.step(REF, _measured(sig), t=k * 1e-3)
        sig = plant.step(u)
        out.append(u.tobytes())
    return sig, out


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("which", range(5))
def test_a_controller_and_a_rough_plant_copied_mid_run_continue_bitwise(how, which):
    twin_of = (lambda x: pickle.loads(pickle.dumps(x))) if how == "pickle" else copy.deepcopy
    ctrl, plant = controllers()[which], rough_plant()
    sig = plant.reset([0.02, 0.1, -0.01, 0.0])
    sig, _ = _loop(ctrl, plant, sig, 0, 250)
    c2, p2 = twin_of(ctrl), twin_of(plant)
    assert type(c2) is type(ctrl) and c2.config == ctrl.config and p2.config == plant.config
    _same(p2.signals, plant.signals)
    s1, u1 = _loop(ctrl, plant, sig, 250, 400)
    s2, u2 = _loop(c2, p2, p2.signals, 250, 400)
    assert u1 == u2
    _same(s1, s2)
    cmds = np.column_stack([np.linspace(-0.05, 0.05, 50), np.full(50, 0.01)])
    _same(twin_of(plant).run(cmds), plant.run(cmds))


def _rss_mib():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


@pytest.mark.slow
def test_pickles_and_memory_stay_flat_over_300k_steps():
    """300,000 closed-loop steps: the pickles are as long as after 10,000 (but for the digits of
    their numbers) and the process does not grow (the former replay log grew by 104 bytes a
    controller step and 24 a plant step: 31 MB and 7 MB here)."""
    n, first = 300_000, 10_000
    ctrl, plant = gg.controllers.InverseModel(), rough_plant()
    sig = plant.reset()
    p0, c0 = len(pickle.dumps(plant)), len(pickle.dumps(ctrl))
    sig, _ = _loop(ctrl, plant, sig, 0, first)
    p1, c1 = len(pickle.dumps(plant)), len(pickle.dumps(ctrl))
    linux = os.path.exists("/proc/self/statm")
    rss = _rss_mib() if linux else 0.0
    k = first
    while k < n:
        sig, _ = _loop(ctrl, plant, sig, k, 10_000)
        k += 10_000
    p2, c2 = len(pickle.dumps(plant)), len(pickle.dumps(ctrl))
    assert p2 <= p1 + 64 and c2 <= c1 + 64, (p0, p1, p2, c0, c1, c2)
    assert p2 < 8_000 and c2 < 2_000, (p2, c2)
    if linux:
        grown = _rss_mib() - rss
        assert grown < 4.0, f"the process grew by {grown:.1f} MiB over {n - first} steps"


def _reduced(obj):
    fn, args, state = obj.__reduce__()
    return fn, args, state


def _fresh(obj):
    fn, args, _ = _reduced(obj)
    return fn(*args)


@pytest.mark.parametrize("make", [rough_plant, gg.controllers.InverseModel])
def test_a_corrupt_or_foreign_state_gives_a_clear_error(make):
    obj = make()
    what = "Plant" if isinstance(obj, gg.Plant) else "Controller"
    _, _, state = _reduced(obj)
    head = json.loads(state)
    assert head["version"] == 2

    def refused(bad, match):
        target = _fresh(obj)
        before = _reduced(target)[2]
        with pytest.raises(ValueError, match=match):
            target.__setstate__(bad)
        assert _reduced(target)[2] == before, "a refused state leaves the object as it was"

    refused(("{}", b"\x00" * 8), "version 1")
    refused(b"{}", "JSON text")
    refused("{", "not JSON")
    refused("[]", "JSON object")
    refused(json.dumps({**head, "version": 3}), "version 3")
    refused(json.dumps({k: v for k, v in head.items() if k != "version"}), "no version")
    refused(json.dumps({k: v for k, v in head.items() if k != "state"}), "state")
    bad = copy.deepcopy(head)
    if what == "Plant":
        bad["state"]["sensors"]["rates"] = bad["state"]["sensors"]["rates"][:-1]
        refused(json.dumps(bad), "sensors.rates")
        bad = copy.deepcopy(head)
        bad["state"]["noise"]["seed"] = "xyz"
        refused(json.dumps(bad), "noise.seed")
        bad = copy.deepcopy(head)
        bad["state"]["state"]["psi"] = "fast"
        refused(json.dumps(bad), "state.state.psi")
    else:
        bad["state"]["history"] = bad["state"]["history"][:3]
        refused(json.dumps(bad), "history")
        bad = copy.deepcopy(head)
        bad["state"] = {"kind": "adrc", "z": [[0.0] * 3] * 2, "started": True}
        refused(json.dumps(bad), "kind")
        bad = copy.deepcopy(head)
        bad["state"]["surplus"] = 1
        refused(json.dumps(bad), "surplus")


def _leaves(v, path=()):
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _leaves(x, (*path, k))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from _leaves(x, (*path, i))
    else:
        yield path


_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=5),
    st.lists(st.integers(-3, 3), max_size=3),
)


@settings(max_examples=150, deadline=None)
@given(which=st.sampled_from(["plant", "controller"]), pick=st.integers(0, 10**6), junk=_JUNK)
def test_a_mangled_state_never_panics(which, pick, junk):
    obj = rough_plant() if which == "plant" else gg.controllers.InverseModel()
    head = json.loads(_reduced(obj)[2])
    paths = list(_leaves(head))
    path = paths[pick % len(paths)]
    node = head
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = junk
    target = _fresh(obj)
    try:
        target.__setstate__(json.dumps(head))
    except ValueError:
        return
    # accepted: the object works (a plant steps or fails cleanly)
    try:
        if which == "plant":
            target.step([0.0, 0.0])
        else:
            target.step(REF, _measured(gg.Plant().signals))
    except (ValueError, ArithmeticError):
        pass


def test_absurd_inputs_are_refused_before_they_reach_the_state():
    """Absurd measurements (far beyond a plant that has not diverged) are refused up front,
    naming the element, and absurd references are refused when the torque is not finite; either
    way the controller goes on as if the call never happened, and pickles (a non-finite state,
    which JSON cannot hold, could once be left behind this way)."""
    for kind in ("pid", "adrc", "inverse"):
        ctrl = gg.controllers.make(kind)
        twin = copy.deepcopy(ctrl)
        with pytest.raises(gg.InvalidConfigError, match=r"measured\.angles\[0\]"):
            ctrl.step(REF, {"angles": [1e308, 0.0], "rates": [1e308, -1e308], "acc": [0.0, 0.0]})
        with pytest.raises(gg.InvalidConfigError, match=r"measured\.rates\[1\]"):
            ctrl.step(REF, {"angles": [0.0, 0.0], "rates": [0.0, -2e9], "acc": [0.0, 0.0]})
        calm = {"angles": [0.0, 0.0], "rates": [0.0, 0.0], "acc": [0.0, 0.0]}
        assert ctrl.step(REF, calm).tobytes() == twin.step(REF, calm).tobytes(), kind
        assert pickle.loads(pickle.dumps(ctrl)).config == ctrl.config


# ---- a refused call leaves the object as it was --------------------------------------------------
MOVING = np.array([[0.05, 0.1, 0.0], [0.02, 0.0, 0.1]])
MEASURED = {"angles": [0.01, 0.02], "rates": [0.1, 0.2], "acc": [0.0, 0.0]}


@pytest.mark.parametrize("kind", ["pid", "inverse"])
def test_a_refused_controller_step_leaves_the_controller_as_it_was(kind):
    c = gg.controllers.make(kind)
    c.step(MOVING, MEASURED)
    twin = copy.deepcopy(c)
    with pytest.raises(gg.NonFiniteError):
        c.step(np.full((2, 3), 1e308), MEASURED)  # (a torque that is not finite)
    assert pickle.dumps(c) == pickle.dumps(twin)
    for k in range(3):
        assert c.step(MOVING, MEASURED, 1e-3 * k).tobytes() == twin.step(MOVING, MEASURED, 1e-3 * k).tobytes()


def test_a_refused_plant_reset_or_step_or_run_leaves_the_plant_as_it_was():
    p = gg.Plant(spec="wide", seed=1)
    p.reset()
    p.step([0.01, 0.0])
    before, config = pickle.dumps(p), p.config
    with pytest.raises(gg.NonFiniteError):
        p.reset(episode=5, state=[0, 1e300, 0, 0])  # (the new episode's plant is kept only once it reset)
    assert (p.episode, p.config, pickle.dumps(p)) == (0, config, before)
    with pytest.raises(gg.NonFiniteError):
        p.reset(state=[0, 1e300, 0, 0])
    assert pickle.dumps(p) == before
    fast = gg.Plant()
    fast.reset(state=[0, 1e6, 0, 1e6])  # (diverges at its first step)
    kept = pickle.dumps(fast)
    with pytest.raises(gg.NonFiniteError, match="diverged"):
        fast.step([0, 0])
    assert pickle.dumps(fast) == kept
    with pytest.raises(gg.NonFiniteError, match="step 0"):
        fast.run(np.zeros((5, 2)))
    assert pickle.dumps(fast) == kept
    twin = pickle.loads(before)
    assert p.step([0.02, 0.0])["state"].tobytes() == twin.step([0.02, 0.0])["state"].tobytes()


def test_a_run_gives_the_signals_a_step_gives():
    p, q = gg.Plant(spec="wide", seed=2), gg.Plant(spec="wide", seed=2)
    p.reset()
    q.reset()
    commands = np.array([[0.5, -0.4], [3.0, 0.1], [-2.0, 2.0]])
    run = p.run(commands)
    for k, c in enumerate(commands):
        s = q.step(c)
        assert run["saturated"][k].tolist() == list(s["saturated"])
        for key in ("euler321", "omega", "alpha", "acc"):
            np.testing.assert_array_equal(run["base_" + key][k], s["base"][key])


@pytest.mark.parametrize("substeps", [2**64 - 1, 2**53 + 1])
def test_a_state_whose_clock_does_not_fit_is_refused(substeps):
    p = gg.Plant()
    p.reset()
    p.step([0.0, 0.0])
    doc = json.loads(p.__reduce__()[2])
    doc["state"]["substeps"] = substeps
    before = pickle.dumps(p)
    with pytest.raises(gg.InvalidConfigError, match="substeps"):
        p.__setstate__(json.dumps(doc))
    assert pickle.dumps(p) == before


@pytest.mark.parametrize(
    "key, value, error", [("state", [1e300] * 4, gg.NonFiniteError), ("current", [1e300, 0.0], gg.InvalidConfigError)]
)
def test_a_state_no_running_plant_has_is_refused_when_restored(key, value, error):
    # (an API probe: they were taken, and the next step failed instead)
    p = gg.Plant()
    p.reset()
    p.step([0.0, 0.0])
    doc = json.loads(p.__reduce__()[2])
    doc["state"][key] = value
    before = pickle.dumps(p)
    with pytest.raises(error):
        p.__setstate__(json.dumps(doc))
    assert pickle.dumps(p) == before
    fast = gg.Plant()
    fast.reset(state=[0, 1e6, 0, 1e6])  # (a state a reset takes round-trips, diverging or not)
    assert pickle.dumps(pickle.loads(pickle.dumps(fast))) == pickle.dumps(fast)


def test_a_failed_closed_loop_run_leaves_the_controller_as_it_was():
    # (an API probe: the run had reset the controller and stepped it before it failed)
    c = gg.controllers.PID()
    c.step(MOVING, MEASURED)
    before = pickle.dumps(c)
    with pytest.raises(gg.NonFiniteError):
        gg.controllers.run(c, gg.reference.paper_set(1), 1.0, plant={"disturbance": {"paper_scale": 1e300}})
    assert pickle.dumps(c) == before

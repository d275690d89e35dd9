"""Property-based fuzzing of the public constructors and functions that take configurations:
whatever goes in (random JSON-like values, nested or self-referential containers, valid
configurations with one leaf replaced, removed or an unknown key added), the result is either a
working object or one of the documented exceptions (ValueError, TypeError, ArithmeticError and
their subclasses, InvalidConfigError and NonFiniteError among them). A Rust panic surfaces as
pyo3's PanicException, a BaseException, and fails the test; no NaN reaches an output."""

from __future__ import annotations

import copy
import json
import math
import os
from typing import Any

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym import controllers as ctl
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ALLOWED = (ValueError, TypeError, ArithmeticError)
# GIMBAL_FUZZ_EXAMPLES raises the count for a longer hunt (the suite runs 400 a test).
FUZZ = settings(
    max_examples=int(os.environ.get("GIMBAL_FUZZ_EXAMPLES", "400")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)

leaves = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e-320, 1e308, -1e308, 1e-300, 0.5, 2.0, 1e6]),
    st.text(max_size=8),
)
json_like = st.recursive(
    leaves, lambda ch: st.lists(ch, max_size=4) | st.dictionaries(st.text(max_size=6), ch, max_size=4), max_leaves=12
)


def paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path to a leaf or container inside a JSON-like object."""
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += paths(v, prefix + (i,))
    return out


@st.composite
def mutated(draw: Any, base: dict) -> dict:
    """``base`` with one element replaced by a random value, removed, or an unknown key added."""
    obj = copy.deepcopy(base)
    p = draw(st.sampled_from(paths(obj)))
    parent = obj
    for k in p[:-1]:
        parent = parent[k]
    action = draw(st.sampled_from(["replace", "replace", "remove", "unknown"]))
    if action == "replace":
        parent[p[-1]] = draw(json_like)
    elif action == "remove" and isinstance(parent, dict):
        del parent[p[-1]]
    elif isinstance(parent, dict):
        parent["no_such_key_" + draw(st.text(min_size=1, max_size=4))] = draw(json_like)
    return obj


def allowed(fn: Any, *args: Any, **kwargs: Any) -> Any:
    """``fn(...)``, or None when it raises one of the documented exceptions."""
    try:
        return fn(*args, **kwargs)
    except ALLOWED:
        return None


PARAMS = gg.Params.default().to_dict()
SPECS = [gg.RandomizationSpec.preset(p).to_dict() for p in ("paper", "wide")]
CONFIGS = {k: {kk: v for kk, v in ctl.make(k).config.items() if kk != "kind"} for k in ("pid", "adrc", "inverse")}


@FUZZ
@given(value=st.one_of(json_like, mutated(PARAMS)))
def test_params_from_anything(value):
    p = allowed(gg.Params.from_dict, value) if isinstance(value, dict) else allowed(gg.Params.from_dict, {"J_a": value})
    if p is not None:
        # absurd but valid parameters (a 1e307 kg gimbal) may overflow: a NonFiniteError, never NaN
        out = allowed(gg.dynamics.forward, np.zeros(4), np.zeros(2), params=p)
        if out is not None:
            assert np.all(np.isfinite(out[0])) and np.all(np.isfinite(out[1]))


@FUZZ
@given(spec=st.one_of(mutated(SPECS[0]), mutated(SPECS[1]), json_like.filter(lambda v: isinstance(v, dict))))
def test_randomization_specs_from_anything(spec):
    s = allowed(gg.RandomizationSpec.from_dict, spec)
    if s is None:
        return
    # a spec that loads samples valid plants (the environments never meet an invalid one later);
    # an absurd one may diverge, which Plant.step reports as a NonFiniteError, never as NaN
    plant = gg.Plant(spec=s, seed=1)
    plant.reset([0.0, 0.0, 0.0, 0.0])
    sig = allowed(plant.step, [0.01, 0.0])
    if sig is not None:
        assert all(np.all(np.isfinite(np.asarray(sig[k], dtype=float))) for k in ("state", "qdd"))
    json.dumps(s.to_dict())  # and it serializes


@FUZZ
@given(data=st.data())
def test_controllers_from_anything(data):
    kind = data.draw(st.sampled_from(sorted(CONFIGS)))
    cfg = data.draw(st.one_of(mutated(CONFIGS[kind]), json_like))
    regime = data.draw(st.sampled_from(["tuned", "paper", "other"]))
    c = allowed(ctl.make, kind, cfg, regime)
    if c is None:
        return
    u = allowed(c.step, np.zeros((2, 3)), {"angles": [0.01, 0.0], "rates": [0.0, 0.0], "acc": [0.0, 0.0]})
    if u is not None:
        assert np.all(np.isfinite(u))


@FUZZ
@given(
    ref=st.one_of(
        json_like,
        mutated({"kind": "sine", "amplitude": 0.1, "freq_hz": 2.0}),
        mutated({"kind": "chirp", "amplitude": 0.1, "f0": 0.0, "f1": 20.0, "duration": 10.0}),
    )
)
def test_references_from_anything(ref):
    out = allowed(gg.reference.evaluate, ref, np.linspace(0.0, 2.0, 5))
    if out is not None:
        assert all(np.all(np.isfinite(a)) for a in out)


ENV_KW = {
    "episode_steps": 20,
    "reward": {"tracking": 1.0, "action": 0.01, "smoothness": 0.01},
    "privileged": False,
    "action_scale": [0.5, 0.5],
    "regime": "paper",
}


@FUZZ
@given(kw=mutated(ENV_KW), task=st.sampled_from(["Compensation", "Tracking", "Stabilization"]))
def test_environment_kwargs_from_anything(kw, task):
    env = allowed(gym.make, f"gimbal_gym/{task}-v0", **kw)
    if env is None:
        return
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, r, _, _, _ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and math.isfinite(r)


def test_self_referential_configurations_are_refused():
    a: list[Any] = []
    a.append(a)
    d: dict[str, Any] = {}
    d["pid"] = d
    for fn, arg in (
        (gg.Params.from_dict, {"J_a": a}),
        (gg.RandomizationSpec.from_dict, {"params": d}),
        (lambda c: ctl.PID(c), d),
    ):
        with pytest.raises(gg.InvalidConfigError, match="self-referential"):
            fn(arg)

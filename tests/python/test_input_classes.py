"""The four classes of bad in-process input, each property-tested on every public function that
takes such input (the bindings in src/python/; the Rust core validates again):

1. conversion: every Python object read as numbers or as a configuration (arrays, dicts, nested
   lists, objects with ``tolist``/``__array__``) goes through one bounded, cycle-safe converter:
   self-referential, very deep or odd objects are an error, never a crash;
2. allocation: a size the caller controls that cannot be allocated (here under an address-space
   limit) is a ``MemoryError`` or an ``InvalidConfigError`` naming the argument, never an abort;
3. integers: every integer argument out of its range, or not an integer, is a ``ValueError`` or
   ``TypeError`` naming the argument (never pyo3's bare ``OverflowError``);
4. every error names the argument the caller gave (``duration``, not a derived step count).
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from typing import Any

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym import controllers as ctl
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ALLOWED = (ValueError, TypeError, ArithmeticError)
FUZZ = settings(
    max_examples=int(os.environ.get("GIMBAL_FUZZ_EXAMPLES", "150")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
ENV = "gimbal_gym/Compensation-v0"


# --- 1. one bounded, cycle-safe converter -------------------------------------------------------


class ToList:
    """An object with ``tolist`` (as torch tensors and pandas objects have)."""

    def __init__(self, v: Any):
        self.v = v

    def tolist(self) -> Any:
        return self.v


class ArrayLike:
    """An object with ``__array__`` (the numpy protocol)."""

    def __init__(self, v: Any):
        self.v = v

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.v, dtype=dtype)


class Raising:
    """An array-like whose conversion raises."""

    def __array__(self, dtype=None, copy=None):
        raise RuntimeError("no")

    def tolist(self):
        raise ValueError("no")


@st.composite
def hostile(draw: Any, width: int) -> Any:
    """A value shaped like an input of `width` numbers, made hostile: a cycle somewhere, nesting
    far too deep, an odd leaf, an object with tolist/__array__ (possibly of the same)."""
    row = [draw(st.floats(-1.0, 1.0)) for _ in range(width)]
    kind = draw(st.sampled_from(["cycle", "cycle_inner", "cycle_dict", "deep", "leaf", "tolist", "array", "raising"]))
    if kind == "cycle":
        v: Any = list(row)
        v.insert(draw(st.integers(0, width)), v)
        return v
    if kind == "cycle_inner":
        inner: list[Any] = list(row)
        outer = [inner, list(row)]
        inner.append(outer)
        return outer
    if kind == "cycle_dict":
        d: dict[str, Any] = {"x": list(row)}
        d["self"] = [d]
        return [d] * 2
    if kind == "deep":
        v = list(row)
        for _ in range(draw(st.integers(70, 400))):
            v = [v]
        return v
    if kind == "leaf":
        leaf = draw(st.sampled_from([None, True, "x", b"x", {"a": 1}, object(), float("nan"), 2**80, 1j]))
        v = list(row)
        v[draw(st.integers(0, width - 1))] = leaf
        return v
    if kind == "tolist":
        cyc: list[Any] = list(row)
        cyc.append(cyc)
        return ToList(draw(st.sampled_from([row, [row, row], cyc, None, "abc"])))
    if kind == "array":
        return ArrayLike(draw(st.sampled_from([row, [row, row], [row[:-1]]])))
    return Raising()


def _survives(fn, *args, **kwargs) -> None:
    """`fn` returns finite numbers or raises a documented exception (a crash kills the run)."""
    try:
        out = fn(*args, **kwargs)
    except ALLOWED:
        return
    except RuntimeError as e:  # only the Raising object's own error may come through
        assert str(e) == "no", e
        return
    for a in out if isinstance(out, tuple) else (out,):
        if isinstance(a, np.ndarray) and a.dtype.kind == "f":
            assert np.all(np.isfinite(a))


ZERO4, ZERO2 = np.zeros(4), np.zeros(2)
PLANT = gg.Plant(seed=0)
CONTROLLER = ctl.make("pid")
MLP = gg.nn.MLP([6, 4, 2])
MEASURED = {"angles": [0.0, 0.0], "rates": [0.0, 0.0], "acc": [0.0, 0.0]}
VENV = gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point")
VENV.reset(seed=0)

# every public function that reads numbers from a Python object: (name, width, call)
ARRAY_INPUTS = [
    ("dynamics.forward state", 4, lambda v: gg.dynamics.forward(v, ZERO2)),
    ("dynamics.forward torque", 2, lambda v: gg.dynamics.forward(ZERO4, v)),
    ("dynamics.inverse qdd", 2, lambda v: gg.dynamics.inverse(ZERO4, v)),
    ("dynamics.forward base", 3, lambda v: gg.dynamics.forward(ZERO4, ZERO2, base={"omega": v})),
    ("dynamics.reduced", 4, lambda v: gg.dynamics.reduced(v)),
    ("dynamics.energy", 4, lambda v: gg.dynamics.energy(v)),
    ("dynamics.simulate x0", 4, lambda v: gg.dynamics.simulate(v, ZERO2, dt=1e-3)),
    ("motor.t2v", 2, lambda v: gg.motor.t2v(v, 0.0)),
    ("disturbance.paper_torques", 4, lambda v: gg.disturbance.paper_torques(v)),
    ("Plant.step", 2, lambda v: PLANT.step(v)),
    ("Plant.run", 2, lambda v: PLANT.run(v)),
    ("Plant.reset", 4, lambda v: PLANT.reset(v)),
    ("Controller.step reference", 3, lambda v: CONTROLLER.step(v, MEASURED)),
    ("Controller.step measured", 2, lambda v: CONTROLLER.step(np.zeros((2, 3)), {**MEASURED, "angles": v})),
    ("reference.evaluate t", 3, lambda v: gg.reference.evaluate({"kind": "sine", "amplitude": 0.1, "freq_hz": 1.0}, v)),
    ("metrics.tracking", 3, lambda v: gg.metrics.tracking(v)),
    ("MLP.predict", 6, lambda v: MLP.predict(v)),
    ("nn.train x", 6, lambda v: gg.nn.train(MLP, v, np.zeros((1, 2)), options={"max_iter": 1})),
    ("Params.from_dict", 3, lambda v: gg.Params.from_dict({"r_Ga_a": v})),
    ("RandomizationSpec.from_dict", 3, lambda v: gg.RandomizationSpec.from_dict({"params": {"r_Ga_a": v}})),
    ("controllers.make config", 3, lambda v: ctl.make("pid", {"kp": v})),
    ("vector env step", 2, lambda v: VENV.step([v, [0.0, 0.0]])),
]


@FUZZ
@given(data=st.data())
@pytest.mark.parametrize("name,width,call", ARRAY_INPUTS, ids=[a[0] for a in ARRAY_INPUTS])
def test_hostile_objects_are_refused_not_crashed_on(name, width, call, data):
    _survives(call, data.draw(hostile(width)))


def test_the_issue_examples():
    a: list[Any] = [0.0, 0.0, 0.0]
    a.append(a)
    with pytest.raises(gg.InvalidConfigError, match="self-referential") as e:
        gg.dynamics.forward(a, [0.0, 0.0])
    assert e.value.field == "state[3]"
    deep: Any = [0.0, 0.0]
    for _ in range(100):
        deep = [deep]
    with pytest.raises(gg.InvalidConfigError, match="nested deeper"):
        gg.dynamics.forward(ZERO4, deep)
    # array-likes and tolist objects are read like lists
    qdd, _ = gg.dynamics.forward(ArrayLike([0.0, 0.0, 0.0, 0.0]), ToList([0.0, 0.0]))
    np.testing.assert_array_equal(qdd, gg.dynamics.forward(ZERO4, ZERO2)[0])
    with pytest.raises(TypeError, match="not bools"):
        gg.dynamics.forward([0.0, True, 0.0, 0.0], ZERO2)


# --- 2. fallible allocation -----------------------------------------------------------------------

ALLOC = r"""
import resource, sys
import gymnasium as gym, gimbal_gym as gg
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
cases = {
    "num_envs": lambda n: gym.make_vec("gimbal_gym/Compensation-v0", num_envs=n, vectorization_mode="vector_entry_point"),
    "raw_throughput num_envs": lambda n: gg._core.raw_throughput("{}", n, 1, 1),
    "sizes": lambda n: gg.nn.MLP([6, n // 64 + 1, n // 64 + 1, 2]),
    "duration": lambda n: gg.nn.dataset(episodes=n // 1000 + 1, duration=1e6),
}
for n in map(int, sys.argv[1:]):
    for name, f in cases.items():
        try:
            f(n)
            print(name, n, "ok")
        except MemoryError:
            print(name, n, "MemoryError")
        except gg.InvalidConfigError as e:
            print(name, n, "InvalidConfigError", e.field)
        except (ValueError, TypeError) as e:
            print(name, n, type(e).__name__, str(e)[:80].replace(" ", "_"))
"""


@settings(max_examples=3, deadline=None)
@given(sizes=st.lists(st.integers(600_000, 4_000_000), min_size=2, max_size=2))
def test_sizes_that_cannot_be_allocated_are_errors_not_aborts(sizes):
    r = subprocess.run([sys.executable, "-c", ALLOC, *map(str, sizes)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]  # an abort would be -6 (SIGABRT)
    lines = r.stdout.split("\n")
    outcomes = [line.split() for line in lines if line]
    assert len(outcomes) == 4 * len(sizes), r.stdout
    for o in outcomes:
        if o[-1] != "ok" and o[-2] == "InvalidConfigError":
            assert o[-1] in ("num_envs", "sizes", "duration"), o


# --- 3. integer arguments ---------------------------------------------------------------------------


@functools.cache
def vector_env():
    """A vector env of 3 envs, reset (made once)."""
    env = gym.make_vec(ENV, 3, vectorization_mode="vector_entry_point").unwrapped
    env.reset(seed=0)
    return env


bad_ints = st.one_of(
    st.integers(max_value=0),
    st.integers(min_value=2**64, max_value=2**80),
    st.booleans(),
    st.floats(allow_nan=True),
    st.text(max_size=3),
    st.none(),
)

# (argument name, call, the strategy of invalid values)
INT_ARGS = [
    ("episodes", lambda v: gg.nn.dataset(episodes=v, duration=0.1), bad_ints),
    ("decimate", lambda v: gg.nn.dataset(decimate=v, duration=0.1), bad_ints),
    ("max_evals", lambda v: ctl.tune("pid", max_evals=v), bad_ints),
    ("sizes", lambda v: gg.nn.MLP([6, v, 2]), bad_ints),
    ("seed", lambda v: gg.nn.MLP([6, 2], seed=v), st.integers(max_value=-1) | st.booleans()),
    ("episode", lambda v: PLANT.reset(episode=v), st.integers(max_value=-1) | st.integers(min_value=2**64)),
    ("seed", lambda v: gg.Plant(seed=v), st.integers(max_value=-1) | st.integers(min_value=2**64)),
    ("env_index", lambda v: gg.randomize.sample("paper", 0, env_index=v), st.integers(max_value=-1)),
    ("num_envs", lambda v: gg._core.raw_throughput("{}", v, 1, 1), bad_ints),
    ("num_threads", lambda v: gg._core.raw_throughput("{}", 1, v, 1), bad_ints),
    ("steps", lambda v: gg._core.raw_throughput("{}", 1, 1, v), bad_ints),
    ("num_envs", lambda v: gym.make_vec(ENV, num_envs=v, vectorization_mode="vector_entry_point"), bad_ints),
    (
        "episode_steps",
        lambda v: gym.make(ENV, episode_steps=v),
        st.integers(max_value=0) | st.integers(min_value=2**64),
    ),
    (
        "env index",
        lambda v: vector_env().plant(v),
        st.integers(max_value=-1) | st.integers(min_value=3, max_value=2**80),
    ),
    ("env index", lambda v: vector_env().reset_info(v), st.integers(max_value=-1) | st.integers(min_value=3)),
]


@FUZZ
@given(data=st.data())
@pytest.mark.parametrize("arg,call,values", INT_ARGS, ids=[f"{a[0]}-{i}" for i, a in enumerate(INT_ARGS)])
def test_integer_arguments_are_validated_by_name(arg, call, values, data):
    v = data.draw(values)
    if v is None and arg in ("sizes",):
        return
    with pytest.raises((ValueError, TypeError)) as e:
        call(v)
    assert not isinstance(e.value, OverflowError), e.value
    assert arg in str(e.value) or getattr(e.value, "field", "") == arg, e.value


# --- 4. the argument the caller gave ----------------------------------------------------------------

NAMED = [
    ("duration", lambda v: gg.nn.dataset(duration=v), st.floats(max_value=4.9e-4) | st.just(float("nan"))),
    ("episodes", lambda v: gg.nn.dataset(episodes=v), st.just(0)),
    ("decimate", lambda v: gg.nn.dataset(decimate=v, duration=0.1), st.just(0)),
    ("coverage_deg", lambda v: gg.nn.dataset(coverage_deg=v, duration=0.1), st.just(["x"]) | st.just(None)),
    ("max_evals", lambda v: ctl.tune("pid", max_evals=v), st.just(0)),
    ("sizes", lambda v: gg.nn.MLP(v), st.lists(st.integers(-3, 0), min_size=2, max_size=4)),
]


@FUZZ
@given(data=st.data())
@pytest.mark.parametrize("arg,call,values", NAMED, ids=[a[0] for a in NAMED])
def test_errors_name_the_argument_the_caller_gave(arg, call, values, data):
    with pytest.raises((ValueError, TypeError)) as e:
        call(data.draw(values))
    assert arg in str(e.value), e.value


def test_the_issue_examples_of_named_errors():
    with pytest.raises(gg.InvalidConfigError, match="duration") as e:
        gg.nn.dataset(duration=1e-4)
    assert "episode_steps" not in str(e.value) and e.value.field == "duration"
    for call, name in ((lambda: gg.nn.dataset(episodes=-1), "episodes"), (lambda: ctl.tune(max_evals=-1), "max_evals")):
        with pytest.raises(ValueError, match=name) as e:
            call()
        assert not isinstance(e.value, OverflowError)

"""Property test: whatever numbers go in, the dynamics return finite values or raise one of the
documented exceptions; nothing panics (a Rust panic would surface as a BaseException) and no NaN
comes out."""

import gimbal_gym as gg
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite_big = st.floats(min_value=-1e200, max_value=1e200, allow_nan=False)
ALLOWED = (ValueError, TypeError, ArithmeticError)


def check(fn, *args, **kwargs):
    try:
        out = fn(*args, **kwargs)
    except ALLOWED:
        return
    for a in out if isinstance(out, tuple) else [out]:
        assert np.all(np.isfinite(a)), (args, kwargs, out)


@settings(max_examples=300, deadline=None)
@given(
    state=hnp.arrays(
        np.float64, st.sampled_from([(4,), (3, 4), (0, 4), (4, 1)]), elements=st.one_of(floats, finite_big)
    ),
    u=hnp.arrays(np.float64, st.sampled_from([(2,), (3, 2), (0, 2)]), elements=st.one_of(floats, finite_big)),
    omega=hnp.arrays(np.float64, (3,), elements=st.one_of(floats, finite_big)),
    model=st.sampled_from(["consistent", "paper"]),
)
def test_forward_inverse_never_panic_or_nan(state, u, omega, model):
    check(gg.dynamics.forward, state, u, base={"omega": omega}, model=model)
    check(gg.dynamics.inverse, state, u, base={"omega": omega}, model=model)
    check(gg.dynamics.reduced, state, base={"omega": omega}, model=model)


@settings(max_examples=100, deadline=None)
@given(
    x0=hnp.arrays(np.float64, (4,), elements=st.floats(-1e3, 1e3)),
    u=hnp.arrays(np.float64, (5, 2), elements=st.one_of(st.floats(-1e6, 1e6), floats)),
    dt=st.one_of(st.floats(1e-6, 1.0), st.just(0.0), st.just(-1.0), st.just(float("nan"))),
    kind=st.sampled_from(["torque", "voltage"]),
)
def test_simulate_never_panics_or_returns_nan(x0, u, dt, kind):
    try:
        out = gg.dynamics.simulate(x0, u, dt=dt, input=kind)
    except ALLOWED:
        return
    for v in out.values():
        assert np.all(np.isfinite(v))


def test_too_many_substeps_is_an_error():
    with pytest.raises(gg.InvalidConfigError, match="physics_dt"):
        gg.dynamics.simulate(np.zeros(4), np.zeros((1, 2)), dt=1.0, physics_dt=1e-12)

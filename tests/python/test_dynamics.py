"""gg.dynamics: the ARCHITECTURE.md §4 contract (single and batch, base, friction, model=), invariants
checked from Python, and clear errors for bad input."""

import gimbal_gym as gg
import numpy as np
import pytest
from conftest import random_states

FORMULATIONS = ["consistent", "paper"]


@pytest.mark.parametrize("model", FORMULATIONS)
def test_inverse_of_forward_batch(rng, model):
    n = 200
    x = random_states(rng, n)
    t = rng.uniform(-0.5, 0.5, (n, 2))
    base = {
        "euler321": rng.uniform(-1, 1, (n, 3)),
        "omega": rng.uniform(-2, 2, (n, 3)),
        "alpha": rng.uniform(-5, 5, (n, 3)),
        "acc": rng.uniform(-3, 3, (n, 3)),
    }
    fr = rng.uniform(-0.1, 0.1, (n, 2))
    params = gg.Params.from_dict({"r_Gm_m": [0.002, -0.0445, 0.001], "r_Ga_a": [0.001, -0.002, 0.0575]})
    qdd, r_f = gg.dynamics.forward(x, t, params=params, base=base, friction=fr, model=model)
    assert qdd.shape == (n, 2) and r_f.shape == (n, 10) and qdd.dtype == np.float64
    t_back, r_i = gg.dynamics.inverse(x, qdd, params=params, base=base, friction=fr, model=model)
    np.testing.assert_allclose(t_back, t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r_i, r_f, rtol=1e-9, atol=1e-9)


def test_single_matches_batch_and_broadcasts(rng):
    x = random_states(rng, 5)
    t = rng.uniform(-0.5, 0.5, (5, 2))
    qdd, r = gg.dynamics.forward(x, t)
    for k in range(5):
        q1, r1 = gg.dynamics.forward(x[k], t[k])
        assert q1.shape == (2,) and r1.shape == (10,)
        np.testing.assert_array_equal(q1, qdd[k])
        np.testing.assert_array_equal(r1, r[k])
    # a single torque broadcasts over a batch of states; lists are accepted
    qb, _ = gg.dynamics.forward(x, [0.1, -0.2])
    q0, _ = gg.dynamics.forward(x[0].tolist(), [0.1, -0.2])
    np.testing.assert_array_equal(qb[0], q0)


def test_reduced_form_matches_forward(rng):
    x = random_states(rng, 50)
    base = {"omega": [0.3, -0.2, 0.5]}
    m, h = gg.dynamics.reduced(x, base=base)
    assert m.shape == (50, 2, 2) and h.shape == (50, 2)
    qdd, _ = gg.dynamics.forward(x, [0.2, 0.1], base=base)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", m, qdd) + h, np.broadcast_to([0.2, 0.1], (50, 2)), atol=1e-12)
    np.testing.assert_allclose(m, np.transpose(m, (0, 2, 1)), atol=1e-15)


def test_signs_and_formulations():
    x = np.zeros(4)
    qdd, _ = gg.dynamics.forward(x, [0.0, 0.1])
    assert qdd[1] > 0
    qdd, _ = gg.dynamics.forward(x, [0.0, 0.1], model="paper")
    assert qdd[1] < 0
    qdd, _ = gg.dynamics.forward(x, [0.1, 0.0])
    assert qdd[0] > 0


def test_static_level_base_agreement_and_moving_base_difference(rng):
    x = random_states(rng, 20)
    t = rng.uniform(-0.3, 0.3, (20, 2))
    flip = t * [1, -1]
    a, _ = gg.dynamics.forward(x, t)
    b, _ = gg.dynamics.forward(x, flip, model="paper")
    np.testing.assert_allclose(a, b, atol=1e-9)
    base = {"omega": [0.5, 1.0, -0.7], "euler321": [0.0, 0.3, 0.2]}
    a, _ = gg.dynamics.forward(x, t, base=base)
    b, _ = gg.dynamics.forward(x, flip, base=base, model="paper")
    assert np.max(np.abs(a - b)) > 1.0


def test_energy_of_free_motion_from_python():
    params = gg.Params.from_dict({"r_Gm_m": [0.003, -0.0445, -0.002]})
    x0 = np.array([0.2, 2.0, -0.1, -1.5])
    euler = [0.0, 0.3, -0.2]
    out = gg.dynamics.simulate(
        x0, np.zeros((2000, 2)), dt=1e-3, params=params, base={"euler321": euler}, physics_dt=2e-4
    )
    ke, pe = gg.dynamics.energy(out["state"], params=params, euler321=euler)
    e = ke + pe
    assert np.max(np.abs(e - e[0])) < 1e-9
    ke0, pe0 = gg.dynamics.energy(x0, params=params, euler321=euler)
    assert isinstance(ke0, float) and ke0 + pe0 == pytest.approx(e[0], abs=1e-15)


def test_simulate_voltage_and_reactions():
    out = gg.dynamics.simulate(np.zeros(4), np.tile([1.0, 0.5], (20, 1)), input="voltage", reactions=True)
    assert out["state"].shape == (21, 4) and out["reactions"].shape == (20, 10)
    assert out["current"][-1, 0] > 0.5 / 1.42  # the yaw current has risen towards V/R
    assert np.all(np.diff(out["t"]) > 0)
    # the reactions returned by simulate are those of forward at the recorded states
    q, r = gg.dynamics.forward(
        out["state"][5],
        [
            0.0615 * out["current"][5, 0] - 2.15e-5 * out["state"][5, 1],
            0.036 * out["current"][5, 1] - 10.45e-6 * out["state"][5, 3],
        ],
    )
    np.testing.assert_allclose(r, out["reactions"][5], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(q, out["qdd"][5], rtol=1e-9, atol=1e-12)


def test_t2v_steady_state():
    v = gg.motor.t2v(0.1, 2.0)
    assert v == pytest.approx(1.42 * (0.1 + 2.15e-5 * 2.0) / 0.0615 + 0.0616 * 2.0)
    va = gg.motor.t2v(np.array([0.1, 0.2]), np.array([2.0, 3.0]), axis="pitch")
    assert va.shape == (2,)
    with pytest.raises(gg.InvalidConfigError, match="axis"):
        gg.motor.t2v(0.1, 0.0, axis="roll")


def test_t2v_takes_a_numpy_scalar_or_0d_array_as_the_number_it_holds():
    # (a physics review: np.float64 was "must be a 1-D float64 array ..., got a scalar")
    want = gg.motor.t2v(0.05, 0.5)
    for v in (np.float64(0.05), np.array(0.05)):
        got = gg.motor.t2v(v, np.float64(0.5))
        assert isinstance(got, float) and got == want
    assert gg.motor.t2v(np.int64(1), 0.5) == gg.motor.t2v(1.0, 0.5)
    for bad in (np.bool_(True), np.complex128(1j), np.ma.masked):
        with pytest.raises(TypeError, match="torque"):
            gg.motor.t2v(bad, 0.5)


# ---- bad input: clear exceptions, never a panic or a silent wrong answer -------------------


@pytest.mark.parametrize("fn", ["forward", "inverse"])
@pytest.mark.parametrize(
    "state, u, exc, match",
    [
        ([0, 0, np.nan, 0], [0, 0], gg.NonFiniteError, r"state\[2\]"),
        ([0, 0, 0, 0], [np.inf, 0], gg.NonFiniteError, r"\[0\]"),
        ([0, 0, 0], [0, 0], ValueError, "shape"),
        ([0, 0, 0, 0], [0, 0, 0], ValueError, "shape"),
        (np.zeros((3, 4, 1)), [0, 0], ValueError, "shape"),
        (np.zeros(4, dtype=np.float32), [0, 0], TypeError, "float64"),
        (np.zeros(4, dtype=np.int64), [0, 0], TypeError, "float64"),
        (np.asfortranarray(np.zeros((3, 4))), [0, 0], ValueError, "contiguous"),
        (np.zeros((3, 8))[:, ::2], [0, 0], ValueError, "contiguous"),
        ("abcd", [0, 0], TypeError, "state"),
        (np.zeros((3, 4)), np.zeros((2, 2)), ValueError, "batch sizes differ"),
    ],
)
def test_bad_arrays(fn, state, u, exc, match):
    with pytest.raises(exc, match=match):
        getattr(gg.dynamics, fn)(state, u)


def test_bad_options():
    with pytest.raises(gg.InvalidConfigError, match="model"):
        gg.dynamics.forward(np.zeros(4), [0, 0], model="exact")
    with pytest.raises(gg.InvalidConfigError) as info:
        gg.dynamics.forward(np.zeros(4), [0, 0], base={"omeg": [0, 0, 0]})
    assert info.value.field == "base.omeg"
    with pytest.raises(gg.NonFiniteError, match="base.acc"):
        gg.dynamics.forward(np.zeros(4), [0, 0], base={"acc": [0, np.nan, 0]})
    with pytest.raises(gg.NonFiniteError, match="friction"):
        gg.dynamics.inverse(np.zeros(4), [0, 0], friction=[np.nan, 0])
    with pytest.raises(TypeError, match="params"):
        gg.dynamics.forward(np.zeros(4), [0, 0], params=3)
    with pytest.raises(gg.InvalidConfigError, match="m_x"):
        gg.dynamics.forward(np.zeros(4), [0, 0], params={"m_x": 1})
    with pytest.raises(gg.InvalidConfigError, match="input"):
        gg.dynamics.simulate(np.zeros(4), np.zeros((3, 2)), input="current")
    with pytest.raises(gg.InvalidConfigError, match="dt"):
        gg.dynamics.simulate(np.zeros(4), np.zeros((3, 2)), dt=-1.0)
    with pytest.raises(gg.InvalidConfigError, match="current_model"):
        gg.dynamics.simulate(np.zeros(4), np.zeros((3, 2)), current_model="fast")
    with pytest.raises(gg.NonFiniteError, match=r"inputs\[1, 0\]"):
        gg.dynamics.simulate(np.zeros(4), np.array([[0.0, 0.0], [np.nan, 0.0]]))
    with pytest.raises(ValueError, match="K, 2"):
        gg.dynamics.simulate(np.zeros(4), np.zeros(2))


def test_inputs_are_not_modified(rng):
    x = random_states(rng, 4)
    x_copy = x.copy()
    gg.dynamics.forward(x, [0.1, 0.1])
    np.testing.assert_array_equal(x, x_copy)

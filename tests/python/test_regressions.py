"""One regression test per bug found in review, named after it."""

import numpy as np
import pytest

import gimbal_gym as gg


def test_params_json_array_is_not_positional_fields():
    with pytest.raises(gg.InvalidConfigError):
        gg.Params.from_json("[2, 3]")
    with pytest.raises(gg.InvalidConfigError, match="motor_yaw"):
        gg.Params.from_json('{"motor_yaw": [0.1, 0.1, 1, 0.001, 0]}')
    with pytest.raises(gg.InvalidConfigError, match="motor_yaw"):
        gg.Params.from_dict({"motor_yaw": (0.1, 0.1, 1, 0.001, 0)})


def test_huge_python_int_is_invalid_config_naming_the_field():
    with pytest.raises(gg.InvalidConfigError) as info:
        gg.Params.from_dict({"m_a": 10**400})
    assert info.value.field == "m_a"


def test_subnormal_motor_constant_is_rejected():
    with pytest.raises(gg.InvalidConfigError, match="motor_yaw.Kt"):
        gg.Params.from_dict({"motor_yaw": {"Kt": 1e-320, "Kb": 0.06, "R": 1.4, "L": 6e-4, "b": 0}})


def test_bools_inside_sequences_are_not_numbers():
    with pytest.raises(TypeError, match="bool"):
        gg.dynamics.forward([True, False, 0, 0], [0.0, 0.0])
    with pytest.raises(TypeError, match="bool"):
        gg.dynamics.forward([[0, 0, 0, 0]], [[True, 0.0]])


def test_energy_and_t2v_overflow_raise_instead_of_inf():
    with pytest.raises(gg.NonFiniteError):
        gg.dynamics.energy([0.0, 1e200, 0.0, 0.0])
    with pytest.raises(gg.NonFiniteError):
        gg.motor.t2v(1e308, 1e308)


def test_quasi_static_simulate_records_the_applied_acceleration():
    u = np.array([[1.0, 0.5], [-1.0, -0.5], [1.0, 0.5]])
    out = gg.dynamics.simulate(np.zeros(4), u, input="voltage", current_model="quasi_static", current0=[5.0, 5.0])
    p = gg.Params.default().to_dict()
    for k in range(3):
        x = out["state"][k]
        t = []
        for axis, m in ((0, p["motor_yaw"]), (1, p["motor_pitch"])):
            w = x[1] if axis == 0 else x[3]
            i = (u[k, axis] - m["Kb"] * w) / m["R"]
            t.append(m["Kt"] * i - m["b"] * w)
        qdd, _ = gg.dynamics.forward(x, t)
        np.testing.assert_allclose(out["qdd"][k], qdd, rtol=1e-9)

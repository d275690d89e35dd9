"""gg.Params: the paper's tables, dict/JSON round trips, validation errors that name the field."""

import json
import pickle
from pathlib import Path

import gimbal_gym as gg
import numpy as np
import pytest

# the fields of a parameter set, shared with tests/params.rs
KEYS = set(
    json.loads((Path(__file__).resolve().parents[1] / "fixtures" / "params_fields.json").read_text(encoding="utf-8"))
)


def test_defaults_are_the_paper_tables():
    d = gg.Params.default().to_dict()
    assert set(d) == KEYS
    assert d["m_a"] == 0.555 and d["m_m"] == 1.138
    assert d["r_Ga_a"] == pytest.approx([0, 0, 0.0575])
    assert d["r_Gm_m"] == pytest.approx([0, -0.0445, 0])
    assert d["r_m_a"] == pytest.approx([0, 0.0445, 0.0575])
    assert d["r_a_b"] == pytest.approx([0.031625, 0, -0.0575])
    assert d["J_m"][1][2] == -1.355e-4 and d["J_a"][0][2] == 2.505e-5
    assert d["motor_yaw"] == {"Kt": 0.0615, "Kb": 0.0616, "R": 1.42, "L": 0.67e-3, "b": 2.15e-5}
    assert d["motor_pitch"] == {"Kt": 0.036, "Kb": 0.0359, "R": 1.31, "L": 0.48e-3, "b": 10.45e-6}
    assert d["field_of_regard"] == pytest.approx([np.radians(45), np.radians(20)])
    assert gg.Params() == gg.Params.default()


def test_round_trips():
    p = gg.Params.default()
    assert gg.Params.from_dict(p.to_dict()) == p
    assert gg.Params.from_json(p.to_json()) == p
    assert json.loads(p.to_json()) == p.to_dict()
    assert pickle.loads(pickle.dumps(p)) == p
    q = p.replace(m_a=0.6)
    assert q.to_dict()["m_a"] == 0.6 and q != p


def test_numpy_values_and_partial_dicts():
    j = np.diag([0.003, 0.004, 0.005])
    p = gg.Params.from_dict({"J_m": j, "m_m": np.float64(1.2)})
    d = p.to_dict()
    assert d["J_m"] == j.tolist() and d["m_m"] == 1.2
    assert d["m_a"] == 0.555  # missing keys keep the paper's values


def test_ideal_zeroes_off_diagonals():
    d = gg.Params.default().ideal().to_dict()
    for name in ("J_a", "J_m"):
        j = np.array(d[name])
        assert np.all(j[~np.eye(3, dtype=bool)] == 0)
        assert np.allclose(np.diag(j), np.diag(gg.Params.default().to_dict()[name]))


@pytest.mark.parametrize(
    "bad, field",
    [
        ({"m_q": 1.0}, "m_q"),
        ({"m_a": -1.0}, "m_a"),
        ({"m_m": 0.0}, "m_m"),
        ({"g": float("nan")}, "g"),
        ({"J_a": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "J_a"),  # not symmetric
        ({"J_a": [[1, 0, 0], [0, -1, 0], [0, 0, 1]]}, "J_a"),  # not positive definite
        ({"J_m": [[0.001, 0, 0], [0, 0.001, 0], [0, 0, 0.003]]}, "J_m"),  # triangle inequality
        ({"motor_yaw": {"Kt": 1, "Kb": 1, "R": -1, "L": 1e-3, "b": 0}}, "motor_yaw.R"),
        ({"motor_pitch": {"Kt": 1, "Kb": 1, "R": 1, "L": 1e-3, "b": 0, "Q": 2}}, "motor_pitch.Q"),
        ({"r_m_a": [0, 0]}, "r_m_a"),
        ({"r_a_b": [0, float("inf"), 0]}, "r_a_b[1]"),
    ],
)
def test_invalid_values_name_the_field(bad, field):
    with pytest.raises(ValueError) as info:
        gg.Params.from_dict(bad)
    assert isinstance(info.value, (gg.InvalidConfigError, gg.NonFiniteError))
    assert info.value.field.startswith(field), (info.value.field, str(info.value))
    assert field.split(".")[0].split("[")[0] in str(info.value)


def test_type_errors():
    with pytest.raises(TypeError):
        gg.Params.from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        gg.Params.from_dict({"m_a": True})
    with pytest.raises(gg.InvalidConfigError):
        gg.Params.from_json("{not json")

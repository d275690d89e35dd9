"""The disturbed plant and domain randomization from Python (issue: disturbed plant)."""

import json
import pickle

import gimbal_gym as gg
import numpy as np
import pytest

PARAM_KEYS = set(gg.Params.default().to_dict())


def test_presets_and_json_round_trip():
    for name in gg.randomize.PRESETS:
        spec = gg.RandomizationSpec.preset(name)
        back = gg.RandomizationSpec.from_json(spec.to_json())
        assert back == spec
        assert gg.RandomizationSpec.from_dict(spec.to_dict()) == spec
        assert pickle.loads(pickle.dumps(spec)) == spec
        assert back.sample(3, 1, 2) == spec.sample(3, 1, 2)
    with pytest.raises(gg.InvalidConfigError, match="preset"):
        gg.RandomizationSpec.preset("extreme")


def test_sample_is_a_jsonable_plant_dict_and_counter_based():
    d = gg.randomize.sample("wide", seed=1, env_index=2, episode=3)
    assert PARAM_KEYS <= set(d) and {"disturbance", "base_motion", "sensors", "actuator", "options"} <= set(d)
    json.dumps(d)
    assert d == gg.randomize.sample(gg.RandomizationSpec.preset("wide"), 1, 2, 3)
    assert d != gg.randomize.sample("wide", 1, 2, 4)
    assert d != gg.randomize.sample("wide", 1, 3, 3)
    assert d != gg.randomize.sample("wide", 2, 2, 3)
    # the sampled Params keys are a valid gg.Params
    gg.Params.from_dict({k: d[k] for k in PARAM_KEYS})
    assert gg.randomize.sample("paper", 0)["disturbance"]["paper_scale"] == 1.0
    assert gg.randomize.sample(None, 0) == gg.randomize.sample("none", 5, 6, 7)


@pytest.mark.parametrize(
    "spec, field",
    [
        ({"params": {"mass_scale": {"dist": "normal", "mean": 1, "std": -0.1}}}, "params.mass_scale.std"),
        ({"params": {"cog_offset": {"dist": "uniform", "low": 0.01, "high": 0.0}}}, "params.cog_offset.low"),
        ({"sensors": {"gyro_nois": 0.1}}, "sensors.gyro_nois"),
        ({"disturbance": {"friction": "coulombic"}}, "disturbance.friction"),
    ],
)
def test_invalid_specs_raise_value_error_naming_the_field(spec, field):
    with pytest.raises(ValueError) as info:
        gg.RandomizationSpec.from_dict(spec)
    assert field in str(info.value)
    with pytest.raises(ValueError):
        gg.RandomizationSpec.from_json(json.dumps(spec))


def test_malformed_json():
    with pytest.raises(gg.InvalidConfigError):
        gg.RandomizationSpec.from_json('{"params": ')
    with pytest.raises(TypeError):
        gg.randomize.sample(3.5, 0)  # type: ignore[arg-type]


def test_paper_torques_formula_and_shapes(rng):
    x = rng.uniform(-1, 1, (50, 4))
    d = gg.disturbance.paper_torques(x)
    assert d.shape == (50, 2)
    p, pd, t, td = x.T
    t_da = (
        -0.08 * td
        - 0.01 * t
        - 0.02 * t**2
        - 0.2 * pd
        - 0.01 * p
        - 0.01 * t * p
        - 0.02 * t**3
        - 0.1 * t * p**2
        - 0.05 * p * t**2
        - 0.00045
    )
    t_dm = (
        -0.08 * td
        - 0.05 * t
        - 0.08 * t**2
        - 0.02 * pd
        - 0.01 * p
        - 0.02 * p**2
        - 0.03 * t * p
        - 0.02 * t * p**2
        - 0.02 * p * t**2
        - 0.00045
    )
    np.testing.assert_allclose(d, np.stack([t_da, t_dm], axis=1), rtol=1e-13, atol=1e-16)
    assert gg.disturbance.paper_torques(x[0]).shape == (2,)
    with pytest.raises(gg.NonFiniteError):
        gg.disturbance.paper_torques([0, np.nan, 0, 0])


def ideal_plant(**changes):
    plant = gg.randomize.sample("none", 0)
    plant.update({k: v for k, v in gg.Params.default().ideal().to_dict().items()})
    plant["actuator"]["actuation"] = "ideal_torque"
    plant["sensors"] = {
        "encoder_resolution": [0, 0],
        "gyro_noise": 0,
        "gyro_bias": [0, 0, 0],
        "gyro_cutoff_hz": 0,
        "accel_window": 1,
    }
    for k, v in changes.items():
        plant[k] = v
    return gg.Plant(plant=plant)


def test_plant_signals_and_residual_on_ideal_plant():
    plant = ideal_plant()
    s = plant.reset([0.1, 0.2, 0.0, -0.1])
    assert s["t"] == 0.0
    for k in range(200):
        s = plant.step([0.02 * np.sin(0.01 * k), 0.01])
        np.testing.assert_allclose(s["delta_u_true"], 0.0, atol=1e-12)
    assert set(s) >= {
        "state",
        "qdd",
        "current",
        "voltage",
        "torque",
        "disturbance",
        "measured",
        "base",
        "delta_u_true",
        "delta_u_measured",
        "reactions",
    }
    assert s["t"] == pytest.approx(0.2)


def test_plant_known_torque_residual():
    plant = ideal_plant(disturbance={"constant": [0.01, -0.02]})
    plant.reset()
    s = plant.run(np.tile([0.0, 0.01], (100, 1)))
    np.testing.assert_allclose(s["delta_u_true"], np.tile([0.01, -0.02], (100, 1)), atol=1e-12)
    assert s["state"].shape == (100, 4)


def test_paper_plant_falls_short_open_loop():
    """Sec. III-B with numbers: ideal-inverse torques of 5°@1 Hz, open loop, `paper` plant."""
    plant = gg.Plant(spec="paper")
    amp, w, dt = np.radians(5), 2 * np.pi, 1e-3
    t = np.arange(3000) * dt
    ref = np.stack(
        [amp * np.sin(w * t), amp * w * np.cos(w * t), amp * np.cos(w * t), -amp * w * np.sin(w * t)], axis=1
    )
    qdd = np.stack([-amp * w * w * np.sin(w * t), -amp * w * w * np.cos(w * t)], axis=1)
    u, _ = gg.dynamics.inverse(ref, qdd, params=gg.Params.default().ideal())
    plant.reset(ref[0])
    out = plant.run(u)
    az = out["state"][1000:, 0]
    assert (az.max() - az.min()) / 2 < 0.5 * amp  # falls far short of the 5° amplitude
    assert abs(np.degrees(az.mean())) > 0.5  # and does not oscillate around zero


def test_plant_errors_and_resampling():
    plant = gg.Plant(spec="wide", seed=4)
    c0 = plant.config
    plant.reset(episode=1)
    assert plant.config != c0 and plant.episode == 1
    plant.reset(episode=0)
    assert plant.config == c0
    with pytest.raises(gg.NonFiniteError):
        plant.step([np.nan, 0.0])
    with pytest.raises(ValueError):
        plant.step([0.0, 0.0, 0.0])
    with pytest.raises(gg.InvalidConfigError, match="m_a"):
        gg.Plant(params={"m_a": -1})
    with pytest.raises(gg.InvalidConfigError):
        gg.Plant(plant={"sensors": {"gyro_cutoff_hz": 900.0}})
    p = gg.Plant(params=gg.Params.default().replace(m_a=0.6))
    assert p.config["m_a"] == 0.6


def test_saturation_and_limits():
    plant = gg.Plant()
    plant.reset()
    s = plant.step([5.0, 5.0])  # far above Kt * 15 A
    assert all(s["saturated"])
    np.testing.assert_allclose(s["torque"], [0.0615 * 15, 0.036 * 15])
    for _ in range(50):
        s = plant.step([5.0, 5.0])
    assert np.all(np.abs(s["current"]) <= 15.0 + 1e-9)
    assert np.all(np.abs(s["voltage"]) <= 24.0)

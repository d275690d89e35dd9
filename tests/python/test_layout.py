"""The layouts listed once in the core and read by Python: the observation tables of the
environments' docstrings match the core's layout data (`gimbal_gym._core.observation_layout`,
src/task/observation.rs), and the batch's arrays and info keys match its field table
(`_core.BATCH_FIELDS`, src/batch/fields.rs)."""

import re

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym._core import OBS_BOUND, observation_layout
from gimbal_gym._task import task_config
from gimbal_gym.envs import CompensationEnv, StabilizationEnv, TrackingEnv

TABLE_ROW = re.compile(r"^\s*\|\s*(\d+)(?:-(\d+))?\s*\|(.*)\|(.*)\|\s*$")
BOX = re.compile(r"`Box\(-10, 10, \((\d+),\), float32\)` \((\d+) with `privileged=True`\)")


def observation_section(doc: str) -> str:
    return doc.split("## Observation Space", 1)[1].split("\n    ## ", 1)[0]


def table(doc: str) -> list[tuple[int, int, str, str]]:
    """`(first index, size, observation, unit)` of each row of the observation table."""
    rows = []
    for line in observation_section(doc).splitlines():
        m = TABLE_ROW.match(line)
        if m:
            first, last = int(m[1]), int(m[2] or m[1])
            rows.append((first, last - first + 1, m[3].strip(), m[4].strip()))
    return rows


def layout_rows(fields) -> list[tuple[int, int, str, str]]:
    rows, i = [], 0
    for _, size, unit, description in fields:
        rows.append((i, size, description, unit))
        i += size
    return rows


def privileged_row(start: int) -> tuple[int, int, str, str]:
    """The privileged blocks as the docstrings write them: one row, each block's description with
    its size and unit in parentheses."""
    parts = []
    for _, size, unit, description in observation_layout("compensation", True)[
        len(observation_layout("compensation")) :
    ]:
        extra = ([str(size)] if size > 1 else []) + ([unit] if unit != "1" else [])
        parts.append(description + (f" ({', '.join(extra)})" if extra else ""))
    total = sum(f[1] for f in observation_layout("compensation", True)) - start
    return (start, total, "privileged: " + ", ".join(parts), "")


@pytest.mark.parametrize(("cls", "task"), [(CompensationEnv, "compensation"), (StabilizationEnv, "stabilization")])
def test_docstring_tables_match_the_layout(cls, task):
    rows = table(cls.__doc__)
    assert rows, f"{cls.__name__} has no observation table"
    fields = observation_layout(task)
    base = [r for r in rows if not r[2].startswith("privileged:")]
    assert base == layout_rows(fields)
    extra = [r for r in rows if r[2].startswith("privileged:")]
    dim = sum(f[1] for f in fields)
    if task == "compensation":
        assert extra, "the Compensation table documents the privileged entries"
    for r in extra:
        assert r == privileged_row(dim)


@pytest.mark.parametrize(
    ("cls", "task"), [(CompensationEnv, "compensation"), (TrackingEnv, "tracking"), (StabilizationEnv, "stabilization")]
)
def test_documented_sizes_match_the_layout_and_the_env(cls, task):
    m = BOX.search(observation_section(cls.__doc__))
    assert m, f"{cls.__name__} documents its observation space"
    assert OBS_BOUND == 10.0  # the bound of the documented Box(-10, 10, ...)
    dims = [sum(f[1] for f in observation_layout(task, p)) for p in (False, True)]
    assert [int(m[1]), int(m[2])] == dims
    for privileged, dim in zip((False, True), dims):
        env = gym.make(f"gimbal_gym/{cls.__name__.removesuffix('Env')}-v0", privileged=privileged)
        assert env.observation_space.shape == (dim,)
        env.close()


def test_tracking_is_compensation_without_u_d():
    comp = observation_layout("compensation")
    assert observation_layout("tracking") == [f for f in comp if f[0] != "u_d"]
    m = re.search(r"without\s+`u_d` \(indices (\d+)-(\d+) are the previous action\)", TrackingEnv.__doc__)
    assert m
    rows = layout_rows(observation_layout("tracking"))
    assert rows[-1][2] == "previous action" and (rows[-1][0], rows[-1][1]) == (int(m[1]), int(m[2]) - int(m[1]) + 1)


def test_unknown_task_is_named():
    with pytest.raises(ValueError, match="balancing"):
        observation_layout("balancing")


def test_batch_arrays_are_the_field_table():
    """Every output field of the batch's table (src/batch/fields.rs) is a Batch attribute of its
    dtype and shape, and the step infos' keys are the table's, in its order."""
    from gimbal_gym import _core

    b = _core.Batch(task_config("compensation"), 3)
    names = [f[0] for f in _core.BATCH_FIELDS]
    assert len(names) == len(set(names)) == len([f for f in _core.FIELDS if not f["query"]])
    for name, dtype, shape, doc in _core.BATCH_FIELDS:
        a = getattr(b, name)
        assert a.dtype == np.dtype(dtype), name
        assert a.shape == eval(shape, {"num_envs": 3, "obs_dim": b.obs_dim, "k": None}), name
        assert a.flags.c_contiguous and doc
    assert _core.INFO_KEYS == tuple(k for k, _, _ in _core.INFO_SOURCES)
    env = gym.make("gimbal_gym/Compensation-v0")
    env.reset(seed=0)
    info = env.step(np.zeros(2, np.float32))[4]
    assert tuple(info) == _core.INFO_KEYS
    assert isinstance(info["reward_tracking"], float) and isinstance(info["diverged"], bool)
    assert info["state"].shape == (4,)


def test_one_unit_of_each_checkable_observation_is_what_the_layout_says():
    # (a physics review: rates and the tracking error were listed by the factor that multiplies
    # them, "0.1 rad/s" for an entry of 0.1 w, while the privileged entries gave the unit; the
    # layout's `unit` is what one unit of the observation is, checked here where the quantity
    # can be read beside the observation)
    si = {"1": 1.0, "rad": 1.0, "0.1 rad": 0.1, "0.1 N m": 0.1, "cm": 0.01, "10 rad/s": 10.0, "1000 rad/s^2": 1000.0}
    fields = observation_layout("compensation", True)
    start, unit = {}, {}
    i = 0
    for name, size, u, _ in fields:
        start[name], unit[name] = slice(i, i + size), si[u] if u in si else None
        i += size
    env = gym.make("gimbal_gym/Compensation-v0", privileged=True, randomization="wide")
    obs, _ = env.reset(seed=4)
    for _ in range(30):
        obs, *_ = env.step(env.action_space.sample())
    names = list(env.unwrapped.plant_param_names)
    p = dict(zip(names, env.unwrapped.reset_info()["plant_params"]))
    nominal = gg.Params.default().to_dict()
    quantities = {
        "tracking_error": obs[start["reference_position"]] - obs[start["encoder_angles"]],
        "coulomb_friction": np.array([p["friction_yaw_coulomb"], p["friction_pitch_coulomb"]]),
        "gm_offset": np.array([p[f"r_Gm_m_{c}"] for c in "xyz"]) - np.array(nominal["r_Gm_m"]),
        "mass_scales": np.array([p["m_a"] / nominal["m_a"], p["m_m"] / nominal["m_m"]]) - 1.0,
    }
    # the reference's derivatives, of a fixed reference evaluated at the observation's time
    ref = {"azimuth": gg.reference.sine(0.05, 2.0), "elevation": gg.reference.cosine(0.03, 3.0)}
    env = gym.make("gimbal_gym/Compensation-v0", reference={"fixed": ref})
    obs_ref, _ = env.reset(seed=4)
    for _ in range(39):
        obs_ref, *_ = env.step(np.zeros(2, np.float32))
    at = [gg.reference.evaluate(ref[a], np.array([0.039])) for a in ("azimuth", "elevation")]
    checked = [(obs, quantities)]
    checked.append(
        (
            obs_ref,
            {
                "reference_position": np.array([at[0][0][0], at[1][0][0]]),
                "reference_velocity": np.array([at[0][1][0], at[1][1][0]]),
                "reference_acceleration": np.array([at[0][2][0], at[1][2][0]]),
            },
        )
    )
    for o, qs in checked:
        for name, q in qs.items():
            assert unit[name] is not None, name
            np.testing.assert_allclose(o[start[name]] * unit[name], q, rtol=1e-5, atol=1e-7, err_msg=name)

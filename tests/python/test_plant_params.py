"""The plant parameters as arrays (docs/OUTPUTS.md): every env's reset infos carry
``plant_params`` (float64, one column per ``plant_param_names``), read from the sampled plant;
``reset(options={"plant_params": P})`` sets chosen entries per env (NaN: as sampled), the reset
infos report exactly what was set, NaN entries equal an unset reset bitwise, invalid values are
refused naming the env and the parameter with no env reset; the single env and the vector env
agree (sub-env ``i`` is the single env seeded ``seed + i``)."""

from __future__ import annotations

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym._core import PLANT_PARAM_NAMES, PLANT_PARAMS, InvalidConfigError
from hypothesis import given, settings
from hypothesis import strategies as st

ENV = "gimbal_gym/Compensation-v0"
K = len(PLANT_PARAM_NAMES)
COL = {name: k for k, name in enumerate(PLANT_PARAM_NAMES)}


def vec(n=4, **kw):
    return gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", randomization="wide", **kw)


def rollout(env, steps=6, seed=None, options=None):
    """The observations and reset infos of a reset and a few steps with fixed actions."""
    obs, info = env.reset(seed=seed, options=options)
    out = [obs.copy()]
    for k in range(steps):
        out.append(env.step(np.full((env.num_envs, 2), 0.2 * np.sin(k)))[0].copy())
    return np.stack(out), info


def test_every_env_reports_its_sampled_plant():
    env = vec(3)
    _, info = env.reset(seed=7)
    p = info["plant_params"]
    assert p.dtype == np.float64 and p.shape == (3, K) and info["_plant_params"].all()
    assert env.unwrapped.plant_param_names == PLANT_PARAM_NAMES == tuple(n for n, _, _ in PLANT_PARAMS)
    assert len(set(PLANT_PARAM_NAMES)) == K and all(unit and doc for _, unit, doc in PLANT_PARAMS)
    for i in range(3):
        plant = env.unwrapped.plant(i)  # the sampled plant's dict: an independent reading
        friction = plant["disturbance"]["friction"]
        cable = plant["disturbance"]["cable"]
        want = {
            "m_a": plant["m_a"],
            "m_m": plant["m_m"],
            "r_Gm_m_y": plant["r_Gm_m"][1],
            "J_a_xy": plant["J_a"][0][1],
            "J_m_zz": plant["J_m"][2][2],
            "motor_pitch_R": plant["motor_pitch"]["R"],
            "paper_scale": plant["disturbance"]["paper_scale"],
            "friction_yaw_coulomb": friction["yaw"]["coulomb"],
            "friction_pitch_stiction": friction["pitch"]["stiction"],
            "cable_pitch_neutral": cable["pitch"]["neutral"],
            "base_roll": plant["base_motion"]["euler321"][2],
            "base_rate_rms_q": plant["base_motion"]["rate"]["rms"][1],
            "gyro_bias_z": plant["sensors"]["gyro_bias"][2],
        }
        for name, v in want.items():
            assert p[i, COL[name]] == v, name
        # the wide preset's friction is the static curve: no LuGre bristles
        assert np.isnan(p[i, COL["friction_yaw_sigma0"]]) and not np.isnan(p[i, COL["friction_yaw_coulomb"]])
        assert np.isnan(p[i]).sum() == 4
    # the paper preset has no friction, cable or band-limited base: those read NaN
    _, info = gym.make(ENV).reset(seed=0)
    q = info["plant_params"]
    assert q.shape == (K,) and q[COL["paper_scale"]] == 1.0
    assert all(np.isnan(q[COL[n]]) == n.startswith(("friction_", "cable_", "base_rate", "base_acc")) for n in COL)


def test_set_entries_are_reported_exactly_and_nan_is_the_unset_reset():
    env, ref = vec(), vec()
    base_obs, base_info = rollout(ref, seed=11)
    # all NaN: bitwise the reset without the option
    obs, info = rollout(env, seed=11, options={"plant_params": np.full((4, K), np.nan)})
    np.testing.assert_array_equal(obs, base_obs)
    np.testing.assert_array_equal(info["plant_params"], base_info["plant_params"])
    # the whole array read back: the same plants, bitwise
    obs, info = rollout(env, seed=11, options={"plant_params": base_info["plant_params"]})
    np.testing.assert_array_equal(obs, base_obs)
    np.testing.assert_array_equal(info["plant_params"], base_info["plant_params"])
    # chosen entries per env
    P = np.full((4, K), np.nan)
    P[:, COL["m_m"]] = [0.9, 1.0, 1.2, 1.4]
    P[1, COL["friction_yaw_coulomb"]] = 0.004
    P[2, COL["J_a_xy"]] = -2e-5
    P[3, COL["gyro_noise"]] = 5e-4
    obs, info = rollout(env, seed=11, options={"plant_params": P})
    got = info["plant_params"]
    set_ = ~np.isnan(P)
    np.testing.assert_array_equal(got[set_], P[set_])
    np.testing.assert_array_equal(
        got[~set_ & ~np.isnan(base_info["plant_params"])],
        base_info["plant_params"][~set_ & ~np.isnan(base_info["plant_params"])],
    )
    assert env.unwrapped.plant(2)["J_a"][1][0] == -2e-5  # symmetric
    assert not np.array_equal(obs[1:], base_obs[1:])  # the heavier payload moves differently
    # (K,) sets every env
    _, info = env.reset(seed=11, options={"plant_params": P[3]})
    np.testing.assert_array_equal(info["plant_params"][:, COL["m_m"]], [1.4] * 4)


def test_the_single_env_is_sub_env_i_with_its_row():
    env = vec(3)
    P = np.full((3, K), np.nan)
    P[:, COL["m_a"]] = [0.5, 0.6, 0.7]
    P[:, COL["cable_yaw_stiffness"]] = [0.0, 0.02, 0.04]
    vobs, vinfo = env.reset(seed=20, options={"plant_params": P})
    for i in range(3):
        single = gym.make(ENV, randomization="wide")
        obs, info = single.reset(seed=20 + i, options={"plant_params": P[i]})
        np.testing.assert_array_equal(obs, vobs[i])
        np.testing.assert_array_equal(info["plant_params"], vinfo["plant_params"][i])
        assert single.unwrapped.plant_param_names == PLANT_PARAM_NAMES


def test_masked_resets_and_autoresets_report_the_envs_that_reset():
    env = vec(3, episode_steps=3, autoreset_mode="same_step")
    _, info = env.reset(seed=1)
    first = info["plant_params"].copy()
    mask = np.array([False, True, False])
    P = np.full((3, K), np.nan)
    P[:, COL["m_a"]] = 0.8  # the rows of envs the mask leaves alone are ignored
    _, info = env.reset(options={"reset_mask": mask, "plant_params": P})
    np.testing.assert_array_equal(info["_plant_params"], mask)
    assert info["plant_params"][1, COL["m_a"]] == 0.8 and not info["plant_params"][[0, 2]].any()
    assert env.unwrapped.plant(0)["m_a"] == first[0, COL["m_a"]]
    for _ in range(3):
        _, _, _, truncated, info = env.step(np.zeros((3, 2)))
    # envs 0 and 2 ended and reset in this step: their new plants in the reset infos
    np.testing.assert_array_equal(info["_plant_params"], truncated)
    for i in np.flatnonzero(truncated):
        assert info["plant_params"][i, COL["m_a"]] == env.unwrapped.plant(i)["m_a"] != first[i, COL["m_a"]]


@pytest.mark.parametrize(
    ("name", "value", "why"),
    [
        ("m_a", -1.0, "factor"),
        ("m_a", 1e5, "factor"),
        ("motor_yaw_R", 0.0, "factor"),
        ("friction_yaw_coulomb", -0.1, ">= 0"),
        ("friction_pitch_stribeck_velocity", 0.0, "> 0"),
        ("cable_yaw_transition", -1.0, "> 0"),
        ("cable_yaw_transition", 2.2e-309, ">= 1e-9 rad"),  # (a subnormal: the state's rate overflowed)
        ("r_Ga_a_z", 2e3, "within"),
        ("J_m_xx", 1e-7, "invalid"),
        ("gyro_noise", 200.0, "rad/s"),
        ("base_rate_rms_p", np.inf, "finite"),
    ],
)
def test_bad_values_name_the_env_and_the_parameter_and_reset_nothing(name, value, why):
    env = vec(3)
    obs0, _ = env.reset(seed=2)
    keys = env.unwrapped._batch.query("episode_key").copy()
    P = np.full((3, K), np.nan)
    P[2, COL[name]] = value
    with pytest.raises(InvalidConfigError, match=f"env 2, `{name}` = .*{why}") as e:
        env.reset(seed=9, options={"plant_params": P})
    assert e.value.field == "plant_params"
    np.testing.assert_array_equal(env.unwrapped._batch.query("episode_key"), keys)  # no env reset
    np.testing.assert_array_equal(env.unwrapped._batch.obs, obs0)


def test_parts_a_plant_lacks_and_bad_shapes():
    env = gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point")  # paper: no friction
    P = np.full((2, K), np.nan)
    P[0, COL["friction_yaw_coulomb"]] = 0.01
    with pytest.raises(InvalidConfigError, match="env 0, `friction_yaw_coulomb` = 0.01: this plant has no friction"):
        env.reset(seed=0, options={"plant_params": P})
    with pytest.raises(ValueError, match=rf"must have shape \(2, {K}\)"):
        env.reset(seed=0, options={"plant_params": np.zeros((3, K))})
    with pytest.raises(TypeError, match="array of numbers"):
        env.reset(seed=0, options={"plant_params": [["a"] * K] * 2})
    with pytest.raises(ValueError, match=rf"must have shape \({K},\)"):
        gym.make(ENV).reset(seed=0, options={"plant_params": np.zeros(K + 1)})


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, K - 1), st.floats(allow_nan=True, allow_infinity=True, width=64)), max_size=4))
def test_any_values_are_set_exactly_or_refused_whole(entries):
    """Fuzzed values: the reset either reports exactly what was set, with finite observations, or
    raises InvalidConfigError naming the env and a parameter, with nothing reset."""
    env = gg.envs.CompensationEnv(randomization="wide")
    env.reset(seed=3)
    key = env.reset_info()["episode_key"].copy()
    p = np.full(K, np.nan)
    for k, v in entries:
        p[k] = v
    try:
        obs, info = env.reset(seed=4, options={"plant_params": p})
    except InvalidConfigError as e:
        assert "env 0, `" in str(e) and e.field == "plant_params"
        np.testing.assert_array_equal(env.reset_info()["episode_key"], key)
        return
    given_ = ~np.isnan(p)
    np.testing.assert_array_equal(info["plant_params"][given_], p[given_])
    assert np.isfinite(obs).all()
    for _ in range(3):
        obs, _, _, truncated, _ = env.step(np.zeros(2, np.float32))
        assert np.isfinite(obs).all()
        if truncated:  # (a plant that diverges ends its episode)
            break


def test_a_value_in_bounds_whose_plant_overflows_at_the_start_is_refused_naming_it():
    """A regression of the fuzzed test above: a cable stiffness of 6.8e306 N m/rad passes its
    bound (>= 0) but its torque overflows the first accelerations; the reset is refused as an
    invalid option naming the value, and the env keeps its episode."""
    env = gg.envs.CompensationEnv(randomization="wide")
    env.reset(seed=3)
    key = env.reset_info()["episode_key"].copy()
    p = np.full(K, np.nan)
    p[COL["cable_pitch_stiffness"]] = 6.765546579781431e306
    with pytest.raises(
        InvalidConfigError, match=r"env 0, `cable_pitch_stiffness` = 6.765546579781431e306: .*not finite at the start"
    ):
        env.reset(seed=4, options={"plant_params": p})
    np.testing.assert_array_equal(env.reset_info()["episode_key"], key)


def test_options_given_per_env_stack_as_one_reset():
    """SB3's per-env ``set_options`` dicts (the SB3 adapter's reset): one vector reset's option,
    NaN rows for the envs without it."""
    from gimbal_gym._outputs import stack_reset_options

    row = np.full(K, np.nan)
    row[COL["m_m"]] = 1.25
    with pytest.raises(ValueError, match="unknown reset option 'other'"):  # (as a single env's reset)
        stack_reset_options([{}, {"plant_params": row, "other": 1}, None], 3)
    got = stack_reset_options([{}, {"plant_params": row}, None], 3)
    assert list(got) == ["plant_params"] and got["plant_params"].shape == (3, K)
    np.testing.assert_array_equal(got["plant_params"][1], row)
    assert np.isnan(got["plant_params"][[0, 2]]).all()
    assert stack_reset_options([{}, None], 2) == {}
    with pytest.raises(ValueError, match="options of env 0: 'plant_params' must have"):
        stack_reset_options([{"plant_params": [1.0]}], 1)
    env = vec(3)
    _, info = env.reset(seed=1, options=got)
    assert info["plant_params"][1, COL["m_m"]] == 1.25


def test_through_the_server():
    """The remote env's reset infos and option are the in-process ones; a bad value is the
    server's INVALID_ARGUMENT naming the env and the parameter, with the world unchanged."""
    pytest.importorskip("grpc")
    pytest.importorskip("dm_env_rpc")
    from gimbal_gym import remote
    from gimbal_gym._core import Server

    server = Server("127.0.0.1", 0, max_worlds=2, max_envs=16)
    try:
        kw = dict(randomization="wide", episode_steps=4)
        far = remote.make_vec(server.address, ENV, 3, **kw)
        near = vec(3, episode_steps=4)
        assert far.plant_param_names == PLANT_PARAM_NAMES
        P = np.full((3, K), np.nan)
        P[:, COL["m_m"]] = [1.0, 1.1, 1.3]
        P[0, COL["cable_pitch_stiffness"]] = 0.03
        for options in (None, {"plant_params": P}, {"plant_params": P[1]}):
            (o1, i1), (o2, i2) = far.reset(seed=6, options=options), near.reset(seed=6, options=options)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(i1["plant_params"], i2["plant_params"])
            np.testing.assert_array_equal(i1["_plant_params"], i2["_plant_params"])
            for _ in range(5):  # an autoreset: the new plants come over the wire with the step
                r1, r2 = far.step(np.full((3, 2), 0.1)), near.step(np.full((3, 2), 0.1))
                np.testing.assert_array_equal(r1[0], r2[0])
                assert ("plant_params" in r1[4]) == ("plant_params" in r2[4])
                if "plant_params" in r2[4]:
                    np.testing.assert_array_equal(r1[4]["plant_params"], r2[4]["plant_params"])
        bad = P.copy()
        bad[1, COL["m_m"]] = -1.0
        with pytest.raises(remote.RemoteError, match="env 1, `m_m` = -1") as e:
            far.reset(seed=6, options={"plant_params": bad})
        assert e.value.code == "INVALID_ARGUMENT"
        o1, _ = far.reset(options={"reset_mask": np.array([True, False, False])})  # the stream goes on
        o2, _ = near.reset(options={"reset_mask": np.array([True, False, False])})
        np.testing.assert_array_equal(o1, o2)
        far.close()
    finally:
        server.stop()


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_reset_info_keys_choose_the_reset_infos_and_nothing_else(mode):
    """``reset_info_keys`` keeps only the named reset infos, in the reset and in the autoreset
    rows of the step infos (single and vector env alike), and changes no rollout; an unknown
    name or a bare string is refused naming the argument."""
    kw = dict(episode_steps=3, autoreset_mode=mode)
    full, only = vec(3, **kw), vec(3, reset_info_keys=["episode_key"], **kw)
    (o1, i1), (o2, i2) = full.reset(seed=2), only.reset(seed=2)
    np.testing.assert_array_equal(o1, o2)
    assert "plant_params" in i1 and "plant_params" not in i2 and "_plant_params" not in i2
    np.testing.assert_array_equal(i1["episode_key"], i2["episode_key"])
    for k in range(4):
        r1, r2 = full.step(np.full((3, 2), 0.1 * k)), only.step(np.full((3, 2), 0.1 * k))
        for a, b in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(a, b)
        assert "plant_params" not in r2[4]
        assert set(r1[4]) - set(r2[4]) <= {"plant_params", "_plant_params"}
    single = gym.make(ENV, randomization="wide", reset_info_keys=["plant_params"])
    _, info = single.reset(seed=2)
    assert set(info) == {"plant_params"}
    np.testing.assert_array_equal(info["plant_params"], i1["plant_params"][0])
    assert set(gym.make(ENV, reset_info_keys=[]).reset(seed=0)[1]) == set()
    # the per-env reset infos (SB3's adapter and tianshou read them) keep to the same keys
    assert "plant_params" not in only.unwrapped.reset_info(1, info_plant=False)
    assert set(single.unwrapped.reset_info()) == {"plant", "reference", "plant_params"}
    with pytest.raises(ValueError, match="reset_info_keys: unknown reset info 'plant'"):
        vec(2, reset_info_keys=["episode_key", "plant"])
    with pytest.raises(TypeError, match="reset_info_keys must be None or a sequence"):
        gym.make(ENV, reset_info_keys="episode_key")

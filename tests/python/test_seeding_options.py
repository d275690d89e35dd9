"""Seeding and reset options as gymnasium defines them, in the single, vector, asynchronous and
remote envs (docs/ARCHITECTURE.md §5): a reset without a seed goes on with the envs seeded
before, also after a masked first reset; ``np_random_seed`` reproduces an unseeded run; reset
options that are no dict, or misspelt, are refused with their name; configuration numbers that
are not finite, actions that are complex, are refused naming them."""

import math

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym import remote

ENV = "gimbal_gym/Compensation-v0"
N = 3


def keys(info):
    return info["episode_key"].view(np.uint64).tolist()


def vector_envs(loopback_server=None):
    """The vector envs that take ``reset(seed=..., options={"reset_mask": ...})``."""
    yield "vector", gym.make_vec(ENV, num_envs=N, vectorization_mode="vector_entry_point", episode_steps=20)
    if loopback_server is not None:
        yield "remote", remote.make_vec(loopback_server.address, ENV, N, episode_steps=20)


def test_a_reset_without_a_seed_goes_on_with_the_envs_a_masked_first_reset_seeded(loopback_server):
    for name, v in vector_envs(loopback_server):
        _, info = v.reset(seed=3, options={"reset_mask": np.array([True, False, False])})
        assert keys(info)[0] == [3, 0], name
        _, info = v.reset(options={"reset_mask": np.array([True, True, False])})
        k = keys(info)
        assert k[0] == [3, 1], name  # env 0 goes on with its own stream, as a single env does
        assert k[1][1] == 0 and k[1][0] != 3, name  # env 1, never seeded, draws a seed of its own
        _, info = v.reset()
        k2 = keys(info)
        assert k2[0] == [3, 2] and k2[1] == [k[1][0], 1] and k2[2][1] == 0, name
        v.close()
    # the single env's sequence, the reference
    e = gym.make(ENV, episode_steps=20)
    assert [keys(e.reset(seed=3)[1]), keys(e.reset()[1]), keys(e.reset()[1])] == [[3, 0], [3, 1], [3, 2]]


def test_an_asynchronous_reset_goes_on_with_the_envs_seeded_before():
    v = gg.vector.CompensationVectorEnv(num_envs=N, batch_size=N, episode_steps=20)
    v.reset(seed=7, options={"reset_mask": np.array([False, True, False])})
    v.async_reset()
    *_, info, ids = v.recv()
    by_env = dict(zip(ids.tolist(), keys(info)))
    assert by_env[1] == [8, 1]  # (sub-env 1 of seed 7)
    assert by_env[0][1] == 0 and by_env[2][1] == 0 and by_env[0][0] != 8
    v.close()


def test_np_random_seed_is_the_seed_that_reproduces_an_unseeded_run():
    e = gym.make(ENV, episode_steps=20)
    obs, info = e.reset()
    seed = e.unwrapped.np_random_seed
    assert keys(info) == [seed, 0]
    obs2, info2 = gym.make(ENV, episode_steps=20).reset(seed=seed)
    assert np.array_equal(obs, obs2) and keys(info2) == [seed, 0]
    v = gym.make_vec(ENV, num_envs=N, vectorization_mode="vector_entry_point")
    _, info = v.reset()
    seed = v.unwrapped.np_random_seed
    assert keys(info) == [[(seed + i) % 2**64, 0] for i in range(N)]


@pytest.mark.parametrize("options", ["plant_params", 5, [1, 2]])
def test_reset_options_that_are_no_dict_are_refused(options, loopback_server):
    e = gym.make(ENV)
    e.reset(seed=0)
    with pytest.raises(TypeError, match="options must be a dict"):
        e.reset(options=options)
    for _name, v in vector_envs(loopback_server):
        v.reset(seed=0)
        with pytest.raises(TypeError, match="options must be a dict"):
            v.reset(options=options)
        v.close()


def test_a_misspelt_reset_option_is_refused_naming_it_and_the_reset_is_not_done(loopback_server):
    e = gym.make(ENV)
    obs, _ = e.reset(seed=0)
    with pytest.raises(ValueError, match="'plant_param'.*'plant_params'"):
        e.reset(options={"plant_param": np.full(66, np.nan)})
    with pytest.raises(ValueError, match="reset option 'reset_mask'"):  # (a vector env's option)
        e.reset(options={"reset_mask": np.array([True])})
    assert np.array_equal(e.step(np.zeros(2))[0], _stepped_once(0))
    for _name, v in vector_envs(loopback_server):
        v.reset(seed=0)
        with pytest.raises(ValueError, match="'reset_masks'"):
            v.reset(options={"reset_masks": np.ones(N, dtype=bool)})
        v.close()


def _stepped_once(seed):
    e = gym.make(ENV)
    e.reset(seed=seed)
    return e.step(np.zeros(2))[0]


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"action_scale": [math.nan, 1.0]}, "action_scale[0]"),
        ({"action_scale": np.array([1.0, np.inf])}, "action_scale[1]"),
        ({"episode_steps": np.array(np.nan)}, "episode_steps"),  # (a 0-d array)
        ({"episode_steps": math.inf}, "episode_steps"),
        (
            {"randomization": {"preset": "paper", "m_m": {"dist": "uniform", "low": math.nan, "high": 1}}},
            "randomization.m_m.low",
        ),
    ],
)
def test_a_configuration_number_that_is_not_finite_is_refused_naming_it(kwargs, field):
    with pytest.raises(gg.InvalidConfigError, match="must be finite") as e:
        gym.make(ENV, **kwargs)
    assert e.value.field == field


def test_a_configuration_value_of_the_wrong_kind_is_said_in_words():
    with pytest.raises(gg.InvalidConfigError) as e:
        gym.make(ENV, episode_steps=-3)
    assert e.value.field == "episode_steps"
    assert str(e.value).endswith("expected a non-negative integer")  # (no JSON text position)
    assert np.array_equal(gym.make(ENV, action_scale=np.array([1.0, 0.5])).unwrapped.action_scale, [1.0, 0.5])
    short = gym.make(ENV, episode_steps=np.array(3))  # (a 0-d array)
    short.reset(seed=0)
    assert [short.step(np.zeros(2))[3] for _ in range(3)] == [False, False, True]
    with pytest.raises(gg.InvalidConfigError, match="`action_scale`: has more elements than it takes"):
        gym.make(ENV, action_scale=[1.0, 2.0, 3.0])


def test_a_complex_action_is_refused_and_the_env_is_as_it_was():
    e = gym.make(ENV)
    e.reset(seed=0)
    with pytest.raises(TypeError, match="action must be real numbers"):
        e.step([0.5 + 3j, -0.2])
    with pytest.raises(gg.NonFiniteError, match=r"in action\[1\]") as err:  # (the action's own shape)
        e.step(np.array([0.0, np.nan]))
    assert err.value.field == "action[1]"
    assert np.array_equal(e.step(np.zeros(2))[0], _stepped_once(0))
    v = gym.make_vec(ENV, num_envs=N, vectorization_mode="vector_entry_point")
    v.reset(seed=0)
    with pytest.raises(TypeError, match="actions must be real numbers"):
        v.step(np.zeros((N, 2), dtype=complex))


def test_before_the_first_reset_there_is_no_reset_info_and_the_frame_draws_no_legend():
    import warnings

    e = gym.make(ENV, render_mode="rgb_array").unwrapped
    with pytest.raises(gym.error.ResetNeeded):
        e.reset_info()
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # (matplotlib's "No artists with labels found")
        assert e.render().shape == (256, 512, 3)
        e.reset(seed=0)
        assert e.reset_info()["episode_key"].tolist() == [0, 0]
        e.close()
        e.render()


def test_a_sub_env_not_yet_reset_has_no_reset_info():
    v = gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point").unwrapped
    with pytest.raises(gym.error.ResetNeeded, match="sub-env 0 has no episode yet"):
        v.reset_info(0)
    v.reset(seed=0, options={"reset_mask": np.array([True, False])})
    assert v.reset_info(0)["episode_key"].tolist() == [0, 0]
    with pytest.raises(gym.error.ResetNeeded, match="sub-env 1"):
        v.reset_info(1)

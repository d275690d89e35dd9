"""The native vector env against gymnasium's SyncVectorEnv over single envs in what a vector env
shows of its sub-envs: the rendered frames (each sub-env's history, begun again at every reset
and autoreset) and ``get_attr`` / ``set_attr``."""

from __future__ import annotations

import gimbal_gym  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

ID = "gimbal_gym/Compensation-v0"


def pair(mode: AutoresetMode, n: int = 3, num_threads: int | None = None, **kwargs):
    native = gym.make_vec(
        ID, n, vectorization_mode="vector_entry_point", autoreset_mode=mode, num_threads=num_threads, **kwargs
    )
    sync = gym.make_vec(ID, n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kwargs)
    return native, sync


def same_frames(native, sync, where: str, draw: bool = False) -> None:
    """The points each frame draws are the same (and, with ``draw``, the frames)."""
    histories = native.unwrapped._histories
    for k, e in enumerate(sync.envs):
        assert histories[k] == e.unwrapped._history, f"{where}: env {k}"
    if draw:
        for k, (a, b) in enumerate(zip(native.render(), sync.render())):
            np.testing.assert_array_equal(a, b, err_msg=f"{where}: env {k}")


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_frames_follow_each_sub_env_through_resets_and_autoresets(mode):
    native, sync = pair(mode, render_mode="rgb_array", episode_steps=4)
    rng = np.random.default_rng(0)
    for env in (native, sync):
        env.reset(seed=1)
    same_frames(native, sync, "first reset")
    for k in range(11):  # (the episodes end at steps 4 and 8: autoresets in both modes)
        a = rng.uniform(-1, 1, (3, 2))
        native.step(a)
        sync.step(a)
        same_frames(native, sync, f"step {k}")
    for env in (native, sync):  # a full reset begins every history again
        env.reset(seed=2)
    same_frames(native, sync, "full reset")
    native.step(np.zeros((3, 2)))
    sync.step(np.zeros((3, 2)))
    mask = np.array([False, True, False])
    for env in (native, sync):  # a masked reset leaves the others' histories as they were
        env.reset(seed=3, options={"reset_mask": mask})
    same_frames(native, sync, "masked reset", draw=True)


def test_a_closed_rendering_env_resets_and_renders_again():
    native, sync = pair(AutoresetMode.NEXT_STEP, render_mode="rgb_array")
    for env in (native, sync):
        env.reset(seed=0)
        env.step(np.zeros((3, 2)))
        env.close()
        env.reset(seed=5)
        env.step(np.full((3, 2), 0.3))
    assert len(native.render()) == 3
    same_frames(native, sync, "after close", draw=True)


def test_get_attr_gives_each_sub_env_s_attribute_as_sync_vector_env():
    native, sync = pair(AutoresetMode.NEXT_STEP, n=2, episode_steps=20, num_threads=1)
    for env in (native, sync):
        env.reset(seed=4)
    for name in ("observation_space", "action_space", "metadata", "render_mode", "plant"):
        assert native.get_attr(name) == sync.get_attr(name), name
    assert native.call("action_scale") == sync.call("action_scale")
    # the sub-env's spec makes the single env (the vector arguments left out)
    spec = native.get_attr("spec")[0]
    assert spec == sync.get_attr("spec")[0]
    single = gym.make(spec)
    assert single.reset(seed=4)[0].tobytes() == sync.envs[0].reset(seed=4)[0].tobytes()
    limited = gym.make_vec(ID, 2, vectorization_mode="vector_entry_point", max_episode_steps=7)
    assert limited.get_attr("spec")[0].max_episode_steps == 7
    assert gym.make(limited.get_attr("spec")[0]).spec.max_episode_steps == 7
    with pytest.raises(AttributeError, match="no generators of their own"):
        native.get_attr("np_random_seed")
    with pytest.raises(ValueError, match="per-env"):
        native.call("close")


def test_set_attr_sets_an_output_option_for_every_sub_env():
    native = gym.make_vec(ID, 2, vectorization_mode="vector_entry_point")
    native.reset(seed=0)
    native.set_attr("episode_statistics", False)
    assert native.unwrapped.episode_statistics is False
    native.set_attr("step_info_keys", [("u_d",), ("u_d",)])
    assert native.unwrapped.step_info_keys == ("u_d",)
    assert set(native.step(np.zeros((2, 2)))[4]) == {"u_d", "_u_d"}
    with pytest.raises(ValueError, match="same value"):
        native.set_attr("episode_statistics", [True, False])
    with pytest.raises(ValueError, match="length"):
        native.set_attr("episode_statistics", [True])
    with pytest.raises(AttributeError, match="share one configuration"):
        native.set_attr("render_mode", ["rgb_array"] * 2)
    with pytest.raises(TypeError):  # (checked as the option is: a refused one changes nothing)
        native.set_attr("episode_statistics", "yes")
    assert native.unwrapped.episode_statistics is False


def test_call_passes_its_arguments_to_a_per_env_method():
    native = gym.make_vec(ID, 2, vectorization_mode="vector_entry_point")
    native.reset(seed=0)
    numeric = native.call("reset_info", info_plant=False)
    assert len(numeric) == 2 and all("plant" not in info for info in numeric)
    assert all("plant" in info for info in native.call("reset_info"))

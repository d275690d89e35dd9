"""Seeded episodes through the standard client: a world created with `seed=S` and driven by
the upstream dm_env adaptor exactly as its users do (`create_and_join_world`, `reset()`,
`step()`) runs the in-process `make_vec(...).reset(seed=S)` episodes, bitwise, in every
autoreset mode (the seeding rule of docs/SERVER.md: an empty Reset keeps a world that has not
moved since its creation or its last seeded reset at that episode)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

grpc = pytest.importorskip("grpc")
pytest.importorskip("dm_env_rpc")

import gimbal_gym  # noqa: E402,F401
from dm_env_rpc.v1 import connection, dm_env_adaptor, dm_env_rpc_pb2  # noqa: E402
from gimbal_gym._core import Server  # noqa: E402

N, EPISODE, STEPS, SEED = 4, 12, 50, 5


@pytest.fixture(scope="module")
def server():
    s = Server("127.0.0.1", 0, max_worlds=4, max_envs=64)
    yield s
    s.stop()


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
@pytest.mark.parametrize("env_id", ["gimbal_gym/Compensation-v0", "gimbal_gym/Stabilization-v0"])
def test_the_dm_env_adaptor_runs_the_in_process_seeded_episodes(server, mode, env_id):
    channel = grpc.insecure_channel(server.address)
    grpc.channel_ready_future(channel).result(timeout=10)
    conn = connection.Connection(channel)
    settings = {"env_id": env_id, "num_envs": N, "seed": SEED, "autoreset_mode": mode, "episode_steps": EPISODE}
    env, world = dm_env_adaptor.create_and_join_world(conn, settings, {})
    near = gym.make_vec(
        env_id, num_envs=N, vectorization_mode="vector_entry_point", episode_steps=EPISODE, autoreset_mode=mode
    )
    try:
        ts = env.reset()  # an empty ResetRequest, then the sequence's first step
        obs, _ = near.reset(seed=SEED)
        assert ts.first()
        np.testing.assert_array_equal(ts.observation["observation"], obs)
        rng = np.random.default_rng(SEED)
        ended = np.zeros(N, dtype=bool)
        firsts = 0
        for _ in range(STEPS):
            a = rng.uniform(-1.0, 1.0, (N, 2))
            ts = env.step({"action": a})
            if mode == "disabled" and ended.all():
                # after LAST the next step starts a new sequence: each env's next episode
                obs, _ = near.reset()
                assert ts.first()
                firsts += 1
                np.testing.assert_array_equal(ts.observation["observation"], obs)
                ended[:] = False
                continue
            obs, reward, terminated, truncated, _ = near.step(a)
            np.testing.assert_array_equal(ts.observation["observation"], obs)
            np.testing.assert_array_equal(ts.observation["terminated"], terminated)
            np.testing.assert_array_equal(ts.observation["truncated"], truncated)
            if ts.first():
                firsts += 1  # next_step: the step after LAST resets every env (reward 0 in-process)
            else:
                np.testing.assert_array_equal(ts.reward, reward)
            ended = terminated | truncated
            if mode != "same_step":
                assert ts.last() == bool(ended.all())
        # 50 steps of 12-step episodes: the later episodes were compared as well
        assert firsts >= (0 if mode == "same_step" else 3)
    finally:
        env.close()
        conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world))
        conn.close()
        channel.close()
        near.close()
    assert server.world_count() == 0


def test_a_seeded_world_keeps_its_first_episode_until_it_steps(server):
    """Reset() twice, joining again, the first step of each sequence: none of them moves a world
    that has not stepped since its creation; the first real step does, and then Reset() moves on."""
    channel = grpc.insecure_channel(server.address)
    grpc.channel_ready_future(channel).result(timeout=10)
    conn = connection.Connection(channel)
    env, world = dm_env_adaptor.create_and_join_world(
        conn, {"env_id": "gimbal_gym/Tracking-v0", "num_envs": 2, "seed": 11}, {}
    )
    near = gym.make_vec("gimbal_gym/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point")
    first, _ = near.reset(seed=11)
    try:
        for _ in range(3):
            np.testing.assert_array_equal(env.reset().observation["observation"], first)
        env.step({"action": np.zeros((2, 2))})
        second, _ = near.reset()
        np.testing.assert_array_equal(env.reset().observation["observation"], second)
    finally:
        env.close()
        conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world))
        conn.close()
        channel.close()

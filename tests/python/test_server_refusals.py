"""Requests the server refuses leave everything as it was, and the remote env refuses what the
in-process one refuses: a step naming an unknown observation does not step the world, worlds
created at once stay within ``--max-worlds``, a DISABLED env that ended is refused a step (the
server would start a new sequence), and the in-process env's own arguments are named."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import gymnasium as gym
import numpy as np
import pytest

grpc = pytest.importorskip("grpc")
pytest.importorskip("dm_env_rpc")

import gimbal_gym as gg  # noqa: E402
from dm_env_rpc.v1 import connection, dm_env_rpc_pb2, error, tensor_utils  # noqa: E402
from gimbal_gym import remote  # noqa: E402
from gimbal_gym._core import Server  # noqa: E402

ENV = "gimbal_gym/Compensation-v0"


@pytest.fixture
def server():
    s = Server("127.0.0.1", 0, max_worlds=1, max_envs=64, max_message_mb=1.0)
    yield s
    s.stop()


def joined(address, n=2):
    """A connection joined to a new world of ``n`` envs (seed 1)."""
    channel = grpc.insecure_channel(address)
    grpc.channel_ready_future(channel).result(timeout=10)
    conn = connection.Connection(channel)
    made = {k: tensor_utils.pack_tensor(v) for k, v in {"env_id": ENV, "num_envs": n, "seed": 1}.items()}
    world = conn.send(dm_env_rpc_pb2.CreateWorldRequest(settings=made)).world_name
    conn.send(dm_env_rpc_pb2.JoinWorldRequest(world_name=world))
    return channel, conn, world


def test_a_step_refused_for_an_unknown_observation_does_not_step_the_world():
    s = Server("127.0.0.1", 0, max_worlds=2, max_envs=64, max_message_mb=1.0)
    try:
        (c1, conn, _), (c2, twin, _) = joined(s.address), joined(s.address)
        act = {1: tensor_utils.pack_tensor(np.full((2, 2), 0.25))}
        step = dm_env_rpc_pb2.StepRequest
        for _ in range(3):  # the sequence's first step (which would take it), then later ones
            with pytest.raises(error.DmEnvRpcError, match="unknown observation uid 99") as e:
                conn.send(step(actions=act, requested_observations=[1, 99]))
            assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT.value[0]
            got = conn.send(step(actions=act, requested_observations=[1, 2]))
            want = twin.send(step(actions=act, requested_observations=[1, 2]))
            assert got == want
        c1.close()
        c2.close()
    finally:
        s.stop()


def test_worlds_created_at_once_stay_within_max_worlds(server):
    results: list[str] = []

    def create():
        channel = grpc.insecure_channel(server.address)
        grpc.channel_ready_future(channel).result(timeout=10)
        conn = connection.Connection(channel)
        made = {k: tensor_utils.pack_tensor(v) for k, v in {"env_id": ENV, "num_envs": 16}.items()}
        ready.wait(30)  # (connected: the four requests go out together, while the first builds)
        try:
            conn.send(dm_env_rpc_pb2.CreateWorldRequest(settings=made))
            results.append("made")
        except error.DmEnvRpcError as e:
            results.append(e.message)
        except BaseException as e:  # (counted, so that the test fails rather than waits)
            results.append(f"{type(e).__name__}: {e}")
        done.wait(30)  # (the stream, and its world, live until every thread has tried)
        channel.close()

    done, ready = threading.Event(), threading.Barrier(4)
    threads = [threading.Thread(target=create) for _ in range(4)]
    for t in threads:
        t.start()
    deadline = time.monotonic() + 60
    while len(results) < 4 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(results) == 4, results
    assert server.world_count() == 1 and server.env_count() == 16
    done.set()
    for t in threads:
        t.join(30)
    assert results.count("made") == 1, results
    assert all("--max-worlds (1)" in r for r in results if r != "made"), results


def test_a_disabled_env_that_ended_is_refused_a_step_as_in_process(server):
    kw = {"autoreset_mode": "Disabled", "episode_steps": 2}
    near = gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point", **kw)
    far = remote.make_vec(server.address, ENV, 2, **kw)
    said = []
    for env in (near, far):
        env.reset(seed=0)
        for _ in range(2):
            env.step(np.zeros((2, 2)))
        for mask in (None, [True, False]):  # every env ended (a new sequence to the server), then one
            if mask is not None:
                env.reset(options={"reset_mask": np.array(mask)})
            with pytest.raises(gym.error.ResetNeeded, match="has ended") as e:
                env.step(np.zeros((2, 2)))
            # (both gymnasium's error for a step without a needed reset and a ValueError naming the field)
            assert type(e.value) is gg.EndedEnvError and isinstance(e.value, gg.InvalidConfigError)
            said.append((str(e.value), e.value.field))
        env.reset(options={"reset_mask": np.array([False, True])})
        said.append(env.step(np.full((2, 2), 0.1))[0].tolist())
    far.close()
    assert said[:3] == said[3:]


@pytest.mark.parametrize(
    "kwarg, error, said",
    [
        ("seed", TypeError, "unexpected keyword argument 'seed'"),
        ("kernel", ValueError, "kernel is not available for a remote vector env"),
        ("batch_size", ValueError, "batch_size is not available for a remote vector env"),
    ],
)
def test_the_in_process_envs_arguments_are_refused_by_name(server, kwarg, error, said):
    with pytest.raises(error, match=said):
        remote.make_vec(server.address, ENV, 2, **{kwarg: {"seed": 7, "kernel": "simd", "batch_size": 2}[kwarg]})
    assert server.world_count() == 0


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"action_scale": [float("nan"), 1.0]}, "action_scale[0]"),
        ({"config": {"reward": {"tracking": float("inf")}}}, "config.reward.tracking"),
    ],
)
def test_a_configuration_number_that_is_not_finite_is_refused_before_the_server_is_asked(server, kwargs, field):
    with pytest.raises(gg.InvalidConfigError, match="must be finite") as e:
        remote.make_vec(server.address, ENV, 2, **kwargs)
    assert e.value.field == field and server.world_count() == 0


def test_a_protocol_step_of_an_ended_disabled_env_is_a_failed_precondition(server):
    """The server's own refusal (the remote env refuses first): some envs ended, not all."""
    channel = grpc.insecure_channel(server.address)
    grpc.channel_ready_future(channel).result(timeout=10)
    conn = connection.Connection(channel)
    made = {"env_id": ENV, "num_envs": 2, "seed": 1, "episode_steps": 2, "autoreset_mode": "disabled"}
    world = conn.send(
        dm_env_rpc_pb2.CreateWorldRequest(settings={k: tensor_utils.pack_tensor(v) for k, v in made.items()})
    )
    conn.send(dm_env_rpc_pb2.JoinWorldRequest(world_name=world.world_name))
    act = {1: tensor_utils.pack_tensor(np.zeros((2, 2)))}
    step = dm_env_rpc_pb2.StepRequest
    conn.send(step())  # (the sequence's first step)
    for _ in range(2):
        conn.send(step(actions=act))
    reset_one = {"reset_mask": tensor_utils.pack_tensor(np.array([True, False]))}
    conn.send(dm_env_rpc_pb2.ResetRequest(settings=reset_one))
    conn.send(step())
    with pytest.raises(error.DmEnvRpcError) as e:
        conn.send(step(actions=act))
    assert e.value.code == grpc.StatusCode.FAILED_PRECONDITION.value[0]
    assert (
        "env 1 has ended (autoreset_mode DISABLED): send a Reset whose `reset_mask` setting covers it"
        in e.value.message
    )
    channel.close()


@pytest.mark.parametrize(
    "address, why",
    [
        ("127.0.0.1", "no port"),
        ("127.0.0.1:70000", "1..=65535"),
        ("http://127.0.0.1:1", "without a scheme"),
        ("127.0.0.1:1/world", "without a path"),
    ],
)
def test_an_address_that_is_not_host_and_port_is_refused_at_once(address, why):
    with pytest.raises(ValueError, match=why):
        remote.make_vec(address, ENV, 1, timeout=30.0)  # (refused before any connection is tried)


def test_a_token_no_client_could_send_and_too_many_threads_are_refused():
    with pytest.raises(ValueError, match="visible ASCII"):
        Server("127.0.0.1", 0, token="t\u00f8ken")
    with pytest.raises(ValueError, match="worker_threads must be in 1..=1024"):
        Server("127.0.0.1", 0, worker_threads=3000)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS as Linux applies it")
def test_worker_threads_the_system_refuses_are_an_error_not_a_hang():
    """tokio's runtime builder panics when the system refuses it a thread, then waits forever
    for the threads it started: the server tries the threads first. Here a process whose address
    space (1.5 GB) holds fewer than 1000 thread stacks of 2 MiB."""
    program = (
        "import resource; resource.setrlimit(resource.RLIMIT_AS, (1_500_000_000, 1_500_000_000))\n"
        "from gimbal_gym._core import Server\n"
        "try:\n    Server('127.0.0.1', 0, worker_threads=1000)\nexcept OSError as e:\n    print('refused:', e)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "refused: cannot start the runtime's 1000 worker threads" in done.stdout, done.stdout + done.stderr


def test_a_remote_envs_spec_round_trips_through_to_json(server):
    # (a review: the remote entry point kept numpy numbers, an AutoresetMode and a
    # RandomizationSpec as they were, so spec.to_json() raised TypeError)
    from gymnasium.envs.registration import EnvSpec
    from gymnasium.vector import AutoresetMode

    kw = {"autoreset_mode": AutoresetMode.SAME_STEP, "episode_steps": np.int64(7)}
    kw["randomization"] = gg.RandomizationSpec.preset("wide")
    env = gym.make_vec(ENV, 2, vectorization_mode="vector_entry_point", address=server.address, **kw)
    text = env.spec.to_json()
    first = env.reset(seed=3)[0]
    env.close()  # (the server holds one world)
    again = gym.make_vec(EnvSpec.from_json(text), 2, vectorization_mode="vector_entry_point")
    assert again.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    np.testing.assert_array_equal(again.reset(seed=3)[0], first)
    again.close()

"""The dm_env_rpc server (`gimbal-gym serve`, src/server/) and its clients: the upstream
dm_env_rpc client, gimbal_gym.remote (bitwise equal to the in-process vector env), request
validation, tokens, disconnects, shutdown and a short load. Servers bind loopback only."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import gymnasium as gym
import numpy as np
import pytest

grpc = pytest.importorskip("grpc")
pytest.importorskip("dm_env_rpc")

import gimbal_gym  # noqa: E402,F401
from dm_env_rpc.v1 import connection, dm_env_adaptor, dm_env_rpc_pb2, dm_env_rpc_pb2_grpc, error, tensor_utils  # noqa: E402
from gimbal_gym import remote  # noqa: E402
from gimbal_gym._core import FIELDS, RESET_SOURCES, Server  # noqa: E402
from gimbal_gym.vector import CompensationVectorEnv  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ENV = "gimbal_gym/Compensation-v0"
CODES = {c.value[0]: c.name for c in grpc.StatusCode}
WALL_TIMES = {f["key"] for f in FIELDS if not f["deterministic"]}  # of info["episode"]


@pytest.fixture
def server():
    s = Server("127.0.0.1", 0, max_worlds=4, max_envs=64, max_message_mb=1.0)
    yield s
    s.stop()


def connect(address, token=None):
    channel = grpc.insecure_channel(address)
    grpc.channel_ready_future(channel).result(timeout=10)
    metadata = [("authorization", f"Bearer {token}")] if token is not None else None
    return channel, connection.Connection(channel, metadata=metadata)


def wait_for(predicate, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def settings(**kw):
    return {k: tensor_utils.pack_tensor(v) for k, v in kw.items()}


def code_of(call):
    """The error code name a request gets in-band (the stream goes on)."""
    with pytest.raises(error.DmEnvRpcError) as e:
        call()
    return CODES[e.value.code], e.value.message


def test_upstream_client_create_join_step_reset_destroy(server):
    channel, conn = connect(server.address)
    n = 3
    world = dm_env_adaptor.create_world(conn, {"env_id": ENV, "num_envs": n, "seed": 7, "episode_steps": 30})
    assert server.world_count() == 1
    env = dm_env_adaptor.join_world(conn, world, {})
    local = CompensationVectorEnv(num_envs=n, episode_steps=30)
    obs, _ = local.reset(seed=7)
    assert env.action_spec()["action"].shape == (n, 2)
    assert env.observation_spec()["observation"].shape == obs.shape
    rng = np.random.default_rng(0)
    # the first step after joining is the sequence's first: the world's initial (seed 7) reset
    ts = env.step({"action": np.zeros((n, 2))})
    assert ts.first()
    np.testing.assert_array_equal(ts.observation["observation"], obs)
    for _ in range(5):
        a = rng.uniform(-1, 1, (n, 2))
        ts = env.step({"action": a})
        o, r, *_ = local.step(a)
        assert ts.mid()
        np.testing.assert_array_equal(ts.observation["observation"], o)
        np.testing.assert_array_equal(ts.reward, r)
    ts = env.reset()  # ResetRequest (no seed: each env's next episode), then the first step
    o, _ = local.reset()
    assert ts.first() and ts.reward is None
    np.testing.assert_array_equal(ts.observation["observation"], o)
    steps = 0
    while not ts.last():
        ts = env.step({"action": np.zeros((n, 2))})
        steps += 1
    assert steps == 30 and ts.discount == 1.0  # INTERRUPTED: a time limit, not a termination
    env.close()
    conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world))
    assert server.world_count() == 0
    conn.close()
    channel.close()


def assert_infos_equal(a, b):
    assert set(a) == set(b) - {"plant", "_plant", "reference", "_reference"}, (set(a), set(b))
    for k, v in a.items():
        if k == "final_info":
            assert_infos_equal(v, b[k])
        elif isinstance(v, dict):  # info["episode"]: bitwise but the wall times (the server's own clock)
            assert list(v) == list(b[k]), k
            for key, x in v.items():
                assert x.dtype == b[k][key].dtype and x.shape == b[k][key].shape, (k, key)
                if key not in WALL_TIMES:
                    np.testing.assert_array_equal(x, b[k][key], err_msg=f"{k}.{key}")
        elif k == "final_obs":
            for x, y in zip(v, b[k]):
                assert (x is None and y is None) or np.array_equal(x, y)
        elif isinstance(v, np.ndarray) and v.dtype != object:
            np.testing.assert_array_equal(v, b[k], err_msg=k)
            assert v.dtype == b[k].dtype, k
        else:
            assert list(v) == list(b[k]), k


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
def test_remote_vector_env_is_bitwise_the_in_process_one(server, mode):
    n, kw = 4, {"episode_steps": 12, "randomization": "wide", "autoreset_mode": mode}
    far = remote.make_vec(server.address, ENV, n, **kw)
    near = gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    assert far.observation_space == near.observation_space and far.action_space == near.action_space
    rng = np.random.default_rng(1)
    for seed in (3, None, [5, None, 7, None]):
        (o1, i1), (o2, i2) = far.reset(seed=seed), near.reset(seed=seed)
        np.testing.assert_array_equal(o1, o2)
        assert_infos_equal(i1, i2)  # numeric by default on both sides: episode_key (int64), plant_params
        assert set(i1) == set(i2) == {p + k for k, _ in RESET_SOURCES for p in ("", "_")}
        for _ in range(30):
            a = rng.uniform(-1.2, 1.2, (n, 2))
            if mode == "disabled" and near.unwrapped._batch.truncated.any():
                mask = near.unwrapped._batch.truncated.copy()
                (o1, _), (o2, _) = far.reset(options={"reset_mask": mask}), near.reset(options={"reset_mask": mask})
                np.testing.assert_array_equal(o1, o2)
            r1, r2 = far.step(a), near.step(a)
            for x, y in zip(r1[:4], r2[:4]):
                np.testing.assert_array_equal(x, y)
                assert x.dtype == y.dtype
            assert_infos_equal(r1[4], r2[4])
    far.close()
    assert wait_for(lambda: server.world_count() == 0)


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_remote_results_are_the_callers(server, mode):
    # The remote env hands out the arrays it read from each answer (its infos are not copied
    # again): no later step changes a result the caller holds, and no two results share memory
    # but the one mask array of a result's infos.
    from test_lent_results import _arrays_of

    n = 6
    far = remote.make_vec(server.address, ENV, n, episode_steps=4, autoreset_mode=mode)
    held = [far.reset(seed=2)]
    snapshots = [[(p, a.copy()) for p, a in _arrays_of(held[0])]]
    for k in range(9):  # (steps that end episodes and steps that autoreset)
        result = far.step(np.full((n, 2), 0.2 * (k % 3) - 0.2))
        held.append(result)
        snapshots.append([(p, a.copy()) for p, a in _arrays_of(result)])
    for k, (result, snapshot) in enumerate(zip(held, snapshots)):
        for (path, a), (_, before) in zip(_arrays_of(result), snapshot):
            np.testing.assert_array_equal(a, before, err_msg=f"result {k}{path} changed later")
    mine = [(k, p, a) for k, r in enumerate(held) for p, a in _arrays_of(r) if "['_" not in p]
    for i, (k, p, a) in enumerate(mine):
        for k2, p2, b in mine[i + 1 :]:
            assert not np.shares_memory(a, b), f"result {k}{p} shares memory with result {k2}{p2}"
    far.close()


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_episode_statistics_travel_for_the_ended_envs_only(server, mode):
    """Envs whose episodes end at different steps: the server sends each episode statistic's
    rows for the envs whose episode ended (fewer than the envs) and the reset infos' episode keys
    for the envs the call reset (NEXT_STEP: did not step; SAME_STEP: ended), and the client's
    ``info["episode"]`` and reset infos are the in-process ones."""
    n, kw = 5, {"episode_steps": 7, "autoreset_mode": mode}
    far = remote.make_vec(server.address, ENV, n, **kw)
    near = gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    far.reset(seed=2), near.reset(seed=2)
    rng = np.random.default_rng(4)
    uid, key_uid, shapes, key_shapes = far._uids["episode_return"], far._uids["episode_key"], [], []
    unpack = far._unpack

    def recording(state, arrays):  # the rows each step's answer carries (its tensors' shapes)
        if uid in arrays:
            shapes.append(list(arrays[uid].shape))
            key_shapes.append(list(arrays[key_uid].shape))
        return unpack(state, arrays)

    far._unpack = recording
    ended = []
    for t in range(40):
        if t == 3:  # envs 0 and 3 start over: their episodes end 3 steps after the others'
            mask = np.array([True, False, False, True, False])
            (o1, i1), (o2, i2) = far.reset(options={"reset_mask": mask}), near.reset(options={"reset_mask": mask})
            np.testing.assert_array_equal(o1, o2)
            assert_infos_equal(i1, i2)
        a = rng.uniform(-1, 1, (n, 2))
        r1, r2 = far.step(a), near.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
        assert_infos_equal(r1[4], r2[4])
        ended.append(int(np.count_nonzero(r2[4]["_episode"])) if "episode" in r2[4] else 0)
        assert shapes[-1] == [ended[-1]], (t, shapes[-1], ended[-1])
        # (the envs the step reset: NEXT_STEP those with a reset info and no step info,
        # SAME_STEP those that ended)
        info = r2[4]
        resets = ended[-1] if mode == "same_step" else int(np.count_nonzero(info["_episode_key"] & ~info["_error"]))
        assert key_shapes[-1] == [resets, 2], (t, key_shapes[-1], resets)
    assert {2, 3} <= set(ended) and ended.count(0) > 20, ended  # (the two groups end apart)
    far.close()
    near.close()


def test_gymnasium_make_vec_with_address_is_remote(server):
    venv = gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point", address=server.address)
    assert isinstance(venv.unwrapped, remote.RemoteVectorEnv) and server.world_count() == 1
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, venv.single_observation_space.shape[0])
    assert len(venv.unwrapped) == 2 and venv.unwrapped.autoreset_mode == gym.vector.AutoresetMode.NEXT_STEP
    venv.close()
    assert server.world_count() == 0
    with pytest.raises(ValueError, match="info_plant"):  # the plant dicts stay on the server
        remote.make_vec(server.address, ENV, 1, info_plant=True)
    assert server.world_count() == 0
    # without address: the native vector env, as before
    assert isinstance(gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point"), CompensationVectorEnv)


def test_bad_requests_get_clear_errors_and_the_stream_goes_on(server):
    channel, conn = connect(server.address)
    create = dm_env_rpc_pb2.CreateWorldRequest
    good = settings(env_id=ENV, num_envs=2, seed=1)
    seen = {}
    seen["unknown setting"] = code_of(lambda: conn.send(create(settings={**good, **settings(colour="red")})))
    seen["num_envs above the limit"] = code_of(lambda: conn.send(create(settings={**good, **settings(num_envs=65)})))
    seen["unknown env_id"] = code_of(lambda: conn.send(create(settings={**good, **settings(env_id="CartPole-v1")})))
    seen["bad randomization"] = code_of(
        lambda: conn.send(create(settings={**good, **settings(randomization="nonesuch")}))
    )
    seen["oversized message"] = code_of(
        lambda: conn.send(create(settings={**good, **settings(config="x" * (1 << 20))}))
    )
    seen["step before join"] = code_of(lambda: conn.send(dm_env_rpc_pb2.StepRequest()))
    seen["join a missing world"] = code_of(lambda: conn.send(dm_env_rpc_pb2.JoinWorldRequest(world_name="nope")))
    world = conn.send(create(settings=good)).world_name
    conn.send(dm_env_rpc_pb2.JoinWorldRequest(world_name=world))
    step = dm_env_rpc_pb2.StepRequest

    def act(a):
        return {1: tensor_utils.pack_tensor(a)}

    conn.send(step(requested_observations=[1]))  # the first step (actions ignored)
    seen["wrong action shape"] = code_of(lambda: conn.send(step(actions=act(np.zeros(4)))))
    seen["wrong action dtype"] = code_of(lambda: conn.send(step(actions=act(np.zeros((2, 2), np.float32)))))
    seen["NaN action"] = code_of(lambda: conn.send(step(actions=act(np.array([[0, np.nan], [0, 0]])))))
    seen["unknown action uid"] = code_of(
        lambda: conn.send(step(actions={9: tensor_utils.pack_tensor(np.zeros((2, 2)))}))
    )
    seen["missing action"] = code_of(lambda: conn.send(step()))
    seen["unknown observation uid"] = code_of(
        lambda: conn.send(step(actions=act(np.zeros((2, 2))), requested_observations=[99]))
    )
    seen["unknown reset setting"] = code_of(lambda: conn.send(dm_env_rpc_pb2.ResetRequest(settings=settings(seeed=1))))
    seen["destroy a joined world"] = code_of(lambda: conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world)))
    # another client's world
    channel2, other = connect(server.address)
    theirs = other.send(create(settings=good)).world_name
    seen["join another client's world"] = code_of(lambda: conn.send(dm_env_rpc_pb2.JoinWorldRequest(world_name=theirs)))
    seen["destroy another client's world"] = code_of(
        lambda: conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=theirs))
    )
    seen["reset another client's world"] = code_of(
        lambda: conn.send(dm_env_rpc_pb2.ResetWorldRequest(world_name=theirs))
    )
    more = [other.send(create(settings=good)).world_name for _ in range(2)]
    assert server.world_count() == 4
    seen["too many worlds"] = code_of(lambda: conn.send(create(settings=good)))
    expected = {
        "unknown setting": "INVALID_ARGUMENT",
        "num_envs above the limit": "INVALID_ARGUMENT",
        "unknown env_id": "INVALID_ARGUMENT",
        "bad randomization": "INVALID_ARGUMENT",
        "oversized message": "RESOURCE_EXHAUSTED",
        "step before join": "FAILED_PRECONDITION",
        "join a missing world": "NOT_FOUND",
        "wrong action shape": "INVALID_ARGUMENT",
        "wrong action dtype": "INVALID_ARGUMENT",
        "NaN action": "INVALID_ARGUMENT",
        "unknown action uid": "INVALID_ARGUMENT",
        "missing action": "INVALID_ARGUMENT",
        "unknown observation uid": "INVALID_ARGUMENT",
        "unknown reset setting": "INVALID_ARGUMENT",
        "destroy a joined world": "FAILED_PRECONDITION",
        "join another client's world": "PERMISSION_DENIED",
        "destroy another client's world": "PERMISSION_DENIED",
        "reset another client's world": "PERMISSION_DENIED",
        "too many worlds": "RESOURCE_EXHAUSTED",
    }
    assert {k: v[0] for k, v in seen.items()} == expected, seen
    assert "colour" in seen["unknown setting"][1] and "--max-envs" in seen["num_envs above the limit"][1]
    assert "non-finite" in seen["NaN action"][1] and "DOUBLE" in seen["wrong action dtype"][1]
    # ... and the stream still serves: a good step on the same connection
    r = conn.send(step(actions=act(np.full((2, 2), 0.1)), requested_observations=[1, 2]))
    assert r.state == dm_env_rpc_pb2.RUNNING and list(r.observations[2].shape) == [2]
    for w in [theirs, *more]:
        other.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=w))
    conn.send(dm_env_rpc_pb2.LeaveWorldRequest())
    conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world))
    assert server.world_count() == 0
    channel.close()
    channel2.close()


def test_a_message_above_the_transport_limit_ends_only_that_stream(server):
    channel, conn = connect(server.address)
    big = settings(config="x" * (3 << 20))  # above twice --max-message-mb: refused before decoding
    with pytest.raises(grpc.RpcError) as e:
        conn.send(dm_env_rpc_pb2.CreateWorldRequest(settings=big))
    assert e.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
    _, conn2 = connect(server.address)
    assert conn2.send(dm_env_rpc_pb2.CreateWorldRequest(settings=settings(env_id=ENV, num_envs=1))).world_name
    channel.close()


def test_tokens_are_enforced():
    with Server("127.0.0.1", 0, token="s3cret") as s:
        for token in (None, "wrong"):
            channel, conn = connect(s.address, token)
            with pytest.raises(grpc.RpcError) as e:
                conn.send(dm_env_rpc_pb2.CreateWorldRequest(settings=settings(env_id=ENV, num_envs=1)))
            assert e.value.code() == grpc.StatusCode.UNAUTHENTICATED, token
            assert s.world_count() == 0
            channel.close()
        with pytest.raises(remote.RemoteError, match="UNAUTHENTICATED"):
            remote.make_vec(s.address, ENV, 1, token="wrong")
        venv = remote.make_vec(s.address, ENV, 2, token="s3cret")
        venv.reset(seed=0)
        assert s.world_count() == 1
        venv.close()
    # a non-loopback bind without a token is refused before anything binds
    with pytest.raises(ValueError, match="non-loopback"):
        Server("0.0.0.0", 0)
    from gimbal_gym import serve

    assert serve.main(["--host", "0.0.0.0", "--port", "0"]) == 2


def test_disconnect_frees_the_worlds(server):
    channel, conn = connect(server.address)
    for _ in range(2):
        conn.send(dm_env_rpc_pb2.CreateWorldRequest(settings=settings(env_id=ENV, num_envs=8)))
    assert server.world_count() == 2 and server.env_count() == 16
    channel.close()  # no LeaveWorld, no DestroyWorld
    assert wait_for(lambda: server.world_count() == 0), server.world_count()
    assert server.env_count() == 0


def test_a_client_process_that_never_closes_its_env_exits_and_frees_the_world(server):
    """Regression: a script that ends with its remote env open used to hang at interpreter exit
    (the env's finalizer waited for an answer from gRPC threads that were gone)."""
    code = (
        "from gimbal_gym import remote\n"
        f"venv = remote.make_vec({server.address!r}, {ENV!r}, num_envs=8)\n"
        "venv.reset(seed=0)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    assert wait_for(lambda: server.world_count() == 0), server.world_count()


def test_a_slow_consumer_is_held_back():
    """A client that sends steps and never reads the responses: the server stops reading its
    requests after a few responses (a bounded queue, then HTTP/2 flow control)."""
    with Server("127.0.0.1", 0) as s:
        channel = grpc.insecure_channel(s.address)
        stub = dm_env_rpc_pb2_grpc.EnvironmentStub(channel)
        n = 512
        sent = [0]
        world = threading.Event()

        def requests():
            req = dm_env_rpc_pb2.EnvironmentRequest
            yield req(create_world=dm_env_rpc_pb2.CreateWorldRequest(settings=settings(env_id=ENV, num_envs=n)))
            yield req(join_world=dm_env_rpc_pb2.JoinWorldRequest(world_name="world-2"))
            a = {1: tensor_utils.pack_tensor(np.zeros((n, 2)))}
            uids = list(range(1, 20))
            for _ in range(5000):
                sent[0] += 1
                yield req(step=dm_env_rpc_pb2.StepRequest(actions=a, requested_observations=uids))
            world.wait(30)

        responses = stub.Process(requests())
        time.sleep(3.0)  # never read
        held = sent[0]
        # each response is about 150 kB: unbounded, 5000 of them would be 750 MB and all sent
        assert held < 1000, held
        world.set()
        responses.cancel()
        channel.close()
        assert wait_for(lambda: s.world_count() == 0)


def test_a_few_clients_in_parallel(server):
    errors, counts = [], []

    def client(k):
        try:
            venv = remote.make_vec(server.address, ENV, 8, autoreset_mode="same_step", episode_steps=50)
            venv.reset(seed=k)
            t0, steps = time.monotonic(), 0
            while time.monotonic() - t0 < 2.0:
                venv.step(np.zeros((8, 2)))
                steps += 1
            counts.append(steps)
            venv.close()
        except Exception as e:  # noqa: BLE001
            errors.append(repr(e))

    threads = [threading.Thread(target=client, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert errors == [] and len(counts) == 3 and min(counts) > 10, (errors, counts)
    assert wait_for(lambda: server.world_count() == 0)


def test_serve_cli_prints_the_address_and_stops_on_sigterm_and_sigint():
    env = dict(os.environ)  # the interpreter's own gimbal_gym (envs/ holds no built extension in a fresh clone)
    for sig in (signal.SIGTERM, signal.SIGINT):
        p = subprocess.Popen(
            [sys.executable, "-m", "gimbal_gym.serve", "--port", "0", "--max-worlds", "2"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        try:
            line = p.stdout.readline().strip()
            assert line.startswith("listening on 127.0.0.1:"), line
            address = line.removeprefix("listening on ")
            venv = remote.make_vec(address, ENV, 2)
            venv.reset(seed=0)
            venv.step(np.zeros((2, 2)))
            p.send_signal(sig)
            assert p.wait(timeout=20) == 0, p.stderr.read()
            venv.close()  # the server is gone: closing is quiet
        finally:
            if p.poll() is None:
                p.kill()
    bad = subprocess.run(
        [sys.executable, "-m", "gimbal_gym.serve", "--port", "70000"], capture_output=True, text=True, env=env
    )
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--port" in bad.stderr


def test_example_drives_the_server_with_the_upstream_adaptor(server):
    out = subprocess.run(
        [sys.executable, os.path.join(ROOT, "examples", "dm_env_rpc_client.py"), "--address", server.address],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    lines = [line for line in out.stdout.splitlines() if line.startswith("episode")]
    assert len(lines) == 2 and all("200 steps" in line for line in lines), out.stdout
    assert wait_for(lambda: server.world_count() == 0)

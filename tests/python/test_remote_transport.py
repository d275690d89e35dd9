"""The remote env's transport (``_core.RpcClient``) as a user meets it: a connection idle for longer
than the server's keepalive timeout still works, a server that starts after the client is
waited for, one call at a time (a second one, from another thread, is refused at once and the
getters never block), and bad arguments are ``ValueError``s, not "no server answered"."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

pytest.importorskip("dm_env_rpc")
from gimbal_gym import RandomizationSpec, remote  # noqa: E402
from gimbal_gym._core import RpcClient, Server  # noqa: E402

ENV = "gimbal_gym/Compensation-v0"


def test_an_idle_connection_answers_the_servers_pings():
    # the server closes a connection whose pings go unanswered for keepalive_timeout
    with Server("127.0.0.1", 0, keepalive=0.3, keepalive_timeout=0.3) as s:
        v = remote.make_vec(s.address, ENV, 2)
        v.reset(seed=0)
        v.step(np.zeros((2, 2)))
        time.sleep(2.5)  # the idle driver takes over after 0.1 s; pings every 0.3 s
        v.step(np.zeros((2, 2)))
        assert s.world_count() == 1
        v.close()


def test_a_server_that_starts_later_is_waited_for():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    got: dict[str, object] = {}

    def connect() -> None:
        try:
            got["env"] = remote.make_vec(f"127.0.0.1:{port}", ENV, 1, timeout=20.0)
        except Exception as e:  # noqa: BLE001 (reported below)
            got["error"] = e

    t = threading.Thread(target=connect)
    t.start()
    time.sleep(0.5)  # the client is refused meanwhile, and tries again
    with Server("127.0.0.1", port):
        t.join(30)
        assert "error" not in got, got.get("error")
        env = got["env"]
        assert isinstance(env, remote.RemoteVectorEnv)
        env.reset(seed=0)
        env.close()


def test_no_server_is_a_clear_error_within_the_timeout():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    t0 = time.perf_counter()
    with pytest.raises(ConnectionError, match=rf"no gimbal-gym server answered at 127.0.0.1:{port} within 0.5 s"):
        remote.make_vec(f"127.0.0.1:{port}", ENV, 1, timeout=0.5)
    assert time.perf_counter() - t0 < 5


def test_one_call_at_a_time_and_the_getters_do_not_block():
    spec = RandomizationSpec.preset("paper").to_dict()
    spec["nominal"]["options"]["physics_dt"] = 1e-7  # a step of 4000 envs: about a second
    with Server("127.0.0.1", 0) as s:
        v = remote.make_vec(s.address, ENV, 4000, randomization=RandomizationSpec.from_dict(spec))
        v.reset(seed=0)
        a = np.zeros((4000, 2))
        done = threading.Event()
        errors: list[BaseException] = []

        def stepping() -> None:
            try:
                v.step(a)
            except BaseException as e:  # noqa: BLE001 (reported below)
                errors.append(e)
            done.set()

        t = threading.Thread(target=stepping)
        t.start()
        time.sleep(0.2)
        assert not done.is_set(), "the step ended before the checks: make it longer"
        assert not v._conn.closed and v._conn.last_response_bytes > 0  # atomics: no wait
        with pytest.raises(RuntimeError, match="busy with another call"):
            v.step(a)
        # the getters and the refusal came back while the step still ran (had they waited for
        # the call's lock, the step would have ended first)
        assert not done.is_set(), "the step ended before the checks: make it longer"
        t.join(60)
        assert not errors, errors
        v.step(a)  # the connection is as it was
        v.close()


def test_bad_arguments_are_value_errors():
    with Server("127.0.0.1", 0) as s:
        with pytest.raises(ValueError, match="printable ASCII"):
            RpcClient(s.address, token="caf\u00e9")
        with pytest.raises(ValueError, match="not an address"):
            RpcClient("not an address")
        with pytest.raises(ValueError, match="timeout"):
            RpcClient(s.address, timeout=0.0)
        with pytest.raises(ValueError, match="needs tls_ca"):
            RpcClient(s.address, tls_server_name="localhost")
        c = RpcClient(s.address, timeout=None)
        assert not c.closed
        c.close()
        assert c.closed
        c.close()  # idempotent

"""A hostile wire: random bytes and HTTP/1 on the server's port, a valid call with a corrupt
protobuf body, 400 clients that create a world and drop the connection, a client that opens a
stream and never reads, connections that never send or never open a stream. After each the
server is up, a good client works, no world is left alive and its RSS is back within 64 MiB of
where it started. The server runs in its own process (its RSS is its own) with short timeouts;
everything is on loopback. `gimbal-gym bench server-load` runs the same at a larger scale."""

from __future__ import annotations

import random
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

grpc = pytest.importorskip("grpc")
pytest.importorskip("dm_env_rpc")

from dm_env_rpc.v1 import connection, dm_env_rpc_pb2, dm_env_rpc_pb2_grpc, tensor_utils  # noqa: E402
from gimbal_gym import remote  # noqa: E402

ENV = "gimbal_gym/Compensation-v0"
PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"
RSS_SLACK_MIB = 64.0

# A server whose world and env counts can be asked for on stdin (one line each).
SERVER = """
import sys
from gimbal_gym._core import Server
s = Server("127.0.0.1", 0, max_worlds=64, max_envs=4096, idle_timeout=2.0, keepalive=1.0,
           keepalive_timeout=2.0, handshake_timeout=1.0, max_connections=512)
print(s.address, flush=True)
for line in sys.stdin:
    print(s.world_count(), s.env_count(), flush=True)
"""


class Wire:
    def __init__(self):
        self.proc = subprocess.Popen(
            [sys.executable, "-c", SERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        self.address = self.proc.stdout.readline().strip()
        self.host, port = self.address.rsplit(":", 1)
        self.port = int(port)

    def counts(self) -> tuple[int, int]:
        self.proc.stdin.write("?\n")
        self.proc.stdin.flush()
        w, e = self.proc.stdout.readline().split()
        return int(w), int(e)

    def rss_mib(self) -> float:
        with open(f"/proc/{self.proc.pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
        raise RuntimeError("no VmRSS")

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(20)


def good_client(address: str) -> None:
    venv = remote.make_vec(address, ENV, 4, episode_steps=20)
    venv.reset(seed=0)
    for _ in range(3):
        venv.step(np.full((4, 2), 0.1))
    venv.close()


@pytest.fixture(scope="module")
def wire():
    w = Wire()
    good_client(w.address)  # warm up: the allocator's pools, a world's first build
    w.rss0 = w.rss_mib()
    yield w
    w.close()


def healthy(wire: Wire, timeout: float = 15.0) -> None:
    """The server is up, a good client works, no world is left, RSS is back near the start."""
    assert wire.proc.poll() is None, "the server died"
    good_client(wire.address)
    deadline = time.monotonic() + timeout
    while wire.counts() != (0, 0) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert wire.counts() == (0, 0), "worlds left alive"
    rss = wire.rss_mib()
    assert rss <= wire.rss0 + RSS_SLACK_MIB, (wire.rss0, rss)


def raw(wire: Wire, timeout: float = 5.0) -> socket.socket:
    s = socket.create_connection((wire.host, wire.port), timeout=timeout)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def read_to_eof(s: socket.socket, limit: int = 1 << 20) -> bytes:
    out = b""
    try:
        while len(out) < limit:
            chunk = s.recv(65536)
            if not chunk:
                break
            out += chunk
    except (ConnectionResetError, TimeoutError):
        pass
    return out


def test_random_bytes_on_the_port(wire):
    def noise(k: int) -> None:
        rng = random.Random(k)
        s = raw(wire)
        head = PREFACE if k % 3 == 0 else b""  # a third get past the preface, then noise
        s.sendall(head + rng.randbytes(rng.choice([1, 7, 100, 5000, 70000])))
        read_to_eof(s)  # the server closes it (a protocol error, or the handshake timeout)
        s.close()

    threads = [threading.Thread(target=noise, args=(k,)) for k in range(60)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    healthy(wire)


def test_http1_gets_a_plain_answer(wire):
    for request in (
        b"GET / HTTP/1.1\r\nHost: localhost\r\n\r\n",
        b"POST /dm_env_rpc.v1.Environment/Process HTTP/1.1\r\nHost: x\r\nContent-Length: 3\r\n\r\nabc",
        b"GET / HTTP/1.1\r\nHost: x\r\nConnection: Upgrade, HTTP2-Settings\r\nUpgrade: h2c\r\n\r\n",
    ):
        s = raw(wire)
        s.sendall(request)
        reply = read_to_eof(s)
        s.close()
        assert reply.startswith(b"HTTP/1.1 426 Upgrade Required\r\n"), reply[:80]
        assert b"gRPC" in reply
    healthy(wire)


def test_a_valid_call_with_a_corrupt_body(wire):
    channel = grpc.insecure_channel(wire.address)
    call = channel.stream_stream(
        "/dm_env_rpc.v1.Environment/Process", request_serializer=lambda b: b, response_deserializer=lambda b: b
    )
    create = dm_env_rpc_pb2.EnvironmentRequest(
        create_world=dm_env_rpc_pb2.CreateWorldRequest(
            settings={"env_id": tensor_utils.pack_tensor(ENV), "num_envs": tensor_utils.pack_tensor(8)}
        )
    ).SerializeToString()
    rng = random.Random(1)
    bodies = [b"\xff" * 16, b"\x0a\xff\xff\xff\xff\x0f", create[: len(create) // 2], rng.randbytes(300)]
    for body in bodies:
        # a good request first (a world is created), then the corrupt one: the stream ends with
        # an error and the world with it
        with pytest.raises(grpc.RpcError) as e:
            for _ in call(iter([create, body])):
                pass
        assert e.value.code() in (grpc.StatusCode.INTERNAL, grpc.StatusCode.INVALID_ARGUMENT), e.value
    channel.close()
    healthy(wire)


def _create_and_vanish(address: str, errors: list) -> None:
    try:
        channel = grpc.insecure_channel(address)
        conn = connection.Connection(channel)
        settings = {"env_id": tensor_utils.pack_tensor(ENV), "num_envs": tensor_utils.pack_tensor(4)}
        conn.send(dm_env_rpc_pb2.CreateWorldRequest(settings=settings))
        channel.close()  # no LeaveWorld, no DestroyWorld
    except Exception as e:  # noqa: BLE001
        errors.append(repr(e))


def test_400_clients_create_a_world_and_drop_the_connection(wire):
    errors: list = []
    for _ in range(50):  # 50 rounds of 8 at once
        threads = [threading.Thread(target=_create_and_vanish, args=(wire.address, errors)) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
    assert errors == [], errors[:3]
    # and a few whose TCP connection just drops mid-stream (a killed process): a raw socket that
    # opened a stream with the preface and vanishes
    for _ in range(8):
        s = raw(wire)
        s.sendall(PREFACE + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00")  # SETTINGS, then gone
        s.close()
    healthy(wire)


def test_a_client_that_opens_a_stream_and_never_reads(wire):
    """It sends steps of 512 envs and reads nothing: the server stops reading its requests after
    a few responses (a bounded queue, then HTTP/2 flow control), and once a response has waited
    for the idle timeout (2 s here) it ends the stream and frees the world, while the client is
    still connected."""
    channel = grpc.insecure_channel(wire.address)
    stub = dm_env_rpc_pb2_grpc.EnvironmentStub(channel)
    n, sent, stop, name = 512, [0], threading.Event(), []
    created = threading.Event()

    def requests():
        req = dm_env_rpc_pb2.EnvironmentRequest
        settings = {"env_id": tensor_utils.pack_tensor(ENV), "num_envs": tensor_utils.pack_tensor(n)}
        yield req(create_world=dm_env_rpc_pb2.CreateWorldRequest(settings=settings))
        created.wait(10)
        yield req(join_world=dm_env_rpc_pb2.JoinWorldRequest(world_name=name[0]))
        a = {1: tensor_utils.pack_tensor(np.zeros((n, 2)))}
        for _ in range(5000):
            if stop.is_set():
                return
            sent[0] += 1
            yield req(step=dm_env_rpc_pb2.StepRequest(actions=a, requested_observations=list(range(1, 21))))
        stop.wait(30)

    responses = stub.Process(requests())
    name.append(next(responses).create_world.world_name)  # the one response it reads
    created.set()
    deadline = time.monotonic() + 10
    while wire.counts()[0] == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert wire.counts() == (1, n)
    peak = 0.0
    deadline = time.monotonic() + 15
    while wire.counts() != (0, 0) and time.monotonic() < deadline:
        peak = max(peak, wire.rss_mib())
        time.sleep(0.1)
    assert wire.counts() == (0, 0), "the stalled stream still holds its world"
    assert sent[0] < 1000, sent[0]  # each response is ~150 kB: unbounded, all 5000 would be taken
    assert peak <= wire.rss0 + RSS_SLACK_MIB, (wire.rss0, peak)
    stop.set()
    responses.cancel()
    channel.close()
    healthy(wire)


def test_silent_and_streamless_connections_are_closed(wire):
    # nothing sent: closed after the handshake timeout (1 s)
    t0 = time.monotonic()
    s = raw(wire, timeout=10)
    assert read_to_eof(s) == b"" and time.monotonic() - t0 < 5
    s.close()
    # HTTP/2 but never a stream: closed after the idle timeout (2 s), the server's SETTINGS and
    # a GOAWAY (or nothing more) before the end
    t0 = time.monotonic()
    s = raw(wire, timeout=10)
    s.sendall(PREFACE + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00")
    read_to_eof(s)
    assert 1.5 < time.monotonic() - t0 < 8
    s.close()
    healthy(wire)


def test_connection_limit():
    from gimbal_gym._core import Server

    with Server("127.0.0.1", 0, max_connections=3, handshake_timeout=5.0) as s:
        host, port = s.address.rsplit(":", 1)
        held = [socket.create_connection((host, int(port)), timeout=5) for _ in range(3)]
        for h in held:
            h.sendall(PREFACE)
        time.sleep(0.2)
        extra = socket.create_connection((host, int(port)), timeout=5)
        assert read_to_eof(extra) == b""  # closed at once
        extra.close()
        for h in held:
            h.close()
        time.sleep(0.3)
        good_client(s.address)  # the slots are free again


def test_connection_options_are_validated():
    from gimbal_gym._core import Server

    for kw in ({"idle_timeout": -1.0}, {"keepalive_timeout": 0.0}, {"handshake_timeout": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            Server("127.0.0.1", 0, **kw)
    with pytest.raises(ValueError, match="max-connections"):
        Server("127.0.0.1", 0, max_connections=0)
    from gimbal_gym import serve

    with pytest.raises(SystemExit) as e:
        serve.main(["--idle-timeout", "-3"])
    assert e.value.code == 2

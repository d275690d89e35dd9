"""``gimbal-gym bench server-load``, the load benchmark of the dm_env_rpc server (not a test): K client processes, each with a remote
vector env of N envs, step for T seconds against one server on loopback, plaintext and (with
--tls) over TLS; then the same K x N with the in-process vector env, in the same run; then a
slow consumer; then (with --hostile) the hostile wire at scale.

    gimbal-gym bench server-load --clients 1 --num-envs 64,4096 --seconds 5 --tls --hostile

Reports: errors (must be 0), env-steps/s remote (plaintext, TLS) and in-process for each N,
per-step latency (median and p99 of one client's step() round trip), the server's RSS before
the load, after it, and during and after a slow consumer (a client that sends --slow-requests
steps of 512 envs and reads none for --slow-seconds); with --hostile, the connections of each
hostile kind the server survived (random bytes, HTTP/1, corrupt bodies, --vanishing clients that
create a world and drop the connection, never-reading clients) and its RSS before and after.
Exit 1 on any error, a world left alive, or growth above --max-slow-growth-mib. Only loopback
addresses are used. Needs the ``remote`` extra (dm_env_rpc and grpcio), and ``cryptography`` for
``--tls`` (:mod:`gimbal_gym.bench.tls` makes the certificates).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

from gimbal_gym.cli_args import float_in, int_in, int_list, positive_float, positive_int

ENV = "gimbal_gym/Compensation-v0"
HELP = "Load the dm_env_rpc server with client processes on loopback, against the in-process vector env."


def rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


# a server process whose world count can be asked for on stdin (one line each)
SERVER = """
import sys
from gimbal_gym._core import Server
tls = sys.argv[1:3] if len(sys.argv) > 2 else [None, None]
s = Server("127.0.0.1", 0, max_worlds=64, max_envs=65536, tls_cert=tls[0], tls_key=tls[1], idle_timeout=2.0,
           handshake_timeout=1.0, keepalive=1.0, keepalive_timeout=2.0)
print(s.address, flush=True)
for line in sys.stdin:
    print(s.world_count(), flush=True)
"""


class ServerProcess:
    def __init__(self, env: dict, tls: tuple[str, str] | None = None):
        args = [sys.executable, "-c", SERVER, *(tls or ())]
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self._in, self._out = self.proc.stdin, self.proc.stdout
        self.address = self._out.readline().strip()
        self.pid = self.proc.pid
        if ":" not in self.address:
            raise SystemExit(f"gimbal-gym bench server-load: the server did not start (exit {self.proc.wait(10)})")

    def worlds(self) -> int:
        self._in.write("?\n")
        self._in.flush()
        return int(self._out.readline())

    def close(self) -> None:
        self._in.close()
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def _client(address: str, num_envs: int, seconds: float, seed: int, remote_env: bool, q, tls_ca=None) -> None:
    try:
        import gymnasium as gym

        import gimbal_gym  # noqa: F401

        venv: Any
        if remote_env:
            from gimbal_gym import remote

            venv = remote.make_vec(
                address, ENV, num_envs, autoreset_mode="next_step", randomization="wide", tls_ca=tls_ca
            )
        else:
            venv = gym.make_vec(
                ENV, num_envs=num_envs, vectorization_mode="vector_entry_point", randomization="wide", num_threads=1
            )
        venv.reset(seed=seed)
        rng = np.random.default_rng(seed)
        actions = rng.uniform(-0.2, 0.2, (16, num_envs, 2))
        lat = []
        steps = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            t = time.perf_counter()
            venv.step(actions[steps % 16])
            lat.append(time.perf_counter() - t)
            steps += 1
        elapsed = time.perf_counter() - t0
        venv.close()
        q.put(("ok", steps * num_envs, elapsed, lat))
    except Exception as e:  # noqa: BLE001
        q.put(("error", repr(e), 0.0, []))


def run_phase(address: str, clients: int, num_envs: int, seconds: float, remote_env: bool, tls_ca=None):
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [
        ctx.Process(target=_client, args=(address, num_envs, seconds, k, remote_env, q, tls_ca)) for k in range(clients)
    ]
    for p in procs:
        p.start()
    results = [q.get(timeout=seconds + 120) for _ in procs]
    for p in procs:
        p.join(30)
    errors = [r[1] for r in results if r[0] != "ok"]
    ok = [r for r in results if r[0] == "ok"]
    rate = sum(r[1] / r[2] for r in ok)
    lat = np.array(ok[0][3]) if ok else np.array([np.nan])
    return errors, rate, float(np.median(lat)), float(np.percentile(lat, 99))


def slow_consumer(address: str, requests: int, seconds: float, pid: int) -> tuple[int, float]:
    """Send steps and read nothing for ``seconds``; the requests the server took and its RSS then."""
    import grpc  # type: ignore[import-untyped]
    from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb  # type: ignore[import-untyped]
    from dm_env_rpc.v1 import dm_env_rpc_pb2_grpc, tensor_utils

    channel = grpc.insecure_channel(address, options=[("grpc.max_receive_message_length", -1)])
    stub = dm_env_rpc_pb2_grpc.EnvironmentStub(channel)
    n, sent, done = 512, [0], threading.Event()
    created = threading.Event()
    name = [""]

    def reqs():
        yield pb.EnvironmentRequest(
            create_world=pb.CreateWorldRequest(
                settings={"env_id": tensor_utils.pack_tensor(ENV), "num_envs": tensor_utils.pack_tensor(n)}
            )
        )
        created.wait(30)
        yield pb.EnvironmentRequest(join_world=pb.JoinWorldRequest(world_name=name[0]))
        a = {1: tensor_utils.pack_tensor(np.zeros((n, 2)))}
        for _ in range(requests):
            sent[0] += 1
            yield pb.EnvironmentRequest(step=pb.StepRequest(actions=a, requested_observations=list(range(1, 20))))
        done.wait(seconds + 30)

    responses = stub.Process(reqs())
    name[0] = next(responses).create_world.world_name
    created.set()
    time.sleep(seconds)
    held, rss = sent[0], rss_mib(pid)
    done.set()
    responses.cancel()
    channel.close()
    return held, rss


def hostile(server: ServerProcess, vanishing: int) -> tuple[dict[str, int], bool]:
    """The hostile wire against ``server``: the connections of each kind it took, and whether it
    is still up with no world alive afterwards."""
    import random
    import socket

    import grpc  # type: ignore[import-untyped]
    from dm_env_rpc.v1 import connection, tensor_utils  # type: ignore[import-untyped]
    from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb  # type: ignore[import-untyped]

    host, port = server.address.rsplit(":", 1)
    preface = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"

    def raw(payload: bytes) -> None:
        with socket.create_connection((host, int(port)), timeout=5) as s:
            s.sendall(payload)
            try:
                while s.recv(65536):
                    pass
            except OSError:
                pass

    rng = random.Random(0)
    counts: dict[str, int] = {}
    threads = [
        threading.Thread(target=raw, args=((preface if k % 3 == 0 else b"") + rng.randbytes(rng.choice([7, 5000])),))
        for k in range(200)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    counts["random bytes"] = len(threads)
    for _ in range(200):
        raw(b"GET / HTTP/1.1\r\nHost: localhost\r\n\r\n")
    counts["HTTP/1"] = 200
    settings = {"env_id": tensor_utils.pack_tensor(ENV), "num_envs": tensor_utils.pack_tensor(4)}
    create = pb.EnvironmentRequest(create_world=pb.CreateWorldRequest(settings=settings)).SerializeToString()
    channel = grpc.insecure_channel(server.address)
    call = channel.stream_stream("/dm_env_rpc.v1.Environment/Process", lambda b: b, lambda b: b)
    for k in range(200):
        try:
            for _ in call(iter([create, rng.randbytes(50 + k)])):
                pass
        except grpc.RpcError:
            pass
    channel.close()
    counts["corrupt bodies"] = 200

    def vanish() -> None:
        ch = grpc.insecure_channel(server.address)
        connection.Connection(ch).send(pb.CreateWorldRequest(settings=settings))
        ch.close()

    for _ in range(vanishing // 8):
        ts = [threading.Thread(target=vanish) for _ in range(8)]
        for t in ts:
            t.start()
        for t in ts:
            t.join(30)
    counts["vanishing clients"] = vanishing // 8 * 8
    for _ in range(4):
        slow_consumer(server.address, 2000, 3.0, server.pid)
    counts["never-reading clients"] = 4
    deadline = time.monotonic() + 15
    while server.worlds() and time.monotonic() < deadline:
        time.sleep(0.1)
    return counts, server.proc.poll() is None and server.worlds() == 0


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``gimbal-gym bench server-load``."""
    ap.add_argument("--clients", type=positive_int, default=4, help="concurrent client processes K")
    ap.add_argument(
        "--num-envs",
        type=int_list(1, 65536),
        default=(64,),
        metavar="N1,N2,...",
        help="envs per client N, or a comma list (default: 64)",
    )
    ap.add_argument("--seconds", type=positive_float(1e6, " s"), default=10.0, help="stepping time T per phase")
    ap.add_argument("--tls", action="store_true", help="also measure over TLS (a certificate made for the run)")
    ap.add_argument("--hostile", action="store_true", help="then the hostile wire (connections survived, RSS)")
    ap.add_argument("--vanishing", type=int_in(0, 100_000), default=400, help="clients that create a world and vanish")
    ap.add_argument("--slow-requests", type=positive_int, default=4000, help="steps the slow consumer sends")
    ap.add_argument("--slow-seconds", type=positive_float(1e6, " s"), default=5.0, help="how long it reads nothing")
    ap.add_argument(
        "--max-slow-growth-mib",
        type=float_in(0, 1e9, " MiB"),
        default=64.0,
        help="the server's allowed RSS growth, MiB",
    )


def run(args: argparse.Namespace) -> int:
    """The phases (module docs); exit status 1 on any error, a world left alive or too much growth."""
    sizes = list(args.num_envs)
    env = dict(os.environ)  # the interpreter's own gimbal_gym
    server = ServerProcess(env)
    tls_server = ca = None
    tmp = None
    if args.tls:
        import pathlib
        import tempfile

        from .tls import make_certificates  # the CA and server certificate of the TLS tests

        tmp = tempfile.TemporaryDirectory()
        ca, cert, key = make_certificates(pathlib.Path(tmp.name))
        tls_server = ServerProcess(env, (str(cert), str(key)))
    failed = False
    try:
        rss0 = rss_mib(server.pid)
        k, t = args.clients, args.seconds
        print(f"server {server.address}, {k} clients, {t:g} s per phase, {os.cpu_count()} cores")
        for n in sizes:
            errors, rate, med, p99 = run_phase(server.address, k, n, t, remote_env=True)
            failed |= bool(errors)
            print(
                f"N={n:5d} remote:     {rate:12,.0f} env-steps/s  step median {med * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms"
                f"  errors {len(errors)}"
            )
            for e in errors[:5]:
                print(f"  error: {e}")
            if tls_server is not None:
                errors, rate_tls, med_t, p99_t = run_phase(tls_server.address, k, n, t, True, str(ca))
                failed |= bool(errors)
                print(
                    f"N={n:5d} remote TLS: {rate_tls:12,.0f} env-steps/s  step median {med_t * 1e3:.3f} ms, "
                    f"p99 {p99_t * 1e3:.3f} ms  errors {len(errors)}  (TLS / plaintext {rate_tls / rate:.2f})"
                )
            _, rate_local, med_l, p99_l = run_phase(server.address, k, n, t, remote_env=False)
            print(
                f"N={n:5d} in-process: {rate_local:12,.0f} env-steps/s  step median {med_l * 1e3:.3f} ms, "
                f"p99 {p99_l * 1e3:.3f} ms  (remote / in-process {rate / rate_local:.2f})"
            )
        rss1 = rss_mib(server.pid)
        print(f"server RSS: {rss0:.1f} MiB before, {rss1:.1f} MiB after the load")
        held, rss_slow = slow_consumer(server.address, args.slow_requests, args.slow_seconds, server.pid)
        time.sleep(1.0)
        rss2 = rss_mib(server.pid)
        growth = rss_slow - rss1
        print(
            f"slow consumer: the server took {held} of {args.slow_requests} step requests in "
            f"{args.slow_seconds:g} s; RSS {rss_slow:.1f} MiB while held (+{growth:.1f}), {rss2:.1f} MiB after"
        )
        failed |= growth > args.max_slow_growth_mib
        if args.hostile:
            before = rss_mib(server.pid)
            counts, up = hostile(server, args.vanishing)
            after = rss_mib(server.pid)
            print("hostile wire: " + ", ".join(f"{v} {name}" for name, v in counts.items()))
            print(
                f"  after it: server {'up, no world alive' if up else 'DOWN or worlds left'}; "
                f"RSS {before:.1f} MiB before, {after:.1f} MiB after ({after - before:+.1f})"
            )
            failed |= not up or after - before > args.max_slow_growth_mib
        print("FAILED" if failed else "ok")
        return 1 if failed else 0
    finally:
        server.close()
        if tls_server is not None:
            tls_server.close()
        if tmp is not None:
            tmp.cleanup()

"""Load benchmark of the dm_env_rpc server (not a test): K client processes, each with a remote
vector env of N envs, step for T seconds against one ``gimbal-gym serve`` on loopback; then the
same K x N with the in-process vector env, in the same run; then a slow consumer.

    .venv/bin/python benches/server_load.py --clients 4 --num-envs 64 --seconds 10

Reports: errors (must be 0), env-steps/s remote and in-process, per-step latency (median and p99
of one client's step() round trip), the server's RSS before the load, after it, and during and
after a slow consumer (a client that sends --slow-requests steps of 512 envs and reads none for
--slow-seconds). Exit 1 on any error or if the slow consumer grew the server by more than
--max-slow-growth-mib. Only loopback addresses are used.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import subprocess
import sys
import threading
import time

import numpy as np

ENV = "gimbal_gym/Compensation-v0"


def rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _client(address: str, num_envs: int, seconds: float, seed: int, remote_env: bool, q) -> None:
    try:
        import gimbal_gym  # noqa: F401
        import gymnasium as gym

        if remote_env:
            from gimbal_gym import remote

            venv = remote.make_vec(address, ENV, num_envs, autoreset_mode="next_step", randomization="wide")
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


def run_phase(address: str, clients: int, num_envs: int, seconds: float, remote_env: bool):
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=_client, args=(address, num_envs, seconds, k, remote_env, q)) for k in range(clients)]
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
    import grpc
    from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Load-test the dm_env_rpc server against the in-process vector env.")
    ap.add_argument("--clients", type=int, default=4, help="concurrent client processes K (default 4)")
    ap.add_argument("--num-envs", type=int, default=64, help="envs per client N (default 64)")
    ap.add_argument("--seconds", type=float, default=10.0, help="stepping time T per phase (default 10)")
    ap.add_argument("--slow-requests", type=int, default=4000, help="steps the slow consumer sends (default 4000)")
    ap.add_argument("--slow-seconds", type=float, default=5.0, help="how long it reads nothing (default 5)")
    ap.add_argument("--max-slow-growth-mib", type=float, default=64.0, help="allowed growth (default 64)")
    args = ap.parse_args(argv)
    if min(args.clients, args.num_envs) < 1 or args.seconds <= 0:
        ap.error("--clients and --num-envs must be >= 1, --seconds > 0")
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.join(here, "envs"), os.environ.get("PYTHONPATH", "")])}
    server = subprocess.Popen(
        [sys.executable, "-m", "gimbal_gym.serve", "--host", "127.0.0.1", "--port", "0"],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = server.stdout.readline().strip()
        if not line.startswith("listening on "):
            print(f"server_load: the server did not start: {line!r}", file=sys.stderr)
            return 1
        address = line.removeprefix("listening on ")
        rss0 = rss_mib(server.pid)
        k, n, t = args.clients, args.num_envs, args.seconds
        print(f"server {address}, {k} clients x {n} envs, {t:g} s per phase, {os.cpu_count()} cores")
        errors, rate, med, p99 = run_phase(address, k, n, t, remote_env=True)
        rss1 = rss_mib(server.pid)
        print(
            f"remote:     {rate:12,.0f} env-steps/s  step latency median {med * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms"
            f"  errors {len(errors)}"
        )
        for e in errors[:5]:
            print(f"  error: {e}")
        _, rate_local, med_l, p99_l = run_phase(address, k, n, t, remote_env=False)
        print(
            f"in-process: {rate_local:12,.0f} env-steps/s  step latency median {med_l * 1e3:.3f} ms, "
            f"p99 {p99_l * 1e3:.3f} ms  (remote / in-process {rate / rate_local:.2f})"
        )
        print(f"server RSS: {rss0:.1f} MiB before, {rss1:.1f} MiB after the load")
        held, rss_slow = slow_consumer(address, args.slow_requests, args.slow_seconds, server.pid)
        time.sleep(1.0)
        rss2 = rss_mib(server.pid)
        growth = rss_slow - rss1
        print(
            f"slow consumer: the server took {held} of {args.slow_requests} step requests in "
            f"{args.slow_seconds:g} s; RSS {rss_slow:.1f} MiB while held (+{growth:.1f}), {rss2:.1f} MiB after"
        )
        ok = not errors and growth <= args.max_slow_growth_mib
        print("ok" if ok else "FAILED")
        return 0 if ok else 1
    finally:
        server.terminate()
        try:
            server.wait(20)
        except subprocess.TimeoutExpired:
            server.kill()


if __name__ == "__main__":
    sys.exit(main())

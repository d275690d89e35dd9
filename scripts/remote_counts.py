"""Instructions per env-step of a remote step, server and client counted apart, exactly (no
timing): a loopback server process and a `gimbal_gym.remote.make_vec` client, one of the two
under `valgrind --tool=callgrind`, step Compensation-v0 (`randomization="paper"`, zero actions)
for two step counts; the difference of the two runs' totals, divided by the env-steps between
them, is what one env-step costs that process. Everything a process executes in user space is
counted (the world's step, the codec, tonic and hyper, Python, numpy), the kernel's work (the
socket copies) is not.

    .venv/bin/python scripts/remote_counts.py [--num-envs 4096] [--steps 20,60] [--top 12]

Each side is counted with every step info and with `step_info_keys=()`, as the throughput
suite's `remote_vector_env` rows. `--top K` also prints each run's K largest functions (their
own instructions per env-step).

A caveat on reading them: valgrind counts one iteration of a `rep movsb`/`rep stosb` as one
instruction, and glibc's `memcpy`/`memset` use them for copies above a few KiB, so there the count
is nearer the bytes moved than the instructions.

A developer's tool of the source tree, as `scripts/kernel_counts.py`: it needs valgrind, the
built extension in `envs/gimbal_gym` and the remote extra (`dm-env-rpc`).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "envs"))
sys.path.insert(0, os.path.join(ROOT, "scripts"))

from callgrind_runs import callgrind, difference, environment, functions  # noqa: E402
from gimbal_gym.bench.remote_rate import SERVER_PROGRAM  # noqa: E402  (the suite's server)

CLIENT = """
import sys
import numpy as np
from gimbal_gym import remote
address, n, steps, infos = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
kw = {"randomization": "paper"}
if infos == "none":
    kw["step_info_keys"] = ()
# (a connect timeout for a client under valgrind on a loaded machine, which starts slowly)
env = remote.make_vec(address, "gimbal_gym/Compensation-v0", n, timeout=300.0, **kw)
env.reset(seed=0)
a = np.zeros((n, 2))
for _ in range(steps):
    env.step(a)
env.close()
"""


def run(side: str, n: int, steps: int, infos: str, out: str) -> None:
    """One session of `steps` steps, the process `side` ("server" or "client") under
    callgrind, its profile written to `out` (the server's stderr, valgrind's report among it,
    to `out.server.log`)."""
    env = environment()
    server_cmd = [sys.executable, "-c", SERVER_PROGRAM]
    if side == "server":
        server_cmd = callgrind(out) + server_cmd
    with open(out + ".server.log", "w") as log:
        server = subprocess.Popen(
            server_cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log, text=True, env=env
        )
        try:
            assert server.stdout is not None
            address = server.stdout.readline().strip()
            if ":" not in address:
                raise RuntimeError("the server did not start")
            client_cmd = [sys.executable, "-c", CLIENT, address, str(n), str(steps), infos]
            if side == "client":
                client_cmd = callgrind(out) + client_cmd
            done = subprocess.run(client_cmd, env=env, capture_output=True, text=True)
            if done.returncode != 0:  # (what the client said: valgrind's report and the traceback)
                raise RuntimeError(f"the client exited with status {done.returncode}: {done.stderr[-3000:]}")
        finally:
            if server.stdin is not None:
                server.stdin.close()
            server.wait(600)
    if server.returncode != 0:
        with open(out + ".server.log") as f:
            raise RuntimeError(f"the server exited with status {server.returncode}: {f.read()[-2000:]}")


def counts(n: int, steps: tuple[int, int], work: str) -> dict[tuple[str, str], dict[str, float]]:
    """Per (side, step infos): instructions per env-step, by function and `"total"`."""
    result = {}
    for side in ("server", "client"):
        for infos in ("all", "none"):
            runs = []
            for s in steps:
                out = os.path.join(work, f"cg.{side}.{infos}.{s}")
                run(side, n, s, infos, out)
                runs.append(functions(out))
            result[(side, infos)] = difference(runs[0], runs[1], n * (steps[1] - steps[0]))
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=4096)
    ap.add_argument("--steps", default="20,60", help="the two step counts whose difference is counted")
    ap.add_argument("--top", type=int, default=0, help="also print each run's K largest functions")
    a = ap.parse_args()
    s1, s2 = (int(x) for x in a.steps.split(","))
    with tempfile.TemporaryDirectory() as work:
        c = counts(a.num_envs, (s1, s2), work)
    print("| side | step infos | instructions per env-step |\n|---|---|---:|")
    for (side, infos), by in c.items():
        print(f"| {side} | {infos} | {by['total']:,.0f} |")
    if a.top:
        for (side, infos), by in c.items():
            print(f"\n{side}, step infos {infos}:")
            top = sorted(((v, k) for k, v in by.items() if k != "total"), reverse=True)[: a.top]
            for v, k in top:
                print(f"  {v:8.1f}  {k[:140]}")


if __name__ == "__main__":
    sys.exit(main())

"""Instructions per call of the Python front end, exactly (no timing): a loop of the vector
env's `step` (`CompensationVectorEnv` made by `gymnasium.make_vec`, Compensation-v0 with
`randomization="paper"`, zero actions, one thread, `copy=False` as the throughput suite's
native rows) against a loop of the
bare `Batch.step` of the same batch, each under `valgrind --tool=callgrind` for two step counts;
the difference of the two runs' totals, divided by the calls between them, is what one call
costs. The vector env's call beyond `Batch.step`'s is its front end: the action's conversion,
the lent results, the info dict and the Python code around them. The single env
(`CompensationEnv.step` of `gymnasium.make(...).unwrapped`, one env) is counted the same way, and so is the asynchronous vector env
(`batch_size = num_envs / 2`): a `recv` and the `send` of its envs against the bare
`Batch.recv_arrays` and `Batch.send`, per pair of calls (half the envs).

    .venv/bin/python scripts/front_end_counts.py [--num-envs 256] [--steps 100,300] [--top 12]

Each loop is counted with every step info and with `step_info_keys=()`. `--top K` also prints
the K functions that add the most to the vector env's call (their own instructions per call,
the vector env's loop against the bare one's).

A developer's tool of the source tree, as `scripts/remote_counts.py`: it needs valgrind and the
built extension in `envs/gimbal_gym`.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts"))

from callgrind_runs import callgrind, difference, environment, functions  # noqa: E402

LOOP = """
import sys
import gymnasium as gym
import numpy as np
import gimbal_gym
env, loop, n, steps, infos = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
ENV = "gimbal_gym/Compensation-v0"
kw = {"randomization": "paper"}
if infos == "none":
    kw["step_info_keys"] = ()
# (made as users make them: gymnasium's make sets the env's spec, and the env's own code runs)
vector = lambda **k: gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", **k).unwrapped
if env == "async":
    e = vector(num_threads=1, copy=False, batch_size=n // 2, **kw)
    e.async_reset(seed=0)
    e.send(np.zeros((n // 2, 2)), e.recv()[-1])
    a, b, fields = np.zeros((n // 2, 2)), e._batch, e._recv_outputs[0]
    for _ in range(steps):
        if loop == "env":
            e.send(a, e.recv()[-1])
        else:
            b.send(a, b.recv_arrays(None, fields)[0])
    sys.exit(0)
if env == "vector":
    e = vector(num_threads=1, copy=False, **kw)
    a = np.zeros((n, 2))
else:
    e = gym.make(ENV, episode_steps=10**9, **kw).unwrapped
    a = np.zeros(2)
e.reset(seed=0)
step = e.step if loop == "env" else e._batch.step
bare = a.reshape(-1, 2)
for _ in range(steps):
    step(a) if loop == "env" else step(bare)
"""


def per_call(env: str, loop: str, n: int, steps: tuple[int, int], infos: str, work: str) -> dict[str, float]:
    """Instructions per call of `loop` ("env": the env's `step`; "bare": `Batch.step`) of the
    `env` ("vector" of `n` envs, "single", or "async": `n` envs received and sent in halves, a
    call being a `recv` and its `send`), by function and `"total"`."""
    runs = []
    for s in steps:
        out = os.path.join(work, f"cg.{env}.{loop}.{infos}.{s}")
        cmd = [*callgrind(out), sys.executable, "-c", LOOP, env, loop, str(n), str(s), infos]
        subprocess.run(cmd, check=True, env=environment(), capture_output=True)
        runs.append(functions(out))
    return difference(runs[0], runs[1], steps[1] - steps[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=256, help="the vector env's envs")
    ap.add_argument("--steps", default="100,300", help="the two step counts whose difference is counted")
    ap.add_argument("--top", type=int, default=0, help="also print the K functions that add the most")
    a = ap.parse_args()
    steps = tuple(int(x) for x in a.steps.split(","))
    assert len(steps) == 2
    print(
        "| env | step infos | the env's call | the bare call | front end | per env-step |\n|---|---|---:|---:|---:|---:|"
    )
    tops = []
    with tempfile.TemporaryDirectory() as work:
        for env, n in (("vector", a.num_envs), ("single", 1), ("async", a.num_envs)):
            for infos in ("all", "none"):
                full = per_call(env, "env", n, steps, infos, work)
                bare = per_call(env, "bare", n, steps, infos, work)
                extra = full["total"] - bare["total"]
                name = {"vector": f"vector, {n} envs", "single": "single", "async": f"async, {n // 2} of {n} envs"}[env]
                per = n // 2 if env == "async" else n
                print(
                    f"| {name} | {infos} | {full['total']:,.0f} | {bare['total']:,.0f} | {extra:,.0f} | {extra / per:,.1f} |"
                )
                adds = {k: full.get(k, 0) - bare.get(k, 0) for k in set(full) | set(bare) if k != "total"}
                tops.append((name, infos, adds))
    for name, infos, adds in tops if a.top else ():
        print(f"\n{name}, step infos {infos}:")
        for k, v in sorted(adds.items(), key=lambda kv: -kv[1])[: a.top]:
            print(f"  {v:9.1f}  {k[:140]}")


if __name__ == "__main__":
    sys.exit(main())

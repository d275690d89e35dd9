"""Golden rollouts of the vector env: seeded rollouts of the three tasks in the three autoreset
modes, stepped synchronously (``step``) and asynchronously (``batch_size``: ``send``/``recv``,
rows in completion order), long enough to cross several episode ends and their resets. What the
env returns (observations, rewards, the flags and every numeric info, ``final_obs`` and
``final_info`` included) is hashed env by env and compared with the hashes pinned in
``tests/golden/rollouts.json``, as is the hash that ``gimbal-gym bench rollout-hash`` prints
(:mod:`gimbal_gym.bench.rollout_hash`). Part
``infos`` hashes the info keys that were pinned first (``PINNED_INFOS``: a key added since does not
move it), part ``metrics`` the keys added since: ``saturated``, the plant parameters of the reset
infos and ``info["episode"]`` but its wall time ``t``. Both kernels (``kernel="scalar"`` and
``"simd"``) must give the pinned hashes.

A refactor must leave every hash as it is. A change of behaviour that is meant re-pins them:
``python tests/python/test_golden.py --update`` (say why in the commit). On a mismatch the test
names each case and part (obs, reward, flags, infos) that changed. The Rust engine's own golden
rollouts are ``tests/golden/main.rs``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import gimbal_gym  # noqa: F401  (registers the envs)
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym.bench.rollout_hash import GOLDEN_KEY, rollout_hash

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "tests" / "golden" / "rollouts.json"
TASKS = ("Compensation", "Tracking", "Stabilization")
MODES = ("next_step", "same_step", "disabled")
N = 70  # above the batch's parallel threshold (64): two threads step it
STEPS = 120  # per env; episodes of 37 steps: three episode ends and their resets
SEED = 5
RECV = 16  # batch_size of the asynchronous rollouts
PARTS = ("obs", "reward", "flags", "infos", "metrics")
# the info keys as they were pinned first, hashed in part "infos"; the others go to "metrics"
PINNED_INFOS = frozenset(
    (
        "reward_tracking",
        "reward_action",
        "reward_smoothness",
        "delta_u_true",
        "delta_u_measured",
        "u_d",
        "torque",
        "error",
        "state",
        "qdd",
        "diverged",
        "episode_key",
        "final_obs",
        "final_info",
    )
)
WALL_TIME = "t"  # of info["episode"]: differs from run to run


def action(i: int, k: int) -> np.ndarray:
    """Env ``i``'s action at its ``k``-th step."""
    return np.array([0.9 * np.sin(7 * k + 13 * i), 0.9 * np.cos(5 * k + 3 * i)])


def _make(task: str, mode: str, batch_size: int | None, kernel: str | None = None):
    return gym.make_vec(
        f"gimbal_gym/{task}-v0",
        num_envs=N,
        vectorization_mode="vector_entry_point",
        num_threads=2,
        autoreset_mode=mode,
        episode_steps=37,
        randomization="wide",
        batch_size=batch_size,
        kernel=kernel,
    )


def _info_bytes(infos: dict, j: int, pinned: bool = True) -> bytes:
    """Row ``j`` of a vector info dict, the entries whose mask is set, keys sorted, as bytes: the
    keys of ``PINNED_INFOS`` (``pinned``) or the others (``final_info`` holds both)."""
    out = []
    for key in sorted(infos):
        if key.startswith("_") or not infos["_" + key][j]:
            continue
        v = infos[key]
        if key == "final_info":
            out.append(b"final_info{" + _info_bytes(v, j, pinned) + b"}")
        elif (key in PINNED_INFOS) != pinned:
            continue
        elif isinstance(v, dict):  # info["episode"]
            rows = [(k, np.asarray(v[k][j])) for k in sorted(v) if k != WALL_TIME]
            out.append(f"{key}{{".encode() + b",".join(f"{k}:{x.dtype.str}:".encode() + x.tobytes() for k, x in rows))
        else:
            x = np.asarray(v[j])
            out.append(f"{key}:{x.dtype.str}:".encode() + x.tobytes())
    return b";".join(out)


class Streams:
    """Per part, per env, a hash of every row the env produced, in order."""

    def __init__(self) -> None:
        self.h = {p: [hashlib.sha256() for _ in range(N)] for p in PARTS}
        self.steps = np.zeros(N, dtype=int)  # step rows recorded per env

    def reset_row(self, obs: np.ndarray, j: int, i: int) -> None:
        """A row that an explicit reset returned: its observation (reset infos differ in form
        between ``reset`` and ``recv``)."""
        self.h["obs"][i].update(obs[j].tobytes())
        self.h["flags"][i].update(b"R")

    def step_row(self, result: tuple, j: int, i: int) -> None:
        obs, rew, term, trunc, infos = result[:5]
        self.h["obs"][i].update(obs[j].tobytes())
        self.h["reward"][i].update(rew[j].tobytes())
        self.h["flags"][i].update(bytes([2 * bool(term[j]) + bool(trunc[j])]))
        self.h["infos"][i].update(_info_bytes(infos, j))
        self.h["metrics"][i].update(_info_bytes(infos, j, pinned=False))
        self.steps[i] += 1

    def digest(self) -> dict[str, str]:
        out = {}
        for p in PARTS:
            all_envs = hashlib.sha256()
            for h in self.h[p]:
                all_envs.update(h.digest())
            out[p] = all_envs.hexdigest()
        return out


def sync_rollout(task: str, mode: str, kernel: str | None = None) -> dict[str, str]:
    """Every env steps together; under DISABLED the envs that ended are reset
    (``reset_mask``) before the next step."""
    env = _make(task, mode, None, kernel)
    s = Streams()
    obs, _ = env.reset(seed=SEED)
    for i in range(N):
        s.reset_row(obs, i, i)
    for k in range(STEPS):
        r = env.step(np.stack([action(i, k) for i in range(N)]))
        for i in range(N):
            s.step_row(r, i, i)
        ended = r[2] | r[3]
        if mode == "disabled" and k < STEPS - 1 and ended.any():
            obs, _ = env.reset(options={"reset_mask": ended})
            for i in np.flatnonzero(ended):
                s.reset_row(obs, i, i)
    env.close()
    return s.digest()


def async_rollout(task: str, mode: str, kernel: str | None = None) -> dict[str, str]:
    """Every env is sent its next action as soon as ``recv`` returns it (under DISABLED an env
    that ended is sent its reset first); the first ``STEPS`` steps of each env are recorded."""
    env = _make(task, mode, RECV, kernel)
    s = Streams()
    pool = env.unwrapped._batch
    env.async_reset(seed=SEED)
    sent = np.zeros(N, dtype=int)
    resetting = np.ones(N, dtype=bool)  # the next row of the env is a reset's
    while (s.steps < STEPS).any():
        r = env.recv()
        ids = r[5]
        step, resets = [], []
        for j, i in enumerate(ids):
            record = s.steps[i] < STEPS
            was_reset = resetting[i]
            if was_reset:
                if record:
                    s.reset_row(r[0], j, i)
                resetting[i] = False
            elif record:
                s.step_row(r, j, i)
            if mode == "disabled" and not was_reset and (r[2][j] or r[3][j]):
                resets.append(i)
                resetting[i] = True
            else:
                step.append(i)
        if step:
            env.send(np.stack([action(i, sent[i]) for i in step]), step)
            sent[step] += 1
        if resets:
            pool.send_reset(np.array(resets, dtype=np.int64), [None] * len(resets))
    env.close()
    return s.digest()


def compute(kernel: str | None = None) -> dict:
    """Every case's hashes and the bench's hash, stepped by ``kernel`` (None: the default)."""
    cases = {}
    for task in TASKS:
        for mode in MODES:
            cases[f"{task.lower()}/{mode}/sync"] = sync_rollout(task, mode, kernel)
            cases[f"{task.lower()}/{mode}/async"] = async_rollout(task, mode, kernel)
    return {"cases": cases, GOLDEN_KEY: rollout_hash(kernel)}


def diff(want: dict, got: dict) -> list[str]:
    """One line per case (and part) whose hash changed."""
    lines = []
    for case, parts in want["cases"].items():
        g = got["cases"].get(case)
        if g is None:
            lines.append(f"{case}: no longer computed")
            continue
        changed = [p for p, h in parts.items() if g.get(p) != h]
        if changed:
            lines.append(f"{case}: {', '.join(changed)}")
    lines += [f"{c}: not pinned" for c in got["cases"] if c not in want["cases"]]
    if want.get(GOLDEN_KEY) != got[GOLDEN_KEY]:
        lines.append(f"{GOLDEN_KEY}: {want.get(GOLDEN_KEY)} -> {got[GOLDEN_KEY]}")
    return lines


@pytest.mark.parametrize("kernel", ["scalar", "simd"])
def test_rollouts_are_hash_identical_to_the_golden_ones(kernel):
    """Both kernels give the pinned rollouts (the SIMD kernel's lanes: the scalar bits)."""
    got = compute(kernel)
    want = json.loads(GOLDEN.read_text())
    changed = diff(want, got)
    assert not changed, (
        f"the rollouts of the {kernel} kernel changed (case: parts whose hashes differ from {GOLDEN.relative_to(ROOT)}):\n  "
        + "\n  ".join(changed)
        + "\nIf the change of behaviour is intended, re-pin with: python tests/python/test_golden.py --update"
    )
    # per env, synchronous and asynchronous stepping return the same rows
    for case, parts in got["cases"].items():
        if case.endswith("/async"):
            assert parts == got["cases"][case.replace("/async", "/sync")], case


def test_a_changed_rollout_is_named_with_its_part():
    want = {"cases": {"a/next_step/sync": dict.fromkeys(PARTS, "0"), "b/x/sync": {}}, GOLDEN_KEY: "1"}
    got = {
        "cases": {"a/next_step/sync": {**dict.fromkeys(PARTS, "0"), "reward": "9"}, "c/y/async": {}},
        GOLDEN_KEY: "1",
    }
    assert diff(want, got) == ["a/next_step/sync: reward", "b/x/sync: no longer computed", "c/y/async: not pinned"]
    assert diff(want, {**got, "cases": want["cases"]}) == []


if __name__ == "__main__":
    result = compute()
    if "--add-parts" in sys.argv[1:]:
        # pin the parts not pinned yet, leaving every pinned hash as it is
        pinned = json.loads(GOLDEN.read_text())
        for case, parts in result["cases"].items():
            for part, h in parts.items():
                pinned["cases"].setdefault(case, {}).setdefault(part, h)
        GOLDEN.write_text(json.dumps(pinned, indent=2, sort_keys=True) + "\n")
        print(f"added the new parts to {GOLDEN}")
    elif "--update" in sys.argv[1:]:
        GOLDEN.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
        print(f"wrote {GOLDEN}")
    else:
        print(json.dumps(result, indent=2, sort_keys=True))

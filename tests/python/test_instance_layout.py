"""Every env makes all its attributes in ``__init__``, the same ones whatever its arguments, and at
most ``MAX_ATTRIBUTES`` of them (``gimbal_gym._attributes``): otherwise a later instance of the class
needs a name that no longer fits CPython's shared table of attribute names, gets a real dict, and
every attribute load of its step takes the slow path. Checked two ways: by the attributes an
instance has after construction and after a workout (resets, seeded or not, steps past episode
ends, options assigned and refused, ``spec``, ``np_random``, a pickle, ``close``), and by the
bytecode CPython specialized for the step of an env made after several others (a subprocess, for a
fresh interpreter)."""

from __future__ import annotations

import ast
import pickle
import subprocess
import sys
import textwrap

import gimbal_gym  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym import envs as single
from gimbal_gym import vector
from gimbal_gym._attributes import MAX_ATTRIBUTES

ENV = "gimbal_gym/Compensation-v0"


def names(env) -> set[str]:
    return set(vars(env))  # (materializes this throwaway instance's dict: fine in a test)


def workout(env, vector_env: bool) -> None:
    """Everything a user does to an env that gymnasium or the env might add attributes in."""
    env.spec = gym.spec(ENV)
    a = np.zeros(env.action_space.shape)
    for seed in (3, None):
        env.reset(seed=seed)
        for _ in range(5):  # (past an episode's end: episode_steps=2)
            out = env.step(a)
            if not vector_env and (out[2] or out[3]):
                env.reset()
    env.np_random.random()
    env.np_random_seed  # noqa: B018
    env.step_info_keys = ["error"]
    env.episode_statistics = False
    with pytest.raises(TypeError):
        env.reset_info_keys = 3
    env.step_info_keys = None
    env.episode_statistics = True
    if "remote" not in type(env).__module__:  # (a remote env holds a connection: no pickle)
        pickle.dumps(env)
    env.close()


def check(make, vector_env: bool, variants: dict[str, dict]) -> None:
    made = {}
    for name, kwargs in variants.items():
        env = make(**kwargs)
        made[name] = names(env)
        assert len(made[name]) <= MAX_ATTRIBUTES, (name, len(made[name]), sorted(made[name]))
        workout(env, vector_env)
        assert names(env) - made[name] == set(), (name, "made after __init__")
    first = next(iter(made.values()))
    for name, got in made.items():
        assert got == first, (name, "other attributes than", next(iter(made)), got ^ first)


def test_the_single_env_makes_its_attributes_in_init():
    for cls in (single.CompensationEnv, single.TrackingEnv, single.StabilizationEnv):
        check(
            cls,
            False,
            {
                "plain": dict(episode_steps=2),
                "rendering": dict(episode_steps=2, render_mode="rgb_array", info_plant=True),
                "no infos": dict(episode_steps=2, step_info_keys=(), episode_statistics=False),
            },
        )


def test_the_vector_env_makes_its_attributes_in_init():
    for cls in (vector.CompensationVectorEnv, vector.TrackingVectorEnv, vector.StabilizationVectorEnv):
        check(
            cls,
            True,
            {
                "plain": dict(num_envs=3, episode_steps=2),
                "same step": dict(num_envs=3, episode_steps=2, autoreset_mode="same_step", copy=False),
                "rendering": dict(num_envs=2, episode_steps=2, render_mode="rgb_array", info_plant=True),
                "async": dict(num_envs=4, episode_steps=2, batch_size=2, num_threads=1),
            },
        )


def test_the_async_env_after_send_and_recv_has_no_new_attributes():
    env = vector.CompensationVectorEnv(num_envs=4, episode_steps=2, batch_size=2, num_threads=1)
    made = names(env)
    env.async_reset(seed=0)
    for _ in range(6):
        *_, ids = env.recv()
        env.send(np.zeros((len(ids), 2)), ids)
    env.close()
    assert names(env) - made == set()


def test_the_remote_env_makes_its_attributes_in_init(loopback_server):
    from gimbal_gym import remote

    def make(**kwargs):
        return remote.make_vec(loopback_server.address, ENV, **kwargs)

    check(
        make,
        True,
        {
            "plain": dict(num_envs=3, episode_steps=2),
            "same step": dict(num_envs=3, episode_steps=2, autoreset_mode="same_step", step_info_keys=()),
        },
    )


# ---- the mechanism, in a fresh interpreter --------------------------------------------------
SPECIALIZED = """
import collections, dis, io, sys
import gymnasium as gym, numpy as np, gimbal_gym

def made(kind, seed):
    if kind == "vector":
        env = gym.make_vec("gimbal_gym/Compensation-v0", 4, vectorization_mode="vector_entry_point",
                           num_threads=1, step_info_keys=())
    elif kind == "single":
        env = gym.make("gimbal_gym/Compensation-v0", step_info_keys=())
    else:
        from gimbal_gym import remote
        env = remote.make_vec(sys.argv[2], "gimbal_gym/Compensation-v0", 4, step_info_keys=())
    env = env.unwrapped
    env.reset(seed=seed)
    return env

kind = sys.argv[1]
keep = [made(kind, None) for _ in range(6)]  # (unseeded: gymnasium makes no generator)
env = made(kind, 0)  # (seeded, made by make after six others: gymnasium's late attributes)
a = np.zeros(env.action_space.shape)
for _ in range(200):
    r = env.step(a)
    if kind == "single" and (r[2] or r[3]):
        env.reset()
buf = io.StringIO()
dis.dis(type(env).step, adaptive=True, file=buf)
print(dict(collections.Counter(w for w in buf.getvalue().split() if w.startswith("LOAD_ATTR_"))))
"""


@pytest.mark.skipif(
    sys.implementation.name != "cpython" or not (3, 11) <= sys.version_info[:2] <= (3, 13),
    reason="the specialized instructions' names are CPython 3.11-3.13's",
)
@pytest.mark.parametrize("kind", ["single", "vector", "remote"])
def test_an_env_made_after_others_keeps_fast_attribute_loads(kind, request):
    address = request.getfixturevalue("loopback_server").address if kind == "remote" else ""
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(SPECIALIZED), kind, address],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    loads = ast.literal_eval(out.stdout.strip().splitlines()[-1])  # (the counts, a dict)
    assert loads.get("LOAD_ATTR_INSTANCE_VALUE", 0) > 0, loads
    assert "LOAD_ATTR_WITH_HINT" not in loads, loads  # (the instance's attributes in a dict)

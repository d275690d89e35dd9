"""A refused call leaves the env as it was, and the remote env takes and refuses what the
in-process env does (an adversarial probe's findings):

- a seeded reset refused for its options leaves the seeding as it was: the generator, its seed,
  and which sub-envs were seeded (else a later unseeded reset went on from the refused seed);
- the remote env reads a Fortran-ordered or strided actions array in row-major order, as the
  in-process env does (it sent the column-major buffer as it was);
- it refuses NaN and +-inf actions with the in-process env's NonFiniteError (it clipped inf to
  1 and stepped);
- it ignores the ``plant_params`` rows of envs a masked reset does not reset, as the in-process
  env does (it sent them, and the server refused a bad value there).
"""

from __future__ import annotations

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
import pytest

ENV = "gimbal_gym/Compensation-v0"
K = len(gg.vector.GimbalVectorEnv.plant_param_names)


def single():
    return gym.make(ENV, episode_steps=4).unwrapped


def vector(**kw):
    return gym.make_vec(ENV, 3, vectorization_mode="vector_entry_point", episode_steps=4, **kw).unwrapped


def bad_params(n: int | None) -> np.ndarray:
    """``plant_params`` that every env refuses: a value that is not finite."""
    p = np.full(K if n is None else (n, K), np.nan)
    p[..., 0] = np.inf
    return p


def same(a, b):
    """Two results (a reset's or a step's tuple) alike bit for bit, infos included (but the
    episode's wall time ``t``)."""
    assert len(a) == len(b)
    for x, y in zip(a, b):
        if isinstance(x, dict):
            x, y = (
                {k: ({e: s for e, s in v.items() if e != "t"} if k == "episode" else v) for k, v in i.items()}
                for i in (x, y)
            )
            np.testing.assert_equal(x, y)
        else:
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("kind", ["single", "vector"])
def test_a_refused_seeded_reset_leaves_the_seeding_as_it_was(kind):
    make = single if kind == "single" else vector
    n = None if kind == "single" else 3
    env, twin = make(), make()
    a = np.zeros(env.action_space.shape)
    for e in (env, twin):
        e.reset(seed=3)
        e.step(a)
    before = (env.np_random_seed, np.copy(env._seeded), env.np_random.bit_generator.state)
    with pytest.raises(ValueError, match="plant_params"):
        env.reset(seed=7, options={"plant_params": bad_params(n)})
    assert env.np_random_seed == before[0]
    np.testing.assert_array_equal(env._seeded, before[1])
    assert env.np_random.bit_generator.state == before[2]
    # an unseeded reset goes on from seed 3's streams, as the twin's
    same(env.reset(), twin.reset())
    same(env.step(a), twin.step(a))


@pytest.mark.parametrize("kind", ["single", "vector"])
def test_a_reset_interrupted_after_it_was_applied_keeps_its_seeding(kind, monkeypatch):
    """A Ctrl-C after the batch took the reset (here in ``_record``) keeps the new seeding,
    which the envs run on: a later unseeded reset goes on from seed 7's streams, as the twin's."""
    make = single if kind == "single" else vector
    env, twin = make(), make()
    twin.reset(seed=7)

    def interrupted(*args):
        monkeypatch.undo()
        raise KeyboardInterrupt

    monkeypatch.setattr(env, "_record", interrupted)
    with pytest.raises(KeyboardInterrupt):
        env.reset(seed=7)
    assert env.np_random_seed == 7
    same(env.reset(), twin.reset())


def test_a_never_seeded_env_stays_unseeded_after_a_refused_seeded_reset():
    env = single()
    with pytest.raises(ValueError, match="plant_params"):
        env.reset(seed=7, options={"plant_params": np.zeros(3)})
    assert env._seeded is False and env._np_random is None
    # (an unseeded reset draws a random seed, not the refused 7's streams)
    keys = {int(env.reset()[1]["episode_key"][0]) for _ in range(2)}
    assert 7 not in keys


def test_a_refused_async_reset_leaves_the_seeding_as_it_was():
    env = vector(batch_size=3, num_threads=1)
    env.async_reset(seed=1)
    env.recv()
    env.send(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="in flight"):
        env.async_reset(seed=5)  # (every env is in flight)
    assert env.np_random_seed == 1


def test_empty_env_ids_are_named_as_empty():
    env = vector(batch_size=3, num_threads=1)
    env.async_reset(seed=0)
    env.recv()
    for ids in ([], np.array([], dtype=np.int64)):  # (a list reads as float64: not the dtype's error)
        with pytest.raises(ValueError, match="env_ids must not be empty"):
            env.send(np.zeros((0, 2)), ids)
    assert env.in_flight == 0


# ---- the remote env ------------------------------------------------------------------------
@pytest.fixture
def pair(loopback_server):
    """A remote env and its in-process twin, reset with the same seed."""
    from gimbal_gym import remote

    far = remote.make_vec(loopback_server.address, ENV, 3, episode_steps=4)
    near = vector()
    far.reset(seed=3)
    near.reset(seed=3)
    yield far, near
    far.close()


#: The layouts a policy's actions may come in, each holding the C-ordered array it is given.
LAYOUTS = {
    "fortran": np.asfortranarray,
    "transposed": lambda a: np.ascontiguousarray(a.T).T,
    "strided": lambda a: np.repeat(a, 2, axis=0)[::2],
    "reversed": lambda a: np.ascontiguousarray(a[::-1])[::-1],
}


def test_the_remote_env_reads_any_layout_of_actions_in_row_major_order(pair):
    far, near = pair
    for k, (name, layout) in enumerate(LAYOUTS.items()):
        base = np.array([[0.1, -0.2], [0.3, -0.4], [0.5, -0.6]]) * (1 - k / 10)
        a = layout(base)
        assert not a.flags.c_contiguous and np.array_equal(a, base), name
        got, want = far.step(a), near.step(base)
        for g, w in zip(got[:4], want[:4]):
            np.testing.assert_array_equal(g, w, err_msg=name)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_remote_env_refuses_non_finite_actions_as_in_process(pair, bad):
    far, near = pair
    a = np.zeros((3, 2))
    a[1, 1] = bad
    for env in (far, near):
        with pytest.raises(gg.NonFiniteError, match=r"actions\[1, 1\]"):
            env.step(a)
    same(far.step(np.zeros((3, 2))), near.step(np.zeros((3, 2))))  # (nothing stepped)


def test_the_remote_env_ignores_the_params_of_envs_a_masked_reset_leaves(pair):
    far, near = pair
    p = np.full((3, K), np.nan)
    p[1, 0] = np.inf  # (env 1 is not reset: neither env reads its row)
    options = {"plant_params": p, "reset_mask": np.array([True, False, True])}
    same(far.reset(seed=5, options=options), near.reset(seed=5, options=options))
    same(far.step(np.zeros((3, 2))), near.step(np.zeros((3, 2))))


def test_the_remote_env_names_an_integer_argument_out_of_range(loopback_server):
    from gimbal_gym import remote

    with pytest.raises(ValueError, match="episode_steps"):
        remote.make_vec(loopback_server.address, ENV, 2, episode_steps=2**64)


def test_numpy_integers_configure_an_env_as_python_ints_do():
    a, b = gym.make(ENV, episode_steps=np.int64(5)).unwrapped, gym.make(ENV, episode_steps=5).unwrapped
    same(a.reset(seed=2), b.reset(seed=2))
    with pytest.raises(TypeError, match="configuration value"):
        gym.make(ENV, episode_steps=np.datetime64("2026-01-01"))


# ---- the actions of envs that a step autoresets ------------------------------------------------
def ended_row_actions(bad: float) -> list[np.ndarray]:
    """Five steps' actions for 3 envs of 4-step episodes: at the fifth, NEXT_STEP autoresets
    every env, and env 1's action there is ``bad``."""
    steps = [np.full((3, 2), 0.1 * (k + 1)) for k in range(5)]
    steps[4][1] = bad
    return steps


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_the_action_of_an_env_that_autoresets_is_ignored_as_sync_vector_env_ignores_it(bad, loopback_server):
    from gimbal_gym import remote

    sync = gym.make_vec(ENV, 3, vectorization_mode="sync", episode_steps=4)
    far = remote.make_vec(loopback_server.address, ENV, 3, episode_steps=4)
    envs = {"native": vector(), "async": vector(batch_size=3), "remote": far}
    want = [sync.reset(seed=2)] + [sync.step(a) for a in ended_row_actions(bad)]
    for name, env in envs.items():
        got = [env.reset(seed=2)] + [env.step(a) for a in ended_row_actions(bad)]
        for k, (g, w) in enumerate(zip(got, want)):
            for x, y in zip(g[:-1], w[:-1]):  # (the infos differ: SyncVectorEnv's have no episode keys)
                np.testing.assert_array_equal(x, y, err_msg=f"{name}, call {k}")
    far.close()


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_a_non_finite_action_of_an_env_that_steps_is_refused(mode, loopback_server):
    from gimbal_gym import remote

    far = remote.make_vec(loopback_server.address, ENV, 3, episode_steps=4, autoreset_mode=mode)
    for env in (vector(autoreset_mode=mode), vector(autoreset_mode=mode, batch_size=3), far):
        env.reset(seed=2)
        steps = ended_row_actions(np.nan)
        for a in steps[:4]:
            env.step(a)
        a = steps[4]
        a[0, 0] = np.inf  # (NEXT_STEP: env 0 autoresets too; SAME_STEP: every env steps)
        if mode == "next_step":
            env.step(a)  # every NaN and inf is in a row that autoresets
            a = np.zeros((3, 2))
            a[2, 1] = np.nan
        with pytest.raises(gg.NonFiniteError, match=r"actions\[[02], [01]\]"):
            env.step(a)
    far.close()


# ---- the classes of gymnasium's errors ---------------------------------------------------------
def test_errors_are_gymnasium_s_classes_and_the_builtin_ones(loopback_server):
    from gimbal_gym import remote

    for env in (single(), vector()):
        for bad in (-1, 1.5):
            with pytest.raises(gym.error.Error, match="seed"):
                env.reset(seed=bad)
            with pytest.raises(ValueError, match="seed"):
                env.reset(seed=bad)
    far = remote.make_vec(loopback_server.address, ENV, 3, episode_steps=4)
    for env in (vector(), vector(batch_size=3), far):
        env.reset(seed=0)
        for mask, kind in (([True, False, True], TypeError), (np.array([1, 0, 1]), TypeError)):
            with pytest.raises(kind, match="reset_mask"):
                env.reset(options={"reset_mask": mask})
            with pytest.raises(ValueError, match="reset_mask"):
                env.reset(options={"reset_mask": mask})
        with pytest.raises(ValueError, match="reset_mask") as e:
            env.reset(options={"reset_mask": np.ones(2, dtype=bool)})
        assert not isinstance(e.value, TypeError)
    for env, builtin in ((vector(batch_size=3), ValueError), (far, RuntimeError)):
        env.reset(seed=0)
        env.close()
        for call, args in ((env.step, (np.zeros((3, 2)),)), (env.reset, ())):
            with pytest.raises(gym.error.ClosedEnvironmentError, match="closed"):
                call(*args)
            with pytest.raises(builtin, match="closed"):
                call(*args)


@pytest.mark.parametrize("first", [False, True])
def test_the_action_of_an_env_a_masked_reset_left_is_ignored_alike_everywhere(first, loopback_server):
    """An env that a masked reset left to autoreset at the next step (it had ended; or, with
    ``first``, it was never reset) takes any action, in process, asynchronous and remote alike
    (and as SyncVectorEnv, which a never-reset sub-env would fail)."""
    from gimbal_gym import remote

    far = remote.make_vec(loopback_server.address, ENV, 3, episode_steps=4)
    envs = {"native": vector(), "async": vector(batch_size=3), "remote": far}
    if not first:
        envs["sync"] = gym.make_vec(ENV, 3, vectorization_mode="sync", episode_steps=4)
    mask = np.array([True, False, True])
    a = np.full((3, 2), 0.2)
    a[1] = np.nan
    got = {}
    for name, env in envs.items():
        if not first:
            env.reset(seed=2)
            for step in ended_row_actions(0.0)[:4]:
                env.step(step)
        env.reset(seed=5, options={"reset_mask": mask})
        got[name] = [env.step(a), env.step(np.zeros((3, 2)))]
    rows = [0, 2] if first else [0, 1, 2]  # (with `first`, env 1's episode is unseeded: random)
    for name, results in got.items():
        for k, (g, w) in enumerate(zip(results, got["native"])):
            for x, y in zip(g[:-1], w[:-1]):
                np.testing.assert_array_equal(x[rows], y[rows], err_msg=f"{name}, step {k}")
    far.close()


@pytest.mark.parametrize("api", ["step", "send"])
def test_a_step_of_a_disabled_sub_env_that_ended_is_gymnasiums_reset_needed(api):
    # (the single env raises ResetNeeded for a step after its episode ended; the vector env's
    # refusal is that too, and the InvalidConfigError naming `reset_mask` it was before)
    kw = {"batch_size": 3} if api == "send" else {}
    env = vector(autoreset_mode="disabled", **kw)
    if api == "send":
        env.async_reset(seed=1)
        env.recv()
    else:
        env.reset(seed=1)
    for _ in range(4):
        env.step(np.zeros((3, 2))) if api == "step" else (env.send(np.zeros((3, 2))), env.recv())
    call = env.step if api == "step" else env.send
    with pytest.raises(gym.error.ResetNeeded, match=f"{api}: env 0 has ended") as e:
        call(np.zeros((3, 2)))
    assert type(e.value) is gg.EndedEnvError and isinstance(e.value, gg.InvalidConfigError)
    assert e.value.field == "reset_mask"
    one = single()
    one.reset(seed=1)
    for _ in range(4):
        one.step(np.zeros(2))
    with pytest.raises(gym.error.ResetNeeded):
        one.step(np.zeros(2))

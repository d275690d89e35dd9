"""The vector env's step results are the caller's: the native step lends the arrays it wrote
(python/slot.rs, ARCHITECTURE.md §6, "Outputs"); no later step or reset writes a result the
caller holds, results never share memory, and an array is reused only once nothing can see it."""

import numpy as np
import pytest
from gimbal_gym.vector import GimbalVectorEnv
from gymnasium.vector import AutoresetMode


def _arrays_of(result):
    """The numpy arrays of a vector step's or reset's result, with where they sit (an object
    array of rows, ``final_obs``, as its rows)."""
    found = []

    def walk(x, path):
        if isinstance(x, np.ndarray) and x.dtype == object:
            for i, row in enumerate(x):
                walk(row, f"{path}[{i}]")
        elif isinstance(x, np.ndarray):
            found.append((path, x))
        elif isinstance(x, dict):
            for k, v in x.items():
                walk(v, f"{path}[{k!r}]")
        elif isinstance(x, (tuple, list)):
            for i, v in enumerate(x):
                walk(v, f"{path}[{i}]")

    walk(result, "")
    return found


@pytest.mark.parametrize("copy", [True, False])
@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_step_results_are_never_written_again(mode, copy):
    # The native step lends the arrays it wrote as its results and writes the next step into new
    # ones: no later step or reset may change a result the caller holds, and no two results may
    # share memory. Exceptions, as documented: the observations under copy=False are the output
    # array itself, and one mask array serves every `_key` of a result's infos. The caller may
    # also write, reshape or keep its results without touching later ones.
    n = 40  # above the parallel threshold
    v = GimbalVectorEnv(num_envs=n, num_threads=2, episode_steps=5, autoreset_mode=mode, copy=copy)

    def own(path):  # the arrays that are the caller's alone
        return not (not copy and path == "[0]") and "['_" not in path

    held = []
    result = v.reset(seed=3)
    for k in range(14):
        held.append((k, result, [(p, a.copy()) for p, a in _arrays_of(result) if own(p)]))
        if mode == AutoresetMode.DISABLED and v._batch.truncated.any():
            result = v.reset(options={"reset_mask": v._batch.truncated.copy()})
        else:
            result = v.step(np.full((n, 2), 0.1 * (k % 3), np.float32))
            np.testing.assert_array_equal(v._batch.reward, result[1])  # the batch's arrays are current
        if k == 3:  # the caller's own use of what it holds
            for p, a in _arrays_of(result):
                if own(p):
                    a.fill(0)
            result[1].shape = (n // 4, 4)
        if k == 9:
            result = v.reset(seed=[None] * n)
    for k, result, snapshot in held:
        now = [(p, a) for p, a in _arrays_of(result) if own(p)]
        for (path, a), (_, before) in zip(now, snapshot):
            np.testing.assert_array_equal(a, before, err_msg=f"result {k}{path} changed later")
    assert v.step(np.zeros((n, 2)))[1].shape == (n,)
    mine = [(k, p, a) for k, r, _ in held for p, a in _arrays_of(r) if own(p)]
    for i, (k, p, a) in enumerate(mine):
        for k2, p2, b in mine[i + 1 :]:
            assert not np.shares_memory(a, b), f"result {k}{p} shares memory with result {k2}{p2}"


def test_a_dropped_result_is_reused_only_when_nothing_can_see_it():
    # A whole write reuses the array lent the step before last once no one holds it (the two
    # arrays of a field take turns; python/slot.rs). A view of it, or a weak reference to it,
    # keeps it from being reused: what they see never changes.
    import weakref

    n = 20
    v = GimbalVectorEnv(num_envs=n, num_threads=2, copy=True)
    v.reset(seed=0)
    a = np.zeros((n, 2))
    reward = v.step(a)[1]
    view, view_before = reward[2:7], reward[2:7].copy()
    del reward
    infos = v.step(a)[4]
    torque = infos["torque"]
    ref, torque_before = weakref.ref(torque), torque.copy()
    del infos, torque
    for k in range(6):
        result = v.step(np.full((n, 2), 0.05 * k))
        del result
    np.testing.assert_array_equal(view, view_before)
    assert ref() is None or np.array_equal(ref(), torque_before)
    # and the results of a loop that rebinds them stay its own, step after step
    held = []
    for k in range(6):
        result = v.step(np.full((n, 2), 0.1 * k))
        held.append((result[1], result[1].copy(), result[4]["torque"], result[4]["torque"].copy()))
    for r, r0, t, t0 in held:
        np.testing.assert_array_equal(r, r0)
        np.testing.assert_array_equal(t, t0)


def test_results_asked_twice_without_a_step_are_copies():
    v = GimbalVectorEnv(num_envs=20, num_threads=2)
    v.reset(seed=0)
    v._batch.step(np.zeros((20, 2)))
    first, second = v._batch.all_stepped_results(True), v._batch.all_stepped_results(True)
    # the first results are the arrays the step wrote, lent; the second are copies of them
    assert first[0] is v._batch.obs and first[1] is v._batch.reward
    assert first[4]["torque"] is v._batch.torque
    for (p, a), (_, b) in zip(_arrays_of(first), _arrays_of(second)):
        np.testing.assert_array_equal(a, b)
        assert "['_" in p or not np.shares_memory(a, b), p


def test_copy_false_observations_are_the_output_array_written_in_place():
    v = GimbalVectorEnv(num_envs=20, num_threads=2, copy=False)
    obs, _ = v.reset(seed=0)
    assert obs is v._batch.obs
    before = obs.copy()
    obs2, reward, *_ = v.step(np.full((20, 2), 0.5))
    assert obs2 is obs and not np.array_equal(obs, before)
    assert reward is v._batch.reward  # the rest is lent as under copy=True


def test_a_failed_step_after_a_lent_one_changes_no_result_and_no_output():
    v = GimbalVectorEnv(num_envs=20, num_threads=2)
    v.reset(seed=0)
    result = v.step(np.zeros((20, 2)))
    snapshot = [(p, a.copy()) for p, a in _arrays_of(result)]
    outputs = {f: getattr(v._batch, f).copy() for f in ("obs", "reward", "truncated", "torque", "state")}
    bad = np.zeros((20, 2))
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"actions\[7, 1\]"):
        v.step(bad)
    for (p, a), (_, before) in zip(_arrays_of(result), snapshot):
        np.testing.assert_array_equal(a, before, err_msg=p)
    for f, before in outputs.items():
        np.testing.assert_array_equal(getattr(v._batch, f), before, err_msg=f)
    again = v.step(np.zeros((20, 2)))
    assert np.isfinite(again[0]).all() and not np.shares_memory(again[1], result[1])


def test_arrays_reshaped_in_place_change_no_later_result():
    # The batch's arrays are reachable (v._batch.terms, or a lent result): reshaping one in place
    # must not change the shape of later results, nor make the info columns index past the end
    # (it panicked through the reward-terms column copy).
    n = 20
    v = GimbalVectorEnv(num_envs=n, num_threads=2)
    v.reset(seed=0)
    ref = GimbalVectorEnv(num_envs=n, num_threads=2)
    ref.reset(seed=0)
    first = v.step(np.zeros((n, 2)))
    ref.step(np.zeros((n, 2)))
    v._batch.terms.shape = (3 * n,)
    first[1].shape = (n // 4, 4)  # the lent rewards
    again = v._batch.all_stepped_results(True)  # a second look: copies, of the fields' shapes
    assert again[1].shape == (n,)
    np.testing.assert_array_equal(again[1], first[1].reshape(n))
    got, want = v.step(np.zeros((n, 2))), ref.step(np.zeros((n, 2)))
    for (p, a), (_, b) in zip(_arrays_of(got), _arrays_of(want)):
        assert a.shape == b.shape, p
        np.testing.assert_array_equal(a, b, err_msg=p)

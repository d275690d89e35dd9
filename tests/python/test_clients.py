"""What the RL clients rely on (issue 15): TorchRL's kwarg retry and ``autoreset_mode``,
tianshou's ``len()``, DLPack-ready numeric infos (gymnasium's ``NumpyToTorch``), specs with a
``RandomizationSpec`` through ``EnvSpec.to_json``, and ``Plant`` / ``Controller`` pickling.
TorchRL and tianshou are not in the test set-up: these tests check the behaviours they use."""

import copy
import json
import pickle

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym.vector import GimbalVectorEnv
from gymnasium.envs.registration import EnvSpec
from gymnasium.vector import AutoresetMode

ENV = "gimbal_gym/Compensation-v0"


def test_unknown_kwargs_have_pythons_wording_which_torchrl_retries_on():
    # TorchRL's GymEnv passes frameskip=... and retries without it only on this exact text
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        gym.make(ENV, frameskip=1)
    with pytest.raises(TypeError, match=r"CompensationVectorEnv\(\) got an unexpected keyword argument 'frameskip'"):
        gym.make_vec(ENV, 2, vectorization_mode="vector_entry_point", frameskip=1)
    with pytest.raises(TypeError, match=r"CompensationEnv\(\) got an unexpected keyword argument 'a' \(and 'b'\)"):
        gg.envs.CompensationEnv(b=1, a=2)
    with pytest.raises(TypeError, match="accepted: .*episode_steps"):
        gg.envs.TrackingEnv(episode_step=3)


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_vector_env_has_autoreset_mode_and_len(mode):
    v = gym.make_vec(ENV, 3, vectorization_mode="vector_entry_point", autoreset_mode=mode)
    assert v.autoreset_mode == mode == v.metadata["autoreset_mode"]  # TorchRL's GymWrapper
    assert len(v) == 3 == v.num_envs  # tianshou


def _dlpack_ready(info, path="info"):
    for k, x in info.items():
        if isinstance(x, dict):
            _dlpack_ready(x, f"{path}.{k}")
        else:
            assert isinstance(x, np.ndarray) and x.dtype.kind in "biuf", f"{path}.{k}"
            x.__dlpack__()  # numpy exports it (an object array raises BufferError here)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED])
def test_vector_infos_export_through_dlpack(mode):
    """What gymnasium's NumpyToTorch does to every info value (from_dlpack): each is a numeric
    array or a bool mask, at reset and at autoreset steps."""
    v = GimbalVectorEnv(num_envs=4, autoreset_mode=mode, episode_steps=2)
    _, info = v.reset(seed=0)
    _dlpack_ready(info)
    for _ in range(6):
        if mode == AutoresetMode.DISABLED and v._batch.truncated.any():
            _, info = v.reset(options={"reset_mask": v._batch.truncated.copy()})
            _dlpack_ready(info)
        *_, info = v.step(np.zeros((4, 2), np.float32))
        _dlpack_ready(info)


def test_numpy_to_torch_wrapper():
    torch = pytest.importorskip("torch")
    # gymnasium's array conversion needs array_api_compat (the clients extra)
    pytest.importorskip("array_api_compat")
    from gymnasium.wrappers.vector import NumpyToTorch

    v = NumpyToTorch(GimbalVectorEnv(num_envs=3, episode_steps=2))
    obs, info = v.reset(seed=0)
    assert isinstance(obs, torch.Tensor) and isinstance(info["episode_key"], torch.Tensor)
    for _ in range(4):
        obs, rew, term, trunc, info = v.step(torch.zeros((3, 2)))
    assert all(isinstance(x, torch.Tensor) for x in info.values())


def test_torchrl_gym_env_makes_and_rolls_out_the_single_env():
    pytest.importorskip("torchrl")
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv(ENV, episode_steps=4)
    check_env_specs(env)
    td = env.rollout(10, break_when_any_done=False)
    assert td.batch_size == (10,)
    assert td["next", "truncated"].sum().item() >= 2  # it reset and went on
    # TorchRL's GymEnv retries without `frameskip` on Python's own wording: an unknown argument
    # is refused with that wording, so the retry cannot hide a typo
    with pytest.raises(TypeError, match="unexpected keyword argument 'episode_stepz'"):
        GymEnv(ENV, episode_stepz=4)


@pytest.mark.parametrize("mode", ["disabled", "same_step"])
@pytest.mark.parametrize("kind", ["native", "sync"])
def test_torchrl_gym_wrapper_steps_the_vector_envs(mode, kind):
    """TorchRL's GymWrapper on the native vector env and on gymnasium's SyncVectorEnv over the
    single envs, in both modes it accepts (DISABLED: it resets the done envs itself; SAME_STEP:
    it reads the reset info's keys, ``episode_key``, from every step's info, as torch tensors)."""
    pytest.importorskip("torchrl")
    import torch
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    # (TorchRL under SAME_STEP reads every reset info key from every step's info: plant_params
    # is a reset info alone, so the envs give only episode_key, which every step carries)
    keys = ["episode_key"]
    if kind == "native":
        v = gym.make_vec(
            ENV,
            num_envs=4,
            vectorization_mode="vector_entry_point",
            autoreset_mode=mode,
            episode_steps=3,
            reset_info_keys=keys,
        )
    else:
        v = gym.vector.SyncVectorEnv(
            [lambda: gym.make(ENV, episode_steps=3, reset_info_keys=keys) for _ in range(4)],
            autoreset_mode={"disabled": AutoresetMode.DISABLED, "same_step": AutoresetMode.SAME_STEP}[mode],
        )
    env = GymWrapper(v)
    assert env.batch_size == (4,)
    check_env_specs(env)
    td = env.rollout(9, break_when_any_done=False)
    assert td.batch_size == (4, 9)
    assert td["next", "truncated"].sum().item() == 4 * 3  # every env ended three times and reset
    if mode == "disabled":
        return  # (TorchRL reads no infos here)
    keys = td["next", "episode_key"]
    assert keys.dtype == torch.int64 and keys.shape == (4, 9, 2)
    assert (keys[:, 1:, 1] >= keys[:, :-1, 1]).all()  # the episode index never goes back


def test_a_spec_with_a_randomization_spec_round_trips_through_to_json():
    spec = gg.RandomizationSpec.preset("wide")
    env = gym.make(ENV, randomization=spec, episode_steps=20)
    text = env.spec.to_json()
    again = gym.make(EnvSpec.from_json(text))
    assert gg.RandomizationSpec.from_json(json.dumps(again.spec.kwargs["randomization"])) == spec
    o1, _ = env.reset(seed=3)
    o2, _ = again.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    for _ in range(5):
        a = np.full(2, 0.3, np.float32)
        np.testing.assert_array_equal(env.step(a)[0], again.step(a)[0])
    v = gym.make_vec(ENV, 2, vectorization_mode="vector_entry_point", randomization=spec)
    assert json.loads(v.spec.to_json())["kwargs"]["randomization"] == json.loads(spec.to_json())


@pytest.mark.parametrize(
    "kw",
    [
        {"episode_steps": np.int64(7)},
        {"action_scale": np.array([1.0, 0.5])},
        {"action_scale": [np.float32(1.0), 0.5]},
        {"autoreset_mode": AutoresetMode.SAME_STEP},
    ],
    ids=["numpy-int", "numpy-array", "numpy-in-list", "autoreset-mode"],
)
def test_a_spec_of_numpy_values_and_an_autoreset_mode_round_trips_through_to_json(kw):
    # (the envs take these values; JSON holds none of them as they are)
    if "autoreset_mode" not in kw:
        env = gym.make(ENV, episode_steps=7, **{k: v for k, v in kw.items() if k != "episode_steps"})
        again = gym.make(EnvSpec.from_json(env.spec.to_json()))
        np.testing.assert_array_equal(env.reset(seed=4)[0], again.reset(seed=4)[0])
        a = np.full(2, 0.4, np.float32)
        np.testing.assert_array_equal(env.step(a)[0], again.step(a)[0])
    v = gym.make_vec(ENV, 2, vectorization_mode="vector_entry_point", **kw)
    w = gym.make_vec(EnvSpec.from_json(v.spec.to_json()), 2, vectorization_mode="vector_entry_point")
    assert w.metadata["autoreset_mode"] == v.metadata["autoreset_mode"]
    np.testing.assert_array_equal(v.reset(seed=5)[0], w.reset(seed=5)[0])
    a = np.full((2, 2), -0.3, np.float32)
    np.testing.assert_array_equal(v.step(a)[0], w.step(a)[0])


def _same(a, b):
    if isinstance(a, dict):
        assert sorted(a) == sorted(b)
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    else:
        assert a == b or (a is None and b is None)


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_plant_pickled_mid_episode_resumes_bitwise(how):
    plant = gg.Plant(spec="wide", seed=4, env_index=2)
    plant.reset([0.1, 0.0, -0.05, 0.0])
    plant.run(np.column_stack([0.2 * np.sin(np.arange(300) * 0.05), np.full(300, 0.05)]))
    plant.reset(episode=3)  # re-sampled: the copy is the episode-3 plant
    for k in range(40):
        plant.step([0.1 * np.cos(k), -0.02])
    twin = pickle.loads(pickle.dumps(plant)) if how == "pickle" else copy.deepcopy(plant)
    assert twin.episode == 3 and twin.config == plant.config
    _same(twin.signals, plant.signals)
    cmds = np.column_stack([np.linspace(-0.3, 0.3, 200), np.full(200, -0.1)])
    _same(twin.run(cmds), plant.run(cmds))
    _same(twin.step([0.05, 0.05]), plant.step([0.05, 0.05]))
    fixed = gg.Plant(plant=plant.config, seed=9)
    fixed.reset()
    fixed.step([0.1, 0.1])
    twin = pickle.loads(pickle.dumps(fixed))
    _same(twin.step([0.2, 0.0]), fixed.step([0.2, 0.0]))


def _measured(sig):
    return {k: sig["measured"][k] for k in ("angles", "rates", "acc")}


@pytest.mark.parametrize("make", [gg.controllers.PID, gg.controllers.ADRC, gg.controllers.InverseModel])
def test_a_controller_pickled_mid_run_resumes_bitwise(make):
    ref = {
        "azimuth": {"kind": "sine", "amplitude": 0.1, "freq_hz": 1.0},
        "elevation": {"kind": "cosine", "amplitude": 0.05, "freq_hz": 0.5},
    }
    ctrl = make()
    gg.controllers.run(ctrl, ref, 0.05, spec="wide", seed=1)  # its state: this run ...
    plant = gg.Plant(spec="wide", seed=2)
    sig = plant.reset()
    r = np.array([[0.05, 0.0, 0.0], [0.02, 0.0, 0.0]])
    for k in range(30):  # ... then 30 steps
        u = ctrl.step(r, _measured(sig), t=k * 1e-3)
        sig = plant.step(u)
    twin = pickle.loads(pickle.dumps(ctrl))
    assert type(twin) is type(ctrl) and twin.config == ctrl.config
    p2 = pickle.loads(pickle.dumps(plant))
    s1 = s2 = sig
    for k in range(30, 80):
        u1 = ctrl.step(r, _measured(s1), t=k * 1e-3)
        u2 = twin.step(r, _measured(s2), t=k * 1e-3)
        assert u1.tobytes() == u2.tobytes()
        s1, s2 = plant.step(u1), p2.step(u2)
    ctrl.reset()
    assert pickle.loads(pickle.dumps(ctrl)).step(r, _measured(s1)).tobytes() == ctrl.step(r, _measured(s1)).tobytes()
    base = gg._core.Controller("pid")
    assert type(pickle.loads(pickle.dumps(base))) is gg._core.Controller

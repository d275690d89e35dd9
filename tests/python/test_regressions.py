"""One regression test per bug found in review, named after it."""

import gimbal_gym as gg
import numpy as np
import pytest


def test_params_json_array_is_not_positional_fields():
    with pytest.raises(gg.InvalidConfigError):
        gg.Params.from_json("[2, 3]")
    with pytest.raises(gg.InvalidConfigError, match="motor_yaw"):
        gg.Params.from_json('{"motor_yaw": [0.1, 0.1, 1, 0.001, 0]}')
    with pytest.raises(gg.InvalidConfigError, match="motor_yaw"):
        gg.Params.from_dict({"motor_yaw": (0.1, 0.1, 1, 0.001, 0)})


def test_huge_python_int_is_invalid_config_naming_the_field():
    with pytest.raises(gg.InvalidConfigError) as info:
        gg.Params.from_dict({"m_a": 10**400})
    assert info.value.field == "m_a"


def test_subnormal_motor_constant_is_rejected():
    with pytest.raises(gg.InvalidConfigError, match="motor_yaw.Kt"):
        gg.Params.from_dict({"motor_yaw": {"Kt": 1e-320, "Kb": 0.06, "R": 1.4, "L": 6e-4, "b": 0}})


def test_bools_inside_sequences_are_not_numbers():
    with pytest.raises(TypeError, match="bool"):
        gg.dynamics.forward([True, False, 0, 0], [0.0, 0.0])
    with pytest.raises(TypeError, match="bool"):
        gg.dynamics.forward([[0, 0, 0, 0]], [[True, 0.0]])


def test_energy_and_t2v_overflow_raise_instead_of_inf():
    with pytest.raises(gg.NonFiniteError):
        gg.dynamics.energy([0.0, 1e200, 0.0, 0.0])
    with pytest.raises(gg.NonFiniteError):
        gg.motor.t2v(1e308, 1e308)


def test_quasi_static_simulate_records_the_applied_acceleration():
    u = np.array([[1.0, 0.5], [-1.0, -0.5], [1.0, 0.5]])
    out = gg.dynamics.simulate(np.zeros(4), u, input="voltage", current_model="quasi_static", current0=[5.0, 5.0])
    p = gg.Params.default().to_dict()
    for k in range(3):
        x = out["state"][k]
        t = []
        for axis, m in ((0, p["motor_yaw"]), (1, p["motor_pitch"])):
            w = x[1] if axis == 0 else x[3]
            i = (u[k, axis] - m["Kb"] * w) / m["R"]
            t.append(m["Kt"] * i - m["b"] * w)
        qdd, _ = gg.dynamics.forward(x, t)
        np.testing.assert_allclose(out["qdd"][k], qdd, rtol=1e-9)


# ---- found by a fuzzing review (second round) --------------------------------------------------


def test_lm_options_that_cannot_end_are_refused():
    rng = np.random.default_rng(0)
    x, y = rng.random((60, 6)), rng.random((60, 2))
    for bad in (
        {"mu": 0.0},
        {"mu_inc": 1.0},
        {"mu_inc": 0.5},
        {"mu_dec": 1.0},
        {"mu_max": float("inf")},
        {"val_fraction": -0.5},
    ):
        field = next(iter(bad))
        with pytest.raises(ValueError, match=field):  # InvalidConfigError (NonFiniteError for inf)
            gg.nn.train(gg.nn.MLP([6, 5, 2]), x, y, options={**bad, "max_iter": 3})
    for bad in ({"batch_size": 0}, {"lr": 0.0}):
        with pytest.raises(gg.InvalidConfigError, match=next(iter(bad))):
            gg.nn.train(gg.nn.MLP([6, 5, 2]), x, y, method="adam", options=bad)


class Stop(Exception):
    pass


def test_progress_exceptions_stop_training_and_tuning():
    rng = np.random.default_rng(0)
    x, y = rng.random((60, 6)), rng.random((60, 2))
    calls = []

    def stop(*args):
        calls.append(args)
        raise Stop("from the callback")

    with pytest.raises(Stop, match="from the callback"):
        gg.nn.train(gg.nn.MLP([6, 5, 2]), x, y, options={"max_iter": 50}, progress=stop)
    assert len(calls) == 1  # stopped at the first report
    calls.clear()
    with pytest.raises(Stop):
        gg.controllers.tune("pid", 300, stop)
    assert len(calls) == 1
    with pytest.raises(TypeError, match="progress"):
        gg.controllers.tune("pid", 20, 5)
    with pytest.raises(TypeError, match="progress"):
        gg.nn.train(gg.nn.MLP([6, 5, 2]), x, y, progress="not callable")
    with pytest.raises(gg.InvalidConfigError, match="max_evals"):
        gg.controllers.tune("pid", 0)


def test_thread_and_env_counts_are_bounded():
    from gimbal_gym.vector import GimbalVectorEnv

    for kw in ({"num_threads": 2**40}, {"num_threads": 0}, {"num_envs": 2**40}, {"num_envs": True}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            GimbalVectorEnv(**{"num_envs": 2, **kw})


def test_cli_numbers_are_checked_by_argparse(capsys):
    from gimbal_gym import bench, demo

    for argv in (
        ["--suite", "throughput", "--seconds", "nan"],
        ["--suite", "throughput", "--seconds", "0"],
        ["--suite", "throughput", "--seconds", "inf"],
    ):
        with pytest.raises(SystemExit) as e:
            bench.main(argv)
        assert e.value.code == 2 and "--seconds" in capsys.readouterr().err
    for argv in (["--duration", "nan"], ["--amplitude", "1e300"], ["--duration", "1e9"], ["--freqs", "-1"]):
        with pytest.raises(SystemExit) as e:
            demo.main(argv)
        assert e.value.code == 2
    with pytest.raises(ValueError, match="seconds"):
        bench.run_throughput(seconds=float("nan"))


def test_references_out_of_range_are_refused_or_named():
    t = np.linspace(0, 1, 11)
    for bad, field in (
        (gg.reference.sine(0.1, 1e200), "freq_hz"),
        (gg.reference.sine(1e300, 1.0), "amplitude"),
        (gg.reference.pulse(0.1, 1.0, 0.5, rise=1e-300), "rise"),
    ):
        with pytest.raises(gg.InvalidConfigError, match=field):
            gg.reference.evaluate(bad, t)
    with pytest.raises(gg.NonFiniteError, match=r"t\[0\]"):
        gg.reference.evaluate(gg.reference.sine(0.1, 1.0), np.array([1e308]))


def test_reward_weights_are_bounded():
    import gymnasium as gym

    with pytest.raises(ValueError, match="reward.tracking"):
        gym.make("gimbal_gym/Compensation-v0", reward={"tracking": 1e308})


def test_partial_controller_config_keeps_the_other_gains():
    full = gg.controllers.PID().config
    c = gg.controllers.PID({"azimuth": {"kp": 1.0}}).config
    assert (
        c["azimuth"]["kp"] == 1.0
        and c["azimuth"]["kv"] == full["azimuth"]["kv"]
        and c["elevation"] == full["elevation"]
    )


def test_bad_json_env_arguments_name_the_argument():
    import gymnasium as gym

    with pytest.raises(ValueError, match="randomization"):
        gym.make("gimbal_gym/Tracking-v0", randomization="{bad")
    with pytest.raises(ValueError, match="config"):
        gym.make("gimbal_gym/Tracking-v0", config="{bad")
    with pytest.raises(TypeError, match="config"):
        gym.make("gimbal_gym/Tracking-v0", config=[1])


def test_percent_decrease_refuses_a_zero_or_non_finite_base():
    assert gg.metrics.percent_decrease(2.0, 1.0) == 50.0
    with pytest.raises(gg.InvalidConfigError, match="`base`: must be nonzero"):
        gg.metrics.percent_decrease(0.0, 0.0)
    with pytest.raises(gg.NonFiniteError, match="in base"):
        gg.metrics.percent_decrease(float("nan"), 1.0)


def test_tracking_metrics_of_errors_near_the_float_limit_do_not_overflow():
    """The RMS of +-1e308 squared its terms into inf."""
    m = gg.metrics.tracking(np.array([1e308, -1e308]))
    assert m["mean_abs"] == m["rms"] == m["peak"] == 1e308


def test_bench_refuses_an_empty_case_list(tmp_path, capsys):
    from gimbal_gym import bench

    with pytest.raises(SystemExit) as e:
        bench.main(["--cases", ",", "--out", str(tmp_path)])
    assert e.value.code == 2
    assert "--cases names no case: ','" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_complete_plant_excludes_params():
    with pytest.raises(gg.InvalidConfigError, match="complete plant dict excludes `params` and `spec`"):
        gg.Plant(params=gg.Params.default(), plant=gg.randomize.sample("paper", 0, 0, 0))


def test_controller_step_refuses_a_non_finite_time():
    c = gg.controllers.PID()
    measured = {"angles": [0.0, 0.0], "rates": [0.0, 0.0], "acc": [0.0, 0.0]}
    with pytest.raises(gg.NonFiniteError, match="in t$"):
        c.step(np.zeros((2, 3)), measured, float("nan"))
    # the refused step left no trace: the controller goes on as a fresh one
    ref = np.array([[0.1, 0.0, 0.0], [0.05, 0.0, 0.0]])
    fresh = gg.controllers.PID()
    for t in (0.0, 0.001):
        u = c.step(ref, measured, t)
        assert np.abs(u).max() > 0
        np.testing.assert_array_equal(u, fresh.step(ref, measured, t))


@pytest.mark.parametrize(
    ("field", "spec", "reason"),
    [
        ("sensors.gyro_noise", {"sensors": {"gyro_noise": -1.0}}, "a value >= 0; its largest value is -1"),
        ("disturbance.sigma0", {"disturbance": {"sigma0": -100.0}}, "a value > 0; its largest value is -100"),
        ("sensors.gyro_noise", {"sensors": {"gyro_noise": {"dist": "fixed", "value": -1.0}}}, "a value >= 0"),
    ],
)
def test_randomization_bounds_name_the_field(field, spec, reason):
    import json

    with pytest.raises(gg.InvalidConfigError, match=f"invalid `{field}`: must be able to take {reason}"):
        gg.randomize.RandomizationSpec.from_json(json.dumps(spec))


def test_sb3_seed_must_be_non_negative():
    pytest.importorskip("stable_baselines3")
    with pytest.raises(ValueError, match="seed"):
        gg.sb3.make_vec_env("gimbal_gym/Tracking-v0", 2).seed(-5)


def test_long_references_are_accepted():
    """The angle bound applies to angles only: periods and durations may be long. The values are
    the closed forms: a chirp's phase 2 pi (f0 t + (f1 - f0) t^2 / 2D), a pulse of period 300 s."""
    t = np.array([0.0, 150.0, 400.0])
    a, f0, f1, dur = 0.05, 0.1, 1.0, 600.0
    pos, vel, _ = gg.reference.evaluate(
        {"kind": "chirp", "amplitude": a, "f0": f0, "f1": f1, "duration": dur, "cosine": False}, t
    )
    phase = 2 * np.pi * (f0 * t + (f1 - f0) * t**2 / (2 * dur))
    np.testing.assert_allclose(pos, a * np.sin(phase), rtol=0, atol=1e-12)
    np.testing.assert_allclose(vel, a * 2 * np.pi * (f0 + (f1 - f0) * t / dur) * np.cos(phase), rtol=1e-12)
    pos, vel, acc = gg.reference.evaluate(gg.reference.pulse(a, 300.0, 0.5), t)
    np.testing.assert_array_equal(pos, [a, -a, a])
    np.testing.assert_array_equal(vel, 0.0)
    np.testing.assert_array_equal(acc, 0.0)


def test_self_referential_or_deeply_nested_params_are_errors_not_crashes():
    """A self-referential list (or a ~20k-deep one) passed as a parameter used to overflow the
    stack while converting it (SIGSEGV); it is now an InvalidConfigError naming the nesting.
    Run in a subprocess so that a regression cannot take the test run down."""
    import subprocess
    import sys

    code = (
        "import gimbal_gym as gg\n"
        "a = []; a.append(a)\n"
        "d = {}; d['x'] = d\n"
        "deep = 0\n"
        "for _ in range(20000): deep = [deep]\n"
        "for value in (a, d, deep):\n"
        "    try:\n"
        "        gg.Params.from_dict({'J_a': value})\n"
        "    except gg.InvalidConfigError as e:\n"
        "        assert 'nested deeper than 64' in str(e), e\n"
        "    else:\n"
        "        raise SystemExit('accepted')\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", (out.returncode, out.stderr[-2000:])


def test_vector_env_steps_before_reset_raise_reset_needed():
    """The vector env stepped silently at seed 0 before its first reset (and after unpickling),
    where the single env raises ResetNeeded."""
    import pickle

    import gymnasium as gym

    venv = gym.make_vec("gimbal_gym/Compensation-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(gym.error.ResetNeeded):
        venv.step(np.zeros((2, 2), np.float32))
    venv.reset(seed=0)
    venv.step(np.zeros((2, 2), np.float32))
    clone = pickle.loads(pickle.dumps(venv))
    with pytest.raises(gym.error.ResetNeeded):
        clone.step(np.zeros((2, 2), np.float32))


def test_seed_list_reset_is_one_batch_call():
    """reset(seed=list) reset the batch once per env (O(N^2) work: 7-10 s at 8192 envs); it is now
    one call whose sub-envs equal single envs reset with their own seeds."""
    import gymnasium as gym

    venv = gym.make_vec("gimbal_gym/Compensation-v0", num_envs=4, vectorization_mode="vector_entry_point")
    calls = []
    batch = venv._batch
    real = batch.reset_each

    class Spy:
        def __getattr__(self, name):
            return getattr(batch, name)

        def reset_each(self, seeds, mask=None):
            calls.append(list(seeds))
            return real(seeds, mask)

        def reset(self, *a, **k):
            raise AssertionError("a seed list must not reset env by env")

    venv._batch = Spy()
    obs, _ = venv.reset(seed=[5, 9, 2**63, 0])
    assert calls == [[5, 9, 2**63, 0]]
    for i, s in enumerate([5, 9, 2**63, 0]):
        single, _ = gym.make("gimbal_gym/Compensation-v0").reset(seed=s)
        assert np.array_equal(obs[i], single)


def test_extreme_control_periods_and_run_lengths_are_errors_not_aborts():
    """control_dt = 1e-300 panicked with "capacity overflow" (the run's buffers were sized by
    duration / dt); periods are bounded and a run's length is checked before any allocation."""
    from gimbal_gym import controllers as ctl
    from gimbal_gym import reference

    spec = gg.RandomizationSpec.preset("paper").to_dict()
    for dt in (1e-300, 1e-9, 10.0):
        bad = {**spec, "nominal": {**spec["nominal"], "options": {**spec["nominal"]["options"], "control_dt": dt}}}
        with pytest.raises(gg.InvalidConfigError, match="control_dt"):
            gg.RandomizationSpec.from_dict(bad)
    fine = {
        **spec,
        "nominal": {
            **spec["nominal"],
            "options": {**spec["nominal"]["options"], "control_dt": 1e-6, "physics_dt": 1e-6},
        },
    }
    with pytest.raises(gg.InvalidConfigError, match="duration"):
        ctl.run(ctl.PID({"dt": 1e-6}), reference.paper_set(1), 1e5, spec=gg.RandomizationSpec.from_dict(fine))


def test_non_finite_controller_output_truncates_as_diverged():
    """A PID that produces a non-finite torque (kv = kd = 1e308) raised after the plant advanced;
    as documented, it ends that env's episode with info["diverged"], the same for any thread
    count, and never puts a NaN in an observation."""
    import gymnasium as gym

    results = []
    for threads in (1, 2):
        kw = {"controller": {"azimuth": {"kv": 1e308, "kd": 1e308}}, "randomization": "wide"}
        venv = gym.make_vec(
            "gimbal_gym/Compensation-v0",
            num_envs=80,
            vectorization_mode="vector_entry_point",
            num_threads=threads,
            **kw,
        )
        obs, _ = venv.reset(seed=1)
        diverged = np.zeros(80, dtype=bool)
        trace = [obs.copy()]
        for _ in range(30):
            obs, _, _, truncated, info = venv.step(np.zeros((80, 2), np.float32))
            assert np.all(np.isfinite(obs))
            if "diverged" in info:
                diverged |= info["diverged"] & truncated
            trace.append(obs.copy())
        results.append(np.stack(trace))
        assert diverged.any()
    assert np.array_equal(results[0], results[1])


def test_failed_batch_step_leaves_every_env_as_it_was():
    """An invalid step (a NaN action in one env) is refused before any env changes: the next
    valid step equals that of a twin that never saw the bad one."""
    import gymnasium as gym

    def make():
        v = gym.make_vec(
            "gimbal_gym/Compensation-v0",
            num_envs=70,
            vectorization_mode="vector_entry_point",
            num_threads=2,
            episode_steps=5,
        )
        v.reset(seed=3)
        return v

    a, b = make(), make()
    good = np.full((70, 2), 0.05, np.float32)
    bad = good.copy()
    bad[40, 1] = np.nan
    for _ in range(4):  # through an autoreset (episodes of 5 steps)
        with pytest.raises(gg.NonFiniteError, match=r"actions\[40, 1\]"):
            a.step(bad)
        oa, ra, *_ = a.step(good)
        ob, rb, *_ = b.step(good)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb)


def test_second_thread_reading_a_vector_env_while_it_steps():
    """A second Python thread calling v.plant(i) while another stepped made step() fail with
    RuntimeError("Already borrowed"); calls into one batch now wait for each other (the GIL
    released), and the rollout is the same as without the reader."""
    import threading

    import gymnasium as gym

    def rollout(with_reader: bool) -> np.ndarray:
        v = gym.make_vec(
            "gimbal_gym/Compensation-v0", num_envs=256, vectorization_mode="vector_entry_point", num_threads=2
        )
        v.reset(seed=4)
        stop = threading.Event()
        errors: list[BaseException] = []

        def reader():
            try:
                while not stop.is_set():
                    v.plant(7)
                    v.reset_info(3)
                    v.call("plant")
            except BaseException as e:  # noqa: BLE001 - report anything to the main thread
                errors.append(e)

        t = threading.Thread(target=reader)
        if with_reader:
            t.start()
        obs = []
        try:
            for _ in range(60):
                o, *_ = v.step(np.full((256, 2), 0.01, np.float32))
                obs.append(o.copy())
        finally:
            stop.set()
            if with_reader:
                t.join()
        assert not errors, errors
        return np.stack(obs)

    assert np.array_equal(rollout(True), rollout(False))


def test_model_files_outside_sane_ranges_are_refused_on_load():
    """An MLP JSON with in_std = 5e-324 or weights of 1e308 loaded, and bench then recorded
    "diverged" and exited 0; such files are refused when they load, naming the field."""
    import json

    good = json.loads(gg.nn.MLP([6, 4, 2], seed=0).to_json())
    tiny = {**good, "in_std": [5e-324] * 6}
    with pytest.raises(gg.InvalidConfigError, match="in_std"):
        gg.nn.MLP.from_json(json.dumps(tiny))
    huge = json.loads(json.dumps(good))
    huge["layers"][0]["weights"] = [1e308] * len(huge["layers"][0]["weights"])
    with pytest.raises(gg.InvalidConfigError, match=r"layers\[0\]"):
        gg.nn.MLP.from_json(json.dumps(huge))


def test_training_on_targets_near_1e154_is_refused_instead_of_reporting_success():
    """LM on targets around 1e154 reported a tiny loss while predicting +-inf, then saved null
    weights; data beyond what a network's normalization can hold is refused up front."""
    x = np.random.default_rng(0).normal(size=(200, 6))
    y = np.full((200, 2), 1e154) * np.random.default_rng(1).uniform(0.5, 1.5, (200, 2))
    with pytest.raises(gg.InvalidConfigError, match="y"):
        gg.nn.train(gg.nn.MLP([6, 4, 2], seed=0), x, y, method="lm")


def test_metrics_refuse_degenerate_input():
    """percent_decrease and frequency_response returned -inf or NaN on extreme input."""
    with pytest.raises(gg.InvalidConfigError, match="base"):
        gg.metrics.percent_decrease(1e-320, 1.0)
    t = np.linspace(0.0, 1.0, 200)
    with pytest.raises(gg.NonFiniteError, match=r"y\[3"):
        gg.metrics.frequency_response(
            t, np.where(np.arange(200) == 3, np.nan, 0.0), {"kind": "sine", "amplitude": 0.1, "freq_hz": 5.0}
        )
    with pytest.raises(gg.InvalidConfigError, match="degenerate"):
        gg.metrics.frequency_response(
            t, 1e300 * np.sin(10 * np.pi * t), {"kind": "sine", "amplitude": 1e-300, "freq_hz": 5.0}
        )
    # a huge but finite response is fitted, not overflowed
    fr = gg.metrics.frequency_response(
        t, 1e200 * np.sin(10 * np.pi * t), {"kind": "sine", "amplitude": 1e200, "freq_hz": 5.0}
    )
    assert np.allclose(fr["gain"], 1.0, rtol=1e-6)


def test_argument_errors_name_the_argument():
    """Negative seeds raised an OverflowError naming nothing; forward(base=[1, 2, 3]) a
    TypeError without the argument; an out-of-range reference frequency was accepted at make
    and blamed on "the state" at reset."""
    import gymnasium as gym

    with pytest.raises(ValueError, match=r"`seed` must be an int in \[0, 2\*\*64\), got -1"):
        gg.Plant(spec="paper", seed=-1)
    with pytest.raises(ValueError, match="`episode`"):
        gg.randomize.sample("paper", seed=1, episode=-3)
    with pytest.raises(TypeError, match="`seed`"):
        gg.controllers.run(gg.controllers.PID(), gg.reference.paper_set(1), 0.1, seed=1.5)
    with pytest.raises(TypeError, match="`base` must be a dict"):
        gg.dynamics.forward(np.zeros(4), np.zeros(2), base=[1, 2, 3])
    with pytest.raises(gg.InvalidConfigError, match=r"reference\.freq_hz"):
        gym.make("gimbal_gym/Compensation-v0", reference={"freq_hz": [1e300, 1e300]})


def test_sizes_that_cannot_fit_in_memory_are_errors_not_aborts():
    """A vector env of millions of envs or LM on a huge network aborted the process when the
    allocation failed; both are checked against the memory available first (about 8 kB an env;
    LM holds J^T J per chunk of samples)."""
    import gymnasium as gym

    with pytest.raises(gg.InvalidConfigError, match="num_envs") as e:
        gym.make_vec("gimbal_gym/Compensation-v0", num_envs=4_000_000, vectorization_mode="vector_entry_point")
    assert "GiB" in str(e.value)
    x = np.random.default_rng(0).normal(size=(64, 6))
    y = np.random.default_rng(1).normal(size=(64, 2))
    with pytest.raises(gg.InvalidConfigError, match="mlp"):
        gg.nn.train(gg.nn.MLP([6] + [128] * 12 + [2], seed=0), x, y, method="lm")


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs os.fork")
def test_a_forked_child_steps_and_drops_a_parallel_vector_env_without_hanging():
    """The batch's worker threads do not exist in a forked child: stepping there runs on the
    caller alone (the same results), and dropping the env must not wait for them."""
    import os
    import time
    import warnings

    from gimbal_gym.vector import CompensationVectorEnv

    n = 128
    v = CompensationVectorEnv(num_envs=n, num_threads=2, copy=True)
    v.reset(seed=5)
    a = np.full((n, 2), 0.1)
    v.step(a)  # starts the workers
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # fork in a multi-threaded process
        pid = os.fork()
    if pid == 0:  # the child: step, compare with the parent's next step through a file, drop
        code = 1
        try:
            obs = v.step(a)[0]
            np.save(f"/tmp/gimbal-fork-{os.getppid()}.npy", obs)
            v.close()
            del v
            code = 0
        finally:
            os._exit(code)
    expected = v.step(a)[0]
    deadline = time.monotonic() + 60
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            pytest.fail("the forked child hung stepping or dropping the vector env")
        time.sleep(0.05)
    assert os.waitstatus_to_exitcode(status) == 0
    path = f"/tmp/gimbal-fork-{os.getpid()}.npy"
    try:
        np.testing.assert_array_equal(np.load(path), expected)
    finally:
        os.remove(path)
    v.close()

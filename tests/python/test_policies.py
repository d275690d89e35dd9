"""Policies in the benchmark suite: the environment runner reproduces the Rust closed loop
bitwise, user policies load from a module or a file, and bad specs fail with clear errors."""

import sys
import textwrap

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_gym import bench, policies

SPEC = gg.RandomizationSpec.preset("wide")


class ZeroPolicy:
    """Compensation-v0 with zero action is the cascaded PID."""

    env_id = "gimbal_gym/Compensation-v0"

    def __init__(self):
        self.resets = 0

    def reset(self):
        self.resets += 1

    def __call__(self, obs):
        assert obs.shape == (16,) and obs.dtype == np.float32
        return np.zeros(2)


@pytest.mark.parametrize("k,seed", [(1, 3), (5, 7)])
def test_zero_action_policy_equals_rust_pid_bitwise(k, seed):
    ref = gg.reference.paper_set(k)
    a = policies.load_runner("pid").run(ref, 1.0, SPEC, seed)
    zero = ZeroPolicy()
    b = policies.PolicyRunner("zero", zero).run(ref, 1.0, SPEC, seed)
    assert zero.resets == 1
    for key in ("t", "reference", "state", "torque"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_tracking_policy_torque_and_the_same_plant_per_seed():
    class Hold:
        env_id = "gimbal_gym/Tracking-v0"

        def predict(self, obs, deterministic=True):
            return np.array([0.1, -0.2], np.float32), None

    r = policies.PolicyRunner("hold", Hold(), Hold.env_id)
    assert r.torque_limit == pytest.approx([0.9225, 0.54])
    tr = r.run(gg.reference.paper_set(1), 0.05, SPEC, 4)
    np.testing.assert_allclose(tr["torque"], np.tile([0.09225, -0.108], (50, 1)))
    again = r.run(gg.reference.paper_set(1), 0.05, SPEC, 4)
    np.testing.assert_array_equal(tr["state"], again["state"])
    other = r.run(gg.reference.paper_set(1), 0.05, SPEC, 5)
    assert not np.array_equal(tr["state"], other["state"])


def test_py_callable_from_module_and_file(tmp_path, monkeypatch):
    src = textwrap.dedent(
        """
        import numpy as np
        def zero(obs):
            return np.zeros(2)
        class Small:
            def __call__(self, obs):
                return np.full(2, 0.01)
        """
    )
    (tmp_path / "my_policy_mod.py").write_text(src)
    monkeypatch.syspath_prepend(str(tmp_path))
    res, _ = bench.run_suite(
        "paper",
        ["pid", "py:my_policy_mod:zero", f"py:{tmp_path / 'my_policy_mod.py'}:Small"],
        cases=["set1"],
        progress=False,
    )
    assert res["controllers"] == ["pid", "py:zero", "py:Small"]
    rows = {(r["controller"], r["axis"]): r["mean_abs_error_deg"] for r in res["cases"]}
    for axis in bench.AXES:
        assert rows[("py:zero", axis)] == rows[("pid", axis)]  # zero action is the PID
        assert rows[("py:Small", axis)] != rows[("pid", axis)]
    sys.modules.pop("my_policy_mod", None)


@pytest.mark.parametrize(
    "spec,match",
    [
        ("py:no_such_module_xyz:f", "cannot import"),
        ("py:json:no_such_attr", "no attribute"),
        ("py:nofile.py:f", "no file"),
        ("py:justone", "expected py:MODULE:CALLABLE"),
        ("sb3:/no/such/model.zip", "no model file"),
        ("pid+mlp:/no/such.json", "no weights file"),
        ("lqr", "unknown controller"),
    ],
)
def test_bad_specs_name_the_problem(spec, match):
    with pytest.raises(ValueError, match=match):
        policies.load_runner(spec)


def test_policy_errors():
    with pytest.raises(ValueError, match="tracking tasks"):
        policies.PolicyRunner("s", lambda o: np.zeros(2), "gimbal_gym/Stabilization-v0")
    bad = policies.PolicyRunner("bad", lambda o: np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="2 finite values"):
        bad.run(gg.reference.paper_set(1), 0.01, SPEC, 0)
    wrong = policies.PolicyRunner("wrong", lambda o: np.zeros(3))
    with pytest.raises(ValueError, match="2 finite values"):
        wrong.run(gg.reference.paper_set(1), 0.01, SPEC, 0)


def test_cli_rejects_unknown_case(tmp_path, capsys):
    assert bench.main(["--controllers", "pid", "--cases", "set9", "--out", str(tmp_path), "--no-progress"]) == 2
    assert "unknown case" in capsys.readouterr().err


def test_runner_names():
    assert policies.runner_name("sb3:runs/ppo_wide/model.zip") == "sb3:ppo_wide"
    assert policies.runner_name("sb3:a/b/best.zip") == "sb3:best"
    assert policies.runner_name("py:pkg.mod:Policy") == "py:Policy"
    assert policies.runner_name("pid+mlp:x.json") == "pid+mlp"


def test_user_policy_errors_are_value_errors(tmp_path, monkeypatch):
    (tmp_path / "pol_args.py").write_text("class NeedsArgs:\n    def __init__(self, k):\n        self.k = k\n")
    (tmp_path / "pol_boom.py").write_text("raise RuntimeError('boom at import')\n")
    (tmp_path / "pol_kw.py").write_text(
        "import numpy as np\nclass P:\n    env_kwargs = {'no_such_arg': 1}\n    def __call__(self, obs):\n        return np.zeros(2)\n"
    )
    (tmp_path / "pol_raise.py").write_text("def f(obs):\n    raise KeyError('inside')\n")
    monkeypatch.chdir(tmp_path)  # modules in the current directory import as with `python -m`
    with pytest.raises(ValueError, match="without arguments"):
        policies.load_runner("py:pol_args:NeedsArgs")
    with pytest.raises(ValueError, match="boom at import"):
        policies.load_runner("py:pol_boom.py:f")
    with pytest.raises(ValueError, match="no_such_arg"):
        policies.load_runner("py:pol_kw:P")
    r = policies.load_runner("py:pol_raise:f")
    with pytest.raises(ValueError, match="raised KeyError"):
        r.run(gg.reference.paper_set(1), 0.01, SPEC, 0)


def test_saturation_is_measured_against_the_drive_limit():
    class Scaled:
        env_kwargs = {"action_scale": [0.05, 0.05]}

        def __call__(self, obs):
            return np.zeros(2)

    r = policies.PolicyRunner("scaled", Scaled(), env_kwargs=Scaled.env_kwargs)
    assert r.torque_limit == pytest.approx([0.9225, 0.54])
    res, _ = bench.run_suite("paper", ["pid", r], cases=["set5"], progress=False)
    sat = {(row["controller"], row["axis"]): row["saturated_fraction"] for row in res["cases"]}
    for axis in bench.AXES:
        assert sat[("scaled", axis)] == sat[("pid", axis)]  # the same trajectory (zero action)


def test_saturation_counts_the_drives_voltage_and_current_limits():
    """A wide plant whose motor constant is below nominal reaches its drive's limit with the torque
    below the nominal limit: the drive's flag counts, as the applied torque at the limit does (a
    controller clamping its own command there), for the controllers' and the policies' traces."""
    from gimbal_gym.bench import runners

    spec, _ = runners.load_spec("wide", None)
    case = {c.name: c for c in bench.paper_cases()}["set5"]
    pid = runners.make_runners(["pid"])["pid"]
    trace = runners.run_case(pid, case, spec, 900003)  # (its azimuth is held at the drive's limit)
    drive = trace["saturated"][:, 0]
    assert drive.mean() > 0.5 and np.abs(trace["torque"][:, 0]).max() < 0.99 * pid.torque_limit[0]
    rows = runners.case_metrics(case, trace, pid.torque_limit)
    assert rows[0]["saturated_fraction"] == pytest.approx(drive.mean())
    # a trace at the torque limit without the drive's flag (a controller clamping its command)
    clamped = {
        **trace,
        "torque": np.full_like(trace["torque"], pid.torque_limit[0]),
        "saturated": np.zeros_like(drive[:, None].repeat(2, 1)),
    }
    assert runners.case_metrics(case, clamped, pid.torque_limit)[0]["saturated_fraction"] == 1.0
    zero = policies.PolicyRunner("zero", lambda obs: np.zeros(2))
    assert zero.run(case.reference, 0.2, spec, 900003)["saturated"].dtype == bool

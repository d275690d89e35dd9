"""The compensator's training recipes (python -m gimbal_agents.train_compensator): the regime's PID
reaches the data, the default recipe is bitwise what main computed before the regimes existed,
--paper-literal is Fig. 13 as drawn (the training sweep only, the true residual, the PID-torque
input, trainlm's limits), the LM / Adam limits stop training with their reason, compensator
files carry their settings (old bare weights still load) and the suite honours them, bad input
is a one-line usage error."""

import hashlib
import json
import math
import os

import gimbal_gym as gg
import gimbal_gym.envs  # noqa: F401
import numpy as np
import pytest
from gimbal_agents import train_compensator as tc
from gimbal_gym import atomic, policies

# Checksums computed with main's code (commit f5f6b2d) before the regime / input / reference
# options existed: the default recipe must not move by a bit. Re-pinned three times (issue 16;
# tests/learn.rs says by how much the data moved): when the ideal inverse model and then the
# plant's model on a static level base became closed form, and when the sines and cosines became
# the libm crate's.
DEFAULT_DATASET_SHA = "4a2e1e867616a8cb"  # the CLI's default data set (8000 x 6)
# MLP([6, 8, 2]) after 5 LM iterations on its first 128 rows: FNV-1a of the JSON weights (the
# blocked normal equations' value, which no thread count changes; main's 0x6D8AEDCA4C066852
# (0xB3A582C79E9131D7 on today's data set) came from the old accumulation, which tests/learn.rs
# still checks and compares within 1e-9)
SMALL_LM_FNV = 0x9DEB09274C758315


def _sha(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def _fnv(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def _cli_default_dataset(**kw):
    args = dict(
        randomization="paper",
        episodes=1,
        seed=0,
        inverse_model="proposed",
        decimate=10,
        coverage_deg=[2.0, 5.0, 8.0],
        residual="measured",
    )
    return gg.nn.dataset(**{**args, **kw})


def test_the_default_recipe_is_bitwise_what_main_computed():
    x, y = _cli_default_dataset()
    assert x.shape == (8000, 6)
    assert _sha(x, y) == DEFAULT_DATASET_SHA, "the default data set changed"
    # the defaults spelled out are the same data
    x2, y2 = _cli_default_dataset(regime="tuned", nn_input="desired_inverse", controller={})
    np.testing.assert_array_equal(x2, x)
    np.testing.assert_array_equal(y2, y)
    m, rep = gg.nn.train(gg.nn.MLP([6, 8, 2], seed=0), x[:128], y[:128], method="lm", options={"max_iter": 5})
    assert _fnv(m.to_json().encode()) == SMALL_LM_FNV, "the default LM recipe changed"
    assert rep["stop_reason"] == "max_iter" and len(rep["history"]) == 5
    # the options used are reported: today's limits
    o = rep["options"]
    assert (o["max_iter"], o["min_grad"], o["max_seconds"]) == (5, 0.0, None)


def test_the_regime_changes_the_residual():
    x_t, y_t = gg.nn.dataset(duration=0.5, coverage_deg=[], residual="measured")
    x_p, y_p = gg.nn.dataset(duration=0.5, coverage_deg=[], residual="measured", regime="paper")
    np.testing.assert_array_equal(x_p, x_t)  # the default input depends on the reference alone
    # the paper PID lags far more than the tuned one: the plant's motion, so its residual, differs
    assert np.max(np.abs(y_p - y_t)) > 1e-3
    with pytest.raises(gg.InvalidConfigError, match="regime"):
        gg.nn.dataset(duration=0.1, regime="papr")
    with pytest.raises(gg.InvalidConfigError, match="nn_input"):
        gg.nn.dataset(duration=0.1, nn_input="torque")


def test_the_pid_torque_input_is_the_envs_pid_torque():
    x, y = gg.nn.dataset(duration=0.3, coverage_deg=[], regime="paper", nn_input="pid_torque")
    sweep = {"fixed": gg.reference.training_sweep(0.3)}
    env = gg.envs.CompensationEnv(episode_steps=300, regime="paper", reference=sweep)
    env.reset(seed=0)
    for k in range(300):
        _, _, _, _, info = env.step(np.zeros(2, np.float32))
        np.testing.assert_array_equal(x[k, 4:6], info["u_d"])
        np.testing.assert_array_equal(y[k], info["delta_u_true"])
    x_d, _ = gg.nn.dataset(duration=0.3, coverage_deg=[], regime="paper")
    np.testing.assert_array_equal(x[:, :4], x_d[:, :4])
    assert not np.array_equal(x[:, 4:], x_d[:, 4:])


def test_paper_literal_uses_the_training_sweep_the_true_residual_and_the_pid_torque():
    mlp, rep = tc.train(
        regime="paper", paper_literal=True, decimate=50, hidden=(3,), progress=False, options={"max_iter": 2}
    )
    assert rep["samples"] == 20_000 // 50, "the 20 s training sweep alone (no coverage sweeps)"
    assert (rep["residual"], rep["nn_input"], rep["coverage_deg"], rep["regime"]) == ("true", "pid_torque", [], "paper")
    # trainlm's limits under the user's max_iter
    o = rep["options"]
    limits = (o["max_iter"], o["patience"], o["min_grad"], o["mu"], o["mu_dec"], o["mu_inc"], o["mu_max"])
    assert limits == (2, 6, 1e-7, 1e-3, 0.1, 10.0, 1e10)
    # exactly the data of that recipe
    x, y = gg.nn.dataset(
        regime="paper", decimate=50, coverage_deg=[], residual="true", nn_input="pid_torque", inverse_model="proposed"
    )
    assert x.shape == (400, 6)
    m2, _ = gg.nn.train(gg.nn.MLP([6, 3, 2], seed=0), x, y, options={"max_iter": 2}, preset="trainlm")
    assert m2 == mlp
    # the literal recipe's own limits: trainlm's 1000 epochs
    _, rep = tc.train(regime="paper", paper_literal=True, decimate=200, hidden=(2,), progress=False, max_seconds=0.5)
    assert rep["options"]["max_iter"] == 1000 and rep["options"]["max_seconds"] == 0.5
    assert rep["iterations"] <= 1000


def test_references_replace_the_sweeps():
    a = math.radians(5.0)
    refs = [{"azimuth": gg.reference.sine(a, 3.0), "elevation": gg.reference.cosine(a, 3.0)}, gg.reference.paper_set(5)]
    _, rep = tc.train(
        references=refs, reference_duration=0.5, decimate=10, hidden=(3,), progress=False, options={"max_iter": 1}
    )
    assert rep["samples"] == 2 * 500 // 10 and rep["references"] == refs and rep["coverage_deg"] == []
    x, _ = gg.nn.dataset(references=refs, duration=0.5, decimate=10, residual="measured")
    pos, vel, _ = gg.reference.evaluate(refs[1]["azimuth"], [0.1])
    # the second reference starts at row 50; row 50 + 10 is its step 100 (t = 0.1 s)
    assert (x[60, 0], x[60, 2]) == (pos[0], vel[0])
    bad = [refs[0], {"azimuth": gg.reference.sine(a, -1.0), "elevation": gg.reference.cosine(a, 1.0)}]
    with pytest.raises(ValueError, match=r"references\[1\]"):
        tc.train(references=bad, reference_duration=0.5, progress=False)
    with pytest.raises(ValueError, match=r"references\[0\]"):
        tc.train(references=[{"azimuth": gg.reference.sine(a, 1.0)}], progress=False)
    with pytest.raises(ValueError, match="references"):
        tc.train(references=[], progress=False)


def test_limits_stop_training_with_their_reason():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (300, 2))
    y = (np.sin(2 * x[:, 0]) * x[:, 1])[:, None]
    net = gg.nn.MLP([2, 6, 1], seed=0)
    _, rep = gg.nn.train(net, x, y, options={"max_iter": 3, "patience": 100})
    assert (len(rep["history"]), rep["stop_reason"]) == (3, "max_iter")
    _, rep = gg.nn.train(net, x, y, options={"max_iter": 500, "patience": 500, "max_seconds": 1e-9})
    assert len(rep["history"]) == 1 and rep["stop_reason"].startswith("max_seconds")
    _, rep = gg.nn.train(net, x, y, options={"min_grad": 1e9})
    assert len(rep["history"]) == 0 and rep["stop_reason"].startswith("min_grad")
    _, rep = gg.nn.train(net, x, y, method="adam", options={"epochs": 500, "patience": 500, "max_seconds": 1e-9})
    assert len(rep["history"]) == 1 and rep["stop_reason"].startswith("max_seconds")
    bad = (
        ({"max_seconds": 0.0}, "max_seconds"),
        ({"max_seconds": float("nan")}, "max_seconds"),
        ({"min_grad": -1.0}, "min_grad"),
    )
    for opts, name in bad:
        with pytest.raises(ValueError, match=name):  # InvalidConfigError, or NonFiniteError for the NaN
            gg.nn.train(net, x, y, options=opts)
    with pytest.raises(gg.InvalidConfigError, match="preset"):
        gg.nn.train(net, x, y, method="adam", preset="trainlm")
    with pytest.raises(gg.InvalidConfigError, match="max_itr"):
        gg.nn.train(net, x, y, options={"max_itr": 3})
    # a diverging run raises instead of reporting success
    with pytest.raises(gg.NonFiniteError):
        gg.nn.train(net, x, y, method="adam", options={"epochs": 20, "lr": 1e300})


def test_old_bare_weights_still_load_and_run_as_before(tmp_path):
    mlp = gg.nn.MLP([6, 4, 2], seed=3)
    old = tmp_path / "old.json"
    old.write_text(mlp.to_json())  # a file as main wrote it: the MLP's fields only
    comp = gg.nn.load_compensator(old)
    assert (comp.mlp, comp.nn_input, comp.regime) == (mlp, "desired_inverse", None)
    assert gg.nn.load(old) == mlp
    runner = policies.load_runner(f"pid+mlp:{old}", regime="paper")
    direct = gg.controllers.Controller("pid_mlp", {"mlp": json.loads(mlp.to_json())}, "paper")
    ref = gg.reference.paper_set(1)
    a = runner.run(ref, 0.5, gg.RandomizationSpec.preset("paper"), 0)
    b = gg.controllers.run(direct, ref, 0.5, spec="paper")
    np.testing.assert_array_equal(a["state"], b["state"])


def test_the_recorded_input_is_honoured_by_pid_mlp(tmp_path):
    x, y = gg.nn.dataset(
        duration=2.0, coverage_deg=[], regime="paper", residual="true", nn_input="pid_torque", decimate=5
    )
    mlp, _ = gg.nn.train(gg.nn.MLP([6, 5, 2], seed=0), x, y, options={"max_iter": 5})
    path = tmp_path / "literal.json"
    gg.nn.save_compensator(path, mlp, nn_input="pid_torque", regime="paper", training={"paper_literal": True})
    doc = json.loads(path.read_text())
    assert (doc["format"], doc["nn_input"], doc["regime"]) == ("gimbal_gym.compensator", "pid_torque", "paper")
    runner = policies.load_runner(f"pid+mlp:{path}", regime="paper")
    assert runner.controller.config["nn_input"] == "pid_torque"
    ref, spec = gg.reference.paper_set(1), gg.RandomizationSpec.preset("paper")
    got = runner.run(ref, 0.5, spec, 0)
    w = json.loads(mlp.to_json())
    literal_ctl = gg.controllers.Controller("pid_mlp", {"mlp": w, "nn_input": "pid_torque"}, "paper")
    literal = gg.controllers.run(literal_ctl, ref, 0.5, spec="paper")
    default = gg.controllers.run(gg.controllers.Controller("pid_mlp", {"mlp": w}, "paper"), ref, 0.5, spec="paper")
    np.testing.assert_array_equal(got["state"], literal["state"])
    assert not np.array_equal(got["state"], default["state"]), "the input mode must change the rollout"
    # a file trained against another regime runs on the suite's PID, without complaint
    tuned = policies.load_runner(f"pid+mlp:{path}", regime="tuned")
    assert tuned.controller.config["pid"] == gg.controllers.preset("pid", "tuned")
    assert tuned.controller.config["nn_input"] == "pid_torque"


def test_bad_compensator_files_are_named(tmp_path):
    mlp = json.loads(gg.nn.MLP([6, 3, 2]).to_json())
    for doc, match in (
        ({"mlp": mlp, "nn_input": "torque"}, "nn_input"),
        ({"mlp": mlp, "regime": "fast"}, "regime"),
        ({"mlp": mlp, "version": 2}, "version"),
        ({"mlp": mlp, "colour": 1}, "colour"),
        ([1, 2], "JSON object"),
    ):
        p = tmp_path / "bad.json"
        p.write_text(json.dumps(doc))
        with pytest.raises(ValueError, match=match):
            gg.nn.load_compensator(p)
    with pytest.raises(ValueError, match="nn_input"):
        gg.nn.save_compensator(tmp_path / "x.json", gg.nn.MLP([6, 3, 2]), nn_input="torque")


def test_cli_writes_a_literal_compensator_atomically(tmp_path):
    out = tmp_path / "sub" / "literal.json"
    argv = [
        "--out",
        str(out),
        "--regime",
        "paper",
        "--paper-literal",
        "--decimate",
        "100",
        "--max-seconds",
        "0.3",
        "--no-progress",
    ]
    assert tc.main(argv) == 0
    comp = gg.nn.load_compensator(out)
    recorded = (comp.nn_input, comp.regime, comp.training["paper_literal"], comp.training["residual"])
    assert recorded == ("pid_torque", "paper", True, "true")
    hist = json.loads((tmp_path / "sub" / "literal.history.json").read_text())
    assert (hist["samples"], hist["options"]["max_seconds"]) == (200, 0.3)
    assert hist["iterations"] == len(hist["history"])
    left = sorted(p.name for p in out.parent.iterdir())
    assert left == ["literal.history.json", "literal.json"], "no temporary files left"
    atomic.write_text(str(out), "{}")
    assert out.read_text() == "{}"


_BAD_SINE = json.dumps([{"azimuth": gg.reference.sine(0.1, -2.0), "elevation": gg.reference.sine(0.1, 1.0)}])


@pytest.mark.parametrize(
    "args, names",
    [
        (["--regime", "fast"], "--regime"),
        (["--seed", "-1"], "--seed"),
        (["--max-seconds", "0"], "--max-seconds"),
        (["--max-seconds", "nan"], "--max-seconds"),
        (["--max-seconds", "soon"], "--max-seconds"),
        (["--episodes", "0"], "--episodes"),
        (["--references", "[1, 2]"], "references[0]"),
        (["--references", "{not json"], "--references"),
        (["--references", '{"azimuth": {}}'], "--references"),
        (["--references", _BAD_SINE], "references[0]"),
        # (flags that would be ignored: a CLI probe found them accepted silently)
        (["--references", _BAD_SINE.replace("-2.0", "2.0"), "--coverage", "5", "8"], "--coverage"),
        (["--max-iter", "1"], "--reference-duration"),
    ],
)
def test_cli_bad_input_is_a_one_line_usage_error(tmp_path, capsys, args, names):
    argv = ["--out", str(tmp_path / "c.json"), "--no-progress", "--reference-duration", "0.2", *args]
    if "--references" not in args and names != "--reference-duration":
        argv.remove("--reference-duration")
        argv.remove("0.2")
    try:
        rc = tc.main(argv)
    except SystemExit as e:  # argparse
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert names in err[-1], err
    assert "Traceback" not in "\n".join(err)
    assert not (tmp_path / "c.json").exists()


def test_cli_checks_out_before_the_work(tmp_path, capsys, monkeypatch):
    called = []
    monkeypatch.setattr(tc, "train", lambda *a, **k: called.append(1))
    assert tc.main(["--out", str(tmp_path), "--no-progress"]) == 2  # a directory
    assert "--out" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert tc.main(["--out", str(blocker / "c.json"), "--no-progress"]) == 2  # its directory is a file
    assert "--out" in capsys.readouterr().err
    if os.path.isdir("/proc/self"):  # a directory no one can create files in, not even root
        assert tc.main(["--out", "/proc/c.json", "--no-progress"]) == 2
        assert "not writable" in capsys.readouterr().err
    assert not called, "the training ran before --out was checked"


def test_cli_bad_input_creates_no_directory(tmp_path, capsys):
    # (a CLI probe: --out's directory was made before the inputs were read)
    assert tc.main(["--out", str(tmp_path / "new" / "c.json"), "--randomization", "bogus", "--no-progress"]) == 2
    assert "randomization" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_cli_a_randomization_file_that_is_no_spec_names_the_file(tmp_path, capsys):
    # (it said `unknown preset "[1,2]\n"`, the file's text taken for a preset's name)
    spec = tmp_path / "spec.json"
    spec.write_text("[1, 2]\n")
    assert tc.main(["--out", str(tmp_path / "c.json"), "--randomization", str(spec), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"--randomization {spec}:" in err and "JSON object" in err and "preset" not in err, err


def test_cli_a_failed_write_replaces_neither_file(tmp_path, capsys, monkeypatch):
    # (a CLI probe: the compensator and its history were written one after the other, so an
    # injected ENOSPC left the new compensator beside the old history, and named the wrong file)
    out = tmp_path / "c.json"
    argv = ["--out", str(out), "--decimate", "100", "--max-iter", "2", "--no-progress"]
    assert tc.main(argv) == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert sorted(before) == ["c.history.json", "c.json"]
    replace, moves = os.replace, []

    def failing(a, b, *args, **kw):
        if os.path.dirname(str(b)) == str(tmp_path) and ".previous" not in str(a):
            moves.append(b)
            if len(moves) == 2:  # the compensator, after its history
                raise OSError(28, "No space left on device")
        return replace(a, b, *args, **kw)

    monkeypatch.setattr(os, "replace", failing)
    assert tc.main([*argv, "--seed", "5"]) == 1
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert "c.json" in err and "c.history.json" in err and "No space left" in err, err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_cli_a_diverged_training_is_a_failure(tmp_path, capsys, monkeypatch):
    def diverge(*a, **k):
        raise gg.NonFiniteError("non-finite value (NaN or inf) in Adam's loss at epoch 1")

    monkeypatch.setattr(tc, "train", diverge)
    assert tc.main(["--out", str(tmp_path / "c.json"), "--no-progress"]) == 1
    assert "training failed" in capsys.readouterr().err
    assert not (tmp_path / "c.json").exists()

"""The README's Python examples run as written, its commands name real subcommands, and its results table is current."""

import pathlib
import re

import numpy as np

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def _blocks(path: pathlib.Path, lang: str) -> list[str]:
    """The fenced code blocks of ``path`` whose info string is ``lang`` ("" for a bare fence)."""
    return [
        m.group(2)
        for m in re.finditer(r"(?ms)^```(\w*)\n(.*?)^```", path.read_text(encoding="utf-8"))
        if m.group(1) == lang
    ]


def _python_blocks(path: pathlib.Path) -> list[str]:
    return _blocks(path, "python")


def test_readme_training_loop_runs():
    blocks = _python_blocks(README)
    assert len(blocks) >= 2, "README has the training loop and the randomization study"
    ns: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), ns)
    envs = ns["envs"]
    assert ns["obs"].shape == (256, *envs.single_observation_space.shape)
    assert np.isfinite(ns["obs"]).all() and np.isfinite(ns["rewards"]).all()
    assert ns["env"].observation_space.contains(ns["obs"][0].astype(ns["env"].observation_space.dtype))


def test_readme_randomization_study_runs_and_measures_what_it_says(capsys):
    """The study sets the disturbance's scale per env through the reset option, and the episode
    metrics it regresses are each env's own: a larger disturbance gives a larger mean error."""
    ns: dict = {}
    exec(compile(_python_blocks(README)[1], "README.md", "exec"), ns)
    names, params, error = ns["names"], ns["params"], ns["error"]
    col = names.index("paper_scale")
    np.testing.assert_array_equal(params[:, col], np.linspace(0.0, 2.0, ns["n"]))
    others = [k for k in range(len(names)) if k != col]
    assert not np.allclose(params[:, others], params[0, others])  # the rest still sampled per env
    assert np.isfinite(error).all() and (error > 0).all()
    assert ns["slope"] > 0
    assert "deg of mean azimuth error" in capsys.readouterr().out


def test_physics_page_example_runs():
    blocks = _python_blocks(README.parent / "docs" / "physics.md")
    assert blocks, "docs/physics.md has a python example"
    ns: dict = {}
    exec(compile(blocks[0], "docs/physics.md", "exec"), ns)
    np.testing.assert_allclose(ns["torque"], [0.05, 0.02], atol=1e-12)
    assert ns["out"]["state"].shape == (1001, 4)


def _commands() -> list[list[str]]:
    import shlex

    out = []
    for block in _blocks(README, "") + _blocks(README, "bash"):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("gimbal-gym "):
                out.append(shlex.split(line)[1:])
    return out


def test_readme_commands_name_real_subcommands_and_write_to_their_own_folders():
    from gimbal_gym import cli

    cmds = _commands()
    assert len(cmds) >= 10
    known = cli.commands()
    outs = []
    for argv in cmds:
        assert argv[0] in known, argv
        if argv[0] == "bench":
            assert argv[1] in ("paper", "robustness", "throughput"), argv  # the subcommand spelling
        if "--out" in argv:
            outs.append(argv[argv.index("--out") + 1])
    assert all(not o.startswith("results") for o in outs), outs
    dirs = [o for o in outs if not o.endswith(".json")]
    assert len(dirs) == len(set(dirs)), dirs  # each example its own folder


def test_readme_results_table_is_generated_from_the_committed_run():
    """The README's results table is scripts/results_table.py's rendering of the committed
    docs/results/reproduce.json, and that run is of the current protocol (the same predictions
    with the same bands and paper figures, the same targets), so neither can go stale alone."""
    import json
    import subprocess
    import sys

    from gimbal_agents.experiments import protocol

    root = README.parents[0]
    proc = subprocess.run(
        [sys.executable, str(root / "scripts" / "results_table.py"), "--check"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((root / "docs" / "results" / "reproduce.json").read_text(encoding="utf-8"))
    assert doc["quick"] is False
    registered = {p["id"]: (p["band"], p["paper"]) for p in protocol.protocol()["predictions"]}
    assert {p["id"]: (p["band"], p["paper"]) for p in doc["protocol"]["predictions"]} == registered
    assert [t["id"] for t in doc["protocol"]["targets"]] == [t["id"] for t in protocol.protocol()["targets"]]

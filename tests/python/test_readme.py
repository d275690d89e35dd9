"""The README's Python example runs as written."""

import pathlib
import re

import numpy as np

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def test_readme_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    assert blocks, "README has a python example"
    ns: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), ns)
    np.testing.assert_allclose(ns["torque"], [0.05, 0.02], atol=1e-12)
    assert ns["out"]["state"].shape == (1001, 4)


def _commands() -> list[list[str]]:
    import shlex

    text = README.read_text(encoding="utf-8")
    out = []
    for block in re.findall(r"```\n(.*?)```", text, re.S):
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

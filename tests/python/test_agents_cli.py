"""The agents' command lines (gimbal_agents.*): one-line errors with exit status 2 for usage and
1 for failures, tracebacks only with --debug, output paths checked before the work, and the notes
of sb3_train (a run shorter than one rollout, a learning curve without a finished episode)."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest
from gimbal_gym import atomic, cli_args

AGENTS = pathlib.Path(__file__).resolve().parents[2] / "agents" / "gimbal_agents"
CLIS = (
    "train_compensator",
    "sb3_train",
    "rllib_train",
    "compensator_study",
    "identify_disturbance",
    "residual_floor",
    "reproduce",
)


#: The module that builds a command line's parser, where it is not the entry module itself.
PARSERS = {"identify_disturbance": "identify/cli.py"}


@pytest.mark.parametrize("name", CLIS)
def test_every_agent_cli_runs_through_run_main_with_debug(name):
    src = (AGENTS / f"{name}.py").read_text(encoding="utf-8")
    parser = (AGENTS / PARSERS.get(name, f"{name}.py")).read_text(encoding="utf-8")
    if name != "reproduce":  # reproduce runs as gimbal-gym reproduce, under gimbal-gym's own handler
        assert "cli_args.run_main(" in src.split('if __name__ == "__main__":')[-1]
        assert "cli_args.add_debug(ap)" in parser
    ast.parse(src)


def test_run_main_is_one_line_unless_debug(capsys):
    def boom(argv):
        raise RuntimeError("it broke\nsecond line")

    assert cli_args.run_main("prog", boom, ["--x"]) == 1
    assert capsys.readouterr().err.strip() == "prog: error: RuntimeError: it broke (--debug for the traceback)"
    with pytest.raises(RuntimeError):
        cli_args.run_main("prog", boom, ["--debug"])
    assert cli_args.run_main("prog", lambda argv: len(argv), ["a", "--debug", "b"]) == 2  # --debug taken out


def _run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *argv], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "argv",
    [
        ("gimbal_agents.compensator_study", "--out", "{file}"),
        ("gimbal_agents.compensator_study", "--out", "{tmp}/s", "--eval-seeds", "-1"),
        ("gimbal_agents.sb3_train", "--algo", "ppo", "--timesteps", "10", "--out", "{file}"),
        ("gimbal_agents.sb3_train", "--algo", "ppo", "--timesteps", "10", "--seed", "-1", "--out", "{tmp}/r"),
        ("gimbal_agents.residual_floor", "--json", "{tmp}"),
        ("gimbal_agents.train_compensator", "--seed", "-1", "--out", "{tmp}/c.json"),
        ("gimbal_agents.identify_disturbance", "--out", "{file}"),
    ],
)
def test_usage_errors_are_one_line_exit_2_before_any_work(argv, tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    p = _run(*(a.format(file=f, tmp=tmp_path) for a in argv))
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip().splitlines()
    assert "Traceback" not in p.stderr and ": error: " in err[-1]
    assert any(k in err[-1] for k in ("--out", "--json", "--seed", "--eval-seeds")), err[-1]


def test_check_out_file(tmp_path):
    assert atomic.check_out_file(str(tmp_path)) == "is a directory"
    assert atomic.check_out_file(str(tmp_path / "new" / "deeper" / "x.json")) is None
    (tmp_path / "f").write_text("x")
    assert "not a directory" in atomic.check_out_file(str(tmp_path / "f" / "x.json"))


def test_sb3_train_says_what_a_short_run_does():
    from gimbal_agents import sb3_train

    ppo = sb3_train.recipe("ppo")
    n, envs = ppo["algo_kwargs"]["n_steps"], ppo["n_envs"]
    note = sb3_train.rollout_note("ppo", 100, ppo)
    assert note == (
        f"note: --timesteps 100 is less than one PPO rollout ({n} steps x {envs} envs); "
        f"SB3 will run one rollout of {n * envs} steps"
    )
    assert sb3_train.rollout_note("ppo", n * envs, ppo) is None
    assert "2048 steps x 1 envs" in sb3_train.rollout_note("ppo", 10, {})  # SB3's default n_steps
    sac = sb3_train.recipe("sac")
    assert "learning_starts" in sb3_train.rollout_note("sac", 10, sac)
    assert sb3_train.rollout_note("sac", 10**7, sac) is None


def test_learning_curve_without_a_finished_episode_says_so(tmp_path):
    from gimbal_agents import sb3_train

    monitor = tmp_path / "monitor.csv"
    monitor.write_text('#{"t_start": 0, "env_id": "x"}\nr,l,t\n')
    png = tmp_path / "curve.png"
    assert sb3_train.learning_curve(str(monitor), str(png), "PPO", trained_steps=100) == 0
    assert png.stat().st_size > 1000
    monitor.write_text('#{"t_start": 0}\nr,l,t\n-1.0,200,0.1\n-0.5,200,0.2\n')
    assert sb3_train.learning_curve(str(monitor), str(png), "PPO", trained_steps=400) == 2

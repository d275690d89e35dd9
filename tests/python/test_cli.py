"""The gimbal-gym command: help lists every subcommand, errors are one line with the documented
exit status, and unexpected failures give no traceback unless --debug."""

from __future__ import annotations

import json

import pytest
from gimbal_gym import cli


def test_help_lists_every_command_with_a_sentence(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    listed = cli.commands()
    assert list(listed)[:3] == ["bench", "tune", "demo"]
    # gimbal_agents' entry points (gimbal_gym.commands)
    assert {"train", "reproduce", "identify", "study", "residual-floor"} <= set(listed)
    for name, text in listed.items():
        assert f"  {name}" in out and text in out
        assert text.endswith(".") and text[0].isupper()


def test_usage_errors_are_one_line_exit_2(capsys, tmp_path):
    assert cli.main([]) == 2
    assert cli.main(["nope"]) == 2
    assert "unknown command 'nope'" in capsys.readouterr().err
    for argv in (["tune", "--evaluations", "1"], ["tune", "--out", str(tmp_path)], ["tune", "--regime", "fast"]):
        with pytest.raises(SystemExit) as e:
            cli.main(argv)
        assert e.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err[-1].startswith("gimbal-gym tune: error:") and "Traceback" not in "\n".join(err)


def test_tune_out_creates_its_directory_as_every_command_does(tmp_path, capsys):
    # (it was "not a file in a writable directory" for a directory not yet there)
    out = tmp_path / "new" / "sub" / "pid.json"
    assert cli.main(["tune", "--evaluations", "7", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["config"]


@pytest.mark.parametrize(
    "argv, option",
    [
        (["demo", "--duration", "0.0001"], "--duration"),
        (["bench", "paper", "--controllers", "pid", "--seeds", "100000000000", "--out", "{tmp}"], "--seeds"),
        (["bench", "step-loop", "native", "100000000000", "1", "10"], "envs"),
        (["tune", "pid", "--evaluations", "100000000000000"], "--evaluations"),
    ],
)
def test_out_of_range_numbers_are_usage_errors_naming_the_option(argv, option, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        cli.main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert f"argument {option}" in err[-1] and "Traceback" not in "\n".join(err), err


def test_a_bad_robustness_option_is_named_and_a_parallel_run_s_error_is_its_own(capsys, tmp_path):
    base = ["bench", "robustness", "--controllers", "pid", "--cases", "set1", "--plants", "1", "--out", str(tmp_path)]
    assert cli.main([*base, "--sweep-base", "bogus"]) == 2
    assert "--sweep-base" in capsys.readouterr().err
    assert cli.main([*base, "--sweep", "cog_offset_mm=1e9"]) == 2
    assert "--sweep cog_offset_mm=1e+09" in capsys.readouterr().err
    assert cli.main(["bench", "parallel", "--seeds", "1", "--controllers", "bogus", "--no-plots"]) == 2
    captured = capsys.readouterr()
    assert "CalledProcessError" not in captured.err + captured.out


def test_unexpected_errors_are_one_line_unless_debug(capsys, monkeypatch):
    def boom(cmd, rest):
        raise RuntimeError("something broke\nsecond line")

    monkeypatch.setattr(cli, "_run", boom)
    assert cli.main(["bench", "--out", "x"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == "gimbal-gym bench: error: RuntimeError: something broke (--debug for the traceback)"
    with pytest.raises(RuntimeError):
        cli.main(["bench", "--debug"])


def test_one_registry_lists_and_runs_every_command(monkeypatch, capsys):
    reg = cli.registry()
    assert list(reg) == list(cli.commands())  # --help lists exactly what runs
    assert [c.name for c in cli.BUILTIN] == list(reg)[: len(cli.BUILTIN)]
    for name, c in reg.items():
        assert callable(c.load()), name
    ran = []
    monkeypatch.setattr(cli.Command, "load", lambda self: lambda argv: ran.append((self.name, argv)) or 7)
    assert cli.main(["study", "--x", "--debug"]) == 7 and ran == [("study", ["--x"])]


@pytest.mark.parametrize("cmd", ["study", "residual-floor", "identify"])
def test_agents_subcommands_have_help(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main([cmd, "--help"])
    assert e.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: gimbal-gym {cmd}")


def test_usage_errors_of_the_agents_subcommands_name_the_command(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert cli.main(["study", "--out", str(f)]) == 2
    assert capsys.readouterr().err.startswith("gimbal-gym study: error: --out")
    assert cli.main(["residual-floor", "--json", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("gimbal-gym residual-floor: error: --json")

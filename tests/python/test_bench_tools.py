"""The measurement tools of ``gimbal-gym bench`` (``gimbal_gym.bench.cli.TOOLS``): each has a
``--help`` under its own name, and the cheap ones run end to end on tiny sizes (the figures are
never asserted). ``benches/`` holds only cargo's Rust benches (every Python-level benchmark is a
suite or a tool of ``gimbal-gym bench``)."""

from __future__ import annotations

import pathlib

import pytest
from conftest import load_script
from gimbal_gym import cli
from gimbal_gym.bench.cli import TOOLS
from gimbal_gym.bench.rollout_hash import GOLDEN_KEY

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_benches_holds_only_rust_benches():
    others = sorted(p.name for p in (ROOT / "benches").iterdir() if p.suffix != ".rs")
    assert not others, (
        f"benches/ is cargo's Rust benches only; move {others} into gimbal_gym.bench "
        "(a suite row or a tool of gimbal-gym bench) or scripts/"
    )


@pytest.mark.parametrize("tool", sorted(TOOLS))
def test_every_tool_has_help(tool, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["bench", tool, "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: gimbal-gym bench {tool}") and f"gimbal-gym bench {tool}" in out.split("\n\n", 2)[-1]


def test_bench_help_lists_the_tools(capsys):
    with pytest.raises(SystemExit):
        cli.main(["bench", "--help"])
    out = capsys.readouterr().out
    assert all(tool in out for tool in TOOLS)


def test_rollout_hash_prints_the_pinned_hash(capsys):
    import json

    pinned = json.loads((ROOT / "tests" / "golden" / "rollouts.json").read_text())[GOLDEN_KEY]
    assert cli.main(["bench", "rollout-hash", "--kernel", "scalar"]) == 0
    assert capsys.readouterr().out.strip() == pinned


def test_soak_and_step_loop_run(capsys):
    assert cli.main(["bench", "soak", "--seconds", "0.2", "--num-envs", "4", "--interval", "0.1"]) == 0
    assert "RSS: start" in capsys.readouterr().out
    for loop in ("native", "raw"):
        assert cli.main(["bench", "step-loop", loop, "4", "1", "20"]) == 0
        assert capsys.readouterr().out.startswith(f"{loop} 4 x 1:")


def test_a_soak_reports_its_end_when_it_falls_between_intervals(capsys):
    assert cli.main(["bench", "soak", "--seconds", "0.3", "--num-envs", "4", "--interval", "5"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3, lines  # the start, the end (0.3 s, between intervals) and the summary
    end_s, env_steps = float(lines[1].split()[0]), int(lines[1].split()[2].replace(",", ""))
    assert end_s >= 0.3 and env_steps > 0, lines
    assert not lines[2].endswith(" 0 env-steps/s"), lines


@pytest.mark.parametrize(
    "argv",
    [
        ["bench", "soak", "--max-growth-mib", "nan"],
        ["bench", "soak", "--max-growth-mib", "-1"],
        ["bench", "server-load", "--max-slow-growth-mib", "nan"],
        ["bench", "server-load", "--vanishing", "-1"],
    ],
)
def test_a_limit_that_would_turn_its_check_off_is_refused(capsys, argv):
    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    assert e.value.code == 2
    assert argv[2] in capsys.readouterr().err


def test_tool_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["bench", "step-loop", "native", "0", "1", "1"])
    assert e.value.code == 2
    assert "gimbal-gym bench step-loop: error:" in capsys.readouterr().err


@pytest.mark.parametrize("arg", ["--num-envs=100000000", "--threads=100000", "--episode-steps=100001"], ids=str)
def test_soak_bounds_are_usage_errors(capsys, arg):
    # (they were exit 1 with the env's ValueError or serde's "invalid type: floating point")
    with pytest.raises(SystemExit) as e:
        cli.main(["bench", "soak", "--seconds", "0.1", arg])
    assert e.value.code == 2 and arg.split("=")[0] in capsys.readouterr().err


def test_a_misspelt_suite_is_named_with_the_suites(capsys):
    # (it was "unrecognized arguments: robustnes --plants 1": the suite defaulted to paper)
    with pytest.raises(SystemExit) as e:
        cli.main(["bench", "robustnes", "--out", "unused", "--plants", "1"])
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert "unknown suite or tool 'robustnes' (did you mean 'robustness'?)" in err and "step-loop" in err, err


def _kernel_counts():
    return load_script("kernel_counts.py")


def test_the_kernel_counts_were_taken_on_the_code_as_it_is():
    # the suite's flop/s and fraction of peak (`physical_limit` rows) come from these counts
    from gimbal_gym.bench.counts import SOURCE

    tool = _kernel_counts()
    assert SOURCE.get("digest") == tool.source_digest(str(ROOT)), (
        "the stepped code changed since gimbal_gym.bench.counts was counted (on "
        f"{SOURCE.get('commit')}): run `.venv/bin/python scripts/kernel_counts.py --write` "
        "(cargo, valgrind and objdump) and commit envs/gimbal_gym/bench/counts.py"
    )


def test_the_counts_digest_follows_code_not_comments(tmp_path):
    digest = _kernel_counts().source_digest
    (tmp_path / "src" / "server").mkdir(parents=True)
    (tmp_path / "benches").mkdir()
    (tmp_path / "benches" / "throughput.rs").write_text("fn main() {}\n")
    (tmp_path / "Cargo.toml").write_text('[package]\nname = "x"\n\n[profile.release]\nlto = "thin"\n')
    step = tmp_path / "src" / "step.rs"
    step.write_text("/// Steps.\npub fn step(x: f64) -> f64 {\n    x * 2.0 // doubled\n}\n")
    base = digest(str(tmp_path))
    step.write_text("/// Steps one env.\npub fn step(x: f64) -> f64 { x * 2.0 }\n")
    (tmp_path / "src" / "server" / "codec.rs").write_text("pub fn encode() {}\n")
    (tmp_path / "src" / "tests.rs").write_text("#[test]\nfn t() {}\n")
    assert digest(str(tmp_path)) == base  # comments, layout, uncounted modules, unit tests
    step.write_text("pub fn step(x: f64) -> f64 { x * 3.0 }\n")
    assert digest(str(tmp_path)) != base
    step.write_text("pub fn step(x: f64) -> f64 { x * 2.0 }\n")
    assert digest(str(tmp_path)) == base
    (tmp_path / "Cargo.toml").write_text('[package]\nname = "x"\n\n[profile.release]\nlto = "fat"\n')
    assert digest(str(tmp_path)) != base

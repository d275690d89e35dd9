"""``gimbal-gym identify`` and the ``--plant`` files it reads (``gimbal_gym.plantfile``): outputs,
plant files, bad input as one-line errors, exit statuses and the loop modes. The identification
itself is tested in test_identify.py."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_agents import identify as ident
from gimbal_agents import identify_disturbance as idd
from gimbal_gym import cli as gg_cli
from gimbal_gym.plantfile import apply_plant_file, load_plant_file
from hypothesis import given, settings
from hypothesis import strategies as st
from identify_plants import cog_above_the_elevation_axis, ideal_plant


def test_plant_files(tmp_path):
    params = gg.Params.default().replace(m_a=0.6)
    pf = tmp_path / "params.json"
    pf.write_text(params.to_json())
    d, kind = load_plant_file(str(pf))
    assert kind == "params" and d == params.to_dict()
    spec, described = apply_plant_file(gg.RandomizationSpec.preset("paper"), str(pf))
    assert described["plant_file"] == "params.json" and described["plant_file_kind"] == "params"
    sample = spec.sample(0)
    assert sample["m_a"] == 0.6 and sample["disturbance"]["paper_scale"] == 1.0  # only the params changed
    assert {k: v for k, v in sample.items() if k != "m_a"} == {
        k: v for k, v in gg.randomize.sample("paper", 0).items() if k != "m_a"
    }

    full = gg.randomize.sample("wide", 3)
    ff = tmp_path / "plant.json"
    ff.write_text(json.dumps(full))
    d, kind = load_plant_file(str(ff))
    assert kind == "plant" and d == full
    spec, described = apply_plant_file(gg.RandomizationSpec.preset("none"), str(ff))
    assert described["plant_file_kind"] == "plant" and described["spec_replaces"] == []
    assert spec.sample(0) == full and spec.sample(5) == full  # the whole nominal replaced
    _, described = apply_plant_file(gg.RandomizationSpec.preset("paper"), str(ff))
    assert described["spec_replaces"] == ["disturbance.paper_scale"]

    for content, problem in [
        ("{not json", "is not JSON"),
        ("[1, 2]", "must hold a JSON object"),
        ('{"m_a": 0.6, "bogus": 1}', "bogus"),
        ('{"m_a": -1}', "m_a"),
        ('{"sensors": {"gyro_noise": "loud"}}', "sensors.gyro_noise"),
        ('{"disturbance": {"paper_scale": 1, "wind": 2}}', "disturbance.wind"),
    ]:
        bad = tmp_path / "bad.json"
        bad.write_text(content)
        with pytest.raises(ValueError, match=problem) as e:
            load_plant_file(str(bad))
        assert "bad.json" in str(e.value)
    with pytest.raises(ValueError, match="cannot be read"):
        load_plant_file(str(tmp_path / "missing.json"))


# --- the command line --------------------------------------------------------------------------


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    rc = idd.main([*args, "--no-progress"])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_cli_writes_identification_json_and_figures(tmp_path, capsys):
    out = tmp_path / "out"
    rc, stdout, err = run_cli(capsys, "--out", str(out), "--duration", "3")
    assert rc == 0, err
    r = json.loads((out / "identification.json").read_text())
    assert len(r["coefficients"]["yaw"]) == 37 and len(r["coefficients"]["pitch"]) == 37
    assert all(math.isfinite(v) for a in idd.AXES for v in r["coefficients"][a])
    assert len(r["basis"]) == 37 and r["basis"][2] == "psi_dot"
    assert [e["name"] for e in r["experiments"]] == ["(1)", "(2)", "(3)"]
    assert r["experiments"][0]["reference"]["elevation"]["kind"] == "cosine"
    assert r["held_out"]["name"] == "held-out" and r["held_out"]["reference"]["azimuth"]["freq_hz"] == 3.0
    assert r["files"] == ["identification.json", "fig11_torques.png", "fig12_estimated_vs_real.png"]
    for f in r["files"][1:]:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(os.listdir(out)) == sorted(r["files"])  # no temporary files left behind
    assert "k1_a, paper" in stdout and "variance explained" in stdout


def test_cli_plant_files(tmp_path, capsys):
    pf = tmp_path / "params.json"
    pf.write_text(gg.Params.default().replace(m_m=1.2).to_json())
    rc, _, err = run_cli(capsys, "--out", str(tmp_path / "a"), "--plant", str(pf), "--duration", "1", "--no-plots")
    assert rc == 0, err
    r = json.loads((tmp_path / "a" / "identification.json").read_text())
    assert r["plant"]["plant_file_kind"] == "params" and r["plant"]["config"]["m_m"] == 1.2
    assert r["plant"]["config"]["disturbance"]["paper_scale"] == 1.0  # the default plant's disturbance stays
    assert r["files"] == ["identification.json"]

    full = gg.randomize.sample("wide", 3)  # friction, cable, base motion, sensor noise
    ff = tmp_path / "plant.json"
    ff.write_text(json.dumps(full))
    rc, _, err = run_cli(capsys, "--out", str(tmp_path / "b"), "--plant", str(ff), "--duration", "1", "--no-plots")
    assert rc == 0, err
    r = json.loads((tmp_path / "b" / "identification.json").read_text())
    assert r["plant"]["plant_file_kind"] == "plant" and r["plant"]["config"] == full
    assert r["true_coefficients"] is None and "not a polynomial" in r["true_coefficients_note"]
    assert len(r["coefficients"]["pitch"]) == 37


def test_cli_bad_input(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    earlier = out / "identification.json"
    earlier.write_text('{"earlier": true}')

    def fails(code: int, needle: str, *args: str) -> None:
        rc, stdout, err = run_cli(capsys, "--out", str(out), *args)
        assert rc == code, (args, err)
        assert err.count("\n") == 1 and needle in err and "Traceback" not in err, err
        assert earlier.read_text() == '{"earlier": true}'  # left intact
        assert sorted(os.listdir(out)) == ["identification.json"]  # nothing partial

    zero = tmp_path / "zero.json"
    zero.write_text(
        json.dumps(
            [
                {
                    "name": e.name,
                    "reference": {"azimuth": gg.reference.sine(0.0, 2.0), "elevation": gg.reference.cosine(0.0, 2.0)},
                }
                for e in idd.PAPER_EXPERIMENTS
            ]
        )
    )
    fails(1, "no excitation", "--experiments", str(zero))
    blind = gg.randomize.sample("paper", 0)
    blind["sensors"]["encoder_resolution"] = [1.0, 1.0]  # 1 rad per count: the angles read 0 throughout
    bf = tmp_path / "blind.json"
    bf.write_text(json.dumps(blind))
    fails(1, "singular regression: rank", "--plant", str(bf), "--duration", "1")
    bad = tmp_path / "bad.json"
    bad.write_text('{"m_a": 0.6, "wheels": 4}')
    fails(2, "wheels", "--plant", str(bad))
    bad.write_text("not json")
    fails(2, "bad.json", "--plant", str(bad))
    fails(2, "missing.json", "--plant", str(tmp_path / "missing.json"))
    blocker = tmp_path / "file"
    blocker.write_text("")
    rc, _, err = run_cli(capsys, "--out", str(blocker / "sub"))
    assert rc == 2 and "is not a directory" in err and err.count("\n") == 1
    # bad input creates no output directory (it made one before reading the plant)
    rc, _, err = run_cli(capsys, "--out", str(tmp_path / "new"), "--plant", str(tmp_path / "missing.json"))
    assert rc == 2 and not (tmp_path / "new").exists(), err


def test_a_run_that_fails_writing_keeps_the_earlier_figures(tmp_path, capsys):
    # (a CLI probe: the figures were written into --out one by one, so a failed write left the
    # new run's figures beside the earlier run's identification.json)
    out = tmp_path / "out"
    assert run_cli(capsys, "--out", str(out), "--duration", "0.5")[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    (out / "fig12_estimated_vs_real.png").unlink()
    (out / "fig12_estimated_vs_real.png").mkdir()  # a target no file can replace
    rc, _, err = run_cli(capsys, "--out", str(out), "--duration", "0.7")
    assert rc == 1 and "cannot write" in err, err
    for name in ("identification.json", "fig11_torques.png"):
        assert (out / name).read_bytes() == before[name], name
    assert sorted(os.listdir(out)) == sorted(before), "no staging directory left"


def test_cli_process_exit_status(tmp_path):
    # The real process: a one-line error and status 1, no traceback.
    zero = tmp_path / "zero.json"
    zero.write_text(
        json.dumps(
            [
                {
                    "name": "(1)",
                    "reference": {"azimuth": gg.reference.sine(0.0, 2.0), "elevation": gg.reference.sine(0.0, 2.0)},
                }
            ]
        )
    )
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "gimbal_agents.identify_disturbance",
            "--out",
            str(tmp_path / "o"),
            "--experiments",
            str(zero),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 1 and p.stderr.strip().count("\n") == 0 and "Traceback" not in p.stderr
    assert "no excitation" in p.stderr
    assert not (tmp_path / "o" / "identification.json").exists()


# --- gimbal-gym identify and --loop ------------------------------------------------------------


def test_gimbal_gym_identify_is_a_subcommand(tmp_path, capsys):
    assert gg_cli.main(["--help"]) == 0
    assert "identify" in gg_cli.commands() and "  identify" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        gg_cli.main(["identify", "--help"])
    assert e.value.code == 0
    help_text = capsys.readouterr().out
    assert help_text.startswith("usage: gimbal-gym identify")
    for option in ("--out", "--plant", "--seed", "--duration", "--experiments", "--signals", "--loop", "--no-plots"):
        assert option in help_text
    assert "{open,closed,auto}" in help_text and "default auto" in help_text
    out = tmp_path / "o"
    rc = gg_cli.main(
        ["identify", "--out", str(out), "--duration", "1", "--loop", "closed", "--no-plots", "--no-progress"]
    )
    assert rc == 0, capsys.readouterr().err
    r = json.loads((out / "identification.json").read_text())
    assert r["settings"]["loop"] == "closed" and r["files"] == ["identification.json"]
    assert "closed loop (closed loop was asked for" in capsys.readouterr().out


def test_cli_loop_modes_on_the_unstable_plant(tmp_path, capsys):
    cfg, _ = cog_above_the_elevation_axis()
    pf = tmp_path / "unstable.json"
    pf.write_text(json.dumps(cfg))
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, "--out", str(out), "--plant", str(pf), "--duration", "2", "--loop", "open")
    assert rc == 1 and err.count("\n") == 1 and "diverges open loop" in err and "Traceback" not in err
    assert not (out / "identification.json").exists()
    rc, stdout, err = run_cli(capsys, "--out", str(out), "--plant", str(pf), "--duration", "2", "--no-plots")
    assert rc == 0, err
    r = json.loads((out / "identification.json").read_text())
    assert r["settings"]["loop"] == "closed" and r["settings"]["loop_reason"].startswith("auto: experiment (1)")
    assert "closed loop (auto: experiment (1)" in stdout


@settings(max_examples=40, deadline=None)
@given(st.text(max_size=12).filter(lambda v: v not in ident.LOOP_MODES))
def test_a_bad_loop_is_a_one_line_usage_error_naming_the_flag(value):
    import contextlib
    import io

    for main in (idd.main, ident.main):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as e:
            main(["--out", "unused", f"--loop={value}"])
        assert e.value.code == 2
        text = err.getvalue()
        assert text.count("\n") == 1 and "argument --loop: invalid choice" in text, text


def test_a_plant_that_no_loop_holds_says_so_for_both():
    # A negative stiffness far beyond what the paper PID holds (its stiffness per unit inertia,
    # kv kp = 2600 1/s^2, against 50 / 0.003 = 17000 1/s^2; its torque limit 0.54 N m): auto mode
    # fails naming both loops, in one line.
    k = np.array(idd.PAPER_COEFFICIENTS)
    k[idd.BASIS.index("theta"), 1] += 50.0
    with pytest.raises(
        idd.IdentificationError, match=r"diverges closed loop.*; open loop too: .*diverges open loop"
    ) as e:
        idd.identify(ideal_plant(k), duration=2.0)
    assert "\n" not in str(e.value)

"""The wheel as a user installs it (scripts/check_wheel.sh, slow tier): ``pip wheel .`` builds one
abi3 wheel (cp310-abi3) with both packages and a RECORD that matches; it installs into a fresh
venv and works outside the source tree (``gymnasium.make``, ``gimbal-gym --help``, ``gimbal-gym
serve``). The build backend that adds gimbal_agents to maturin's wheel is checked on its own,
quickly, on a wheel made here."""

from __future__ import annotations

import base64
import hashlib
import importlib.util
import os
import pathlib
import shutil
import subprocess
import sys
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _backend():
    spec = importlib.util.spec_from_file_location(
        "gimbal_build_backend", ROOT / "scripts" / "build_backend" / "gimbal_build_backend.py"
    )
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    if importlib.util.find_spec("maturin") is None:
        pytest.skip("maturin is not installed here (the backend imports it)")
    spec.loader.exec_module(module)
    return module


def _record(z: zipfile.ZipFile) -> dict[str, tuple[str, str]]:
    name = next(n for n in z.namelist() if n.endswith(".dist-info/RECORD"))
    rows = [line.split(",") for line in z.read(name).decode().splitlines() if line]
    return {r[0]: (r[1], r[2]) for r in rows}


def test_the_backend_adds_every_file_of_gimbal_agents_with_its_hash(tmp_path):
    backend = _backend()
    files = backend.package_files()
    names = [a for a, _ in files]
    assert "gimbal_agents/__init__.py" in names and "gimbal_agents/py.typed" in names
    assert all(n.startswith("gimbal_agents/") and "__pycache__" not in n for n in names)
    tracked = subprocess.run(
        ["git", "-C", str(ROOT / "agents"), "ls-files", "gimbal_agents"], capture_output=True, text=True
    )
    if tracked.returncode == 0:
        assert set(tracked.stdout.split()) <= set(names)
    wheel = tmp_path / "gimbal_gym-0.0.0-cp310-abi3-linux_x86_64.whl"
    with zipfile.ZipFile(wheel, "w") as z:  # a wheel as maturin writes one, in miniature
        z.writestr("gimbal_gym/__init__.py", "x = 1\n")
        z.writestr(
            "gimbal_gym-0.0.0.dist-info/RECORD",
            "gimbal_gym/__init__.py,sha256=abc,6\ngimbal_gym-0.0.0.dist-info/RECORD,,\n",
        )
    added = backend.add_packages(str(wheel))
    assert added == names
    with zipfile.ZipFile(wheel) as z:
        record = _record(z)
        assert set(record) == set(z.namelist())
        assert record["gimbal_gym/__init__.py"] == ("sha256=abc", "6")  # maturin's lines kept
        for arcname, path in files:
            data = pathlib.Path(path).read_bytes()
            digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
            assert z.read(arcname) == data and record[arcname] == (f"sha256={digest}", str(len(data)))
        assert z.namelist()[-1].endswith("RECORD")
    with pytest.raises(RuntimeError, match="overlap"):
        backend.add_packages(str(wheel))  # the names are there now: refused, the wheel unchanged
    with zipfile.ZipFile(wheel) as z:
        assert len(z.namelist()) == len(names) + 2


def test_an_editable_wheel_gets_a_path_file_for_the_agents_root(tmp_path):
    backend = _backend()
    wheel = tmp_path / "gimbal_gym-0.0.0-cp310-abi3-linux_x86_64.whl"
    with zipfile.ZipFile(wheel, "w") as z:
        z.writestr("gimbal_gym.pth", str(ROOT / "envs") + "\n")
        z.writestr(
            "gimbal_gym-0.0.0.dist-info/RECORD", "gimbal_gym.pth,sha256=x,1\ngimbal_gym-0.0.0.dist-info/RECORD,,\n"
        )
    backend.add_path_file(str(wheel))
    with zipfile.ZipFile(wheel) as z:
        assert z.read("gimbal_agents.pth").decode() == str(ROOT / "agents") + "\n"


@pytest.mark.slow
def test_the_wheel_builds_installs_into_a_fresh_venv_and_runs_outside_the_tree(tmp_path):
    if shutil.which("cargo") is None:
        pytest.skip("building the wheel needs a Rust toolchain")
    base = getattr(sys, "_base_executable", None) or sys.executable
    env = {**os.environ, "PYTHON": base, "CHECK_WHEEL_PYTHONS": base, "TMPDIR": str(tmp_path)}
    p = subprocess.run(
        ["bash", str(ROOT / "scripts" / "check_wheel.sh")],
        capture_output=True,
        text=True,
        env=env,
        timeout=2400,
    )
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-4000:]
    out = p.stdout
    assert "cp310-abi3" in out and "RECORD verified" in out
    assert "gymnasium.make('gimbal_gym/Compensation-v0'): reset and 10 steps ok" in out
    assert "gimbal-gym serve: 'listening on 127.0.0.1:" in out and "== wheel OK:" in out

"""The type stubs of the extension module agree with the runtime (mypy.stubtest)."""

import subprocess
import sys


def test_stubtest_core():
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy.stubtest",
            "gimbal_gym._core",
            "gimbal_gym.dynamics",
            "gimbal_gym.motor",
            "gimbal_gym.randomize",
            "gimbal_gym.disturbance",
            "gimbal_gym.controllers",
            "gimbal_gym.reference",
            "gimbal_gym.metrics",
            "gimbal_gym.nn",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_package_type_checks():
    """The installed packages type-check against the stubs (mypy in package mode)."""
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", "-p", "gimbal_gym", "-p", "gimbal_agents"],
        capture_output=True,
        text=True,
        cwd="/",
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr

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

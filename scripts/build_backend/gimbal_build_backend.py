"""gimbal-gym's PEP 517 build backend: maturin's, with the second package added to each wheel.

The project has two Python packages, each in its own source root: ``envs/gimbal_gym`` (with the
Rust extension ``gimbal_gym._core``) and ``agents/gimbal_agents`` (the learning side, a layer
above it). maturin packs the extension and the packages of *one* root (``python-source =
"envs"``); it cannot place a package from another root at the top level of the wheel. So this
backend runs maturin unchanged and then adds ``agents/gimbal_agents`` to what it built:

- ``build_wheel``: the files of ``agents/gimbal_agents`` (every file but caches and dotfiles)
  written into the wheel at ``gimbal_agents/...``, with their hashes in its RECORD, so that one
  wheel (and so one ``pip install .``) installs both packages;
- ``build_editable``: a ``gimbal_agents.pth`` naming ``agents/``, beside maturin's own ``.pth``
  for ``envs/``, so that an editable install imports both from the source tree;
- everything else (the sdist, whose ``[tool.maturin] include`` carries ``agents/`` and this
  file, metadata, build requirements) is maturin's.

``pip wheel .``, ``pip install .`` and ``uv pip install .`` go through this backend; ``maturin
build`` run by hand does not, and its wheel lacks gimbal_agents.
"""

from __future__ import annotations

import base64
import hashlib
import os
import tempfile
import time
import zipfile
from collections.abc import Mapping
from typing import Any

import maturin
from maturin import (  # noqa: F401 - the hooks that are maturin's as they are
    build_sdist,
    get_requires_for_build_editable,
    get_requires_for_build_sdist,
    get_requires_for_build_wheel,
    prepare_metadata_for_build_wheel,
)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
"""The project root (this file is ``scripts/build_backend/`` below it)."""

EXTRA_ROOTS = {"agents": ("gimbal_agents",)}
"""The source roots besides maturin's ``python-source``, with the packages each holds."""


def _skipped(name: str) -> bool:
    return name.startswith(".") or name == "__pycache__" or name.endswith((".pyc", ".pyo"))


def package_files(root: str = ROOT) -> list[tuple[str, str]]:
    """``(path in the wheel, file on disk)`` for every file of the extra packages, sorted."""
    out = []
    for src_root, packages in EXTRA_ROOTS.items():
        for package in packages:
            top = os.path.join(root, src_root, package)
            if not os.path.isfile(os.path.join(top, "__init__.py")):
                raise RuntimeError(f"{top} is not a Python package (no __init__.py)")
            for dirpath, dirnames, filenames in os.walk(top):
                dirnames[:] = sorted(d for d in dirnames if not _skipped(d))
                for f in sorted(filenames):
                    if not _skipped(f):
                        path = os.path.join(dirpath, f)
                        out.append((os.path.relpath(path, os.path.join(root, src_root)).replace(os.sep, "/"), path))
    return sorted(out)


def _record_line(arcname: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode("ascii")
    return f"{arcname},sha256={digest},{len(data)}"


def _date_time() -> tuple[int, int, int, int, int, int]:
    """The entries' time stamp: ``SOURCE_DATE_EPOCH`` when set (reproducible builds), else
    1980-01-01 as maturin writes its own entries."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch:
        return time.gmtime(max(int(epoch), 315532800))[:6]
    return (1980, 1, 1, 0, 0, 0)


def add_packages(wheel: str, files: list[tuple[str, str]] | None = None) -> list[str]:
    """Write ``files`` (default :func:`package_files`) into the wheel at ``wheel``, rewriting it
    (through a temporary file in the same directory, then a rename) with the new entries and
    their RECORD lines; returns the names added. Refuses a name the wheel already has."""
    files = package_files() if files is None else files
    mode = os.stat(wheel).st_mode & 0o777
    with zipfile.ZipFile(wheel) as zin:
        names = zin.namelist()
        records = [n for n in names if n.endswith(".dist-info/RECORD")]
        if len(records) != 1:
            raise RuntimeError(f"{wheel}: expected one .dist-info/RECORD, found {records}")
        clash = sorted({a for a, _ in files} & set(names))
        if clash:
            raise RuntimeError(f"{wheel} already holds {clash[:3]}: the packages of two roots overlap")
        fd, tmp = tempfile.mkstemp(prefix=".gimbal-wheel.", dir=os.path.dirname(os.path.abspath(wheel)))
        os.close(fd)
        try:
            with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zout:
                added = []
                for arcname, path in files:
                    with open(path, "rb") as f:
                        data = f.read()
                    info = zipfile.ZipInfo(arcname, _date_time())
                    info.external_attr = (0o100644 & 0xFFFF) << 16
                    info.compress_type = zipfile.ZIP_DEFLATED
                    zout.writestr(info, data)
                    added.append(_record_line(arcname, data))
                for item in zin.infolist():
                    if item.filename == records[0]:
                        continue
                    zout.writestr(item, zin.read(item.filename))
                record = zin.read(records[0]).decode("utf-8").splitlines()
                lines = [ln for ln in record if ln and not ln.startswith(records[0] + ",")]
                lines += added + [f"{records[0]},,"]
                info = zin.getinfo(records[0])
                zout.writestr(info, ("\n".join(lines) + "\n").encode("utf-8"))
            os.chmod(tmp, mode)  # the rewritten wheel keeps the permissions maturin gave it
            os.replace(tmp, wheel)
        except BaseException:
            os.unlink(tmp)
            raise
    return [a for a, _ in files]


def add_path_file(wheel: str) -> str:
    """Add ``gimbal_agents.pth`` (the absolute path of each extra root) to an editable wheel."""
    text = "".join(os.path.join(ROOT, r) + "\n" for r in EXTRA_ROOTS)
    with tempfile.TemporaryDirectory() as d:
        pth = os.path.join(d, "gimbal_agents.pth")
        with open(pth, "w", encoding="utf-8") as f:
            f.write(text)
        add_packages(wheel, [("gimbal_agents.pth", pth)])
    return text


def build_wheel(
    wheel_directory: str, config_settings: Mapping[str, Any] | None = None, metadata_directory: str | None = None
) -> str:
    name = maturin.build_wheel(wheel_directory, config_settings, metadata_directory)
    add_packages(os.path.join(wheel_directory, name))
    return name


def build_editable(
    wheel_directory: str, config_settings: Mapping[str, Any] | None = None, metadata_directory: str | None = None
) -> str:
    name = maturin.build_editable(wheel_directory, config_settings, metadata_directory)
    add_path_file(os.path.join(wheel_directory, name))
    return name

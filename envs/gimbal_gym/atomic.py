"""Output files written atomically: a reader (or a later run) sees either the previous file or the
complete new one, never a truncated one, and a failed run leaves earlier outputs as they were.

Each file is written to a temporary file in the same directory, flushed and fsynced, then renamed
over the target (``os.replace``); the directory is fsynced so that the rename is durable where the
platform allows it. On any error the temporary file is removed.

A run of several files (a JSON and its plots) writes them all into a staging directory inside the
output directory and moves them in only when every one is written (:func:`staged_outputs`): a run
that fails or is interrupted while it writes leaves the earlier run's files as they were, and a
move that fails puts back the files it had replaced.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
import uuid
from collections.abc import Callable, Iterator
from typing import Any

__all__ = [
    "check_out_dir",
    "check_out_file",
    "fsync_path",
    "move_in",
    "save_figure",
    "staged_outputs",
    "write_atomic",
    "write_bytes",
    "write_json",
    "write_text",
]


def write_atomic(path: str, write: Callable[[io.BufferedWriter], Any]) -> None:
    """Write ``path`` atomically: ``write(f)`` fills a binary temporary file beside it (``f`` is
    a ``BufferedWriter``, so writers that take a ``BufferedIOBase``, such as Stable-Baselines3's
    ``model.save``, can be passed as they are)."""
    directory = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(directory, f".{os.path.basename(path)}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "xb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_path(directory)


def write_bytes(path: str, data: bytes) -> None:
    """``data`` into ``path``, atomically."""
    write_atomic(path, lambda f: f.write(data))


def write_text(path: str, text: str) -> None:
    """``text`` (UTF-8) into ``path``, atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str, obj: Any, *, sort_keys: bool = True, indent: int = 1) -> None:
    """``obj`` as JSON into ``path``, atomically. NaN and infinity are refused (``ValueError``):
    they are not JSON."""
    write_text(path, json.dumps(obj, indent=indent, sort_keys=sort_keys, allow_nan=False) + "\n")


def save_figure(fig: Any, path: str, dpi: int = 110) -> None:
    """A matplotlib figure as PNG into ``path``, atomically; the figure is closed either way."""
    import matplotlib.pyplot as plt

    try:
        write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=dpi))
    finally:
        plt.close(fig)


@contextlib.contextmanager
def staged_outputs(out: str, last: tuple[str, ...] = ()) -> Iterator[str]:
    """A staging directory inside ``out`` (created if needed) for the ``with`` block to write a
    run's files into; when the block ends normally, every file written there is moved into
    ``out`` (the names of ``last`` after the others: the run's main file, so that it is never
    newer than its plots), and the staging directory removed. When the block raises (a failed
    write, a Ctrl-C), nothing is moved: ``out`` keeps the earlier run's files as they were. The
    moves run with SIGINT and SIGTERM held back (when called from the main thread), so a Ctrl-C
    then takes effect once they are done; a staging directory that a killed run left behind is
    removed by the next run into ``out``."""
    os.makedirs(out, exist_ok=True)
    _remove_abandoned_staging(out)
    staging = tempfile.mkdtemp(prefix=f"{_STAGING}{os.getpid()}-", dir=out)
    try:
        yield staging
        names = sorted(os.listdir(staging), key=lambda name: (name in last, last.index(name) if name in last else 0))
        move_in(staging, out, names)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def move_in(staging: str, out: str, names: list[str]) -> None:
    """Move the files ``names`` (in this order) from ``staging``, a directory in ``out``'s file
    system, into ``out``, all or none, with SIGINT and SIGTERM held back (from the main thread):
    each is fsynced first; a target that is a directory is refused before anything moves; each
    file a move replaces is first kept in a backup directory of ``staging`` (:func:`_move_all`),
    and when a move fails (an I/O error) the files moved so far are put back as they were (or
    removed, where there was none) before the error is raised."""
    for name in names:
        fsync_path(os.path.join(staging, name))
    for name in names:  # (what a move could fail on, found before anything moves)
        if os.path.isdir(os.path.join(out, name)):
            raise IsADirectoryError(f"cannot write {os.path.join(out, name)!r}: it is a directory")
    with _signals_held():
        _move_all(staging, out, names)
        fsync_path(out)


def _move_all(staging: str, out: str, names: list[str]) -> None:
    """The moves of :func:`move_in`. Each file a move replaces is kept first: hard-linked (the
    target stays in place), else copied, else (a file this user can neither link nor read)
    renamed aside, so that a failed move can put it back."""
    previous = tempfile.mkdtemp(prefix=".previous-", dir=staging)  # (no name being moved)
    done: list[tuple[str, bool]] = []  # (name, whether its old file was kept), in order
    try:
        for name in names:
            target, kept = os.path.join(out, name), os.path.join(previous, name)
            existed = os.path.lexists(target)
            if existed:
                try:
                    os.link(target, kept, follow_symlinks=False)
                except OSError:  # (no hard links here, or protected_hardlinks)
                    try:
                        shutil.copy2(target, kept, follow_symlinks=False)
                    except OSError:
                        os.replace(target, kept)
            done.append((name, existed))
            os.replace(os.path.join(staging, name), target)
    except BaseException:
        for name, existed in reversed(done):
            target, kept = os.path.join(out, name), os.path.join(previous, name)
            with contextlib.suppress(OSError):
                if existed:
                    os.replace(kept, target)
                elif os.path.lexists(target) and not os.path.lexists(os.path.join(staging, name)):
                    os.unlink(target)  # (moved in, where there was none)
        raise


#: The prefix of a staging directory's name, followed by the pid of the run that made it.
_STAGING = ".staging-"


def fsync_path(path: str) -> None:
    """Flush the file or directory ``path`` to the disk, where the platform allows it (an
    ``OSError`` is ignored: a platform without directory fds, say)."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _remove_abandoned_staging(out: str) -> None:
    """Remove the staging directories in ``out`` whose run is gone (killed before it cleaned up)."""
    for name in os.listdir(out):
        if not name.startswith(_STAGING):
            continue
        pid = name[len(_STAGING) :].split("-", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(os.path.join(out, name), ignore_errors=True)
        except OSError:  # (alive, another user's)
            pass


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back in the block (in the main thread, where Python's signal
    handlers run, whichever thread the signal reached): raised again after it."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    kinds = [s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None)) if s is not None]
    # (a handler installed outside Python reads as None: such a signal is left alone)
    kinds = [s for s in kinds if signal.getsignal(s) is not None]
    handlers = {s: signal.signal(s, lambda signum, frame: held.append(signum)) for s in kinds}
    try:
        yield
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler)
        for s in dict.fromkeys(held):
            signal.raise_signal(s)


def check_out_dir(path: str) -> str | None:
    """Why ``path`` cannot be an output directory (``None`` if it can), without creating it: an
    existing directory must be writable; otherwise its nearest existing parent must be a writable
    directory (a file is created there and removed, to be sure)."""
    p = os.path.abspath(path)
    if os.path.exists(p):
        if not os.path.isdir(p):
            return "exists and is not a directory"
        return None if _can_create_in(p) else "is not writable"
    parent = os.path.dirname(p)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        return f"cannot be created: {parent!r} is not a directory"
    return None if _can_create_in(parent) else f"cannot be created: {parent!r} is not writable"


def _can_create_in(directory: str) -> bool:
    """Whether a file can be created in ``directory``: by its permissions, then by creating one
    and removing it (permissions do not stop root, and a file system can refuse anyway)."""
    if not os.access(directory, os.W_OK | os.X_OK):
        return False
    try:
        fd, probe = tempfile.mkstemp(prefix=".probe.", dir=directory)
    except OSError:
        return False
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return True


def check_out_file(path: str) -> str | None:
    """Why ``path`` cannot be an output file (``None`` if it can), without creating anything: it
    must not be a directory, and its directory must be writable or creatable
    (:func:`check_out_dir`)."""
    p = os.path.abspath(path)
    if os.path.isdir(p):
        return "is a directory"
    if os.path.exists(p) and not os.access(p, os.W_OK):
        return "exists and is not writable"
    why = check_out_dir(os.path.dirname(p))
    return None if why is None else f"its directory {why}"

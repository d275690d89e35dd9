"""The building blocks of every gimbal-gym command line (gimbal-gym's own and the subcommands that
other packages add, such as gimbal_agents'): argparse value types, the help formatter, the
description of a module's docstring, ``--debug``, and :func:`run_main` with :func:`one_line`, the
one way an error becomes one line on stderr. A public module: a package that adds a command
builds it from these."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def positive_float(upper: float, unit: str = "") -> Callable[[str], float]:
    """An argparse ``type``: a finite float in ``(0, upper]`` (an argparse error otherwise)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(v) and 0 < v <= upper):
            raise argparse.ArgumentTypeError(f"must be finite, > 0 and <= {upper:g}{unit}, got {text!r}")
        return v

    return parse


def int_in(low: int, high: int | None = None, what: str = "an integer") -> Callable[[str], int]:
    """An argparse ``type``: an integer in ``[low, high)`` (no upper bound when ``high`` is None)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {what}: {text!r}") from None
        if v < low or (high is not None and v >= high):
            bound = f"[{low}, {high})" if high is not None else f">= {low}"
            raise argparse.ArgumentTypeError(f"must be {what} {bound}, got {text!r}")
        return v

    return parse


def int_list(low: int, high: int) -> Callable[[str], tuple[int, ...]]:
    """An argparse ``type``: comma-separated integers, each in ``[low, high]``, at least one
    (repeats dropped, order kept)."""

    def parse(text: str) -> tuple[int, ...]:
        items = [x.strip() for x in text.split(",") if x.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"names no integer: {text!r}")
        out: list[int] = []
        for x in items:
            try:
                v = int(x)
            except ValueError:
                raise argparse.ArgumentTypeError(f"not an integer: {x!r}") from None
            if not low <= v <= high:
                raise argparse.ArgumentTypeError(f"{v} is not in [{low}, {high}]")
            if v not in out:
                out.append(v)
        return tuple(out)

    return parse


def float_in(low: float, high: float, unit: str = "") -> Callable[[str], float]:
    """An argparse ``type``: a finite float in ``[low, high]``."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(v) and low <= v <= high):
            raise argparse.ArgumentTypeError(f"must be in [{low:g}, {high:g}]{unit}, got {text!r}")
        return v

    return parse


#: A seed: an integer in [0, 2^63) (the JSON-safe range of the counter-based streams' keys).
seed = int_in(0, 2**63)
#: A count: an integer >= 1.
positive_int = int_in(1)


def any_positive_float(text: str) -> float:
    """An argparse ``type``: a finite float > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be finite and > 0, got {text!r}")
    return v


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help that says every option's default: an option whose help does not mention its default
    gets ``(default: VALUE)`` (``off`` for a flag); a required one ``(required)``. Descriptions
    keep their line breaks."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if not action.option_strings or action.default is argparse.SUPPRESS or "default" in text:
            return text
        if action.required:
            return text if "required" in text else f"{text} (required)"
        if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
            return f"{text} (default: off)"
        return f"{text} (default: %(default)s)"


def description(doc: str | None) -> str:
    """A module docstring's first paragraph as one line of whole sentences (for ``description=``):
    its lines joined, reST markup dropped, and a trailing colon turned into a full stop."""
    first = (doc or "").strip().split("\n\n")[0]
    text = " ".join(first.split()).replace("``", "")
    return text[:-1] + "." if text.endswith(":") else text


def run_main(prog: str, main: Callable[[list[str]], int], argv: list[str] | None = None) -> int:
    """Run a command line's ``main(argv)`` the way every gimbal-gym command runs: a usage error is
    argparse's (one line, exit status 2); an unexpected error is one line on stderr naming it, exit
    status 1, unless ``--debug`` (anywhere in ``argv``) asks for the traceback; Ctrl-C is one line,
    exit status 130."""
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    try:
        return main(argv)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - the last line of defence: one line, not a traceback
        if debug:
            raise
        print(f"{prog}: error: {one_line(e)} (--debug for the traceback)", file=sys.stderr)
        return 1


def one_line(e: BaseException, with_type: bool = True) -> str:
    """An error as one line: ``TypeName: the first line of its message`` (the first line is the
    summary; what follows it, such as a traceback's context, is ``--debug``'s); without
    ``with_type`` the first line alone. The type's name alone where the message is empty."""
    lines = str(e).strip().splitlines()
    text = lines[0].strip() if lines else ""
    if not text:
        return type(e).__name__
    return f"{type(e).__name__}: {text}" if with_type else text


def add_regime(ap: argparse.ArgumentParser, help_text: str) -> None:
    """The ``--regime`` option: the controllers' presets, one of ``REGIMES`` (default ``tuned``);
    ``help_text`` says what they are used for."""
    from ._core import REGIMES

    ap.add_argument("--regime", default="tuned", choices=list(REGIMES), help=help_text)


def add_debug(ap: argparse.ArgumentParser) -> None:
    """The ``--debug`` option (listed in the help; :func:`run_main` acts on it)."""
    ap.add_argument(
        "--debug", action="store_true", help="show the traceback of an unexpected error instead of one line"
    )

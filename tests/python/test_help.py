"""Every command line's help: each option says its default (or that it is required), and the
description is whole sentences (not a docstring line cut off mid-sentence)."""

from __future__ import annotations

import argparse
import importlib

import pytest
from gimbal_gym import cli


class _Captured(BaseException):
    pass


def _parser_of(monkeypatch, run) -> argparse.ArgumentParser:
    """The parser a command line builds: its parse_args is stopped before parsing."""
    seen: list[argparse.ArgumentParser] = []

    def capture(self, args=None, namespace=None):
        seen.append(self)
        raise _Captured

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", capture)
    with pytest.raises(_Captured):
        run()
    return seen[0]


def _agent(module: str):
    return lambda: importlib.import_module(f"gimbal_agents.{module}").main([])


COMMANDS = {
    "bench": lambda: cli.main(["bench", "paper"]),
    "tune": lambda: cli.main(["tune"]),
    "demo": lambda: cli.main(["demo"]),
    "serve": lambda: cli.main(["serve"]),
    "reproduce": lambda: cli.main(["reproduce"]),
    "train compensator": lambda: cli.main(["train", "compensator"]),
    "train sb3": lambda: cli.main(["train", "sb3"]),
    "identify": lambda: cli.main(["identify"]),
    "study": lambda: cli.main(["study"]),
    "residual-floor": lambda: cli.main(["residual-floor"]),
    **{m: _agent(m) for m in ("compensator_study", "identify_disturbance", "residual_floor")},
}


def _parsers(p: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    out = [p]
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sp in a.choices.values():
                out += _parsers(sp)
    return out


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_option_says_its_default_and_descriptions_are_sentences(name, monkeypatch):
    for p in _parsers(_parser_of(monkeypatch, COMMANDS[name])):
        d = (p.description or "").strip()
        assert d and d[0].isupper() and d.endswith("."), f"{p.prog}: description {d!r}"
        formatter = p._get_formatter()
        for a in p._actions:
            if not a.option_strings or isinstance(a, argparse._HelpAction):
                continue
            text = formatter._get_help_string(a) % {**vars(a), "prog": p.prog} if a.help else ""
            assert "default" in text or "required" in text, f"{p.prog} {a.option_strings[0]}: help {text!r}"

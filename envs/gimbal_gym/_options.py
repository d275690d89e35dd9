"""The envs' output options (``info_plant``, ``episode_statistics``, ``reset_info_keys``,
``step_info_keys``) as attributes that are checked whenever they are assigned, as the
constructors' arguments are, and that a pickled env keeps as they are at the time
(docs/ARCHITECTURE.md §4, the output options).

A training library may change an option after it has made the env (the SB3 adapter turns
``episode_statistics`` on). What an env derives from its options follows the assignment: the
bits of the step infos its batch builds (:class:`StepInfoKeys`), the observations a remote env
requests from its server. An env that derives something has an ``_outputs_changed()`` method,
called after each assignment once the env is built; it may refuse the new value (a ValueError),
and the option then keeps its old one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ._outputs import info_key_bits, reset_info_keys, step_info_keys

#: The output options, in the constructors' order.
OPTIONS: tuple[str, ...] = ("info_plant", "episode_statistics", "reset_info_keys", "step_info_keys")


def check_flag(value: Any, name: str) -> bool:
    """``value`` as a bool, or a TypeError naming the argument ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


#: The old value of an option not assigned before (restored by deleting it).
_MISSING = object()


class OutputOption:
    """An env's output option: assigning it keeps ``check(value)`` (a TypeError or ValueError
    naming the option for a bad value, which changes nothing), then calls the env's
    ``_outputs_changed()`` if it has one and is built (``_built``); if that raises, the option
    gets its old value back."""

    def __init__(self, check: Callable[[Any, str], Any]):
        self.check = check
        self.name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, env: Any, owner: Any = None) -> Any:
        if env is None:
            return self
        try:
            return env.__dict__["_" + self.name]
        except KeyError:
            raise AttributeError(f"{type(env).__name__!r} object has no attribute {self.name!r}") from None

    def __set__(self, env: Any, value: Any) -> None:
        new = self.check(value, self.name)
        old = env.__dict__.get("_" + self.name, _MISSING)
        self.keep(env, new)
        changed = getattr(env, "_outputs_changed", None)
        if changed is None or not env.__dict__.get("_built", False):
            return
        try:
            changed()
        except BaseException:
            if old is _MISSING:
                del env.__dict__["_" + self.name]
            else:
                self.keep(env, old)
            raise

    def keep(self, env: Any, value: Any) -> None:
        """Keep the checked ``value`` (and what this option derives from it) in ``env``."""
        env.__dict__["_" + self.name] = value


class StepInfoKeys(OutputOption):
    """``step_info_keys``: the keys, checked (``_outputs.step_info_keys``; None: every key), kept
    as a tuple, with their bits (``_outputs.info_key_bits``) in the env's ``_info_bits``, which
    its step passes to the batch."""

    def __init__(self) -> None:
        super().__init__(lambda keys, _name: step_info_keys(keys))

    def keep(self, env: Any, value: Any) -> None:
        super().keep(env, value)
        env.__dict__["_info_bits"] = info_key_bits(value)


def flag_option() -> OutputOption:
    """An option that is a bool (``info_plant``, ``episode_statistics``)."""
    return OutputOption(check_flag)


def reset_info_keys_option() -> OutputOption:
    """``reset_info_keys``: the keys, checked (``_outputs.reset_info_keys``; None: every key),
    kept as a tuple."""
    return OutputOption(lambda keys, _name: reset_info_keys(keys))


def step_info_keys_option() -> OutputOption:
    """``step_info_keys`` without the bits (an env whose step builds no infos in Rust: the remote
    env's): the keys, checked (``_outputs.step_info_keys``; None: every key), kept as a tuple."""
    return OutputOption(lambda keys, _name: step_info_keys(keys))


def current_options(env: Any, names: tuple[str, ...] = OPTIONS) -> dict[str, Any]:
    """The options ``names`` of ``env`` as they are now, as constructor arguments (keys as
    lists): what a pickle of the env holds beside its other arguments, so that an option changed
    after construction survives it."""
    out: dict[str, Any] = {}
    for name in names:
        value = getattr(env, name)
        out[name] = list(value) if isinstance(value, tuple) else value
    return out

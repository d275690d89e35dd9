"""The envs' output options (``info_plant``, ``episode_statistics``, ``reset_info_keys``,
``step_info_keys``) as attributes that are checked whenever they are assigned, as the
constructors' arguments are, and that a pickled env keeps as they are at the time
(docs/ARCHITECTURE.md §4, the output options).

A training library may change an option after it has made the env (the SB3 adapter turns
``episode_statistics`` on). What an env derives from its options follows the assignment: the
bits of the step infos its batch builds (:func:`step_info_keys_option`), the observations a remote env
requests from its server. An env that derives something has an ``_outputs_changed()`` method,
called after each assignment once the env is built; it may refuse the new value (a ValueError),
and the option then keeps its old one.
"""

from __future__ import annotations

import operator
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


def output_option(name: str, check: Callable[[Any], Any], derive: Callable[[Any, Any], None] | None = None) -> property:
    """The env attribute of output option ``name``: assigning it keeps ``check(value)`` in the
    env's ``_<name>`` (a TypeError or ValueError naming the option for a bad value, which
    changes nothing) and calls ``derive(env, kept)`` (what the option derives, such as the bits
    of the step infos), then the env's ``_outputs_changed()`` once it is built (``_built``); if
    that raises, the option gets its old value back.

    A property whose getter is C (``operator.attrgetter``) and which stores plain instance
    attributes: an option is read in some steps, and a descriptor's Python ``__get__`` cost
    about a thousand instructions a read there, as did reaching the instance's ``__dict__``,
    which makes CPython give up its fast attribute access for the whole instance."""
    attr = "_" + name

    def keep(env: Any, value: Any) -> None:
        setattr(env, attr, value)
        if derive is not None:
            derive(env, value)

    def assign(env: Any, value: Any) -> None:
        new = check(value)
        if not getattr(env, "_built", False):
            keep(env, new)
            return
        old = getattr(env, attr)
        keep(env, new)
        try:
            env._outputs_changed()
        except BaseException:
            keep(env, old)
            raise

    return property(operator.attrgetter(attr), assign, doc=f"The output option ``{name}`` (checked when assigned).")


def _bits(env: Any, keys: tuple[str, ...]) -> None:
    env._info_bits = info_key_bits(keys)


def flag_option(name: str) -> property:
    """An option that is a bool (``info_plant``, ``episode_statistics``)."""
    return output_option(name, lambda value: check_flag(value, name))


def reset_info_keys_option() -> property:
    """``reset_info_keys``: the keys, checked (``_outputs.reset_info_keys``; None: every key),
    kept as a tuple."""
    return output_option("reset_info_keys", reset_info_keys)


def step_info_keys_option(bits: bool = True) -> property:
    """``step_info_keys``: the keys, checked (``_outputs.step_info_keys``; None: every key), kept
    as a tuple, and with ``bits`` their bits (``_outputs.info_key_bits``) in the env's
    ``_info_bits``, which its step passes to the batch (the remote env's step builds no infos
    in Rust: no bits)."""
    return output_option("step_info_keys", step_info_keys, _bits if bits else None)


def current_options(env: Any) -> dict[str, Any]:
    """The options of ``env`` as they are now, as constructor arguments (keys as
    lists): what a pickle of the env holds beside its other arguments, so that an option changed
    after construction survives it."""
    out: dict[str, Any] = {}
    for name in OPTIONS:
        value = getattr(env, name)
        out[name] = list(value) if isinstance(value, tuple) else value
    return out

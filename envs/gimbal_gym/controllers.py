"""The paper's controllers (Sec. IV), implemented in Rust.

Each one commands an acceleration per axis and turns it into torque with the ideal inverse
dynamics, sees only the sensors, and has ``reset()`` / ``step(reference, measured)`` and a
``config`` dict (missing keys of ``config=`` take the tuned defaults; see ``gimbal-gym tune``):

- ``PID``: cascaded PID (position -> rate -> acceleration -> ideal inverse dynamics -> torque),
  anti-windup, acceleration and torque limits.
- ``ADRC``: a linear extended state observer per channel, bandwidth-parameterized (``wc``,
  ``wo``).
- ``InverseModel``: the PID plus the online differential torque of the second ideal inverse
  (Figs. 19-20).

``run(controller, reference, duration, spec=..., seed=...)`` runs one closed loop in Rust;
``tune("pid"|"adrc")`` reruns the automatic tuning on the paper's tuning pulse.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ._core import Controller, run, tune

__all__ = ["ADRC", "PID", "Controller", "InverseModel", "make", "run", "tune"]


class PID(Controller):
    """Cascaded PID with ideal inverse dynamics (Fig. 14 without the NN)."""

    def __new__(cls, config: Mapping[str, Any] | str | None = None) -> "PID":
        return super().__new__(cls, "pid", config)


class ADRC(Controller):
    """Linear ADRC with one extended state observer per channel (Sec. IV-B, Fig. 18)."""

    def __new__(cls, config: Mapping[str, Any] | str | None = None) -> "ADRC":
        return super().__new__(cls, "adrc", config)


class InverseModel(Controller):
    """Cascaded PID plus inverse-model compensation from measured signals (Figs. 19-20)."""

    def __new__(cls, config: Mapping[str, Any] | str | None = None) -> "InverseModel":
        return super().__new__(cls, "inverse", config)


def make(name: str, config: Mapping[str, Any] | str | None = None) -> Controller:
    """The built-in controller ``name`` ("pid", "adrc" or "inverse")."""
    return Controller(name, config)

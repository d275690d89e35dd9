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

Regimes (``regime=``): ``"tuned"`` (the default) starts from the tuned defaults, far tighter
than the paper's loops; ``"paper"`` from presets that behave like the paper's controllers
(``src/control/presets/paper.json``): a PID fitted to the responses the paper reports (4.75 deg
on 5 deg @ 1 Hz, 0.73 of the 1 deg chirp at 5 Hz, ...; ``calibration(PID(regime="paper"))``
measures them) and a setpoint-law ADRC tuned on the pulse. ``preset(name, regime)`` gives a
preset as a dict; ``feedforward`` switches the PID's and the ADRC's reference feedforward.

``run(controller, reference, duration, spec=..., seed=...)`` runs one closed loop in Rust;
``tune("pid"|"adrc", regime=...)`` reruns the tuning that produced a regime's preset.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ._core import REGIMES, Controller, calibration, preset, run, tune

__all__ = ["ADRC", "PID", "REGIMES", "Controller", "InverseModel", "calibration", "make", "preset", "run", "tune"]


class PID(Controller):
    """Cascaded PID with ideal inverse dynamics (Fig. 14 without the NN)."""

    def __new__(cls, config: Mapping[str, Any] | str | None = None, regime: str = "tuned") -> PID:
        return super().__new__(cls, "pid", config, regime)


class ADRC(Controller):
    """Linear ADRC with one extended state observer per channel (Sec. IV-B, Fig. 18)."""

    def __new__(cls, config: Mapping[str, Any] | str | None = None, regime: str = "tuned") -> ADRC:
        return super().__new__(cls, "adrc", config, regime)


class InverseModel(Controller):
    """Cascaded PID plus inverse-model compensation from measured signals (Figs. 19-20)."""

    def __new__(cls, config: Mapping[str, Any] | str | None = None, regime: str = "tuned") -> InverseModel:
        return super().__new__(cls, "inverse", config, regime)


def make(name: str, config: Mapping[str, Any] | str | None = None, regime: str = "tuned") -> Controller:
    """The built-in controller ``name`` ("pid", "adrc" or "inverse") from ``regime``'s preset,
    with ``config`` merged over it."""
    return Controller(name, config, regime)

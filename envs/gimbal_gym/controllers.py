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
than the paper's loops; ``"paper"`` from the reproduction protocol's calibration
(docs/PROTOCOL.md, ``src/control/presets/paper.json``): the PID is the central member of the set
of cascades that meet the protocol's targets (0.73 of the 1 deg chirp at 5 Hz, -3 dB at 5 Hz,
0.73 deg on 1 deg @ 5 Hz, the Inverse Model's 31.5% on Reference Set 1;
``calibration(PID(regime="paper"))`` measures them), and the ADRC is tuned on the pulse at that
PID's bandwidth. ``preset(name, regime)`` gives a preset as a dict; ``feedforward`` switches the
PID's and the ADRC's reference feedforward.

``run(controller, reference, duration, spec=..., seed=...)`` runs one closed loop in Rust;
``tune("pid"|"adrc", regime=...)`` reruns the tuning that produced a regime's preset (under
``"paper"``: ``calibrate()``, the whole protocol calibration); ``protocol()`` is the protocol file and ``shipped_presets()`` the paper regime's preset file
(the calibration's outcome: admissible set, members, peak metric, ADRC);
``tune_adrc(objective=...)`` is the protocol's ADRC search with another objective (a Reference
Set's own cost: the per-set retuning).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ._core import (
    REGIMES,
    Controller,
    calibrate,
    calibration,
    preset,
    protocol,
    run,
    shipped_presets,
    tune,
    tune_adrc,
)

__all__ = [
    "ADRC",
    "PID",
    "REGIMES",
    "Controller",
    "InverseModel",
    "calibrate",
    "calibration",
    "make",
    "preset",
    "protocol",
    "run",
    "shipped_presets",
    "tune",
    "tune_adrc",
]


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

"""The error of an identification that cannot be made."""

from __future__ import annotations

__all__ = ["DivergenceError", "IdentificationError"]


class IdentificationError(ValueError):
    """The disturbance cannot be identified (no excitation, a singular regression, a plant that
    cannot run the experiments)."""


class DivergenceError(IdentificationError):
    """An experiment's run left the plant's stable range: the plant diverged (a non-finite state
    or a joint rate above ``gimbal_gym``'s divergence bound) or departed from the commanded motion
    by more than ``runs.MAX_DEPARTURE_RAD``. ``experiment`` is the experiment's name, ``loop``
    "open" or "closed", ``t`` the time (s) at which the run was found diverged (the end of its
    last good control period, or the first period beyond the departure bound)."""

    def __init__(self, message: str, experiment: str, loop: str, t: float) -> None:
        super().__init__(message)
        self.experiment = experiment
        self.loop = loop
        self.t = t

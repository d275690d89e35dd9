"""One identification experiment on the plant: open loop (Fig. 10) or closed loop (a PID in the
loop), recording the signals the regression needs.

**Open loop (Fig. 10).** The ideal inverse dynamics of the commanded motion, ``u_d = T_ac``
(N m), drives the plant through its normal actuation path, held over each control period from its
start. An unstable plant (a disturbance with a negative stiffness) runs away from the command.

**Closed loop.** The same experiment with a controller in the loop, by default the ``paper``
regime's cascaded PID (``gg.controllers.PID(regime="paper")``): at the start of each period it
sees the reference and the measured signals and commands the torque the plant then receives. The
regression target is the same ``b = u'_d - u_applied`` (the plant's ``delta_u_measured``), with
``u_applied`` the torque the plant received, whatever commanded it. The paper regime's PID is a
loose loop (kv 80 1/s, kp 33 1/s, -3 dB near 5 Hz): it stabilizes a negative stiffness yet
lets the plant depart from the command by a fraction of its amplitude, and those
departures (with the start-up transient and the disturbance's harmonics) are what make the 37
regressors independent; on the commanded motion alone they have rank 8. The ``tuned`` regime's
far tighter PID holds the plant on the command and leaves the regression nearly rank 8 (on the
tests' open-loop-unstable plant its condition number is about 60 times the paper PID's).

Both start at the commanded initial state (the elevation cosine displaced and at rest, the
azimuth sine at zero with its full rate). The sensor noise is keyed by ``(seed, env_index)``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gimbal_gym as gg
import numpy as np

from .errors import DivergenceError
from .experiments import Experiment, commanded
from .plant import IDEAL, prepare_plant

__all__ = ["LOOPS", "MAX_DEPARTURE_RAD", "Run", "closed_loop_controller", "run_experiment"]

LOOPS = ("open", "closed")
"""The ways an experiment runs: open loop (Fig. 10) or with a PID in the loop."""

MAX_DEPARTURE_RAD = math.pi / 2
"""A run whose true joint angle departs from the commanded one by more than this (a quarter turn)
counts as diverged, as one whose state the plant itself finds non-finite or too fast does: the
plant has left the neighbourhood of the excitation (the default plant's open-loop drift stays
below 0.25 rad on the paper's experiments)."""

_CHUNK = 250
"""Control periods per ``Plant.run`` call of an open-loop run (checked for a runaway after each)."""


@dataclass
class Run:
    """The signals of one experiment, ``K`` control periods.

    ``t_cmd`` (K,) are the starts of the periods, ``commanded`` (K, 4) the commanded state there
    and ``u_d`` (K, 2) the ideal inverse dynamics of the commanded motion (``T_ac, T_ec``, N m).
    ``command`` (K, 2) is what drove the plant over each period: ``u_d`` itself open loop, the
    controller's output closed loop (N m). ``t`` (K,) are the ends of the periods, where the
    plant's signals are: ``torque`` the torque it received (N m), ``state`` the true state,
    ``measured`` the measured one (encoders, gyro rates), ``measured_acc`` (K, 2) the backward
    difference of the measured rates (rad/s^2), ``t_ma`` the ideal inverse of the measured
    motion (``u'_d``), ``t_da`` = ``t_ma - torque`` (the measured residual, ``b``),
    ``delta_u_true`` the residual of the true state and acceleration, ``disturbance`` the plant's
    disturbance torques (mean over the period, N m), ``saturated`` (K, 2) where the drive limited
    the command. ``loop`` is "open" or "closed"."""

    experiment: Experiment
    t_cmd: np.ndarray
    commanded: np.ndarray
    u_d: np.ndarray
    t: np.ndarray
    torque: np.ndarray
    state: np.ndarray
    measured: np.ndarray
    measured_acc: np.ndarray
    t_ma: np.ndarray
    t_da: np.ndarray
    delta_u_true: np.ndarray
    disturbance: np.ndarray
    saturated: np.ndarray
    command: np.ndarray
    loop: str

    def signals(self, which: str) -> tuple[np.ndarray, np.ndarray]:
        """``(x, b)``: the state the regressors see and the residual they fit, from the
        ``"measured"`` signals (the paper's) or the ``"true"`` ones (simulation only)."""
        if which == "measured":
            return self.measured, self.t_da
        if which == "true":
            return self.state, self.delta_u_true
        raise ValueError(f"signals must be 'measured' or 'true', got {which!r}")


def closed_loop_controller() -> Any:
    """The controller of the closed-loop mode: the ``paper`` regime's cascaded PID."""
    return gg.controllers.PID(regime="paper")


def _periods(cfg: Mapping[str, Any], exp: Experiment, duration: float):
    dt = float(cfg["options"]["control_dt"])
    n = int(round(duration / dt))
    if n < 1:
        raise ValueError(f"duration {duration} s is shorter than one control period ({dt} s)")
    t_cmd = np.arange(n) * dt
    x_cmd, qdd_cmd = commanded(exp, t_cmd)
    u_d, _ = gg.dynamics.inverse(x_cmd, qdd_cmd, params=IDEAL)
    return dt, t_cmd, x_cmd, qdd_cmd, np.ascontiguousarray(u_d)


def _check_departure(exp: Experiment, loop: str, t: np.ndarray, state: np.ndarray) -> None:
    x_at_t, _ = commanded(exp, t)
    dep = np.abs(state[:, [0, 2]] - x_at_t[:, [0, 2]])
    over = np.flatnonzero((dep > MAX_DEPARTURE_RAD).any(axis=1))
    if over.size:
        k = int(over[0])
        axis = "azimuth" if dep[k, 0] > MAX_DEPARTURE_RAD else "elevation"
        raise DivergenceError(
            f"experiment {exp.name}: the plant diverges {loop} loop: its {axis} angle departs more than "
            f"{MAX_DEPARTURE_RAD:.3g} rad from the command at t = {t[k]:.3g} s",
            exp.name,
            loop,
            float(t[k]),
        )


def _diverged(exp: Experiment, loop: str, p: Any, err: BaseException) -> DivergenceError:
    t = float(p.signals["t"])  # a failed step leaves the plant at its last good period
    return DivergenceError(
        f"experiment {exp.name}: the plant diverges {loop} loop after {t:.3g} s ({' '.join(str(err).split())})",
        exp.name,
        loop,
        t,
    )


def _run(
    exp: Experiment,
    t_cmd: np.ndarray,
    x_cmd: np.ndarray,
    u_d: np.ndarray,
    t: np.ndarray,
    state: np.ndarray,
    measured: np.ndarray,
    signals: Mapping[str, np.ndarray],
    saturated: np.ndarray,
    command: np.ndarray,
    loop: str,
) -> Run:
    """The Run of an open- or closed-loop experiment: ``signals`` has the plant's ``torque``,
    ``measured_acc``, ``delta_u_measured``, ``delta_u_true`` and ``disturbance`` per period;
    ``t_ma`` and ``t_da`` follow from them."""
    torque, dum = signals["torque"], signals["delta_u_measured"]
    return Run(
        experiment=exp,
        t_cmd=t_cmd,
        commanded=x_cmd,
        u_d=u_d,
        t=t,
        torque=torque,
        state=state,
        measured=measured,
        measured_acc=signals["measured_acc"],
        t_ma=dum + torque,
        t_da=dum,
        delta_u_true=signals["delta_u_true"],
        disturbance=signals["disturbance"],
        saturated=saturated,
        command=command,
        loop=loop,
    )


def _open_loop(cfg: dict[str, Any], exp: Experiment, duration: float, seed: int, env_index: int) -> Run:
    _, t_cmd, x_cmd, _, u_d = _periods(cfg, exp, duration)
    p = gg.Plant(plant=cfg, seed=seed, env_index=env_index)
    rates0 = np.asarray(p.reset(state=x_cmd[0])["measured"]["rates"])
    chunks: list[dict[str, Any]] = []
    for k0 in range(0, len(t_cmd), _CHUNK):  # in chunks, so that a runaway stops early
        try:
            part = p.run(u_d[k0 : k0 + _CHUNK])
        except ValueError as e:  # NonFiniteError: the open-loop plant diverged
            raise _diverged(exp, "open", p, e) from None
        _check_departure(exp, "open", np.asarray(part["t"]), part["state"])
        chunks.append(part)
    out = {key: np.concatenate([c[key] for c in chunks]) for key in chunks[0]}
    t = np.asarray(out["t"])
    ang, rates = out["measured_angles"], out["measured_rates"]
    measured = np.stack([ang[:, 0], rates[:, 0], ang[:, 1], rates[:, 1]], axis=1)
    torque = out["torque"]
    saturated = torque != u_d  # the torque limit (ideal torque sources, and T2V's input clamp)
    if cfg["actuator"]["actuation"] == "torque":
        # the voltage and current limits clamp T2V's voltage; the torque reported stays T2V's input
        w = np.vstack([rates0, rates[:-1]])  # T2V uses the rates measured at the start of the period
        for i, m in enumerate((cfg["motor_yaw"], cfg["motor_pitch"])):
            v_cmd = m["R"] * (torque[:, i] + m["b"] * w[:, i]) / m["Kt"] + m["Kb"] * w[:, i]
            saturated[:, i] |= ~np.isclose(out["voltage"][:, i], v_cmd, rtol=1e-12, atol=1e-12)
    return _run(exp, t_cmd, x_cmd, u_d, t, out["state"], measured, out, saturated, u_d, "open")


def _closed_loop(
    cfg: dict[str, Any], exp: Experiment, duration: float, seed: int, env_index: int, controller: Any
) -> Run:
    _, t_cmd, x_cmd, qdd_cmd, u_d = _periods(cfg, exp, duration)
    n = len(t_cmd)
    # the reference the controller sees: [pos, vel, acc] per axis at the start of each period
    ref = np.ascontiguousarray(
        np.stack(
            [
                np.stack([x_cmd[:, 0], x_cmd[:, 1], qdd_cmd[:, 0]], 1),
                np.stack([x_cmd[:, 2], x_cmd[:, 3], qdd_cmd[:, 1]], 1),
            ],
            1,
        )
    )
    ctrl = copy.deepcopy(controller if controller is not None else closed_loop_controller())
    ctrl.reset()
    p = gg.Plant(plant=cfg, seed=seed, env_index=env_index)
    s = p.reset(state=x_cmd[0])
    t = np.empty(n)
    state = np.empty((n, 4))
    measured = np.empty((n, 4))
    rec = {
        k: np.empty((n, 2))
        for k in ("command", "torque", "measured_acc", "delta_u_measured", "delta_u_true", "disturbance")
    }
    saturated = np.empty((n, 2), dtype=bool)
    for k in range(n):
        u = ctrl.step(ref[k], s["measured"], float(t_cmd[k]))
        try:
            s = p.step(u)
        except ValueError as e:  # NonFiniteError: the loop does not hold the plant
            raise _diverged(exp, "closed", p, e) from None
        m = s["measured"]
        t[k] = s["t"]
        state[k] = s["state"]
        measured[k] = (m["angles"][0], m["rates"][0], m["angles"][1], m["rates"][1])
        rec["command"][k] = u
        rec["torque"][k] = s["torque"]
        rec["measured_acc"][k] = m["acc"]
        rec["delta_u_measured"][k] = s["delta_u_measured"]
        rec["delta_u_true"][k] = s["delta_u_true"]
        rec["disturbance"][k] = s["disturbance"]["total"]
        saturated[k] = s["saturated"]
        if (k + 1) % _CHUNK == 0 or k + 1 == n:  # a runaway stops the run early
            k0 = k - k % _CHUNK
            _check_departure(exp, "closed", t[k0 : k + 1], state[k0 : k + 1])
    return _run(exp, t_cmd, x_cmd, u_d, t, state, measured, rec, saturated, rec["command"], "closed")


def run_experiment(
    plant: Mapping[str, Any],
    exp: Experiment,
    duration: float,
    seed: int = 0,
    env_index: int = 0,
    loop: str = "open",
    controller: Any = None,
) -> Run:
    """Run ``exp`` on ``plant`` (a full plant dict) for ``duration`` s, ``loop="open"`` (Fig. 10)
    or ``"closed"`` (with ``controller``, default :func:`closed_loop_controller`; a copy runs, the
    one given is left as it was).

    Raises ``DivergenceError`` (an ``IdentificationError``) when the plant diverges."""
    if loop not in LOOPS:
        raise ValueError(f"loop must be one of {', '.join(LOOPS)}, got {loop!r}")
    cfg, _ = prepare_plant(plant)
    if loop == "open":
        return _open_loop(cfg, exp, duration, seed, env_index)
    return _closed_loop(cfg, exp, duration, seed, env_index, controller)

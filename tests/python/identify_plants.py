"""Plants for the identification tests (test_identify.py, test_identify_cli.py) whose true
disturbance is a known Eqn 14 polynomial."""

from __future__ import annotations

import gimbal_gym as gg
import numpy as np
from gimbal_agents import identify_disturbance as idd

IDEAL_SENSORS = {
    "encoder_resolution": [0.0, 0.0],
    "gyro_noise": 0.0,
    "gyro_bias": [0.0, 0.0, 0.0],
    "gyro_cutoff_hz": 0.0,
    "accel_window": 1,
}


def known_polynomial() -> np.ndarray:
    """Eqns 18-19 with every other term of Eqn 14 set to a small fixed value, so that all 37
    coefficients of both axes are non-zero (and the open-loop plant stays bounded)."""
    j = np.arange(37)[:, None]
    a = np.arange(2)[None, :]
    return np.where(idd.PAPER_COEFFICIENTS != 0, idd.PAPER_COEFFICIENTS, 0.005 * np.cos(1.7 * j + 2.3 * a))


def ideal_plant(k: np.ndarray) -> dict:
    """A plant whose true residual is exactly the polynomial ``k``: the controller's ideal model
    (inertia off-diagonals zero, CoGs on the axes, consistent formulation, static level base),
    ideal torque sources (no T2V/motor lag), ideal sensors, and the disturbance ``k`` only."""
    cfg = gg.randomize.sample("none", 0)
    cfg.update(gg.Params.default().ideal().to_dict())
    cfg["disturbance"]["polynomial"] = {"yaw": k[:, 0].tolist(), "pitch": k[:, 1].tolist()}
    cfg["sensors"] = dict(IDEAL_SENSORS)
    cfg["actuator"]["actuation"] = "ideal_torque"
    return cfg


def coefficients(d: dict) -> np.ndarray:
    return np.array([d["yaw"], d["pitch"]], dtype=np.float64).T


def cog_above_the_elevation_axis() -> tuple[dict, np.ndarray]:
    """A plant that the open loop cannot identify: Eqns 18-19 plus the torque of a centre of
    gravity 4.45 cm above the elevation axis of the 1.138 kg camera, m g d sin(theta) ~ m g d
    (theta - theta^3 / 6): a negative stiffness of 0.50 N m/rad against Eqn 19's 0.05, an
    open-loop pole near +4.7 1/s (the elevation falls over within 0.7 s), which the paper PID
    holds easily (its stiffness per unit inertia, kv kp = 80 x 33 = 2600 1/s^2, against
    0.45 / 0.003 = 150 1/s^2). Returns the plant and its true coefficients.

    Why this is a fair test of the closed-loop mode: the gimbal is the controller's ideal model with
    ideal torque sources and ideal sensors (``ideal_plant``), so the plant's true residual is this
    polynomial exactly (asserted) and the test measures the identification alone, neither what
    Eqn 14 cannot represent (inertia off-diagonals) nor the sensing chain. The paper's sensing
    chain and motors bias the measured residual by 13-25 % and 2-3 % of its RMS on either loop,
    but the closed loop's regression is about ten times worse conditioned than the open loop's
    (the PID holds the motion near the rank-8 commanded motion), so they cost the closed-loop fit
    far more: with the paper's sensing chain its yaw error on fresh states is about 90 %, with the
    paper's T2V and motors 17 %, while the open loop's on the stable version of this plant with
    both is 17-24 % (the package docstring says what the closed loop costs)."""
    k = np.array(idd.PAPER_COEFFICIENTS)
    mgd = gg.Params.default().to_dict()["m_m"] * 9.81 * 0.0445
    k[idd.BASIS.index("theta"), 1] += mgd
    k[idd.BASIS.index("theta*theta^2"), 1] -= mgd / 6
    return ideal_plant(k), k

"""A NumPy peer of the native batch's physics: the reduced-form RK4 step of the gimbal, vectorized
over envs as a NumPy batch of the same physics would be written (float64 arrays of shape
``(num_envs, ...)``, one expression per quantity, no Python loop over envs).

The physics is the native plant's on its usual path, less the sensors, the controller and the
task: the consistent formulation's reduced form ``M(theta) qdd + h = T`` in closed form on a
static level base (ARCHITECTURE.md §3, ``model/closed_form.rs``), Eqns 18–19 scaled by
``paper_scale``, ideal torque drives, classic RK4 at ``dt``. ``tests/python/test_throughput.py``
checks one episode of it against the native plant with ideal torque actuation (to round-off:
NumPy's sines are not ``libm``'s).

The throughput suite times it in the same run as the native vector env (``numpy_peer`` rows and
"native / NumPy peer"); :func:`peer_rate` is that measurement.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

__all__ = ["NumpyPeer", "peer_rate"]


class NumpyPeer:
    """``num_envs`` gimbals of parameters ``params`` (a ``gimbal_gym.Params`` dict; default the
    paper's), stepped together by :meth:`step` under torques ``(num_envs, 2)`` (N m)."""

    def __init__(self, num_envs: int, params: dict[str, Any] | None = None, paper_scale: float = 1.0, dt: float = 1e-3):
        if params is None:
            from gimbal_gym import Params

            params = Params.default().to_dict()
        n = int(num_envs)
        ja, jm = np.asarray(params["J_a"]), np.asarray(params["J_m"])
        ga, gm, rma = (np.asarray(params[k]) for k in ("r_Ga_a", "r_Gm_m", "r_m_a"))
        ma, mm = float(params["m_a"]), float(params["m_m"])
        sym = 0.5 * (jm + jm.T)
        col = lambda v: np.full(n, float(v))  # noqa: E731 (one coefficient per env, as a batch holds them)
        self.yaw_inertia = col(ja[2, 2] + ma * (ga[0] ** 2 + ga[1] ** 2))
        self.m = col(mm)
        self.rma_x, self.rma_y = col(rma[0]), col(rma[1])
        self.gx, self.gy, self.gz = col(gm[0]), col(gm[1]), col(gm[2])
        self.jxx, self.jzz = col(jm[0, 0]), col(jm[2, 2])
        self.jxy, self.jxz, self.jyz = col(sym[0, 1]), col(sym[0, 2]), col(sym[1, 2])
        self.m22 = col(jm[1, 1] + mm * (gm[0] ** 2 + gm[2] ** 2))
        self.weight = col(mm * float(params["g"]))
        self.paper_scale = col(paper_scale)
        self.dt = float(dt)
        self.x = np.zeros((n, 4))

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Start every env at ``x0`` (``(num_envs, 4)``; default at rest)."""
        self.x = np.zeros_like(self.x) if x0 is None else np.array(x0, dtype=np.float64, copy=True)

    def accelerations(self, x: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """``qdd = M^-1 (T + d - h)`` at the states ``x`` (``(n, 4)``) under ``torque``."""
        p, pd, t, td = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
        s, c = np.sin(t), np.cos(t)
        qx = c * self.gx + s * self.gz
        qz = c * self.gz - s * self.gx
        px = self.rma_x + qx
        py = self.rma_y + self.gy
        m11 = (
            self.yaw_inertia + self.m * (px * px + py * py) + self.jxx * s * s + self.jzz * c * c - 2 * self.jxz * s * c
        )
        m12 = self.jyz * c - self.m * py * qz - self.jxy * s
        dm11 = 2 * self.m * px * qz + 2 * (self.jxx - self.jzz) * s * c - 2 * self.jxz * (c * c - s * s)
        dm12 = self.m * py * qx - self.jxy * c - self.jyz * s
        h1 = dm11 * pd * td + dm12 * td * td
        h2 = -0.5 * dm11 * pd * pd - self.weight * qx
        # Eqns 18-19
        d1 = (
            -0.08 * td - 0.01 * t - 0.02 * t * t - 0.2 * pd - 0.01 * p - 0.01 * t * p
            - 0.02 * t * t * t - 0.1 * t * p * p - 0.05 * p * t * t - 0.00045
        )  # fmt: skip
        d2 = (
            -0.08 * td - 0.05 * t - 0.08 * t * t - 0.02 * pd - 0.01 * p - 0.02 * p * p
            - 0.03 * t * p - 0.02 * t * p * p - 0.02 * p * t * t - 0.00045
        )  # fmt: skip
        r1 = torque[:, 0] + self.paper_scale * d1 - h1
        r2 = torque[:, 1] + self.paper_scale * d2 - h2
        det = m11 * self.m22 - m12 * m12
        return np.stack([(self.m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det], axis=1)

    def derivative(self, x: np.ndarray, torque: np.ndarray) -> np.ndarray:
        qdd = self.accelerations(x, torque)
        return np.stack([x[:, 1], qdd[:, 0], x[:, 3], qdd[:, 1]], axis=1)

    def step(self, torque: np.ndarray) -> np.ndarray:
        """One RK4 step of every env under ``torque`` (held over the step); the new states."""
        h, x = self.dt, self.x
        k1 = self.derivative(x, torque)
        k2 = self.derivative(x + 0.5 * h * k1, torque)
        k3 = self.derivative(x + 0.5 * h * k2, torque)
        k4 = self.derivative(x + h * k3, torque)
        self.x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return self.x


def peer_rate(num_envs: int, seconds: float = 1.0) -> float:
    """Env-steps/s of the peer stepping ``num_envs`` envs under small torques, over at least
    ``seconds``."""
    peer = NumpyPeer(num_envs)
    rng = np.random.default_rng(0)
    peer.reset(
        np.column_stack(
            [rng.uniform(-0.3, 0.3, num_envs), np.zeros(num_envs), rng.uniform(-0.2, 0.2, num_envs), np.zeros(num_envs)]
        )
    )
    torque = np.full((num_envs, 2), 0.01)
    peer.step(torque)  # warm up
    steps, t0 = 0, time.perf_counter()
    while True:
        peer.step(torque)
        steps += 1
        el = time.perf_counter() - t0
        if el >= seconds and steps >= 3:
            return steps * num_envs / el

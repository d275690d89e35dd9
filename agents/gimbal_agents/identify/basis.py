"""The 37-term basis of Eqn 14 and Eqns 18-19 written in it, read from the Rust core
(``src/plant/disturbance/polynomial.rs``, exported by ``gimbal_gym.disturbance``), so that the
basis is defined once.

``x = [theta_dot, theta, psi_dot, psi, psi^2, psi_dot^2, theta^2, theta_dot^2]``: ``k1..k8``
multiply ``x1..x8``, ``k9..k36`` the products ``x_i x_j`` (``i < j``) in lexicographic order,
``k37`` the bias. Coefficients are in N m per unit of the regressor (rad, rad/s).
"""

from __future__ import annotations

import numpy as np
from gimbal_gym import disturbance

__all__ = ["AXES", "BASIS", "N_TERMS", "PAPER_COEFFICIENTS", "regressors", "term_label"]

AXES = ("yaw", "pitch")
"""The two axes of a coefficient set: column 0 the azimuth (``T_da``), 1 the elevation (``T_dm``)."""

BASIS: tuple[str, ...] = tuple(disturbance.POLYNOMIAL_BASIS)
"""The 37 term names of Eqn 14 in the order k1..k37 (entry ``i`` is ``k(i+1)``)."""

N_TERMS = len(BASIS)
"""Coefficients per axis (37)."""


def _paper_coefficients() -> np.ndarray:
    k = np.array(disturbance.PAPER_POLYNOMIAL, dtype=np.float64)
    k.setflags(write=False)
    return k


PAPER_COEFFICIENTS = _paper_coefficients()
"""Eqns 18-19 in the basis of Eqn 14, shape (37, 2), read-only: column 0 yaw (``T_da``), 1 pitch
(``T_dm``)."""


def regressors(x: np.ndarray) -> np.ndarray:
    """The 37 regressors of Eqn 14 (the rows of ``A``, Eqn 15) at states ``x`` of shape (N, 4),
    ``[psi_a, psi_a_dot, theta_m, theta_m_dot]`` (rad, rad/s); returns (N, 37). Evaluated by the
    core's ``polynomial_regressors``; a non-finite state or an overflowing product raises
    ``gimbal_gym.NonFiniteError`` (a ``ValueError``) naming the row."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 4:
        raise ValueError(f"states must have shape (N, 4), got {x.shape}")
    if x.shape[0] == 0:
        return np.zeros((0, N_TERMS))
    return disturbance.polynomial_regressors(x)


def term_label(j: int) -> str:
    """``"k{j+1} (name)"`` for the 0-based term ``j``."""
    return f"k{j + 1} ({BASIS[j]})"

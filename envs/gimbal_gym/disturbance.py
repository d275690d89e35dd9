"""Disturbance torques of the paper. ``paper_torques(state)`` evaluates Eqns 18-19 (torques
added to the drives, N m) for ``state = [psi_a, psi_a_dot, theta_m, theta_m_dot]`` of shape
``(4,)`` or ``(N, 4)``.

The polynomial of Eqn 14 that Eqns 18-19 are written in, as the core defines it
(``src/plant/disturbance/polynomial.rs``): ``POLYNOMIAL_BASIS``, its 37 term names in the order
k1..k37; ``PAPER_POLYNOMIAL``, Eqns 18-19's coefficients (37 rows of yaw, pitch, N m per unit of
the regressor); ``polynomial_regressors(states)``, the 37 regressors at states of shape (N, 4)."""

from ._core import PAPER_POLYNOMIAL, POLYNOMIAL_BASIS, paper_torques, polynomial_regressors

__all__ = ["PAPER_POLYNOMIAL", "POLYNOMIAL_BASIS", "paper_torques", "polynomial_regressors"]

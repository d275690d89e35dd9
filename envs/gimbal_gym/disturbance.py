"""Disturbance torques of the paper. ``paper_torques(state)`` evaluates Eqns 18-19 (torques
added to the drives, N m) for ``state = [psi_a, psi_a_dot, theta_m, theta_m_dot]`` of shape
``(4,)`` or ``(N, 4)``."""

from ._core import paper_torques

__all__ = ["paper_torques"]

"""Forward and inverse dynamics of the two-axis gimbal (Eqns 12-13), its reduced 2x2 form,
mechanical energy, and open-loop simulation.

Every function takes one sample (``state`` of shape ``(4,)``) or a batch (``(N, 4)``); single
samples broadcast against a batch. Arrays must be float64 and C-contiguous (lists are accepted).

- ``forward(state, torque, params=None, base=None, friction=None, model="consistent")``
  returns ``(qdd, reactions)``.
- ``inverse(state, qdd, params=None, base=None, friction=None, model="consistent")``
  returns ``(torque, reactions)``.
- ``reduced(state, ...)`` returns ``(mass, bias)`` with ``mass @ qdd + bias == torque``.
- ``energy(state, params=None, euler321=None)`` returns ``(kinetic, potential)`` in J.
- ``simulate(state0, inputs, dt=1e-3, input="torque"|"voltage", ...)`` runs open loop.

``base`` is a dict with any of ``euler321`` (rad, 3-2-1 ``[yaw, pitch, roll]``), ``omega``
(rad/s), ``alpha`` (rad/s^2) and ``acc`` (m/s^2, the base CoG), all in base axes; missing keys
are zero. ``friction = [T_fra, T_frm]`` (N m) are joint torques that oppose the drives.
"""

from ._core import energy, forward, inverse, reduced, simulate

__all__ = ["energy", "forward", "inverse", "reduced", "simulate"]

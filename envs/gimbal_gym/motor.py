"""The brushless DC motors of Table B.II: ``L di/dt = V - R i - Kb w``, shaft torque
``Kt i - b w``, and the steady-state torque-to-voltage conversion (T2V) of Fig. 9."""

from ._core import t2v

__all__ = ["t2v"]

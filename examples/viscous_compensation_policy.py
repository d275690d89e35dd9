"""An example ``py:`` policy for the benchmark suite: cancel the viscous terms of the paper's
disturbance torques (Eqns 18-19) from the gyro rates, on top of Compensation-v0's PID.

    gimbal-gym bench --controllers pid,py:examples/viscous_compensation_policy.py:ViscousCompensation \\
        --cases set1,set5 --out runs/example_policy

Eqn 18 puts ``-0.2 psi_dot - 0.08 theta_dot`` on the azimuth and Eqn 19 ``-0.02 psi_dot -
0.08 theta_dot`` on the elevation (N m, rad/s). The plant adds these disturbance torques to the
drives, so the policy adds their negatives. Compensation-v0's action is a torque divided by
``action_scale`` (the drive limit by default: 0.9225 and 0.54 N m). Observations 8-9 are the gyro
joint rates times 0.1 (see the env's observation table).

A policy is any object with ``predict(obs, deterministic=True) -> (action, state)`` or
``__call__(obs) -> action``. It may declare ``env_id``, ``env_kwargs`` and ``reset()``.
"""

from __future__ import annotations

import numpy as np

# The velocity coefficients of Eqns 18-19, N m s/rad: rows azimuth, elevation; columns psi_dot, theta_dot.
VISCOUS = np.array([[-0.2, -0.08], [-0.02, -0.08]])
ACTION_SCALE = np.array([0.9225, 0.54])  # N m per unit action (Kt x 15 A)


class ViscousCompensation:
    """Adds ``-VISCOUS @ [psi_dot, theta_dot]`` (N m) to the PID's torque."""

    env_id = "gimbal_gym/Compensation-v0"

    def __init__(self, gain: float = 1.0):
        self.gain = gain

    def reset(self) -> None:
        """Called before every run; this policy has no state."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        rates = 10.0 * np.asarray(obs[8:10], dtype=np.float64)  # rad/s
        torque = -self.gain * VISCOUS @ rates
        return np.clip(torque / ACTION_SCALE, -1.0, 1.0)

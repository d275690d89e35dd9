"""The MLP disturbance compensator (Sec. IV-A, Figs. 13-14).

- ``MLP(sizes=(6, 20, 20, 2), seed=0)``: tanh hidden layers, linear output, normalization; JSON
  weights (``to_json`` / ``from_json``, ``save`` / ``load``); ``predict(x)``.
- ``dataset(...)``: ``(x, y)`` from zero-action Compensation-v0 rollouts over the paper's
  training sweep; ``x = [r_az, r_el, r_dot_az, r_dot_el, u_d_az, u_d_el]`` with ``u_d`` the
  ideal inverse torque of the desired motion (Fig. 13), ``y = delta_u`` (``residual="true"`` or
  ``"measured"``; ``python -m gimbal_agents.train_compensator`` uses the measured one, see its
  docs).
- ``train(mlp, x, y, method="lm"|"adam")``: Levenberg-Marquardt (the paper's method) or Adam.
- ``CompensatorPolicy(mlp)``: a policy for Compensation-v0 (action = -prediction / scale);
  ``compensator_inputs(obs)`` its inputs from the observation.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ._core import MLP, dataset, train

__all__ = ["MLP", "CompensatorPolicy", "compensator_inputs", "dataset", "load", "save", "train"]


def save(mlp: MLP, path: str | os.PathLike[str]) -> None:
    """Write the JSON weights."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(mlp.to_json())


def load(path: str | os.PathLike[str]) -> MLP:
    """Read JSON weights."""
    with open(path, encoding="utf-8") as f:
        return MLP.from_json(f.read())


def compensator_inputs(obs: np.ndarray, ideal: Any = None) -> np.ndarray:
    """The compensator's inputs ``[r_az, r_el, r_dot_az, r_dot_el, u_d_az, u_d_el]`` ([n, 6]) from
    Compensation-v0 observations ([16] or [n, 16]): the reference and its derivatives are in the
    observation, ``u_d`` is the ideal inverse torque of the desired motion (as in training).
    ``ideal``: the ideal model's ``Params`` (default ``Params.default().ideal()``)."""
    from ._core import Params
    from .dynamics import inverse

    o = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    # observation layout of Compensation-v0: r (0-1, rad), r_dot (2-3, x0.1), r_ddot (4-5, x1e-3)
    r, rd, rdd = o[:, 0:2], o[:, 2:4] * 10.0, o[:, 4:6] * 1e3
    state = np.ascontiguousarray(np.stack([r[:, 0], rd[:, 0], r[:, 1], rd[:, 1]], axis=1))
    u_d, _ = inverse(state, np.ascontiguousarray(rdd), params=Params.default().ideal() if ideal is None else ideal)
    return np.concatenate([r, rd, u_d], axis=1)


class CompensatorPolicy:
    """Compensation-v0 policy from a trained compensator: reads ``r_d``, ``r_d_dot`` and ``u_d``
    from the observation and returns ``-delta_u_hat / action_scale`` (DESIGN §3)."""

    def __init__(self, mlp: MLP, action_scale: Any = (0.9225, 0.54)):
        if mlp.sizes[0] != 6 or mlp.sizes[-1] != 2:
            raise ValueError("the compensator needs 6 inputs and 2 outputs")
        from ._core import Params

        self.mlp = mlp
        self.scale = np.asarray(action_scale, dtype=np.float64)
        self._ideal = Params.default().ideal()

    def inputs(self, obs: np.ndarray) -> np.ndarray:
        return compensator_inputs(obs, self._ideal)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        pred = self.mlp.predict(np.ascontiguousarray(self.inputs(obs)))
        a = np.clip(-pred / self.scale, -1.0, 1.0).astype(np.float32)
        return a[0] if np.ndim(obs) == 1 else a

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        """SB3-style ``predict`` so the suite can run it like a trained policy."""
        return self(obs), state

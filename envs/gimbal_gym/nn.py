"""The MLP disturbance compensator (Sec. IV-A, Figs. 13-14).

- ``MLP(sizes=(6, 20, 20, 2), seed=0)``: tanh hidden layers, linear output, normalization; JSON
  weights (``to_json`` / ``from_json``, ``save`` / ``load``); ``predict(x)``.
- ``dataset(...)``: ``(x, y)`` from zero-action Compensation-v0 rollouts (the ``regime``'s PID
  inside the env) over the paper's training sweep, or over ``references``;
  ``x = [r_az, r_el, r_dot_az, r_dot_el, u_d_az, u_d_el]`` (rad, rad/s, N m) with ``u_d`` by
  ``nn_input``: ``"desired_inverse"`` (the default), the ideal inverse torque of the desired
  motion (Fig. 13), or ``"pid_torque"``, the PID's torque (Fig. 14 as drawn);
  ``y = delta_u`` (N m; ``residual="true"`` or ``"measured"``; ``python -m
  gimbal_agents.train_compensator`` documents its recipes).
- ``train(mlp, x, y, method="lm"|"adam", options=None, preset="default"|"trainlm")``:
  Levenberg-Marquardt (the paper's method; ``preset="trainlm"`` takes MATLAB trainlm's limits) or
  Adam; ``max_seconds`` caps either; a diverging run raises ``NonFiniteError``.
- Compensator files: ``save_compensator(path, mlp, nn_input=..., regime=..., training=...)``
  writes the weights with the settings the controller needs to run them as trained;
  ``load_compensator(path)`` reads them back as a :class:`Compensator`, and also reads a bare
  weights file (``save``'s, and every file written before the settings existed) as
  ``nn_input="desired_inverse"``, ``regime=None``. ``load`` returns just the network of either.
- ``CompensatorPolicy(mlp, action_scale, nn_input=...)``: a policy for Compensation-v0 (action =
  -prediction / scale); ``compensator_inputs(obs)`` its inputs from the observation.

The compensator file (JSON)::

    {"format": "gimbal_gym.compensator", "version": 1,
     "nn_input": "desired_inverse" | "pid_torque",   # what the u_d inputs are
     "regime": "tuned" | "paper",                     # the PID it was trained against
     "training": {...},                               # the recipe, for the record
     "mlp": {...}}                                    # MLP.to_json()
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import atomic
from ._core import MLP, NN_INPUTS, REGIMES, dataset, observation_layout, train

__all__ = [
    "COMPENSATOR_FORMAT",
    "NN_INPUTS",
    "MLP",
    "Compensator",
    "CompensatorPolicy",
    "compensator_inputs",
    "dataset",
    "load",
    "load_compensator",
    "save",
    "save_compensator",
    "train",
]

#: The ``format`` tag of a compensator file.
COMPENSATOR_FORMAT = "gimbal_gym.compensator"
_VERSION = 1
_REGIMES = REGIMES
_KEYS = {"format", "version", "nn_input", "regime", "training", "mlp"}


@dataclass(frozen=True)
class Compensator:
    """A trained compensator and how to run it: ``nn_input`` (``"desired_inverse"`` or
    ``"pid_torque"``), ``regime`` (the PID regime it was trained against, None when the file
    does not say) and ``training`` (the recipe, for the record)."""

    mlp: MLP
    nn_input: str = "desired_inverse"
    regime: str | None = None
    training: dict[str, Any] = field(default_factory=dict)

    def controller_config(self) -> dict[str, Any]:
        """The ``pid_mlp`` controller configuration that runs it as trained (without ``pid``:
        the PID comes from the regime the controller is built in)."""
        return {"mlp": json.loads(self.mlp.to_json()), "nn_input": self.nn_input}


def save(mlp: MLP, path: str | os.PathLike[str]) -> None:
    """Write the bare JSON weights (atomically); the controller runs them with the default
    input (``desired_inverse``). :func:`save_compensator` also records the settings."""
    atomic.write_text(os.fspath(path), mlp.to_json())


def save_compensator(
    path: str | os.PathLike[str],
    mlp: MLP,
    nn_input: str = "desired_inverse",
    regime: str = "tuned",
    training: Mapping[str, Any] | None = None,
) -> None:
    """Write a compensator file (atomically): the weights with the input mode and the regime
    they were trained with, and ``training`` (a JSON-able record of the recipe)."""
    if nn_input not in NN_INPUTS:
        raise ValueError(f"nn_input: unknown input {nn_input!r}; expected {' or '.join(NN_INPUTS)}")
    if regime not in _REGIMES:
        raise ValueError(f"regime: unknown regime {regime!r}; expected {' or '.join(_REGIMES)}")
    doc = {
        "format": COMPENSATOR_FORMAT,
        "version": _VERSION,
        "nn_input": nn_input,
        "regime": regime,
        "training": dict(training or {}),
        "mlp": json.loads(mlp.to_json()),
    }
    atomic.write_json(os.fspath(path), doc, sort_keys=False)


def _parse(doc: Any, where: str) -> Compensator:
    if not isinstance(doc, dict):
        raise ValueError(f"{where}: a compensator file must hold a JSON object, got {type(doc).__name__}")
    if "mlp" not in doc:
        # a bare weights file (every file written before the settings existed)
        return Compensator(_network(doc, where))
    unknown = sorted(set(doc) - _KEYS)
    if unknown:
        expected = ", ".join(sorted(_KEYS))
        raise ValueError(f"{where}: unknown key {unknown[0]!r} in the compensator file; expected {expected}")
    if doc.get("format", COMPENSATOR_FORMAT) != COMPENSATOR_FORMAT:
        raise ValueError(f"{where}: format {doc['format']!r} is not {COMPENSATOR_FORMAT!r}")
    version = doc.get("version", _VERSION)
    if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= _VERSION:
        raise ValueError(f"{where}: version {version!r} is not supported (this build reads 1..{_VERSION})")
    nn_input = doc.get("nn_input", "desired_inverse")
    if nn_input not in NN_INPUTS:
        raise ValueError(f"{where}: nn_input {nn_input!r} is not one of {', '.join(NN_INPUTS)}")
    regime = doc.get("regime")
    if regime is not None and regime not in _REGIMES:
        raise ValueError(f"{where}: regime {regime!r} is not one of {', '.join(_REGIMES)}")
    training = doc.get("training", {})
    if not isinstance(training, dict):
        raise ValueError(f"{where}: training must be a JSON object, got {type(training).__name__}")
    return Compensator(_network(doc["mlp"], where), nn_input, regime, training)


def _network(weights: Any, where: str) -> MLP:
    """The network of a file's weights, an error naming the file ``where``."""
    try:
        return MLP.from_json(json.dumps(weights))
    except ValueError as e:  # (InvalidConfigError, NonFiniteError: the network's own check)
        named = type(e)(f"{where}: {e}")
        if hasattr(e, "field"):  # (an InvalidConfigError's field, kept)
            named.field = e.field  # type: ignore[attr-defined]
        raise named from e


def load_compensator(path: str | os.PathLike[str]) -> Compensator:
    """Read a compensator file, or a bare weights file (as ``nn_input="desired_inverse"``,
    ``regime=None``); bad content raises ``ValueError`` naming the file."""
    where = os.fspath(path)
    with open(path, "rb") as f:
        data = f.read()
    try:
        doc = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise ValueError(f"{where}: not a JSON text (not UTF-8: {e})") from e
    except json.JSONDecodeError as e:
        raise ValueError(f"{where}: not JSON ({e})") from e
    except RecursionError:  # (arrays nested past the parser's depth)
        raise ValueError(f"{where}: not a compensator file (JSON nested too deep to read)") from None
    return _parse(doc, where)


def load(path: str | os.PathLike[str]) -> MLP:
    """Read the network of a compensator file or of a bare weights file."""
    return load_compensator(path).mlp


def compensator_inputs(
    obs: np.ndarray, ideal: Any = None, nn_input: str = "desired_inverse", action_scale: Any = (0.9225, 0.54)
) -> np.ndarray:
    """The compensator's inputs ``[r_az, r_el, r_dot_az, r_dot_el, u_d_az, u_d_el]`` ([n, 6]; rad,
    rad/s, N m) from Compensation-v0 observations ([16] or [n, 16]): the reference and its
    derivatives are in the observation; ``u_d`` is the ideal inverse torque of the desired motion
    (``nn_input="desired_inverse"``, as in training; ``ideal``: the ideal model's ``Params``,
    default ``Params.default().ideal()``) or the PID's torque, read from the observation's
    ``u_d / action_scale`` entries (``"pid_torque"``; float32 there, so not bitwise the
    controller's)."""
    o = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    widths = _COMPENSATION_WIDTHS
    if o.ndim != 2 or o.shape[1] not in widths:
        raise ValueError(
            f"obs: Compensation-v0 observations of shape [{widths[0]}] or [n, {widths[0]}] ({widths[1]} with "
            f"privileged=True), got shape {np.shape(obs)}"
        )
    bad = np.argwhere(~np.isfinite(o))
    if len(bad):
        from ._core import NonFiniteError

        i, j = bad[0]
        raise NonFiniteError(f"non-finite value (NaN or inf) in `obs[{i}, {j}]`")
    # observation layout of Compensation-v0: r (0-1, rad), r_dot (2-3, x0.1), r_ddot (4-5, x1e-3),
    # ..., u_d / action_scale (12-13)
    r, rd, rdd = o[:, 0:2], o[:, 2:4] * 10.0, o[:, 4:6] * 1e3
    if nn_input == "pid_torque":
        return np.concatenate([r, rd, o[:, 12:14] * np.asarray(action_scale, dtype=np.float64)], axis=1)
    if nn_input != "desired_inverse":
        raise ValueError(f"nn_input: unknown input {nn_input!r}; expected {' or '.join(NN_INPUTS)}")
    from ._core import Params
    from .dynamics import inverse

    state = np.ascontiguousarray(np.stack([r[:, 0], rd[:, 0], r[:, 1], rd[:, 1]], axis=1))
    u_d, _ = inverse(state, np.ascontiguousarray(rdd), params=Params.default().ideal() if ideal is None else ideal)
    return np.concatenate([r, rd, u_d], axis=1)


#: The widths of Compensation-v0's observation, plain and privileged (its layout tables), read once.
_COMPENSATION_WIDTHS: tuple[int, int] = tuple(  # type: ignore[assignment]
    sum(w for _, w, _, _ in observation_layout("compensation", p)) for p in (False, True)
)


class CompensatorPolicy:
    """Compensation-v0 policy from a trained compensator: reads ``r_d``, ``r_d_dot`` and ``u_d``
    (by ``nn_input``) from the observation and returns ``-delta_u_hat / action_scale``."""

    def __init__(self, mlp: MLP, action_scale: Any = (0.9225, 0.54), nn_input: str = "desired_inverse"):
        if mlp.sizes[0] != 6 or mlp.sizes[-1] != 2:
            raise ValueError("the compensator needs 6 inputs and 2 outputs")
        if nn_input not in NN_INPUTS:
            raise ValueError(f"nn_input: unknown input {nn_input!r}; expected {' or '.join(NN_INPUTS)}")
        from ._core import Params

        self.mlp = mlp
        self.scale = np.asarray(action_scale, dtype=np.float64)
        self.nn_input = nn_input
        self._ideal = Params.default().ideal()

    def inputs(self, obs: np.ndarray) -> np.ndarray:
        """The network's inputs ([n, 6]) for observations ([16] or [n, 16])."""
        return compensator_inputs(obs, self._ideal, self.nn_input, self.scale)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        pred = self.mlp.predict(np.ascontiguousarray(self.inputs(obs)))
        a = np.clip(-pred / self.scale, -1.0, 1.0).astype(np.float32)
        return a[0] if np.ndim(obs) == 1 else a

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        """SB3-style ``predict`` so the suite can run it like a trained policy."""
        return self(obs), state

"""The plant that the identification runs on: the default (the ``paper`` preset's), one from a
``--plant`` file, and its preparation for Fig. 10 (validated, the residual on the ideal model)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import gimbal_gym as gg
from gimbal_gym.plantfile import apply_plant_file, load_plant_file

from .errors import IdentificationError

__all__ = ["IDEAL", "default_plant", "plant_from_file", "prepare_plant"]

IDEAL = gg.Params.default().ideal()
"""The controller's ideal model, which both inverses of Fig. 10 use: the paper's Table values with
the inertia off-diagonals zeroed and the CoGs on the axes (consistent formulation, static level
base)."""


def default_plant(seed: int = 0) -> dict[str, Any]:
    """The ``paper`` preset's plant for ``seed``: the nominal gimbal with Eqns 18-19."""
    return gg.randomize.sample("paper", seed)


def plant_from_file(path: str, seed: int = 0) -> tuple[dict[str, Any], dict[str, Any]]:
    """The plant of a ``--plant`` file, sampled for ``seed``, and the file's description
    (``gimbal_gym.plantfile``); raises ``ValueError`` for a bad file.

    A full plant file is used as it is (the ``none`` randomization). A params file replaces the
    gimbal of the default plant, the ``paper`` preset's (Eqns 18-19 stay), as ``gimbal-gym bench
    --plant`` does."""
    _, kind = load_plant_file(path)
    spec, described = apply_plant_file(gg.RandomizationSpec.preset("paper" if kind == "params" else "none"), path)
    return spec.sample(seed), {**described, "randomization": "paper" if kind == "params" else "none"}


def prepare_plant(plant: Mapping[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """The plant validated and normalized by the core (a deep copy), with its residual on the
    ideal model (``options.residual_model = "ideal"``, as Fig. 10 computes it), and notes on what
    was changed. Raises ``IdentificationError`` for an invalid plant or a voltage-driven one
    (Fig. 10 drives the plant with torques)."""
    cfg = json.loads(json.dumps(dict(plant)))  # a deep, JSON-clean copy
    notes = []
    try:
        cfg = gg.Plant(plant=cfg).config  # validated and normalized
    except (ValueError, TypeError) as e:
        raise IdentificationError(f"invalid plant: {e}") from None
    if cfg["actuator"]["actuation"] == "voltage":
        raise IdentificationError(
            "the plant's actuator.actuation is 'voltage': Fig. 10 drives the plant with the torque u_d "
            "(through T2V), so use 'torque' or 'ideal_torque'"
        )
    if cfg["options"]["residual_model"] != "ideal":
        notes.append(f"options.residual_model {cfg['options']['residual_model']!r} set to 'ideal' (Fig. 10)")
        cfg["options"]["residual_model"] = "ideal"
    return cfg, notes

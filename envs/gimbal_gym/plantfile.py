"""Plant files: the JSON behind ``--plant FILE``, in either of its two forms.

- A **params file**: a bare ``gg.Params`` JSON (what ``gg.Params.to_json()`` writes; missing keys
  take the paper's values). It describes the gimbal only: masses, inertia tensors, distances,
  motors.
- A **plant file**: a complete plant as ``gg.randomize.sample(...)`` returns it, the ``Params``
  keys plus any of ``disturbance``, ``base_motion``, ``sensors``, ``actuator`` and ``options``
  (missing parts take their defaults). A file with any of those five keys is a plant file.

``load_plant_file(path)`` reads and validates a file and returns ``(dict, kind)``;
``apply_plant_file(spec, path)`` puts it into a randomization spec as the nominal plant: a params
file updates only the ``Params`` keys of ``spec.to_dict()["nominal"]`` (the spec's disturbances,
base motion, sensors, ... stay), a plant file replaces the whole nominal. Bad files (unreadable,
not JSON, not an object, unknown keys, invalid values) raise ``ValueError`` naming the file and
the problem.

Combining a plant file with a randomization: sampling applies the spec's groups *on top of* the
nominal plant, and some groups replace what the file says rather than perturbing it:

- ``disturbance.paper_scale``: unless the spec fixes it at 0, the sample takes the spec's value
  (preset ``paper``: 1), not the file's;
- ``disturbance.friction`` (when not ``"none"``) and ``disturbance.cable`` (when true) replace the
  file's friction and cable restraint;
- ``base_motion.kind = "band_limited"`` replaces the file's base rate and acceleration signals
  (its ``tilt`` is added to the file's attitude);
- the ``params`` group scales and offsets the file's parameters (that is usually what one wants),
  and the ``sensors`` group adds noise and bias to the file's.

So the spec that reproduces a plant file exactly is the preset ``none``::

    spec, described = apply_plant_file(gg.RandomizationSpec.preset("none"), "plant.json")
    plant = spec.sample(seed)          # == the file's plant (normalized)

and to randomize *around* a plant file, start from ``none`` and set only the groups you want::

    d = gg.RandomizationSpec.preset("none").to_dict()
    d["params"]["cog_offset"] = {"dist": "uniform", "low": -2e-3, "high": 2e-3}
    spec, described = apply_plant_file(gg.RandomizationSpec.from_dict(d), "plant.json")

``described["spec_replaces"]`` lists, for a plant file, the fields of the file that the spec's
groups replace when sampling (empty for ``none``), so a caller can warn about them.
"""

from __future__ import annotations

import json
import os
from typing import Any

from . import _core

__all__ = ["PLANT_KEYS", "apply_plant_file", "load_plant_file", "replaced_by_spec"]

PLANT_KEYS = _core.PLANT_KEYS  # the sections of a full plant file, as the core lists them
"""The keys of a plant JSON beyond the ``Params`` keys; any of them makes a file a plant file."""


def _problem(path: str, what: str) -> ValueError:
    return ValueError(f"plant file {path!r}: {what}")


def load_plant_file(path: str) -> tuple[dict[str, Any], str]:
    """Read and validate ``path``; returns ``(d, kind)`` with ``kind`` ``"params"`` or ``"plant"``.

    ``d`` is normalized (every key present, as ``gg.Params.to_dict()`` or a sampled plant dict
    has it). Raises ``ValueError`` naming the file and the problem.
    """
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise _problem(path, f"cannot be read ({e})") from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as e:
        raise _problem(path, f"is not JSON ({e})") from None
    if not isinstance(raw, dict):
        raise _problem(path, f"must hold a JSON object, got {type(raw).__name__}")
    kind = "plant" if any(k in raw for k in PLANT_KEYS) else "params"
    try:
        if kind == "params":
            d = _core.Params.from_dict(raw).to_dict()
        else:
            d = _core.Plant(plant=raw).config
    except (ValueError, TypeError, OverflowError) as e:
        # the core's errors name the field ("invalid `disturbance.bogus`: unknown field ...")
        raise _problem(path, f"invalid {kind} file: {e}") from None
    return d, kind


def replaced_by_spec(spec_dict: dict[str, Any]) -> list[str]:
    """The fields of a full nominal plant that sampling ``spec_dict`` (a
    ``RandomizationSpec.to_dict()``) replaces instead of keeping or perturbing them."""
    out: list[str] = []
    dist = spec_dict.get("disturbance", {})
    if dist.get("paper_scale", 0.0) not in (0, 0.0):
        out.append("disturbance.paper_scale")
    if dist.get("friction", "none") != "none":
        out.append("disturbance.friction")
    if dist.get("cable", False):
        out.append("disturbance.cable")
    if spec_dict.get("base_motion", {}).get("kind", "nominal") == "band_limited":
        out += ["base_motion.rate", "base_motion.acc"]
    return out


def apply_plant_file(spec: _core.RandomizationSpec, path: str) -> tuple[_core.RandomizationSpec, dict[str, Any]]:
    """``spec`` with its nominal plant taken from the file at ``path``, and a JSON-able description.

    A params file updates only the ``Params`` keys of the nominal plant; a plant file replaces the
    whole nominal (see the module docstring for how the spec's groups then act on it). The
    description is ``{"plant_file": basename, "plant_file_kind": "params"|"plant", "params": the
    gimbal's parameters}``, plus ``"spec_replaces"`` (a list of fields) for a plant file.
    """
    d, kind = load_plant_file(path)
    sd = spec.to_dict()
    if kind == "params":
        sd["nominal"].update(d)
        params = d
    else:
        sd["nominal"] = d
        params = {k: v for k, v in d.items() if k not in PLANT_KEYS}
    try:
        new = _core.RandomizationSpec.from_dict(sd)
    except (ValueError, TypeError) as e:  # pragma: no cover - the file was validated above
        raise _problem(path, f"does not fit the randomization spec: {e}") from None
    described: dict[str, Any] = {"plant_file": os.path.basename(path), "plant_file_kind": kind, "params": params}
    if kind == "plant":
        described["spec_replaces"] = replaced_by_spec(sd)
    return new, described

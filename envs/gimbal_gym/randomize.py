"""Domain randomization (ARCHITECTURE.md §5): ``RandomizationSpec`` presets ("none", "paper", "wide"),
JSON specs of distributions, and ``sample(spec, seed, env_index=0, episode=0)``, which returns the
sampled plant as a JSON-able dict (the ``Params`` keys plus ``disturbance``, ``base_motion``,
``sensors``, ``actuator`` and ``options``). Samples come from a counter-based generator keyed by
``(seed, env_index, episode)``: the same key always gives the same plant.
"""

from ._core import PRESETS, RandomizationSpec, sample

__all__ = ["PRESETS", "RandomizationSpec", "sample"]

"""What every experiment of ``gimbal-gym reproduce`` shares: the simulated plant, the run's settings,
the progress bar, closed-loop runs of the two controller regimes, and the figure writer.

Units: angles in rad inside the simulation and in degrees in results and plots, frequencies in Hz,
times in s, torques in N m.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import gimbal_gym as gg
import numpy as np
from gimbal_gym import controllers as ctl

AXES = ("azimuth", "elevation")
ELEVATIONS = ("cosine", "sine", "zero")
"""The elevation references that go with an azimuth sine: the protocol's (cosine), and the two its
sensitivity is measured against."""


class Progress:
    """A tqdm bar on stderr over all steps of all items, showing the current item's id. An item
    counts at most its own steps (shared work done by an earlier item is not counted again)."""

    def __init__(self, total: int, enabled: bool):
        from tqdm import tqdm

        self.bar = tqdm(
            total=total, desc="reproduce", unit="step", disable=not enabled, file=sys.stderr, dynamic_ncols=True
        )
        self.budget = 0
        self.n = 0
        """Steps counted so far."""

    def item(self, name: str, steps: int) -> None:
        """Start item ``name``, which takes ``steps`` steps."""
        self.bar.set_description(f"reproduce {name}")
        self.budget = steps

    def step(self, n: int = 1) -> None:
        """Count ``n`` steps of the current item."""
        n = max(0, min(n, self.budget))
        self.budget -= n
        if n:
            self.n += n
            self.bar.update(n)

    def end_item(self) -> None:
        """The current item is done: count the steps it did not need."""
        self.step(self.budget)

    def close(self) -> None:
        self.bar.close()


@dataclass
class Context:
    """The run's plant and settings, shared by the experiments.

    ``spec`` samples the plant for ``(seed, 0, 0)`` (``plant`` is that sample, a full plant dict);
    ``seed`` is the run's base seed (the protocol's noise seeds are added to it); ``elevation`` the
    elevation reference beside an azimuth sine (the protocol's ``cosine``); ``staging`` is the
    directory the figures are written to before the run publishes them; ``cache`` holds what
    several items share (trained networks, per-run results)."""

    spec: gg.RandomizationSpec
    seed: int
    quick: bool
    staging: str
    plant_description: dict[str, Any]
    progress: Progress | None = None
    cache: dict[str, Any] = field(default_factory=dict)
    elevation: str = "cosine"

    @property
    def plant(self) -> dict[str, Any]:
        """The plant of the run (the spec's sample for the seed)."""
        if "plant" not in self.cache:
            self.cache["plant"] = self.spec.sample(self.seed)
        return dict(self.cache["plant"])

    @property
    def params(self) -> gg.Params:
        """The gimbal's parameters (Tables B.I-B.III unless ``--plant`` replaces them)."""
        keys = set(gg.Params.default().to_dict())
        return gg.Params.from_dict({k: v for k, v in self.plant.items() if k in keys})

    def step(self, n: int = 1) -> None:
        """Count ``n`` steps on the progress bar."""
        if self.progress is not None:
            self.progress.step(n)

    def shared(self, key: str, make: Callable[[], Any]) -> Any:
        """``make()``, computed once per run under ``key`` (a network, a suite's results)."""
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]

    def sine_ref(self, amp_deg: float, freq_hz: float) -> dict[str, Any]:
        """``amp_deg`` deg @ ``freq_hz`` Hz: an azimuth sine and the run's elevation reference."""
        return sine_ref(amp_deg, freq_hz, self.elevation)

    def chirp_ref(self, amp_deg: float) -> dict[str, Any]:
        """The protocol's chirp of ``amp_deg`` deg, 0 -> 20 Hz in 10 s: an azimuth sine chirp and the
        run's elevation reference as a chirp (a cosine chirp for the protocol's cosine)."""
        a = math.radians(amp_deg)
        el = {"cosine": (a, True), "sine": (a, False), "zero": (0.0, False)}[self.elevation]
        return {
            "azimuth": gg.reference.chirp(a, 0.0, 20.0, 10.0),
            "elevation": gg.reference.chirp(el[0], 0.0, 20.0, 10.0, cosine=el[1]),
        }

    def set_ref(self, k: int) -> dict[str, Any]:
        """Reference Set ``k`` (5 deg @ k Hz) with the run's elevation reference."""
        return self.sine_ref(5.0, float(k))

    def run(
        self,
        controller: gg.controllers.Controller,
        reference: Mapping[str, Any],
        duration: float,
        seed: int = 0,
    ) -> dict[str, Any]:
        """One closed-loop run of ``controller`` on the run's plant with noise seed ``seed`` (added to
        the run's base seed), starting on the reference; the trace of ``gg.controllers.run``."""
        controller.reset()
        return ctl.run(controller, dict(reference), duration, spec=self.spec, seed=self.seed + seed)

    def undisturbed_plant(self) -> dict[str, Any]:
        """The run's plant without its disturbance torques (Eqns 18-19, any polynomial, constant,
        friction and cable restraint): the variant that measures how much of an error the
        disturbance causes."""
        p = json.loads(json.dumps(self.plant))
        d = p["disturbance"]
        d["paper_scale"] = 0.0
        d["polynomial"] = None
        d["constant"] = [0.0, 0.0]
        d["friction"] = {"yaw": {"model": "none"}, "pitch": {"model": "none"}}
        d["cable"] = {"yaw": None, "pitch": None}
        return p

    def run_on(
        self,
        plant: Mapping[str, Any],
        controller: gg.controllers.Controller,
        reference: Mapping[str, Any],
        duration: float,
        seed: int = 0,
    ) -> dict[str, Any]:
        """Like :meth:`run` on another plant (a full plant dict), with the run's sensor noise key."""
        controller.reset()
        return ctl.run(controller, dict(reference), duration, plant=dict(plant), seed=self.seed + seed)

    def figure(self, name: str, fig: Any) -> str:
        """Write a matplotlib figure as ``name`` (a PNG) into the staging directory; returns ``name``."""
        path = os.path.join(self.staging, name)
        fig.savefig(path, dpi=110)
        return name


def deg(x: Any) -> Any:
    """rad -> deg (numbers or arrays)."""
    return np.degrees(x)


def new_figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (8.0, 4.5), **kw: Any) -> tuple[Any, Any]:
    """A matplotlib figure (no pyplot state, no display) and its axes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axs = fig.subplots(rows, cols, squeeze=False, **kw)
    return fig, axs


def finish_panel(ax: Any, title: str) -> None:
    """A time-response panel: title, time axis, grid and legend."""
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("Time (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")


def sine_ref(amp_deg: float, freq_hz: float, elevation: str = "cosine") -> dict[str, Any]:
    """``amp_deg`` deg @ ``freq_hz`` Hz: an azimuth sine and an elevation ``elevation`` (the paper's
    Reference Sets and examples pair the azimuth sine with an elevation cosine)."""
    a = math.radians(amp_deg)
    el = {
        "cosine": gg.reference.cosine(a, freq_hz),
        "sine": gg.reference.sine(a, freq_hz),
        "zero": gg.reference.sine(0.0, freq_hz),
    }
    if elevation not in el:
        raise ValueError(f"elevation: unknown waveform {elevation!r}; expected {', '.join(ELEVATIONS)}")
    return {"azimuth": gg.reference.sine(a, freq_hz), "elevation": el[elevation]}


def fmt(v: Any, digits: int = 3) -> str:
    """A number for the report (``"n/a"`` for None, ``"not reached"`` for a missing crossing is the
    caller's)."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, (int, float)):
        return f"{v:.{digits}g}"
    return str(v)

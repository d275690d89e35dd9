"""The protocol fixes the elevation reference that goes with an azimuth sine as a cosine (the
paper's Reference Sets and examples pair them so). This measures how the targets and the main
predictions move when it is zero or a sine instead: the central member's targets as the
calibration measures them, and its first run's PID + NN, ADRC and Inverse Model on Sets 1 and 5
(the network trained as the protocol trains it; only the evaluation references change)."""

from __future__ import annotations

from typing import Any

import gimbal_gym as gg

from . import protocol as proto
from .context import ELEVATIONS, Context, sine_ref
from .runs import SET_S, axis_errors, controllers_of, decrease, nn_runs
from .training import key, pid_nn


def elevation_waveforms(ctx: Context) -> dict[str, Any]:
    """``{waveform: {"targets": {id: value}, "cells": {cell: value}}}`` for each elevation
    reference (the protocol's cosine first)."""
    m, s, i = nn_runs(ctx)[0]
    member = proto.members()[0]
    pm = proto.peak_metric()
    out: dict[str, Any] = {}
    for w in ELEVATIONS:
        targets = gg.controllers.calibration(gg.controllers.PID(member.pid, regime="paper"), elevation=w)["targets"]
        c = controllers_of(member)
        nn = pid_nn(ctx, key("main", m, s, i))
        cells: dict[str, Any] = {}
        for k in (1, 5):
            ref = sine_ref(5.0, float(k), w)
            e = {
                n: axis_errors(ctx.run(ctl, ref, SET_S, s), 5.0, float(k))[0]
                for n, ctl in (*c.items(), ("pid+mlp", nn))
            }
            for n in ("pid+mlp", "adrc", "inverse"):
                cells[f"{n}_set{k}_mean_pct"] = decrease(e["pid"]["mean_deg"], e[n]["mean_deg"])
                cells[f"{n}_set{k}_peak_pct"] = decrease(e["pid"]["peak_deg"][pm], e[n]["peak_deg"][pm])
        out[w] = {"targets": {t["id"]: t["ours"] for t in targets}, "cells": cells}
        ctx.step()
    return out

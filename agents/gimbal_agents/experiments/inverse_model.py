"""Sec. IV-D, Fig. 29: NNs trained with the simple inverse model (decoupled rotating inertias,
``T_a = J_azz psi_dd``, ``T_e = J_myy theta_dd``) and with the detailed one Sec. IV-D proposes
("including the effects of CoG offsets, rotation axis misalignments, dynamical mass unbalance and
friction"): the elevation's mean tracking error over Reference Sets 1-5 with each.

The comparison needs a plant that has those effects: on the nominal gimbal (CoGs on the axes) the
detailed model's elevation equals the simple one's. The plant here is the run's plant with a CoG
offset of each body, an axis offset between the joints and static (Stribeck) friction on both
joints (:data:`DETAILED_PLANT`); its Table B.III inertia tensors keep their off-diagonals (the mass
unbalance). Each variant uses its model everywhere the control structure inverts the dynamics: in
the residual the network learns (Fig. 13) and in the PID's acceleration-to-torque block (Fig. 14),
so the network learns what that model leaves out. Runs: the central member x the noise seeds.
"""

from __future__ import annotations

import copy
import json
from typing import Any

import gimbal_gym as gg

from . import protocol as proto
from .context import Context, new_figure
from .measures import tracking_deg
from .outcome import Outcome, by_criterion, judged_outcome, md_table
from .runs import SET_S, SETS, run_seeds
from .training import QUICK_MAX_ITER, settings

FRICTION = {
    "model": "static",
    "viscous": 0.001,
    "coulomb": 0.02,
    "stiction": 0.03,
    "stribeck_velocity": 0.05,
    "smoothing_velocity": 0.001,
}
"""Static friction on both joints (N m s/rad, N m, N m, rad/s, rad/s)."""
DETAILED_PLANT = {
    "r_Ga_a_offset_m": [0.003, 0.002, 0.0],
    "r_Gm_m_offset_m": [0.004, 0.0, 0.003],
    "r_m_a_offset_m": [0.002, 0.0, 0.0],
    "friction": FRICTION,
}
"""What the detailed plant adds to the run's plant: CoG offsets of the yaw and the pitch body,
an offset of the pitch joint from the yaw axis (m), and the joint friction."""


def detailed_plant(ctx: Context) -> dict[str, Any]:
    """The run's plant with :data:`DETAILED_PLANT`'s offsets and friction."""
    p = copy.deepcopy(ctx.plant)
    for key, off in (("r_Ga_a", "r_Ga_a_offset_m"), ("r_Gm_m", "r_Gm_m_offset_m"), ("r_m_a", "r_m_a_offset_m")):
        p[key] = [a + b for a, b in zip(p[key], DETAILED_PLANT[off], strict=True)]
    p["disturbance"]["friction"] = {"yaw": dict(FRICTION), "pitch": dict(FRICTION)}
    return p


def _params(plant: dict[str, Any]) -> dict[str, Any]:
    keys = set(gg.Params.default().to_dict())
    return {k: v for k, v in plant.items() if k in keys}


def pid_config(ctx: Context, model: str) -> dict[str, Any]:
    """The central member's PID with the ``simple`` or the ``detailed`` inverse model."""
    cfg: dict[str, Any] = json.loads(json.dumps(proto.members()[0].pid))
    cfg["inverse_model"] = model
    if model == "detailed":
        p = detailed_plant(ctx)
        cfg["detailed_model"] = {"params": _params(p), "friction": p["disturbance"]["friction"]}
    return cfg


def network(ctx: Context, model: str, seed: int) -> gg.controllers.Controller:
    """PID + NN of ``model`` ("simple" or "detailed"): the main recipe trained on the detailed plant
    with that model in the residual and in the PID, noise seed ``seed`` (computed once)."""

    def make() -> dict[str, Any]:
        from gimbal_agents.train_compensator import train

        sd = gg.RandomizationSpec.preset("none").to_dict()
        sd["nominal"] = detailed_plant(ctx)
        s = settings(ctx.quick)
        pid = pid_config(ctx, model)
        mlp, rep = train(
            randomization=gg.RandomizationSpec.from_dict(sd),  # type: ignore[arg-type]
            inverse_model="simple" if model == "simple" else "detailed",
            seed=seed,
            init_seed=proto.runs(ctx.quick)[1][0],
            decimate=s["decimate"],
            progress=False,
            regime="paper",
            controller=pid,
            max_seconds=s["max_seconds"],
            options={"max_iter": QUICK_MAX_ITER if ctx.quick else 40},
        )
        ctx.step(5)
        ctx.cache.setdefault("trainings", {})[f"fig29_{model}:{seed}"] = {
            k: rep[k] for k in ("samples", "iterations", "best_val_loss", "stop_reason", "dataset_s", "train_s")
        }
        return {"mlp": json.loads(mlp.to_json()), "nn_input": rep["nn_input"], "pid": pid}

    cfg = ctx.shared(f"fig29:{model}:{seed}", make)
    return gg.controllers.Controller("pid_mlp", cfg, "paper")


def fig29(ctx: Context) -> Outcome:
    """Fig. 29: elevation mean errors of the simple- and the detailed-model NNs over Sets 1-5."""
    plant = detailed_plant(ctx)
    seeds = run_seeds(ctx)
    per_seed = []
    holds = []
    for s in seeds:
        row: dict[str, Any] = {"seed": s}
        for name, c in (
            ("pid", gg.controllers.make("pid", proto.members()[0].pid, "paper")),
            ("simple", network(ctx, "simple", s)),
            ("detailed", network(ctx, "detailed", s)),
        ):
            row[name] = [tracking_deg(ctx.run_on(plant, c, ctx.set_ref(k), SET_S, s), 1)["mean_abs_deg"] for k in SETS]
        holds.append(all(d < m for d, m in zip(row["detailed"], row["simple"], strict=True)))
        per_seed.append(row)
    ctx.step()
    cls = proto.criterion_verdict(holds)
    first = per_seed[0]
    fig, axs = new_figure(1, 1, (7.5, 4.2))
    for name, label in (
        ("pid", "PID (ideal inverse)"),
        ("simple", "PID + NN, simple model"),
        ("detailed", "PID + NN, detailed model"),
    ):
        axs[0, 0].plot(list(SETS), first[name], "o-", label=label)
    axs[0, 0].set_yscale("log")
    axs[0, 0].set_xlabel("Reference Set frequency (Hz)")
    axs[0, 0].set_ylabel("Elevation mean tracking error (deg)")
    axs[0, 0].grid(alpha=0.3, which="both")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle(
        "Fig. 29: NNs of the simple and the detailed inverse model (plant with offsets and friction)", fontsize=10
    )
    files = [ctx.figure("fig29_inverse_models.png", fig)]
    better = [sum(d < m for d, m in zip(r["detailed"], r["simple"], strict=True)) for r in per_seed]
    text = f"the detailed model's NN has the lower elevation mean error on {', '.join(map(str, better))} of 5 sets (per noise seed)"
    rows = [[r["seed"], n] + [f"{v:.4f}" for v in r[n]] for r in per_seed for n in ("pid", "simple", "detailed")]
    details = (
        "The detailed plant: the run's plant with CoG offsets (yaw body "
        f"{DETAILED_PLANT['r_Ga_a_offset_m']} m, pitch body {DETAILED_PLANT['r_Gm_m_offset_m']} m), an axis offset"
        f" {DETAILED_PLANT['r_m_a_offset_m']} m and static friction on both joints (coulomb {FRICTION['coulomb']} N m,"
        f" stiction {FRICTION['stiction']} N m, viscous {FRICTION['viscous']} N m s/rad). Elevation mean error (deg):\n\n"
        + md_table(["seed", "controller"] + [f"Set {k}" for k in SETS], rows)
    )
    return judged_outcome(
        by_criterion("fig29", cls, text),
        {"detailed_better_than_simple": True},
        {"sets_better_per_seed": better},
        {"per_seed": per_seed, "holds": holds, "plant": DETAILED_PLANT},
        files,
        details,
        ("the detailed (proposed) model's NN is better", text),
    )

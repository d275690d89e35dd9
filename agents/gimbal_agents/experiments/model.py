"""Sec. II-III experiments without a controller: Fig. 7 (the inverse and forward models' reactions
coincide, Fig. 6) and Sec. III-B's open-loop observation (Fig. 9)."""

from __future__ import annotations

import math
from typing import Any

import gimbal_gym as gg
import numpy as np

from . import protocol as proto
from .context import AXES, Context, deg, new_figure, sine_ref
from .measures import open_loop_shape
from .outcome import Outcome, md_table, verdict

M_AMZ = 7
"""Index of ``M_amz`` among the 10 reactions, in the paper's order ``F_a/m (3), F_a/b (3), M_amx,
M_amz, M_abx, M_aby`` (Eqn 12)."""

FORMULATIONS = ("consistent", "paper")
ROUND_OFF = 1e-9
"""Agreement to round-off: the largest reaction difference over the largest reaction."""
ENERGY_TOLERANCE_J = 1e-6
"""The consistent formulation conserves a free gimbal's energy to this over 2 s (the protocol)."""


def free_energy_drift(params: gg.Params, model: str) -> float:
    """The largest change of a free, frictionless gimbal's energy (J) over 2 s on a tilted base
    (pitch 0.3, roll -0.2 rad) from a spinning start, CoG offset from the pitch axis: the check that
    tells the formulations apart where Fig. 7's identity cannot."""
    p = params.to_dict()
    p["r_Gm_m"] = [0.003, -0.0445, -0.002]
    params = gg.Params.from_dict(p)
    x0 = np.array([0.2, 2.0, -0.1, -1.5])
    euler = [0.0, 0.3, -0.2]
    out = gg.dynamics.simulate(
        x0, np.zeros((2000, 2)), dt=1e-3, params=params, base={"euler321": euler}, physics_dt=2e-4, model=model
    )
    ke, pe = gg.dynamics.energy(out["state"], params=params, euler321=euler, model=model)
    e = np.asarray(ke) + np.asarray(pe)
    return float(np.max(np.abs(e - e[0])))


def inverse_forward(params: gg.Params, reference: dict[str, Any], t: np.ndarray, model: str) -> dict[str, np.ndarray]:
    """Fig. 6 on a reference: the inverse model (Eqn 13) of ``(r, r_dot, r_ddot)`` gives the torques
    and reactions ``X_iI``; the forward model (Eqn 12) of those torques at the same states gives the
    accelerations and ``X_iF``. Returns ``state``, ``qdd`` (commanded), ``torque``, ``qdd_forward``,
    ``reactions_inverse``, ``reactions_forward`` (SI units, static level base, no friction)."""
    pa, va, aa = gg.reference.evaluate(reference["azimuth"], t)
    pe, ve, ae = gg.reference.evaluate(reference["elevation"], t)
    state = np.ascontiguousarray(np.stack([pa, va, pe, ve], axis=1))
    qdd = np.ascontiguousarray(np.stack([aa, ae], axis=1))
    torque, x_i = gg.dynamics.inverse(state, qdd, params=params, model=model)
    qdd_f, x_f = gg.dynamics.forward(state, np.ascontiguousarray(torque), params=params, model=model)
    return {
        "state": state,
        "qdd": qdd,
        "torque": torque,
        "qdd_forward": qdd_f,
        "reactions_inverse": x_i,
        "reactions_forward": x_f,
    }


def agreement(sig: dict[str, np.ndarray]) -> dict[str, float]:
    """How far the forward model's by-products are from the inverse model's: ``M_amz``'s largest
    difference and amplitude (N m), all reactions' largest difference relative to their largest
    value, and the accelerations' largest difference (rad/s^2)."""
    x_i, x_f = sig["reactions_inverse"], sig["reactions_forward"]
    return {
        "m_amz_max_difference_nm": float(np.max(np.abs(x_i[:, M_AMZ] - x_f[:, M_AMZ]))),
        "m_amz_amplitude_nm": float(np.max(np.abs(x_i[:, M_AMZ]))),
        "reactions_relative_difference": float(np.max(np.abs(x_i - x_f)) / max(np.max(np.abs(x_i)), 1e-300)),
        "qdd_max_difference": float(np.max(np.abs(sig["qdd_forward"] - sig["qdd"]))),
    }


def fig7(ctx: Context) -> Outcome:
    """Fig. 7: ``M_amz`` from the inverse and the forward model for 2 deg @ 4 Hz (both formulations)."""
    ref = sine_ref(2.0, 4.0)
    t = np.arange(0.0, 1.0, 1e-3)
    ours: dict[str, Any] = {}
    fig, axs = new_figure(2, 1, (8.0, 5.5), sharex=True)
    for j, model in enumerate(FORMULATIONS):
        sig = inverse_forward(ctx.params, ref, t, model)
        ours[model] = agreement(sig)
        ax = axs[j, 0]
        ax.plot(t, sig["reactions_inverse"][:, M_AMZ], lw=2.0, label=r"$M_{amz}$, Inverse Dynamics ($X_{iI}$)")
        ax.plot(t, sig["reactions_forward"][:, M_AMZ], "--", lw=1.2, label=r"$M_{amz}$, Forward Dynamics ($X_{iF}$)")
        ax.set_ylabel(r"$M_{amz}$ (N m)")
        ax.set_title(
            f'model="{model}": max |X_iI - X_iF| = {ours[model]["m_amz_max_difference_nm"]:.2g} N m', fontsize=9
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
        ctx.step()
    axs[-1, 0].set_xlabel("Time (s)")
    fig.suptitle(
        "Fig. 7: z-component of $M_{a/m}$ from the Inverse and Forward Dynamics models, 2° @ 4 Hz", fontsize=10
    )
    files = [ctx.figure("fig7_m_amz.png", fig)]
    worst = max(ours[m]["reactions_relative_difference"] for m in FORMULATIONS)
    drift = {m: free_energy_drift(ctx.params, m) for m in FORMULATIONS}
    identity = worst <= ROUND_OFF
    conserves = drift["consistent"] <= ENERGY_TOLERANCE_J
    amp = ours["consistent"]["m_amz_amplitude_nm"]
    text = (
        f"X_iI = X_iF to {worst:.1e} of the largest reaction in both formulations (the identity holds for any"
        f" formulation: it solves one linear system two ways); a free gimbal's energy drifts"
        f" {drift['consistent']:.1e} J in 2 s with the consistent formulation and {drift['paper']:.3g} J with the"
        f" paper's printed one; M_amz amplitude {amp:.4f} N m on 2° @ 4 Hz (the paper's text gives no number)"
    )
    v = verdict("verified" if identity and conserves else "differs", text)
    rows = [
        [
            m,
            f"{o['m_amz_amplitude_nm']:.5f}",
            f"{o['m_amz_max_difference_nm']:.2e}",
            f"{o['reactions_relative_difference']:.2e}",
            f"{o['qdd_max_difference']:.2e}",
        ]
        for m, o in ours.items()
    ]
    details = (
        "Reference 2° @ 4 Hz on both axes (azimuth sine, elevation cosine), 1 s at 1 kHz, static level base, no"
        " friction, the run's gimbal parameters. The paper gives no number for Fig. 7; its claim is that the two curves"
        " coincide.\n\n"
        + md_table(
            ["model", "M_amz amplitude (N m)", "max |ΔM_amz| (N m)", "max |ΔX| / max |X|", "max |Δq̈| (rad/s²)"], rows
        )
    )
    details += (
        f"\n\nEnergy of a free, frictionless gimbal (tilted base, CoG off the pitch axis) over 2 s: drift"
        f" {drift['consistent']:.2e} J (consistent), {drift['paper']:.3g} J (paper as printed)."
    )
    measured = {"reactions_relative_difference": worst, "energy_drift_j": drift, "m_amz_amplitude_nm": amp}
    o = Outcome({"coincide": True}, ours, v, proto.item_criterion("fig7"), measured, files, details)
    o.headline = (
        "X_iI = X_iF (the curves coincide)",
        ", ".join(
            f"{m}: max ΔM_amz {ours[m]['m_amz_max_difference_nm']:.1e} of {ours[m]['m_amz_amplitude_nm']:.3f} N m"
            for m in ours
        ),
    )
    return o


OPEN_LOOP_CASES = ((5.0, 1.0), (5.0, 5.0))
"""Sec. III-B's open-loop references: (amplitude deg, frequency Hz), azimuth sine, elevation cosine."""


def open_loop(ctx: Context, amp_deg: float, freq_hz: float, duration: float) -> dict[str, Any]:
    """Fig. 9: the ideal inverse dynamics' torques of the reference drive the run's plant open loop
    (through its T2V and motors). Returns the time, reference and response (rad)."""
    ref = sine_ref(amp_deg, freq_hz)
    dt = float(ctx.plant["options"]["control_dt"])
    n = int(round(duration / dt))
    t_cmd = np.arange(n) * dt
    ideal = gg.Params.default().ideal()
    sig = inverse_forward(ideal, ref, t_cmd, "consistent")
    plant = gg.Plant(plant=ctx.plant, seed=ctx.seed)
    plant.reset(sig["state"][0])
    out = plant.run(np.ascontiguousarray(sig["torque"]))
    t = np.asarray(out["t"])
    r = np.stack([gg.reference.evaluate(ref[a], t)[0] for a in AXES], axis=1)
    return {"t": t, "reference": r, "response": np.stack([out["state"][:, 0], out["state"][:, 2]], axis=1)}


def sec3b(ctx: Context) -> Outcome:
    """Sec. III-B / Fig. 9: the open-loop plant cannot catch the reference's magnitude, does not
    oscillate around 0 and takes a different shape."""
    duration, settle = 4.0, 2.0
    ours: dict[str, Any] = {}
    fig, axs = new_figure(len(OPEN_LOOP_CASES), 2, (10.0, 6.0))
    rows = []
    for i, (amp, f) in enumerate(OPEN_LOOP_CASES):
        run = open_loop(ctx, amp, f, duration)
        key = f"{amp:g}deg@{f:g}Hz"
        ours[key] = {}
        for j, axis in enumerate(AXES):
            m = open_loop_shape(run["t"], run["response"][:, j], math.radians(amp), f, settle)
            ours[key][axis] = m
            rows.append(
                [
                    key,
                    axis,
                    f"{m['amplitude_ratio']:.3f}",
                    f"{m['fundamental_ratio']:.3f}",
                    f"{m['mean_offset_deg']:+.3f}",
                    f"{m['distortion']:.3f}",
                ]
            )
            ax = axs[i, j]
            ax.plot(run["t"], deg(run["reference"][:, j]), "k--", lw=1.0, label="reference")
            ax.plot(run["t"], deg(run["response"][:, j]), lw=1.2, label="real plant, open loop")
            ax.set_title(f"{axis}, {amp:g}° @ {f:g} Hz", fontsize=9)
            ax.set_ylabel("Position (deg)")
            ax.grid(alpha=0.3)
        ctx.step()
    for ax in axs[-1]:
        ax.set_xlabel("Time (s)")
    axs[0, 0].legend(fontsize=8, loc="upper right")
    fig.suptitle(
        "Sec. III-B / Fig. 9: ideal-inverse torques of the reference fed open loop to the real plant", fontsize=10
    )
    files = [ctx.figure("sec3b_open_loop.png", fig)]
    short = all(ours[k][a]["amplitude_ratio"] < 0.97 for k in ours for a in AXES)
    offset = {k: max(abs(ours[k][a]["mean_offset_deg"]) for a in AXES) for k in ours}
    shape = {k: max(ours[k][a]["distortion"] for a in AXES) for k in ours}
    ok = short and all(v > 0.5 for v in offset.values()) and all(v > 0.05 for v in shape.values())
    ratios = {k: [ours[k][a]["amplitude_ratio"] for a in AXES] for k in ours}
    summary = "; ".join(
        f"{k}: amplitude ratio {min(ratios[k]):.2f}-{max(ratios[k]):.2f},"
        f" largest offset {offset[k]:.2f} deg, largest distortion {shape[k]:.2f}"
        for k in ours
    )
    if ok:
        v = verdict(
            "reproduced",
            f"every axis falls short of the reference, each case is off zero by more than 0.5 deg and not a sine"
            f" ({summary})",
        )
    else:
        v = verdict("differs", f"not all three observations hold (falls short everywhere: {short}; {summary})")
    details = (
        "Open loop (Fig. 9): the ideal inverse dynamics (Table values, off-diagonals zeroed, CoGs on the axes) of the"
        " reference drive the run's plant through its T2V and motors, from the reference's initial state, for"
        f" {duration:g} s; measured over t >= {settle:g} s. Amplitude ratio = half the peak-to-peak over the reference"
        " amplitude; fundamental = the amplitude of a sine fit at the reference frequency over the reference's;"
        " distortion = RMS of what that fit leaves over the fitted sine's RMS (0 for a sine). The paper reports these"
        " observations in words only.\n\n"
        + md_table(
            ["reference", "axis", "amplitude ratio", "fundamental ratio", "mean offset (deg)", "distortion"], rows
        )
    )
    paper = {"catches_magnitude": False, "oscillates_around_zero": False, "sine_shape": False}
    fig11 = fig11_magnitudes(ctx)
    details += (
        "\n\nFig. 11's torques (data set (1), 10° @ 2 Hz azimuth, open loop; the paper's text gives no number): azimuth"
        f" T_ac peak {fig11['T_ac_peak_nm']:.4f} N m, T_ma peak {fig11['T_ma_peak_nm']:.4f} N m, T_da RMS"
        f" {fig11['T_da_rms_nm']:.4f} N m (peak {fig11['T_da_peak_nm']:.4f})."
    )
    measured = {"shape": ours, "fig11_torques": fig11}
    o = Outcome(paper, ours, v, proto.item_criterion("sec3b"), measured, files, details)
    o.headline = ("falls short of the reference, not around 0°, not a sine", summary)
    return o


def fig11_magnitudes(ctx: Context) -> dict[str, float]:
    """The azimuth torques of Fig. 11 on data set (1) of the identification (open loop): the
    commanded ideal torque T_ac, the second inverse's T_ma and their difference T_da (N m)."""
    from .identification import identification

    result, _ = identification(ctx)
    return dict(result["fig11_magnitudes"])

"""The paper suite's report: markdown tables like Tables II-III (with the paper's figures beside
ours) and PNG plots in the manner of Figs. 15-17 and 20-23, each file written atomically; the
table cells shared with the robustness suite (``_fmt``)."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from gimbal_gym import atomic, metrics
from gimbal_gym import reference as refs

from .paper import in_case_order
from .runners import AXES


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.2f}"


def _fmt(values: list[float | None], digits: int = 3, kind: str = "g") -> str:
    """One table cell: the value of one run, or mean ± (population) standard deviation over the
    runs, ``digits`` significant (``kind="g"``) or decimal (``kind="f"``) digits; runs that
    diverged (``None``) are counted."""
    ok = [v for v in values if v is not None]
    failed = len(values) - len(ok)
    if not ok:
        return "diverged" if failed else "-"
    text = f"{ok[0]:.{digits}{kind}}" if len(ok) == 1 else f"{np.mean(ok):.{digits}{kind}} ± {np.std(ok):.2g}"
    return text + (f" ({failed} diverged)" if failed else "")


def _fmt_bandwidth(rows: list[dict[str, Any]]) -> str:
    """The chirp's bandwidth over the seeds: "not reached" where the gain never fell below
    70.7% (``bandwidth_hz`` null in a run that did not diverge)."""
    diverged = sum(1 for r in rows if r.get("diverged"))
    reached = [r["bandwidth_hz"] for r in rows if not r.get("diverged") and r["bandwidth_hz"] is not None]
    missing = len(rows) - diverged - len(reached)
    if not reached:
        text = "not reached" if missing else ("diverged" if diverged else "-")
    else:
        text = f"{_fmt(list(reached))} Hz" + (f" ({missing} not reached)" if missing else "")
    return text + (f" ({diverged} diverged)" if diverged and (reached or missing) else "")


# The paper's Tables II-III (azimuth, percent decrease wrt. PID: mean tracking / peak error), by
# (case, controller) as this suite names them.
PAPER_TABLES = {(f"set{k}", name): cells for k, row in refs.PAPER_TABLES.items() for name, cells in row.items()}


def paper_comparison(results: dict[str, Any]) -> str:
    """Our azimuth percent decreases beside the paper's Tables II-III."""
    imp = {(r["reference"], r["controller"]): r for r in results["improvement_vs_pid"] if r["axis"] == "azimuth"}
    rows = ["| reference | controller | paper: mean / peak (%) | ours: mean / peak (%) |", "|---|---|---|---|"]
    for (ref, name), (pm, pp) in PAPER_TABLES.items():
        if (ref, name) in imp:
            r = imp[(ref, name)]
            rows.append(
                f"| {ref} | {name} | {pm:.2f} / {pp:.2f} | {_pct(r['mean_abs_error_pct'])} / {_pct(r['peak_error_pct'])} |"
            )
    return "\n".join(rows) if len(rows) > 2 else ""


def header(results: Mapping[str, Any]) -> str:
    """The line above the printed tables: the suite, the regime, the randomization, the
    ``--plant`` file (with its kind) and the seeds."""
    p = results["plant"]
    parts = [f"regime '{results.get('regime', 'tuned')}'", f"randomization '{p['randomization']}'"]
    if p.get("plant_file"):
        parts.append(f"plant file '{p['plant_file']}' ({p.get('plant_file_kind', 'params')} file)")
    n = p["seeds"]
    return f"Benchmark suite '{results['suite']}': " + ", ".join(parts) + f", {n} seed{'' if n == 1 else 's'}:"


def cells_note(results: Mapping[str, Any]) -> str:
    """What a table cell is: one run, or the mean ± standard deviation over the seeds."""
    seeds = results["plant"].get("seed_list", [])
    if len(seeds) == 1:
        return f"cells: one run per controller (seed {seeds[0]})"
    return f"cells: mean ± std (population) over {len(seeds)} seeds (one sampled plant each)"


def markdown_tables(results: dict[str, Any]) -> str:
    """Tables like the paper's, references in the paper's order (set1..set5, pulse, chirp,
    fig17b) and controllers in the given order: errors per reference and controller, the
    reached amplitudes of the sine cases, and the percent decrease (Tables II-III)."""
    rows = results["cases"]
    names = results["controllers"]
    refs_order = in_case_order([r["reference"] for r in rows])
    out = [f"\n{cells_note(results)}"]
    if "pulse" in refs_order:
        out.append(
            "pulse: the peak leaves out each jump until the error first crosses zero "
            f"(at most {metrics.EDGE_WINDOW_MAX_S} s); "
            "the mean covers every sample, the jumps included"
        )

    def sel(ref: str, axis: str, n: str) -> list[dict[str, Any]]:
        return [r for r in rows if r["reference"] == ref and r["axis"] == axis and r["controller"] == n]

    for axis in AXES:
        out.append(f"\n**{axis.capitalize()}: mean absolute / peak tracking error (deg)**\n")
        out.append("| reference | " + " | ".join(names) + " |")
        out.append("|---|" + "---|" * len(names))
        for ref in refs_order:
            cells = []
            for n in names:
                s = sel(ref, axis, n)
                cell = f"{_fmt([r['mean_abs_error_deg'] for r in s])} / {_fmt([r['peak_error_deg'] for r in s])}"
                if ref == "chirp":
                    cell += f" (bw {_fmt_bandwidth(s)})"
                cells.append(cell)
            out.append(f"| {ref} | " + " | ".join(cells) + " |")
    sine_refs = [
        ref
        for ref in refs_order
        if any(r["reference"] == ref and r.get("reached_amplitude_deg") is not None for r in rows)
    ]
    if sine_refs:
        out.append(
            "\n**Reached amplitude: max |response| for t >= 1/f "
            "(deg; reference 5 deg for set1..set5, 1 deg for fig17b)**\n"
        )
        out.append("| reference | axis | " + " | ".join(names) + " |")
        out.append("|---|---|" + "---|" * len(names))
        for ref in sine_refs:
            for axis in AXES:
                out.append(
                    f"| {ref} | {axis} | "
                    + " | ".join(_fmt([r["reached_amplitude_deg"] for r in sel(ref, axis, n)], 3, "f") for n in names)
                    + " |"
                )
    imp = results["improvement_vs_pid"]
    if imp:
        out.append("\n**Percent decrease wrt. PID (positive = better; Tables II-III)**\n")
        out.append("| reference | axis | controller | mean track error (%) | peak error (%) |")
        out.append("|---|---|---|---|---|")
        for r in imp:
            out.append(
                f"| {r['reference']} | {r['axis']} | {r['controller']} | {_pct(r['mean_abs_error_pct'])} | {_pct(r['peak_error_pct'])} |"
            )
    return "\n".join(out)


RESPONSE_PLOTS = (
    ("set1", "Reference Set 1 (5° @ 1 Hz)", "Figs. 16, 21"),
    ("set5", "Reference Set 5 (5° @ 5 Hz)", "Fig. 22"),
    ("pulse", "Tuning pulse (±3°, 2 s, 50%)", "Figs. 15, 20"),
    ("fig17b", "1° @ 5 Hz", "Fig. 17b"),
)


def save_figure(fig: Any, path: str) -> None:
    """Lay out a matplotlib figure and save it as PNG atomically (:mod:`gimbal_gym.atomic`)."""
    fig.tight_layout()
    atomic.save_figure(fig, path)


def _error_limits(ax: Any, results: Mapping[str, Any], ref: str, axis: str, names: Sequence[str], seed: int) -> None:
    """For a reference with jumps: an error axis scaled to the errors outside the jumps' windows
    (the jumps themselves, as large as the jump, are clipped)."""
    peaks = [
        r["peak_error_deg"]
        for r in results["cases"]
        if r["reference"] == ref
        and r["axis"] == axis
        and r["controller"] in names
        and r["seed"] == seed
        and r["peak_error_deg"] is not None
    ]
    if peaks and max(peaks) > 0:
        lim = 1.3 * max(peaks)
        ax.set_ylim(-lim, lim)
        ax.text(0.01, 0.97, "jumps clipped (peak window)", transform=ax.transAxes, va="top", fontsize=7, color="gray")


def _label_column(col: Any, title: str, labels: Sequence[tuple[str, str | None]]) -> None:
    """Title a column of axes, give each its ``(y label, x label or None)`` and a grid."""
    col[0].set_title(title)
    for ax, (ylabel, xlabel) in zip(col, labels, strict=True):
        ax.set_ylabel(ylabel)
        if xlabel is not None:
            ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)


def write_plots(results: dict[str, Any], traces: dict[tuple[str, str, int], dict[str, Any]], out: str) -> list[str]:
    """PNG plots in the manner of Figs. 15-17 and 20-23 (seed ``seed_list[0]``): the responses of
    set1, set5, the pulse and fig17b and the chirp, each axis with its tracking error (reference
    - response, deg) against time below it, and the errors against frequency (Fig. 23)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = results["controllers"]
    s0 = results["plant"].get("seed_list", [0])[0]
    files = []

    def save(fig: Any, name: str) -> None:
        path = os.path.join(out, name)
        save_figure(fig, path)
        files.append(path)

    for ref, title, figs in RESPONSE_PLOTS:
        if any((ref, n, s0) not in traces for n in names):
            continue
        fig, axs = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True)
        tr0 = traces[(ref, names[0], s0)]
        for i, axis in enumerate(AXES):
            axs[0, i].plot(tr0["t"], np.degrees(tr0["reference"][:, i, 0]), "k--", lw=1.5, label="reference")
            for n in names:
                tr = traces[(ref, n, s0)]
                axs[0, i].plot(tr["t"], np.degrees(tr["state"][:, 2 * i]), lw=1.1, label=n)
                axs[1, i].plot(tr["t"], np.degrees(tr["reference"][:, i, 0] - tr["state"][:, 2 * i]), lw=1.0, label=n)
            if ref == "pulse":
                _error_limits(axs[1, i], results, ref, axis, names, s0)
            axs[1, i].axhline(0.0, color="gray", lw=0.6)
            _label_column(
                axs[:, i], f"{axis}", [(f"{axis} (deg)", None), ("error: reference - response (deg)", "time (s)")]
            )
        axs[0, 0].legend(loc="upper right", fontsize=8)
        fig.suptitle(f"{title}: response and tracking error ({figs})")
        save(fig, f"response_{ref}.png")

    rows = [r for r in results["cases"] if r["reference"].startswith("set")]
    if rows:
        fig, axs = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
        for j, axis in enumerate(AXES):
            for n in names:

                def pick(k: int, key: str, axis: str = axis, n: str = n) -> list[float]:
                    return [
                        r[key]
                        for r in rows
                        if r["reference"] == f"set{k}"
                        and r["axis"] == axis
                        and r["controller"] == n
                        and r[key] is not None
                    ]

                f = [k for k in range(1, 6) if pick(k, "mean_abs_error_deg")]
                axs[0, j].plot(f, [np.mean(pick(k, "mean_abs_error_deg")) for k in f], "o-", label=n)
                axs[1, j].plot(f, [np.mean(pick(k, "peak_error_deg")) for k in f], "o-", label=n)
            _label_column(
                axs[:, j],
                f"{axis}",
                [("mean tracking error (deg)", None), ("peak error (deg)", "reference frequency (Hz)")],
            )
        axs[0, 0].legend(fontsize=8)
        fig.suptitle("Errors against frequency, Reference Sets 1-5 (Fig. 23)")
        save(fig, "errors_vs_frequency.png")

    if all(("chirp", n, s0) in traces for n in names):
        fig, axs = plt.subplots(3, 2, figsize=(12, 8.5))
        tr0 = traces[("chirp", names[0], s0)]
        sel = tr0["t"] <= 5.0
        chirp = refs.paper_chirp()
        for i, axis in enumerate(AXES):
            axs[0, i].plot(tr0["t"][sel], np.degrees(tr0["reference"][sel, i, 0]), "k--", lw=1, label="reference")
            for n in names:
                tr = traces[("chirp", n, s0)]
                s = tr["t"] <= 5.0
                axs[0, i].plot(tr["t"][s], np.degrees(tr["state"][s, 2 * i]), lw=0.9, label=n)
                axs[1, i].plot(
                    tr["t"][s], np.degrees(tr["reference"][s, i, 0] - tr["state"][s, 2 * i]), lw=0.9, label=n
                )
                fr = metrics.frequency_response(
                    np.ascontiguousarray(tr["t"]), np.ascontiguousarray(tr["state"][:, 2 * i]), chirp[axis], cycles=1.0
                )
                axs[2, i].plot(fr["freq_hz"], fr["gain"], label=n)
            axs[2, i].axhline(math.sqrt(0.5), color="gray", ls=":", label="70.7%")
            _label_column(
                axs[:, i],
                f"{axis}: chirp 1° 0→20 Hz in 10 s, first 5 s",
                [
                    (f"{axis} (deg)", None),
                    ("error: reference - response (deg)", "time (s)"),
                    ("response / reference", "chirp frequency (Hz)"),
                ],
            )
        axs[0, 0].legend(fontsize=8)
        axs[2, 0].legend(fontsize=8)
        fig.suptitle("Chirp response, tracking error and gain (Fig. 17a)")
        save(fig, "chirp.png")
    return files

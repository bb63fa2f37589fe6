"""Figures of the comparison study (matplotlib, written as PNG by the results pattern)."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .aggregate import stability_limit, stat
from .config import ComparisonConfig

FLOOR_MM = 1e-4  # deviations below this are drawn on it (VCAC γ = 1 holds sets to ~1e-10 mm)
COLORS = {
    "nearest-point": "C0",
    "tunnel": "C1",
    "proxy": "C2",
    "penalty": "C3",
    "admittance": "0.5",
    "vcac-0.3": "C4",
    "vcac-0.7": "C5",
    "vcac-1": "C6",
    "vcac-1-K": "C9",
}


def trajectories(
    series: dict,
    task: str,
    methods: list[str],
    reference: np.ndarray,
    title: str,
    handle: bool = False,
):
    """x₁–x₂ paths of one seed per method over the set (grey).

    Args:
        series: ``<task>/<method>`` (or ``robot/<task>/<method>``) → one seed's downsampled
            series (:func:`~.grid.series`).
        task: The series' task prefix: ``"<task>"``, or ``"robot/<task>"`` with ``handle``.
        methods: The methods to draw (those without data are skipped).
        reference: Points of the set [m], shape (N, ≥ 2), drawn in grey.
        title: The figure's title.
        handle: Also draw the robot's handle (a dark halo; robot-loop series).

    Returns:
        The matplotlib figure.
    """
    ms = [m for m in methods if f"{task}/{m}" in series]
    cols = min(4, len(ms)) or 1
    rows = math.ceil(len(ms) / cols) or 1
    span = np.ptp(reference[:, :2], axis=0)
    aspect = float(span[1] / max(span[0], 1e-9))
    fig, axes = plt.subplots(
        rows, cols, figsize=(3.6 * cols, 3.6 * aspect * rows + 0.8), squeeze=False
    )
    for ax in axes.ravel():
        ax.set_visible(False)
    for ax, m in zip(axes.ravel(), ms, strict=False):
        s = series[f"{task}/{m}"]
        ax.set_visible(True)
        ax.plot(reference[:, 0], reference[:, 1], color="0.75", lw=3, label="set")
        if handle:  # under the reference, as a dark halo (they are within ~2 mm)
            ax.plot(s["grip_1"], s["grip_2"], color="k", lw=2.0, alpha=0.35, label="handle")
        ax.plot(s["theta_1"], s["theta_2"], color=COLORS.get(m, "k"), lw=0.9, label=m)
        ax.set_title(m, fontsize=9)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def crossing(series: dict, methods: list[str], length: float):
    """The path parameter of the path-based methods on the figure-eight (one seed): a jump of
    the closest point at the crossing shows as a vertical step.

    Args:
        series: ``<task>/<method>`` (or ``robot/<task>/<method>``) → one seed's downsampled
            series (:func:`~.grid.series`).
        methods: The methods whose deviation is drawn (and whose s, for the path-based ones).
        length: The figure-eight path's length [m] (the crossing is at L/4 and 3L/4).

    Returns:
        The matplotlib figure.
    """
    ms = [
        m for m in ("nearest-point", "tunnel", "proxy") if f"figure8/{m}" in series and m in methods
    ]
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for m in ms:
        s = series[f"figure8/{m}"]
        key = "info_sigma_1" if "info_sigma_1" in s else "info_s"
        axes[0].plot(s["t"], s[key], color=COLORS[m], lw=0.9, label=m)
    for m in methods:
        if f"figure8/{m}" in series:
            s = series[f"figure8/{m}"]
            axes[1].plot(s["t"], s["deviation_m"] * 1e3, color=COLORS.get(m, "k"), lw=0.8, label=m)
    axes[0].set_ylabel("s on the path [m]")
    axes[0].axhline(length / 4, color="0.6", ls=":", lw=0.8)
    axes[0].axhline(3 * length / 4, color="0.6", ls=":", lw=0.8)
    axes[0].legend(fontsize=7, loc="upper left")
    axes[1].set_ylabel("deviation [mm]")
    axes[1].set_xlabel("t [s]")
    axes[1].legend(fontsize=6, ncol=4)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(
        "figure-eight (one seed): path parameter (dotted: the crossing) and deviation", fontsize=10
    )
    fig.tight_layout()
    return fig


def deviation_effort(cells: dict, tasks: list[str], methods: list[str]):
    """RMS deviation against mean transversal effort per task (mean ± sd over seeds).

    Args:
        cells: The aggregated cells (:func:`~.aggregate.aggregate`).
        tasks: The tasks, one panel each (tasks without cells are skipped).
        methods: The methods to draw (those without data are skipped).

    Returns:
        The matplotlib figure.
    """
    ts = [t for t in tasks if any(f"{t}/{m}" in cells for m in methods)]
    fig, axes = plt.subplots(1, len(ts), figsize=(4.2 * len(ts), 3.8), squeeze=False)
    for ax, t in zip(axes[0], ts, strict=True):
        for m in methods:
            name = f"{t}/{m}"
            if name not in cells:
                continue
            d = cells[name]["stats"]["deviation_rms_m"]
            e = cells[name]["stats"]["effort_transversal_N"]
            y = max(d["mean"] * 1e3, FLOOR_MM)  # drawn at the floor when below it
            ax.errorbar(
                e["mean"],
                y,
                xerr=e["sd"],
                yerr=min(d["sd"] * 1e3, 0.9 * y),
                fmt="o",
                color=COLORS.get(m, "k"),
                label=m,
                ms=5,
                capsize=2,
            )
        ax.set_title(t)
        ax.set_xlabel("transversal effort [N·m]" if t == "bimanual" else "transversal effort [N]")
        ax.set_ylabel("RMS deviation [mm]")
        ax.set_yscale("log")
        ax.axhline(FLOOR_MM, color="0.6", ls=":", lw=0.8)
        ax.grid(alpha=0.3)
    handles = {m: plt.Line2D([], [], marker="o", ls="", color=COLORS.get(m, "k")) for m in methods}
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=len(methods), fontsize=8)
    fig.suptitle(
        f"Deviation vs operator effort (mean ± sd over seeds; dotted: {FLOOR_MM:g} mm, "
        "values below drawn on it)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig


def contact(cells: dict, cfg: ComparisonConfig, methods: list[str]):
    """Transversal speed in the last second of the contact (log) against the wall stiffness:
    a stable contact rests on the rail (noise-driven motion only), an unstable one oscillates
    (a limit cycle bounded by the safety limiter).

    Args:
        cells: The aggregated cells (:func:`~.aggregate.aggregate`).
        cfg: The study's configuration (the contact sweep's integrators, one panel each).
        methods: The methods to draw (those without data are skipped).

    Returns:
        The matplotlib figure.
    """
    integs = list(cfg.contact.integrators)
    fig, axes = plt.subplots(
        1, len(integs), figsize=(5.0 * len(integs) + 1.8, 4.0), squeeze=False, sharey=True
    )
    metric = "transversal_speed_rms_last_s_m_per_s"
    for ax, integ in zip(axes[0], integs, strict=True):
        for m in methods:
            lim = stability_limit(cells, m, integ)
            if not lim["stiffnesses"]:
                continue
            Ks = lim["stiffnesses"]
            v = [stat(cells, f"contact/{m}/{integ}/K={K:g}", metric) * 1e3 for K in Ks]
            ax.plot(Ks, v, marker="o", color=COLORS.get(m, "k"), label=m, ms=4)
            for K, y, f in zip(Ks, v, lim["unstable_fraction"], strict=True):
                if f > 0:
                    ax.plot(K, y, "x", color="k", ms=10, mew=2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall stiffness K [N/m]")
        ax.set_title(f"integrator: {integ} (× = unstable)", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("RMS transversal speed, last second [mm/s]")
    axes[0, -1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle("Stiff contact at 1 kHz: a rigid rail pressed with 15 N", fontsize=10)
    fig.tight_layout()
    return fig


def compute(results: dict):
    """C time per tick (median, worst) per method and task, log scale.

    Args:
        results: ``<task>/<method>`` → timing (:func:`~.timing.time_cell`); without C timing the
            instruction counts are drawn.

    Returns:
        The matplotlib figure.
    """
    tasks = sorted(
        {k.split("/")[0] for k in results}, key=["ellipse", "figure8", "sphere", "bimanual"].index
    )
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.0 * len(tasks), 3.8), squeeze=False)
    for ax, t in zip(axes[0], tasks, strict=True):
        rows = [(k.split("/")[1], v) for k, v in results.items() if k.startswith(t + "/")]
        names = [m for m, _ in rows]
        key = (
            "c_median_ns" if rows and rows[0][1].get("c_median_ns") is not None else "instructions"
        )
        med = [v[key] for _, v in rows]
        worst = [v.get("c_worst_ns", v[key]) if key == "c_median_ns" else v[key] for _, v in rows]
        x = np.arange(len(rows))
        ax.bar(x, worst, color="0.85", label="worst")
        ax.bar(x, med, color=[COLORS.get(m, "k") for m in names], label="median")
        for i, (_, v) in enumerate(rows):
            if "iterations_mean" in v:
                ax.text(
                    i, worst[i] * 1.1, f"{v['iterations_mean']:.1f} it", ha="center", fontsize=7
                )
        ax.set_xticks(x, names, rotation=45, ha="right", fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("ns per tick (C)" if key == "c_median_ns" else "instructions per tick")
        ax.set_title(t)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("Compute per tick of each controller's step (rehabctl bench)", fontsize=10)
    fig.tight_layout()
    return fig


def transparency(cells: dict, cfg: ComparisonConfig, methods: list[str]):
    """The operator's force along and across the motion against the probe's speed, per method.

    Args:
        cells: The aggregated cells (:func:`~.aggregate.aggregate`).
        cfg: The study's configuration (the probe speeds).
        methods: The methods to draw (those without data are skipped).

    Returns:
        The matplotlib figure.
    """
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    vs = list(cfg.transparency_speeds)
    for m in methods:
        tan = [stat(cells, f"transparency/{m}/v={v:g}", "tangential_resistance_N") for v in vs]
        tsd = [
            stat(cells, f"transparency/{m}/v={v:g}", "tangential_resistance_N", "sd") for v in vs
        ]
        nor = [stat(cells, f"transparency/{m}/v={v:g}", "transversal_support_N") for v in vs]
        if not any(math.isfinite(x) for x in tan):
            continue
        axes[0].errorbar(
            vs, tan, yerr=tsd, marker="o", color=COLORS.get(m, "k"), label=m, capsize=2
        )
        axes[1].plot(vs, nor, marker="o", color=COLORS.get(m, "k"), label=m)
    axes[0].set_ylabel("operator force along the motion [N]")
    axes[1].set_ylabel("operator force across the motion [N]")
    for ax in axes:
        ax.set_xlabel("speed of the intent along the ellipse [m/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Transparency along Ω: moving along the ellipse itself", fontsize=10)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- robot loop
#: the robot figure's bars: (cell prefix, metric, label, colour)
ROBOT_BARS = (
    ("", "deviation_rms_m", "reference, virtual loop", "0.75"),
    ("robot/", "deviation_rms_m", "reference, robot loop (the method's)", "C0"),
    ("robot/", "grip_deviation_rms_m", "handle, robot loop (what the patient feels)", "C3"),
    ("robot/", "tracking_error_rms_m", "tracking error (the robot's)", "k"),
)


def robot_split(cells: dict, tasks: list[str], methods: list[str]):
    """Per robot task and method: the RMS deviation of the admittance reference in the
    virtual and in the robot loop, of the robot's handle, and the robot's RMS tracking error
    (log scale; mean ± sd over seeds).

    Args:
        cells: The aggregated cells (:func:`~.aggregate.aggregate`).
        tasks: The robot tasks, one panel each.
        methods: The methods to draw (those without data are skipped).

    Returns:
        The matplotlib figure.
    """
    fig, axes = plt.subplots(len(tasks), 1, figsize=(10, 3.6 * len(tasks)), squeeze=False)
    width = 0.8 / len(ROBOT_BARS)
    for ax, t in zip(axes[:, 0], tasks, strict=True):
        ms = [m for m in methods if f"robot/{t}/{m}" in cells]
        x = np.arange(len(ms))
        for j, (prefix, metric, label, color) in enumerate(ROBOT_BARS):
            mean = np.array([stat(cells, f"{prefix}{t}/{m}", metric) for m in ms]) * 1e3
            sd = np.array([stat(cells, f"{prefix}{t}/{m}", metric, "sd") for m in ms]) * 1e3
            y = np.maximum(np.nan_to_num(mean, nan=FLOOR_MM), FLOOR_MM)
            ax.bar(
                x + (j - 1.5) * width,
                y,
                width,
                yerr=np.minimum(np.nan_to_num(sd), 0.9 * y),
                color=color,
                label=label,
                capsize=1.5,
            )
        ax.set_xticks(x, ms, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("RMS [mm]")
        ax.set_title(t, fontsize=9)
        ax.axhline(FLOOR_MM, color="0.6", ls=":", lw=0.8)
        ax.grid(alpha=0.3, axis="y")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(ROBOT_BARS), fontsize=8)
    fig.suptitle(
        "UR10 in the loop: whose deviation? (mean ± sd over seeds; dotted: "
        f"{FLOOR_MM:g} mm, values below drawn on it)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig


def robot_tracking(series: dict, tasks: list[str], methods: list[str]):
    """The robot's tracking error ‖handle − reference‖ over time, one seed, per task.

    Args:
        series: ``<task>/<method>`` (or ``robot/<task>/<method>``) → one seed's downsampled
            series (:func:`~.grid.series`).
        tasks: The robot tasks, one panel each.
        methods: The methods to draw (those without data are skipped).

    Returns:
        The matplotlib figure.
    """
    fig, axes = plt.subplots(len(tasks), 1, figsize=(10, 2.8 * len(tasks)), squeeze=False)
    for ax, t in zip(axes[:, 0], tasks, strict=True):
        for m in methods:
            s = series.get(f"robot/{t}/{m}")
            if s is None:
                continue
            err = np.sqrt(sum((s[f"grip_{i}"] - s[f"theta_{i}"]) ** 2 for i in (1, 2, 3)))
            ax.plot(s["t"], err * 1e3, color=COLORS.get(m, "k"), lw=0.7, label=m)
        ax.set_ylabel("tracking error [mm]")
        ax.set_title(t, fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7, ncol=4, loc="upper right")
    fig.suptitle(
        "UR10 tracking error of each method's admittance reference (one seed)", fontsize=10
    )
    fig.tight_layout()
    return fig

"""The cobot-fixture figures: paper 002's Fig. 8 (paths), the box plots of Fig. 9–11, Fig. 12, Fig. 13 and the energy balance."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ... import paths
from .claim_checks import _limited_by_safety, _stopped_by_safety
from .config import CobotConfig, TrialSpec


def _channel(path: paths.Path, delta: float, n: int = 1500):
    s, p = path.sample(n)
    t = path.tangent(s)
    nrm = np.cross([0.0, 0.0, 1.0], t)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return p, p + delta * nrm, p - delta * nrm


def _executed_paths(ax, cfg: CobotConfig, results: dict[str, dict], c, d, stops: list[str]):
    """The executed grip paths of the sweep's repetitions at χ = ``c``, δ = ``d`` in one panel
    of :func:`figure8`: solid up to a safety stop, a black × there, dotted after it.

    Args:
        ax: The panel.
        cfg, results: As in :func:`figure8`.
        c: χ [N/m].
        d: δ [m].
        stops: The legend's list of stops; each stop here is appended to it.

    Returns:
        The panel's notes on its stops.
    """
    here = []
    for r in range(cfg.repetitions):
        key = TrialSpec("sweep", c, d, cfg.mass, cfg.damping, 0.0, r, 0).label
        if key not in results:
            continue
        sr = results[key]["series"]
        colour = "C0" if r else "C3"
        t_stop = results[key]["metrics"].get("stopped_at_s")
        k = len(sr["t"]) if t_stop is None else int(np.searchsorted(sr["t"], t_stop))
        ax.plot(sr["x_1"][: k + 1], sr["x_2"][: k + 1], lw=0.5, color=colour, alpha=0.6)
        if t_stop is not None:
            ax.plot(sr["x_1"][k:], sr["x_2"][k:], lw=0.7, ls=":", color=colour)
            kk = min(k, len(sr["t"]) - 1)
            ax.plot(sr["x_1"][kk], sr["x_2"][kk], "x", color="k", ms=7, mew=1.5, zorder=5)
            here.append(f"rep. {r} stopped at {t_stop:.2f} s")
            stops.append(f"χ = {c:g} N/m, δ = {d * 100:g} cm, rep. {r} at {t_stop:.2f} s")
    return here


def _figure8_legend(n: int, stops: list[str]) -> list:
    """The legend of :func:`figure8`.

    Args:
        n: The repetitions (repetition 0 is drawn in C3, the others in C0: none when n = 1).
        stops: The trials the safety layer stopped (their entry, and the dotted line's, only
            if there are any).

    Returns:
        The legend's handles.
    """
    others = "repetition 1" if n == 2 else f"repetitions 1–{n - 1}"
    handles = [
        Line2D([], [], color="C0", lw=0.8, label=f"executed grip path ({others})"),
        Line2D([], [], color="C3", lw=0.8, label="repetition 0"),
        Line2D([], [], color="k", lw=0.8, ls="--", label="reference path φ(s)"),
        Patch(fc="0.92", ec="0.6", lw=0.5, label="channel ‖x̃⊥‖ < δ (in the plane)"),
    ]
    if n <= 1:
        handles = handles[1:]
    if stops:
        handles += [
            Line2D(
                [],
                [],
                color="k",
                marker="x",
                ls="none",
                ms=7,
                mew=1.5,
                label="stopped by the safety layer: " + "; ".join(stops),
            ),
            Line2D(
                [], [], color="0.3", lw=0.8, ls=":", label="after the stop (braked, not guided)"
            ),
        ]
    return handles


def figure8(cfg: CobotConfig, path: paths.Path, results: dict[str, dict]):
    """Executed grip paths per χ, δ. A trial the torque safety layer stopped is drawn solid up
    to the stop, marked there (black ×, named in the panel and the legend) and dotted
    afterwards: after the stop the arm is braked and held, no longer guided by the fixture.

    Args:
        cfg: The configuration.
        path: The taught path (drawn dashed, with its ±δ channel).
        results: Trial label → the trial's summary (:func:`~.measures.summarize`).

    Returns:
        The matplotlib figure.
    """
    nr, nc = len(cfg.deltas), len(cfg.chis)
    fig, axes = plt.subplots(nr, nc, figsize=(4.2 * nc, 2.6 * nr), squeeze=False)
    stops = []
    for i, d in enumerate(cfg.deltas):
        p, lo, hi = _channel(path, d)
        for j, c in enumerate(cfg.chis):
            ax = axes[i, j]
            ax.fill(np.r_[lo[:, 0], hi[::-1, 0]], np.r_[lo[:, 1], hi[::-1, 1]], color="0.92", lw=0)
            ax.plot(lo[:, 0], lo[:, 1], color="0.6", lw=0.5)
            ax.plot(hi[:, 0], hi[:, 1], color="0.6", lw=0.5)
            here = _executed_paths(ax, cfg, results, c, d, stops)
            ax.plot(p[:, 0], p[:, 1], color="k", lw=0.8, ls="--")
            ax.set_aspect("equal")
            ax.set_title(f"χ = {c:g} N/m, δ = {d * 100:g} cm", fontsize=9)
            if here:
                ax.text(
                    0.02,
                    0.02,
                    "× " + "; ".join(here) + " by the safety layer",
                    transform=ax.transAxes,
                    fontsize=6.5,
                    va="bottom",
                    bbox={"fc": "white", "ec": "0.5", "lw": 0.5, "alpha": 0.85},
                )
            ax.tick_params(labelsize=7)
            ax.set_xlabel("x [m]", fontsize=7)
            ax.set_ylabel("y [m]", fontsize=7)
    handles = _figure8_legend(cfg.repetitions, stops)
    fig.suptitle("Executed grip paths in the horizontal plane (cf. paper 002 Fig. 8)")
    fig.tight_layout(rect=(0, 0.07 if stops else 0.04, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=4 if not stops else 3, fontsize=8)
    return fig


def _box_by_chi(ax, cfg, data: dict, ylabel: str, scale: float = 1.0, deltas_line=False):
    width = 0.8 / len(cfg.deltas)
    handles = []
    for k, d in enumerate(cfg.deltas):
        pos = [j + (k - (len(cfg.deltas) - 1) / 2) * width for j in range(len(cfg.chis))]
        vals = [np.asarray(data[(c, d)]) * scale for c in cfg.chis]
        bp = ax.boxplot(
            vals,
            positions=pos,
            widths=width * 0.85,
            patch_artist=True,
            showfliers=False,
            medianprops={"color": "k"},
        )
        for patch in bp["boxes"]:
            patch.set_facecolor(f"C{k}")
            patch.set_alpha(0.7)
        handles.append(bp["boxes"][0])
        if deltas_line:
            ax.axhline(d * scale, color=f"C{k}", ls=":", lw=1)
    ax.set_xticks(range(len(cfg.chis)), [f"χ = {c:g} N/m" for c in cfg.chis])
    ax.set_ylabel(ylabel)
    ax.set_xlabel("barrier stiffness χ (boxes: quartiles, whiskers 1.5 IQR, outliers hidden)")
    ax.grid(alpha=0.3, axis="y")
    labels = [f"δ = {d * 100:g} cm" for d in cfg.deltas]
    if deltas_line:
        handles = [*handles, Line2D([], [], color="0.3", ls=":", lw=1)]
        labels = [*labels, "δ (dotted, per colour)"]
    ax.legend(handles, labels, fontsize=8)


def _gather(cfg, results, key: str, per_trial: str | None = None) -> dict:
    out: dict = {}
    for r in results.values():
        s = r["spec"]
        if s["group"] != "sweep":
            continue
        v = [r["metrics"][per_trial]] if per_trial else list(r["samples"][key])
        out.setdefault((s["chi"], s["delta"]), []).extend(v)
    return out


def figure_box(cfg, results, which: str):
    """Box plots per χ and δ over the sweep's trials (paper 002 Fig. 9–11).

    Args:
        cfg, results: As in :func:`figure8`.
        which: ``"deviation"`` (normal deviation, Fig. 9), ``"normal_force"`` (all samples,
            Fig. 10) or anything else for the peak normal force per trial (Fig. 11).

    Returns:
        The matplotlib figure.
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    if which == "deviation":
        _box_by_chi(ax, cfg, _gather(cfg, results, "normal_deviation"), "‖x̃⊥‖ [mm]", 1e3, True)
        ax.set_title("Deviation from the path in the normal direction (cf. paper 002 Fig. 9)")
    elif which == "normal_force":
        _box_by_chi(ax, cfg, _gather(cfg, results, "normal_force"), "‖F̂⊥‖ [N]")
        ax.set_title("Normal force exchanged, all samples (cf. paper 002 Fig. 10)")
    else:
        _box_by_chi(ax, cfg, _gather(cfg, results, "", "normal_force_peak_N"), "peak ‖F̂⊥‖ [N]")
        ax.set_title("Peak normal force per trial (cf. paper 002 Fig. 11)")
    fig.tight_layout()
    return fig


def _samples(results, group: str, m: float, b: float, fa: float, chi: float, delta: float):
    vals = []
    for r in results.values():
        s = r["spec"]
        if (s["group"], s["mass"], s["damping"], s["f_assist"], s["chi"], s["delta"]) == (
            group,
            m,
            b,
            fa,
            chi,
            delta,
        ):
            vals.extend(r["samples"]["tangential_force"])
    return np.asarray(vals)


def figure12(cfg, results):
    """The tangential user force with the standard and the light proxy (paper 002 Fig. 12).

    Args:
        cfg, results: As in :func:`figure8`.

    Returns:
        The matplotlib figure.
    """
    c, d = cfg.condition_chi, cfg.condition_delta
    std = _samples(results, "sweep", cfg.mass, cfg.damping, 0.0, c, d)
    lt = _samples(results, "light", cfg.light_mass, cfg.light_damping, 0.0, c, d)
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.boxplot([std, lt], showfliers=False, patch_artist=True, medianprops={"color": "k"})
    ax.set_xticks(
        [1, 2],
        [
            f"m = {cfg.mass:g} kg, b = {cfg.damping:g} N·s/m",
            f"m = {cfg.light_mass:g} kg, b = {cfg.light_damping:g} N·s/m",
        ],
    )
    ax.set_ylabel("F∥ = φ′ᵀF̂_h [N]")
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(
        f"Tangential user force (χ = {c:g} N/m, δ = {d:g} m; cf. paper 002 Fig. 12)", fontsize=10
    )
    fig.tight_layout()
    return fig


def figure13(cfg, results):
    """The tangential user force without and with the virtual assist/resist force (paper 002
    Fig. 13).

    Args:
        cfg, results: As in :func:`figure8`.

    Returns:
        The matplotlib figure.
    """
    c, d = cfg.condition_chi, cfg.condition_delta
    groups = [("standard", _samples(results, "sweep", cfg.mass, cfg.damping, 0.0, c, d))]
    for fa in cfg.assist:
        name = f"{'assist' if fa > 0 else 'resist'} {fa:+g} N"
        groups.append((name, _samples(results, "assist", cfg.mass, cfg.damping, fa, c, d)))
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.boxplot(
        [g[1] for g in groups], showfliers=False, patch_artist=True, medianprops={"color": "k"}
    )
    ax.set_xticks(range(1, len(groups) + 1), [g[0] for g in groups])
    for k, (_, v) in enumerate(groups):
        ax.plot(k + 1, np.mean(v), "D", color="C3", ms=5)
    ax.set_ylabel("F∥ [N]  (◆ mean)")
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(
        "Tangential user force with a virtual assist/resist force (cf. paper 002 Fig. 13)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def _balance_panel(ax, results) -> None:
    """The energy balance of one assisted trial (the first trial if none is assisted).

    Args:
        ax: The panel.
        results: As in :func:`figure_passivity`.
    """
    label = next(
        (
            k
            for k, r in results.items()
            if r["spec"]["group"] == "assist" and r["spec"]["f_assist"] > 0
        ),
        next(iter(results)),
    )
    sr = results[label]["series"]
    ax.plot(sr["t"], sr["stored_minus_initial"], label="S(t) − S(0)")
    ax.plot(sr["t"], sr["human_work"], label="∫ẋᵀF_h dt")
    ax.plot(sr["t"], sr["supplied"], label="+ assist, curvature, sensing", ls="--")
    ax.plot(sr["t"], sr["dissipated"], label="dissipated ∫(bṡ² + x̃̇ᵀK_Dx̃̇) dt", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("energy [J]")
    ax.set_title(f"Energy balance of {label}", fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def _printed_eq20_panel(ax, results, labels: list[str], pas: list[dict], stopped: set) -> None:
    """Eq. (20) as printed per trial without assist force (the claim's trials).

    Args:
        ax: The panel.
        results: As in :func:`figure_passivity`.
        labels: The trials' labels, in the order they are plotted.
        pas: The trials' passivity metrics, in the same order.
        stopped: The indices of the trials the torque safety layer stopped (not shown).
    """
    plain_all = [i for i, k in enumerate(labels) if results[k]["spec"]["f_assist"] == 0]
    plain = [i for i in plain_all if i not in stopped]
    ex = np.array([p["printed_worst_excess_J"] for p in pas])
    ax.plot(plain, ex[plain] * 1e6, ".", ms=4, label="trials without assist force (the claim)")
    off = [i for i in plain_all if i in stopped]
    if off:  # outside the claim's y-range: named in the legend
        ax.plot([], [], " ", label=f"{len(off)} trial(s) stopped by the torque layer not shown")
    ax.axhline(0.0, color="k", lw=0.8, ls=":", label="bound (≤ 0)")
    rest = [i for i in range(len(labels)) if i not in set(plain_all)]
    if rest:  # the assist trials inject energy by design; the claim does not cover them
        ax.plot([], [], " ", label=f"{len(rest)} assist/resist trials not shown (not claimed)")
    if plain:
        lo, hi = float(np.min(ex[plain])) * 1e6, max(float(np.max(ex[plain])) * 1e6, 0.0)
        pad = 0.1 * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlabel("trial")
    ax.set_ylabel("max_t [S(t) − S(0) − ∫ẋᵀF_h dt]  [µJ]")
    ax.set_title("Eq. (20) as printed, per trial (≤ 0 holds)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def _residual_panel(ax, pas: list[dict], stopped: set, limited: set) -> None:
    """Per trial, the balance residual with every term accounted and its first-order bound.

    Args:
        ax: The panel.
        pas: As in :func:`_printed_eq20_panel`.
        stopped: As in :func:`_printed_eq20_panel` (marked ×).
        limited: The indices of the torque-limited trials that were not stopped (marked ▲).
    """
    res = np.array([max(p["max_abs_residual_J"], 1e-12) for p in pas])
    kept = [i for i in range(len(pas)) if i not in stopped | limited]
    ax.semilogy(kept, res[kept], ".", ms=4, label="|residual|")
    if limited:
        idx = sorted(limited)
        ax.semilogy(idx, res[idx], "^", ms=4, color="C1", label="|residual|, torque-limited trial")
    if stopped:
        idx = sorted(stopped)
        ax.semilogy(idx, res[idx], "x", ms=5, color="0.5", label="|residual|, stopped trial")
    ax.semilogy(
        [max(p["residual_bound_J"] + p.get("limiter_work_abs_J", 0.0), 1e-12) for p in pas],
        "_",
        ms=6,
        color="C3",
        label="bound (Δt/2)·TV(P) (+ the torque limiter's work)",
    )
    ax.set_xlabel("trial")
    ax.set_ylabel("energy [J]")
    ax.set_title("Balance with every term accounted: residual vs first-order bound", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)


def figure_passivity(cfg, results):
    """Left: the energy balance of one assisted trial. Middle: per trial, eq. (20) as printed
    (max over t of S(t) − S(0) − ∫ẋᵀF_h dt, ≤ 0 holds). Right: per trial, the balance residual
    with every term accounted and its first-order bound (Δt/2)·TV(P).

    Args:
        cfg, results: As in :func:`figure8`.

    Returns:
        The matplotlib figure.
    """
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    _balance_panel(axes[0], results)
    labels = list(results)
    pas = [results[k]["metrics"]["passivity"] for k in labels]
    # trials the torque safety layer stopped (left out of both claims) or limited (the
    # balance is of the controller's command: counted apart), marked as such
    stopped = {i for i, k in enumerate(labels) if _stopped_by_safety(results[k])}
    limited = {i for i, k in enumerate(labels) if _limited_by_safety(results[k])} - stopped
    _printed_eq20_panel(axes[1], results, labels, pas, stopped)
    _residual_panel(axes[2], pas, stopped, limited)
    fig.tight_layout()
    return fig

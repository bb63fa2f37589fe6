"""The vcac-ellipse figures: paper 000's Fig. 4 (transversal deviation) and Fig. 5 (trajectories)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from ... import constraints
from ...control import VirtualConstraintController
from ...sim.virtual import Trace
from .config import EllipseConfig


def figure4(traces: dict[float, Trace], cfg: EllipseConfig):
    """Transversal states h₁, h₂ and the transversal operator force per γ (paper 000 Fig. 4).

    Args:
        traces: γ → the trial's trace, one column each.
        cfg: The configuration (the settle time is shaded).

    Returns:
        The matplotlib figure.
    """
    gs = list(traces)
    fig, axes = plt.subplots(3, len(gs), figsize=(3.6 * len(gs), 7.5), sharex=True, squeeze=False)
    for j, g in enumerate(gs):
        tr = traces[g]
        axes[0, j].plot(tr.t, tr.h[:, 0], color="C0")
        axes[1, j].plot(tr.t, tr.h[:, 1] * 1e3, color="C0")
        axes[2, j].plot(tr.t, tr.transversal_force[:, 0], label="row 1 (ellipse)", color="C1")
        axes[2, j].plot(tr.t, tr.transversal_force[:, 1], label="row 2 (plane)", color="C2", lw=0.8)
        axes[0, j].set_title(f"γ = {g:g}")
        axes[2, j].set_xlabel("t [s]")
        for i in range(3):
            axes[i, j].grid(alpha=0.3)
            axes[i, j].axvspan(0, cfg.settle, color="0.9", zorder=0)
    axes[0, 0].set_ylabel("h₁ [-]")
    axes[1, 0].set_ylabel("h₂ = x₃ [mm]")
    axes[2, 0].set_ylabel("N(x)τ [N]")
    band = Patch(color="0.9", label=f"t < {cfg.settle:g} s: not in the statistics")
    handles, _ = axes[2, 0].get_legend_handles_labels()
    axes[2, 0].legend(handles=[*handles, band], fontsize=7)
    fig.suptitle("Transversal states and transversal operator force (cf. paper 000 Fig. 4)")
    fig.tight_layout()
    return fig


def figure5(
    traces: dict[float, Trace],
    cfg: EllipseConfig,
    ctrl: VirtualConstraintController,
    ee: dict[float, np.ndarray] | None = None,
):
    """Trajectories over the constraint and target ellipses per γ, with the restoring and the
    operator's transversal force as arrows (paper 000 Fig. 5).

    Args:
        traces: γ → the trial's trace, one column each.
        cfg: The configuration (the ellipses, settle time and dt).
        ctrl: The controller (unused).
        ee: γ → the robot's grip positions [m], shape (steps, ≥ 2), drawn dashed; None for the
            virtual trials.

    Returns:
        The matplotlib figure.
    """
    gs = list(traces)
    con = constraints.Ellipse(cfg.center, cfg.constraint_axes)
    tgt = constraints.Ellipse(cfg.center, cfg.target_axes)
    fig, axes = plt.subplots(1, len(gs), figsize=(3.6 * len(gs), 4.2), squeeze=False)
    scale = 0.004  # m per N for the arrows
    for j, g in enumerate(gs):
        ax, tr = axes[0, j], traces[g]
        ax.plot(*con.points(400)[:, :2].T, color="red", lw=1.5, label="constraint")
        ax.plot(*tgt.points(400)[:, :2].T, color="green", lw=1.5, label="target")
        ax.plot(tr.theta[:, 0], tr.theta[:, 1], color="C0", lw=1.0, label="trajectory")
        if ee is not None:
            ax.plot(ee[g][:, 0], ee[g][:, 1], color="0.4", lw=0.7, ls="--", label="robot grip")
        idx = np.arange(int(cfg.settle / cfg.dt), len(tr.t), int(0.75 / cfg.dt))
        p = tr.theta[idx]
        J = np.array([con.jacobian(x)[0, :2] for x in p])
        nrm = J / np.maximum(np.linalg.norm(J, axis=1, keepdims=True), 1e-12)
        ntau = nrm * tr.transversal_force[idx, :1]
        r = tr.restoring[idx, :2]
        arrows = {"angles": "xy", "scale_units": "xy", "scale": 1, "width": 0.006}
        for vec, color, label in (
            (r, "red", "restoring force A#(v − L_f²h)"),
            (ntau, "orange", "operator's transversal force"),
        ):
            ax.quiver(
                p[:, 0],
                p[:, 1],
                vec[:, 0] * scale,
                vec[:, 1] * scale,
                color=color,
                label=label,
                **arrows,
            )
        ax.set_aspect("equal")
        ax.set_title(f"γ = {g:g}")
        ax.set_xlabel("x₁ [m]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("x₂ [m]")
    handles, labels = axes[0, -1].get_legend_handles_labels()
    fig.suptitle(f"Trajectories; arrows {scale * 1e3:g} mm/N (cf. paper 000 Fig. 5)")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)
    return fig

"""The report's two figures (:mod:`.report`): ``questionnaire.png``, one panel per
questionnaire item, and ``objective.png``, one panel per objective measure — a box plot per
condition in the protocol's order with every participant's value on it."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..sessions.text import counted
from .analysis import StudyData, Variable
from .protocol import SYMBOLS


def _ticks(data: StudyData) -> tuple[list[str], str]:
    """Tick labels (condition id over its parameter values) and the axis caption naming the
    parameters, for compact axes with many conditions."""
    conds = data.protocol.conditions
    keys = list(conds[0].params)
    if not keys or any(list(c.params) != keys for c in conds):
        return [c.id for c in conds], "condition (see the table)"
    ticks = ["\n".join([c.id, *(f"{c.params[k]:g}" for k in keys)]) for c in conds]
    names = [f"{SYMBOLS.get(k, (k, ''))[0]} [{SYMBOLS.get(k, (k, '?'))[1]}]" for k in keys]
    return ticks, "condition: " + ", ".join(names)


def _boxes(ax, mat: np.ndarray, ticks: tuple, scale: float, rng: np.random.Generator):
    labels, caption = ticks
    data = [col[np.isfinite(col)] * scale for col in mat.T]
    pos = np.arange(1, len(labels) + 1)
    keep = [i for i, d in enumerate(data) if len(d)]
    if keep:
        ax.boxplot(
            [data[i] for i in keep],
            positions=pos[keep],
            widths=0.55,
            whis=1.5,
            showfliers=False,
            medianprops={"color": "C3", "linewidth": 2},
            boxprops={"color": "0.25"},
            whiskerprops={"color": "0.25"},
            capprops={"color": "0.25"},
        )
    for i, d in enumerate(data):
        ax.scatter(
            pos[i] + rng.uniform(-0.17, 0.17, len(d)),
            d,
            s=12,
            color="C0",
            alpha=0.6,
            zorder=3,
            linewidths=0,
        )
    ax.set_xticks(pos, labels, fontsize=7)
    ax.set_xlabel(caption, fontsize=7)
    ax.set_xlim(0.4, len(labels) + 0.6)
    ax.grid(axis="y", alpha=0.3)


def _save(fig, axes: np.ndarray, n: int, title: str, path: Path, dpi: int) -> None:
    """Hide the panels after the first ``n``, title the figure, write it to ``path``, close it."""
    ncols = axes.shape[1]
    for k in range(n, axes.size):
        axes[k // ncols][k % ncols].set_visible(False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def questionnaire_figure(data: StudyData, path: Path) -> None:
    """One panel per item (module doc).

    Args:
        data: the study (:func:`~rehabctl.study.analysis.collect`).
        path: the image file to write.
    """
    q = data.protocol.questionnaire
    items = list(q.items)
    n = len(items)
    ncols = n if n <= 3 else (2 if n == 4 else 3)
    nrows = math.ceil(n / ncols)
    labels = _ticks(data)
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(3.3 * ncols + 0.8, 3.0 * nrows + 0.9), squeeze=False
    )
    rng = np.random.default_rng(0)  # jitter of the dots only
    sc = q.scale
    pad = 0.5 * sc.step
    for k, it in enumerate(items):
        ax = axes[k // ncols][k % ncols]
        _boxes(ax, data.matrix(it.key), labels, 1.0, rng)
        ax.set_title(it.label, fontsize=10, fontweight="bold")
        ax.set_ylim(sc.low - pad, sc.high + pad)
        ticks = sc.values() if sc.points <= 11 else np.linspace(sc.low, sc.high, 6)
        ax.set_yticks(ticks)
        ax.set_ylabel(f"{sc.low:g} = {it.anchors[0]}, {sc.high:g} = {it.anchors[1]}", fontsize=8)
    n_part = len(data.participants)
    who = (
        f"{counted(n_part, 'virtual participant')} (a test device, not data)"
        if data.all_virtual()
        else counted(n_part, "participant")
    )
    title = (
        f"{data.protocol.title}\n{who}; box: quartiles, red: median, "
        "whiskers: 1.5 IQR, dots: each rating"
    )
    _save(fig, axes, n, title, path, dpi=120)


def objective_figure(data: StudyData, variables: list[Variable], path: Path) -> None:
    """One panel per objective measure: each participant's median per condition.

    Args:
        data: the study (:func:`~rehabctl.study.analysis.collect`).
        variables: the measures to plot (four panels a row).
        path: the image file to write.
    """
    n = len(variables)
    ncols = 4
    nrows = math.ceil(n / ncols)
    labels = _ticks(data)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 3.0 * nrows + 0.6), squeeze=False)
    rng = np.random.default_rng(0)
    for k, v in enumerate(variables):
        ax = axes[k // ncols][k % ncols]
        _boxes(ax, data.matrix(v.key), labels, v.scale, rng)
        ax.set_title(v.label, fontsize=9)
    title = (
        f"{data.protocol.title}: objective measures (each dot a participant's median over the "
        "condition's repetitions)"
    )
    _save(fig, axes, n, title, path, dpi=110)

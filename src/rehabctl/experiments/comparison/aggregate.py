"""From per-trial metrics to per-cell statistics (mean, sd, min, max over seeds)."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from .grid import TrialKey


def cell_name(key: dict | TrialKey) -> str:
    """The cell's name: ``[robot/]<task>/<method>[/<integrator>/K=<K>][/v=<speed>]``.

    Args:
        key: A :class:`TrialKey` or its dict (``asdict``); the seed is ignored.

    Returns:
        The name, e.g. ``"contact/vcac-1/rk4/K=10000"``.
    """
    k = key if isinstance(key, dict) else key.__dict__
    parts = [k["task"], k["method"]]
    if k["task"] == "contact":
        parts += [k["integrator"], f"K={k['stiffness']:g}"]
    if k.get("speed") is not None:
        parts.append(f"v={k['speed']:g}")
    if k.get("loop", "virtual") == "robot":
        parts.insert(0, "robot")  # the UR10 in the loop: "robot/<task>/<method>"
    return "/".join(parts)


def aggregate(results: list[dict]) -> dict[str, dict]:
    """The per-trial results grouped by cell, with statistics over the seeds.

    Non-finite values are left out of mean, sd, min and max (sd is 0 with one finite value);
    the ``unstable`` flag becomes ``unstable_fraction``; the safety layer's event counts are
    summed.

    Args:
        results: Trial results of :func:`~rehabctl.experiments.comparison.grid.run_trial`
            (``{"key": ..., "metrics": ...}``).

    Returns:
        cell name → {"key": ..., "seeds": [...], "stats": {metric: {mean, sd, min, max}},
        "per_seed": {metric: [...]}, "safety_kinds": ..., "per_seed_safety_kinds": [...]} for
        every numeric metric.
    """
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in results:
        groups[cell_name(r["key"])].append(r)
    out: dict[str, dict] = {}
    for name, rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r["key"]["seed"])
        stats, per_seed = {}, {}
        for metric, v0 in rs[0]["metrics"].items():
            if isinstance(v0, bool) or not isinstance(v0, int | float):
                continue
            vals = np.array([float(r["metrics"][metric]) for r in rs])
            per_seed[metric] = vals.tolist()
            finite = vals[np.isfinite(vals)]
            stats[metric] = {
                "mean": float(np.mean(finite)) if len(finite) else math.nan,
                "sd": float(np.std(finite, ddof=1)) if len(finite) > 1 else 0.0,
                "min": float(np.min(finite)) if len(finite) else math.nan,
                "max": float(np.max(finite)) if len(finite) else math.nan,
            }
        if "unstable" in rs[0]["metrics"]:
            flags = [bool(r["metrics"]["unstable"]) for r in rs]
            per_seed["unstable"] = [float(f) for f in flags]
            stats["unstable_fraction"] = {
                "mean": float(np.mean(flags)),
                "sd": 0.0,
                "min": float(min(flags)),
                "max": float(max(flags)),
            }
        kinds: dict[str, int] = defaultdict(int)
        for r in rs:
            for k, c in r["metrics"].get("safety_kinds", {}).items():
                kinds[k] += int(c)
        out[name] = {
            "key": {k: v for k, v in rs[0]["key"].items() if k != "seed"},
            "seeds": [r["key"]["seed"] for r in rs],
            "stats": stats,
            "per_seed": per_seed,
            "safety_kinds": dict(kinds),
            "per_seed_safety_kinds": [
                {k: int(c) for k, c in r["metrics"].get("safety_kinds", {}).items()} for r in rs
            ],
        }
    return out


def seed_cells(cells: dict[str, dict], seed: int) -> dict[str, dict]:
    """The cells of one seed alone, in the form of :func:`aggregate` (each statistic is that
    seed's value, sd 0), so that every claim can be evaluated on each seed by itself.

    Args:
        cells: The output of :func:`aggregate`.
        seed: The seed to keep.

    Returns:
        The cells that have that seed; a cell without it is left out.
    """
    out: dict[str, dict] = {}
    for name, c in cells.items():
        if seed not in c["seeds"]:
            continue
        i = c["seeds"].index(seed)
        one = {m: [v[i]] for m, v in c["per_seed"].items()}
        stats = {}
        for m, (v,) in one.items():
            f = float(v)
            stats[m] = {"mean": f, "sd": 0.0, "min": f, "max": f}
        if "unstable" in one:
            stats["unstable_fraction"] = stats.pop("unstable")
        kinds = c.get("per_seed_safety_kinds")
        out[name] = {
            "key": c["key"],
            "seeds": [seed],
            "stats": stats,
            "per_seed": one,
            "safety_kinds": dict(kinds[i]) if kinds else dict(c.get("safety_kinds", {})),
            "per_seed_safety_kinds": [dict(kinds[i])] if kinds else [],
        }
    return out


def stat(cells: dict, name: str, metric: str, what: str = "mean") -> float:
    """One statistic of one cell.

    Args:
        cells: The output of :func:`aggregate`.
        name: The cell name (:func:`cell_name`).
        metric: The metric's name.
        what: ``"mean"``, ``"sd"``, ``"min"`` or ``"max"``.

    Returns:
        The value; nan when the cell or the metric is missing.
    """
    c = cells.get(name)
    if c is None or metric not in c["stats"]:
        return math.nan
    return c["stats"][metric][what]


def stability_limit(cells: dict, method: str, integrator: str) -> dict:
    """The contact sweep for one method and integrator: the largest K at which every seed was
    stable below the first K where any seed was unstable, and that first unstable K.

    Args:
        cells: The output of :func:`aggregate`.
        method: The method's name.
        integrator: The integrator's name (``cfg.contact.integrators``).

    Returns:
        {"stiffnesses": swept K [N/m], "unstable_fraction": per K,
        "largest_stable_N_per_m": K or None, "first_unstable_N_per_m": K or None}.
    """
    rows = sorted(
        (c["key"]["stiffness"], c["stats"]["unstable_fraction"]["mean"])
        for c in cells.values()
        if c["key"]["task"] == "contact"
        and c["key"]["method"] == method
        and c["key"]["integrator"] == integrator
    )
    stable_max, first_unstable = None, None
    for K, frac in rows:
        if frac > 0:
            first_unstable = K
            break
        stable_max = K
    return {
        "stiffnesses": [k for k, _ in rows],
        "unstable_fraction": [f for _, f in rows],
        "largest_stable_N_per_m": stable_max,
        "first_unstable_N_per_m": first_unstable,
    }

"""What ``rehabctl placement map`` and ``placement optimise`` print and write: the maps' table;
the placement's result file with the placement re-computed by IK, the figure, the table per
orientation and the summary lines."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from rich.table import Table

from .maps import PayloadMap
from .objective import PlacementResult
from .optimise import evaluate_path


def write_placement(
    robot, res: PlacementResult, maps: dict[str, PayloadMap], points, index: str, out: Path
) -> dict[str, Any]:
    """Write ``placement.json`` and ``placement.png`` of a search into ``out``.

    Args:
        robot: The robot the maps are of (for the IK re-computation at the best placement).
        res: The search's result.
        maps: The payload maps searched, by orientation.
        points: The exercise path's points [m], (N, 3).
        index: The index searched ("payload", "payload-eq3" or "manipulability").
        out: The folder (created if missing).

    Returns:
        The result as written: :meth:`PlacementResult.as_dict` plus ``recomputed_pi``, π of
        the best placement re-computed by IK at every point (when there is a best one).
    """
    from .figures import figure_placement

    out.mkdir(parents=True, exist_ok=True)
    data = res.as_dict()
    if res.best is not None:
        ev = evaluate_path(
            robot,
            res.best.apply(points, res.centroid),
            maps[res.best.orientation].rotation,
            pmap=maps[res.best.orientation],
        )
        data["recomputed_pi"] = ev.pi(index)
    (out / "placement.json").write_text(json.dumps(data, indent=2) + "\n")
    figure_placement(res, maps, points, index=index).savefig(
        out / "placement.png", dpi=130, bbox_inches="tight"
    )
    return data


def placement_table(res: PlacementResult, title: str) -> Table:
    """The best placement per orientation: π of the optimiser and of the grid, the shift, the
    rotation and whether the optimiser reached the grid's value.

    Args:
        res: The search's result.
        title: The table's title.

    Returns:
        A rich table.
    """
    table = Table(title=title)
    for col in ("orientation", "π optimiser", "π grid", "Δx [m]", "Δy [m]", "ψ [°]", "≥ grid"):
        table.add_column(col, justify="left" if col == "orientation" else "right")
    for o, r in res.per_orientation.items():
        b = r.best
        table.add_row(
            o,
            "—" if r.pi is None else f"{r.pi:.3f}",
            "—" if r.grid_pi is None else f"{r.grid_pi:.3f}",
            *(
                ("—",) * 3
                if b is None
                else (f"{b.dx:+.3f}", f"{b.dy:+.3f}", f"{math.degrees(b.psi):+.1f}")
            ),
            "yes" if r.beats_grid else "[red]no[/]",
        )
    return table


def summary_lines(res: PlacementResult, data: dict[str, Any]) -> list[str]:
    """The best placement with its re-computed π and the runner-ups (rich markup).

    Args:
        res: The search's result.
        data: What :func:`write_placement` wrote.

    Returns:
        One line per item.
    """
    if res.best is None:
        return ["[red]no feasible placement[/]"]
    lines = [
        f"π_opt = {res.pi_opt:.3f} ({res.best.orientation}); re-computed by IK at "
        f"every point: {data.get('recomputed_pi')}"
    ]
    for p, v in res.runner_ups:
        lines.append(
            f"  runner-up {p.orientation}: Δ=({p.dx:+.3f}, {p.dy:+.3f}) m, "
            f"ψ={math.degrees(p.psi):+.1f}°, π={v:.3f}"
        )
    return lines


def maps_table(maps: dict[str, PayloadMap], title: str) -> Table:
    """Per map: the points reached, at a limit, unreachable and beyond reach, the largest and the
    median F_z,max and the time it took.

    Args:
        maps: Payload maps by orientation.
        title: The table's title.

    Returns:
        A rich table.
    """
    table = Table(title=title)
    for col in (
        "orientation",
        "reached",
        "at limit",
        "unreachable",
        "beyond reach",
        "max F_z [N]",
        "median F_z [N]",
        "seconds",
    ):
        table.add_column(col, justify="left" if col == "orientation" else "right")
    for o, m in maps.items():
        s = m.summary()
        table.add_row(
            o,
            str(s["ok"]),
            str(s["at_limit"]),
            str(s["unreachable"]),
            str(s["beyond_reach"]),
            f"{s.get('fz_down_max_N', float('nan')):.1f}",
            f"{s.get('fz_down_median_N', float('nan')):.1f}",
            f"{s['seconds']:.1f}",
        )
    return table

"""What the comparison's claims share: the own-check source, number formatting, the switching and crossing checks."""

from __future__ import annotations

import math

from ...results import Claim, Source
from ..aggregate import stat

OWN = Source.own("the comparison study")


DEVIATION_LIMIT = 1e-3  # m: "held" at γ = 1 (the operator pushes with up to 60 N)


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def _fmt(x: float, unit: str = "", scale: float = 1.0, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x * scale:.{digits}g}{unit}"


#: the tasks of the virtual-loop claims, in the order of the tables
BASE_TASKS = ("ellipse", "figure8", "sphere", "bimanual")


def _worst_deviation_metric(task: str) -> str:
    # the relative pose: away from joint-limit contacts, as paper 000 Fig. 8
    return "deviation_free_max_m" if task == "bimanual" else "deviation_max_m"


#: what a change of each regime flag means (the reason a switching claim fails)
REGIME_MEANING = {
    "outside": "the tunnel's wall crossed",
    "barrier_saturated": "the band barrier saturated",
    "breached": "the band breached",
    "masked_rows": "rows of h masked (eq. 26–27: a virtual joint bound reached)",
    "saturated": "the force bound ‖u − τ‖ reached",
}


def _switch_reason(cells: dict, prefix: str, vc: dict[str, float]) -> str:
    """Why VCAC switched: per task with changes, which regime flags changed how often (worst
    seed), and the ticks at a virtual bound."""
    parts = []
    for t, v in vc.items():
        if not (math.isfinite(v) and v > 0):
            continue
        name = f"{prefix}{t}/vcac-1"
        flags = [
            f"{REGIME_MEANING.get(k, k)} ×{n:g}"
            for k in REGIME_MEANING
            if math.isfinite(n := stat(cells, name, f"regime_changes_{k}", "max")) and n > 0
        ]
        at = stat(cells, name, "bound_ticks", "max")
        parts.append(
            f"{t}: "
            + (", ".join(flags) or "a regime flag changed")
            + (f" (up to {at:g} ticks at a virtual bound in a trial)" if _finite(at) and at else "")
        )
    return "VCAC changes regime on " + "; ".join(parts) if parts else ""


def _switching(cells: dict, tasks: list[str], prefix: str) -> tuple[dict, list[str], str, str]:
    """(VCAC's worst regime changes per task, the baselines' summary, why not evaluated,
    why it fails) for the switching claims on the cells under ``prefix``."""
    vc = {t: stat(cells, f"{prefix}{t}/vcac-1", "regime_changes", "max") for t in tasks}
    others = []
    for m in ("tunnel", "proxy", "nearest-point", "penalty"):
        tot = [stat(cells, f"{prefix}{t}/{m}", "regime_changes", "max") for t in tasks]
        tot = [v for v in tot if math.isfinite(v)]
        if tot:
            others.append(f"{m} up to {max(tot):g}")
    bad = [t for t, v in vc.items() if not math.isfinite(v)]
    why = (
        "no task in the configuration"
        if not tasks
        else "no regime count of VCAC (γ = 1) on " + ", ".join(bad)
        if bad
        else ""
    )
    return vc, others, why, _switch_reason(cells, prefix, vc)


def _switching_claim(
    cells: dict, tasks: list[str], prefix: str, key: str, statement: str, bound: str
) -> Claim:
    """VCAC's force law changes no regime on the tasks' cells under ``prefix``."""
    vc, others, why, reason = _switching(cells, tasks, prefix)
    fig = max(vc.values()) if vc and not why else None
    return Claim(
        key,
        statement,
        fig == 0,
        "regime changes per trial, worst seed: VCAC "
        + ", ".join(f"{t} {_fmt(v, '', 1, 3)}" for t, v in vc.items())
        + "; "
        + ", ".join(others)
        + (f". Fails: {reason}" if reason else ""),
        Source.paper("000", "Table II"),
        fig,
        "changes",
        bound,
        why,
    )


def _crossing(cells: dict, prefix: str, key: str, text: str, source: Source) -> Claim:
    """The proxy keeps its branch at the figure-eight's crossing (cells under ``prefix``)."""
    if f"{prefix}figure8/proxy" not in cells:
        why = "no proxy trial on the figure-eight" + (" with the robot" if prefix else "")
        return Claim(key, text, False, why, source, why_not=why)
    jumps = {
        m: stat(cells, f"{prefix}figure8/{m}", "branch_jumps", "mean")
        for m in ("proxy", "nearest-point", "tunnel")
    }
    return Claim(
        key,
        text,
        jumps["proxy"] == 0,
        ", ".join(f"{m}: {_fmt(v, '', 1, 3)} jumps per trial" for m, v in jumps.items()),
        source,
        jumps["proxy"],
        "jumps per trial",
        "= 0",
        "" if math.isfinite(jumps["proxy"]) else "the proxy's branch jumps are NaN",
    )

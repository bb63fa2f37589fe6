"""The quantitative Table II (Markdown and CSV) and the per-task tables of the report.

Every cell is a mean over the seeds with its spread (± one standard deviation), or a stated
extreme ("max" = the worst seed); "n/a" marks a method that cannot express the task, with the
reason in the notes.
"""

from __future__ import annotations

import csv
import io
import math

from .aggregate import stability_limit, stat
from .config import FAMILY, ComparisonConfig

MAIN_TASKS = ("ellipse", "figure8", "sphere", "bimanual")
TASK_LABEL = {
    "ellipse": "ellipse",
    "figure8": "figure-8",
    "sphere": "sphere",
    "bimanual": "bimanual",
    "contact": "contact",
}


def pm(mean: float, sd: float, scale: float = 1.0, digits: int = 3) -> str:
    """``"mean ± sd"`` for a table cell.

    Args:
        mean: The mean.
        sd: The standard deviation.
        scale: Factor applied to both (e.g. 1e3 for m → mm).
        digits: Significant digits of the mean (the sd gets 2).

    Returns:
        The text, or ``"n/a"`` for a non-finite mean.
    """
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean * scale:.{digits}g} ± {sd * scale:.2g}"


def _cell(cells, name, metric, scale=1.0, digits=3) -> str:
    c = cells.get(name)
    if c is None or metric not in c["stats"]:
        return "n/a"
    s = c["stats"][metric]
    return pm(s["mean"], s["sd"], scale, digits)


def _limit(cells, method, integ) -> str:
    lim = stability_limit(cells, method, integ)
    if not lim["stiffnesses"]:
        return "n/a"
    if lim["first_unstable_N_per_m"] is None:
        return f"≥ {max(lim['stiffnesses']):.0e}"
    s = lim["largest_stable_N_per_m"]
    return f"{s:.0e}" if s is not None else f"< {min(lim['stiffnesses']):.0e}"


def table_rows(cells: dict, compute: dict, cfg: ComparisonConfig) -> tuple[list[str], list[list]]:
    """(header, rows) of the quantitative Table II: per method, generalizability (the tasks
    it expresses and its deviation on each), switching (force rate, regime changes, branch
    jumps), stiff-contact stability, computation.

    Args:
        cells: The aggregated cells (:func:`~rehabctl.experiments.comparison.aggregate.aggregate`).
        compute: ``<task>/<method>`` → the timing of that controller (:mod:`.timing`: ``c_median_ns``,
            ``c_p99_ns``, ``c_worst_ns``, ``instructions``, iterations).
        cfg: The study's configuration (methods, tasks, sweeps).

    Returns:
        The column labels and one row of cell texts per method.
    """
    methods = list(cfg.methods)
    header = [
        "method",
        "family (Table II row)",
        "tasks expressed",
        *[f"RMS deviation {TASK_LABEL[t]} [mm]" for t in MAIN_TASKS if t in cfg.tasks],
        "max force rate, ellipse [N/s]",
        "regime changes per trial, ellipse + figure-8",
        "branch jumps per trial, figure-8",
        *[f"largest stable wall K [N/m], {i}" for i in cfg.contact.integrators]
        * ("contact" in cfg.tasks),
        "ns per tick, ellipse: median / p99 (worst)",
        "iterations per tick: mean (max)",
    ]
    rows = []
    expressible = [t for t in (*MAIN_TASKS, "contact") if t in cfg.tasks]
    for m in methods:
        expressed = [
            t
            for t in expressible
            if any(c["key"]["task"] == t and c["key"]["method"] == m for c in cells.values())
        ]
        row = [m, FAMILY.get(m, m), f"{len(expressed)}/{len(expressible)}"]
        for t in MAIN_TASKS:
            if t in cfg.tasks:
                row.append(_cell(cells, f"{t}/{m}", "deviation_rms_m", 1e3))
        row.append(_cell(cells, f"ellipse/{m}", "force_rate_max_N_per_s"))
        rc = [stat(cells, f"{t}/{m}", "regime_changes") for t in ("ellipse", "figure8")]
        rc = [v for v in rc if math.isfinite(v)]
        row.append(f"{sum(rc):.3g}" if rc else "n/a")
        row.append(
            _cell(cells, f"figure8/{m}", "branch_jumps")
            if m in ("nearest-point", "tunnel", "proxy")
            else ("0 (no path parameter)" if f"figure8/{m}" in cells else "n/a")
        )
        if "contact" in cfg.tasks:
            for integ in cfg.contact.integrators:
                row.append(_limit(cells, m, integ))
        c = compute.get(f"ellipse/{'vcac-1' if m.startswith('vcac') else m}")
        if c and c.get("c_median_ns") is not None:
            p99 = c.get("c_p99_ns")
            row.append(
                f"{c['c_median_ns']:.0f} / {'—' if p99 is None else f'{p99:.0f}'} "
                f"({c['c_worst_ns']:.0f})"
            )
        elif c:
            row.append(f"{c['instructions']} instructions")
        else:
            row.append("—")
        its = [stat(cells, f"{t}/{m}", "iterations_mean") for t in ("ellipse", "figure8", "sphere")]
        itm = [
            stat(cells, f"{t}/{m}", "iterations_max", "max")
            for t in ("ellipse", "figure8", "sphere")
        ]
        its = [v for v in its if math.isfinite(v)]
        itm = [v for v in itm if math.isfinite(v)]
        row.append(f"{sum(its) / len(its):.2f} ({max(itm):.0f})" if its else "0")
        rows.append(row)
    return header, rows


def markdown(header: list[str], rows: list[list]) -> str:
    """A Markdown table (``|`` in the cells escaped).

    Args:
        header: The column labels.
        rows: The rows' cells (any values, shown with ``str``).

    Returns:
        The table's text, without a trailing newline.
    """

    def esc(x) -> str:
        return str(x).replace("|", "\\|")

    out = ["| " + " | ".join(esc(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def csv_text(cells: dict, compute: dict, cfg: ComparisonConfig) -> str:
    """Table II as CSV with the mean and the spread in separate columns (machine-readable).

    Args:
        cells, compute, cfg: As in :func:`table_rows`.

    Returns:
        The CSV text (empty fields where a method has no value).
    """
    metrics = (
        [("deviation_rms_m", t) for t in MAIN_TASKS if t in cfg.tasks]
        + [("deviation_max_m", t) for t in MAIN_TASKS if t in cfg.tasks]
        + [
            ("effort_transversal_N", "ellipse"),
            ("effort_tangential_N", "ellipse"),
            ("force_rate_max_N_per_s", "ellipse"),
            ("force_rate_max_N_per_s", "figure8"),
            ("regime_changes", "ellipse"),
            ("regime_changes", "figure8"),
            ("branch_jumps", "figure8"),
            ("iterations_mean", "ellipse"),
            ("iterations_mean", "figure8"),
        ]
    )
    buf = io.StringIO()
    w = csv.writer(buf)
    head = ["method"]
    for metric, t in metrics:
        head += [f"{t}.{metric}.mean", f"{t}.{metric}.sd"]
    if "contact" in cfg.tasks:
        head += [f"contact.largest_stable_K.{i}" for i in cfg.contact.integrators]
    head += ["ellipse.c_median_ns", "ellipse.c_p99_ns", "ellipse.c_worst_ns"]
    w.writerow(head)
    for m in cfg.methods:
        row: list = [m]
        for metric, t in metrics:
            c = cells.get(f"{t}/{m}")
            s = c["stats"].get(metric) if c else None
            row += ["" if s is None else s["mean"], "" if s is None else s["sd"]]
        if "contact" in cfg.tasks:
            for integ in cfg.contact.integrators:
                lim = stability_limit(cells, m, integ)
                v = lim["largest_stable_N_per_m"]
                row.append("" if not lim["stiffnesses"] else ("" if v is None else v))
        c = compute.get(f"ellipse/{'vcac-1' if m.startswith('vcac') else m}") or {}
        row += [c.get("c_median_ns", ""), c.get("c_p99_ns", ""), c.get("c_worst_ns", "")]
        w.writerow(row)
    return buf.getvalue()


def task_table(cells: dict, task: str, methods: list[str], robot: bool = False) -> str:
    """Per-task details: deviation, effort, force continuity, failures.

    Args:
        cells: As in :func:`table_rows`.
        task: The task's name.
        methods: The methods, one row each (in this order; methods without cells are left out).
        robot: Use the robot loop's cells (``robot/<task>/<method>``), with the handle's
            deviation, the tracking error and the F/T error as extra columns.

    Returns:
        The Markdown table.
    """
    pos = "position " if task == "bimanual" else ""
    header = [
        "method",
        f"RMS {pos}deviation [mm]",
        f"max {pos}deviation [mm]",
        "transversal effort [N]" if task != "bimanual" else "transversal effort [N·m]",
        "tangential effort [N]" if task != "bimanual" else "tangential effort [N·m]",
        "max force rate [N/s]",
        "regime changes",
        "branch jumps",
        "saturated ticks",
        "safety events",
    ]
    if task == "bimanual":
        header.insert(3, "RMS orientation [deg]")
    if robot:
        header += [
            "handle RMS deviation [mm]",
            "tracking error RMS [mm]",
            "tracking error max [mm]",
            "F/T error RMS [N]",
        ]
    rows = []
    for m in methods:
        name = f"robot/{task}/{m}" if robot else f"{task}/{m}"
        if name not in cells:
            continue
        r = [
            m,
            _cell(cells, name, "deviation_rms_m", 1e3),
            _cell(cells, name, "deviation_max_m", 1e3),
        ]
        if task == "bimanual":
            r.append(_cell(cells, name, "rotation_rms_rad", 180 / math.pi))
        r += [
            _cell(cells, name, "effort_transversal_N"),
            _cell(cells, name, "effort_tangential_N"),
            _cell(cells, name, "force_rate_max_N_per_s"),
            _cell(cells, name, "regime_changes"),
            _cell(cells, name, "branch_jumps") if "branch_jumps" in cells[name]["stats"] else "—",
            _cell(cells, name, "saturated_ticks"),
            _cell(cells, name, "safety_events"),
        ]
        if robot:
            r += [
                _cell(cells, name, "grip_deviation_rms_m", 1e3),
                _cell(cells, name, "tracking_error_rms_m", 1e3),
                _cell(cells, name, "tracking_error_max_m", 1e3),
                _cell(cells, name, "force_measurement_error_rms_N"),
            ]
        rows.append(r)
    return markdown(header, rows)


def contact_table(cells: dict, cfg: ComparisonConfig, methods: list[str]) -> str:
    """The contact sweep per method and integrator: stable or not (share of seeds), energy
    growth and mean penetration at each wall stiffness.

    Args:
        cells, cfg: As in :func:`table_rows`.
        methods: The methods, one row each per integrator.

    Returns:
        The Markdown table.
    """
    header = ["method", "integrator"] + [f"K = {K:.0e} N/m" for K in cfg.contact.stiffnesses]
    rows = []
    for m in methods:
        for integ in cfg.contact.integrators:
            r = [m, integ]
            for K in cfg.contact.stiffnesses:
                name = f"contact/{m}/{integ}/K={K:g}"
                c = cells.get(name)
                if c is None:
                    r.append("n/a")
                    continue
                frac = c["stats"]["unstable_fraction"]["mean"]
                g = c["stats"]["energy_growth_per_s"]
                pen = c["stats"]["penetration_mean_m"]
                r.append(
                    f"{'UNSTABLE' if frac > 0 else 'stable'} ({frac:.0%}); growth "
                    f"{g['mean']:.2g} ± {g['sd']:.1g}/s; penetration {pen['mean'] * 1e3:.3g} mm"
                )
            rows.append(r)
    return markdown(header, rows)


def transparency_table(cells: dict, cfg: ComparisonConfig, methods: list[str]) -> str:
    """The transparency probe: the operator's tangential and transversal force [N] per speed.

    Args:
        cells, cfg: As in :func:`table_rows`.
        methods: The methods, one row each (in this order; methods without cells are left out).

    Returns:
        The Markdown table.
    """
    header = ["method"] + [
        f"{what} at {v:g} m/s [N]"
        for v in cfg.transparency_speeds
        for what in ("tangential force", "transversal force")
    ]
    rows = []
    for m in methods:
        r = [m]
        have = False
        for v in cfg.transparency_speeds:
            name = f"transparency/{m}/v={v:g}"
            have |= name in cells
            r += [
                _cell(cells, name, "tangential_resistance_N"),
                _cell(cells, name, "transversal_support_N"),
            ]
        if have:
            rows.append(r)
    return markdown(header, rows)


def compute_table(compute: dict) -> str:
    """The controllers' computation per task and method: time per tick, instructions, iterations.

    Args:
        compute: As in :func:`table_rows`.

    Returns:
        The Markdown table.
    """
    header = [
        "task",
        "method",
        "C median [ns]",
        "C p99 [ns]",
        "C worst [ns]",
        "instructions",
        "iterations mean (max / cap)",
    ]
    rows = []
    for name, c in compute.items():
        t, m = name.split("/")
        f = lambda x: "—" if x is None else f"{x:.0f}"  # noqa: E731
        its = (
            f"{c['iterations_mean']:.2f} ({c['iterations_max']} / {c['iterations_cap']})"
            if "iterations_mean" in c
            else "0"
        )
        rows.append(
            [
                t,
                m,
                f(c.get("c_median_ns")),
                f(c.get("c_p99_ns")),
                f(c.get("c_worst_ns")),
                c["instructions"],
                its,
            ]
        )
    return markdown(header, rows)


# ----------------------------------------------------------------------------- robot loop
#: (metric, column label, scale) of the robot table, per robot task
ROBOT_COLUMNS = (
    ("deviation_rms_m", "RMS deviation, virtual loop [mm]", 1e3),
    ("deviation_rms_m", "RMS deviation of the reference, robot loop [mm]", 1e3),
    ("grip_deviation_rms_m", "RMS deviation of the handle [mm]", 1e3),
    ("tracking_error_rms_m", "robot tracking error RMS (worst max) [mm]", 1e3),
)


def robot_table_rows(cells: dict, cfg: ComparisonConfig) -> tuple[list[str], list[list]]:
    """(header, rows) of the robot table: per method and robot task, the deviation of the
    method's admittance reference in the virtual loop and in the robot loop (the method's
    share), the handle's deviation (what the patient feels) and the robot's tracking error
    ‖handle − reference‖ (the robot's share); then the robot loop's switching and events.

    Args:
        cells, cfg: As in :func:`table_rows`.

    Returns:
        The column labels and one row per method that ran with the robot.
    """
    tasks = list(cfg.robot_tasks)
    header = ["method"]
    for t in tasks:
        header += [f"{TASK_LABEL[t]}: {label}" for _, label, _ in ROBOT_COLUMNS]
    header += [
        "regime changes per trial, " + " + ".join(TASK_LABEL[t] for t in tasks),
        "branch jumps per trial, figure-8",
        "safety events per trial",
        "torque-limited ticks",
    ]
    rows = []
    for m in cfg.methods:
        if not any(f"robot/{t}/{m}" in cells for t in tasks):
            continue
        row = [m]
        for t in tasks:
            for i, (metric, _, scale) in enumerate(ROBOT_COLUMNS):
                name = f"{t}/{m}" if i == 0 else f"robot/{t}/{m}"
                row.append(_cell(cells, name, metric, scale))
            worst = stat(cells, f"robot/{t}/{m}", "tracking_error_max_m", "max")
            if math.isfinite(worst):
                row[-1] += f" ({worst * 1e3:.3g})"
        rc = [stat(cells, f"robot/{t}/{m}", "regime_changes") for t in tasks]
        rc = [v for v in rc if math.isfinite(v)]
        row.append(f"{sum(rc):.3g}" if rc else "n/a")
        f8 = "robot/figure8/" + m
        row.append(
            _cell(cells, f8, "branch_jumps")
            if m in ("nearest-point", "tunnel", "proxy") and f8 in cells
            else ("0 (no path parameter)" if f8 in cells else "n/a")
        )
        ev = [stat(cells, f"robot/{t}/{m}", "safety_events") for t in tasks]
        ev = [v for v in ev if math.isfinite(v)]
        row.append(f"{sum(ev) / len(ev):.3g}" if ev else "n/a")
        sat = [stat(cells, f"robot/{t}/{m}", "torque_saturated_ticks", "max") for t in tasks]
        sat = [v for v in sat if math.isfinite(v)]
        row.append(f"{max(sat):.0f}" if sat else "n/a")
        rows.append(row)
    return header, rows


def robot_csv_text(cells: dict, cfg: ComparisonConfig) -> str:
    """The robot table as CSV: mean and sd per metric and robot task (virtual-loop deviation
    alongside, for the comparison).

    Args:
        cells, cfg: As in :func:`table_rows`.

    Returns:
        The CSV text.
    """
    metrics = (
        "deviation_rms_m",
        "deviation_max_m",
        "grip_deviation_rms_m",
        "grip_deviation_max_m",
        "tracking_error_rms_m",
        "tracking_error_max_m",
        "force_measurement_error_rms_N",
        "effort_transversal_N",
        "effort_tangential_N",
        "force_rate_max_N_per_s",
        "regime_changes",
        "branch_jumps",
        "safety_events",
        "torque_saturated_ticks",
    )
    buf = io.StringIO()
    w = csv.writer(buf)
    head = ["method"]
    for t in cfg.robot_tasks:
        head += [f"{t}.virtual.deviation_rms_m.mean", f"{t}.virtual.deviation_rms_m.sd"]
        for metric in metrics:
            head += [f"{t}.robot.{metric}.mean", f"{t}.robot.{metric}.sd"]
    w.writerow(head)
    for m in cfg.methods:
        row: list = [m]
        for t in cfg.robot_tasks:
            for name, ms in ((f"{t}/{m}", ("deviation_rms_m",)), (f"robot/{t}/{m}", metrics)):
                c = cells.get(name)
                for metric in ms:
                    s = c["stats"].get(metric) if c else None
                    row += ["" if s is None else s["mean"], "" if s is None else s["sd"]]
        w.writerow(row)
    return buf.getvalue()

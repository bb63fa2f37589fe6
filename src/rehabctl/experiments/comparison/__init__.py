"""Comparison study: VCAC against the approaches of paper 000's Table II, measured.

VCAC against the approaches it claims to improve on (paper 000 §V-A, Table II), on the same
tasks, operators, virtual dynamics and safety layer, in numbers.

Methods (:mod:`rehabctl.control.baselines`): the nearest-point fixture with a warm-started
Newton search (He [7], Selvaggio [8]), the tunnel with continuous force profiles around a
sampled path (Asl [14]), paper 002's proxy fixture, a penalty spring–damper towards h = 0,
plain admittance, and VCAC at γ ∈ {0.3, 0.7, 1}. Tasks: paper 000's ellipse, paper 002's
figure-eight (self-crossing), a sphere (2-D), the bimanual relative pose (8-D in 14-D), a stiff
rail contact swept over 1e4–1e6 N/m at 1 kHz, and a transparency probe along the ellipse.
Ten seeds per cell, the same operator data for every method. Outputs: the quantitative
Table II (Markdown and CSV), per-task tables, figures, metrics.json, Parquet series, and paper
000's comparative statements as claims that can fail.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict

from ..results import ClaimOverSeeds, ExperimentResult, over_seeds
from . import aggregate, claims, grid, methods, report, robot, tables
from .config import FAMILY, METHODS, ComparisonConfig, default_config, tiny_config
from .tasks import method_list

NAME = "comparison"

__all__ = [
    "FAMILY",
    "METHODS",
    "NAME",
    "ComparisonConfig",
    "default_config",
    "n_trials",
    "run",
    "tiny_config",
]


def _bench_cells(cfg: ComparisonConfig) -> list[tuple[str, str]]:
    from .timing import CELLS

    return [
        (t, m)
        for t, m in CELLS
        if t in cfg.tasks and (m in cfg.methods or (m == "vcac-1" and "vcac-1" in cfg.methods))
    ]


def _jobs(cfg: ComparisonConfig):
    from .timing import time_cell

    keys = grid.trial_keys(cfg)
    series_seed = cfg.seed * 1000 + cfg.seeds[0]
    chunks = grid.chunks(keys)
    # the slowest first (the bimanual loops), so both workers stay busy to the end
    chunks.sort(key=lambda c: (c[0].task != "bimanual", -len(c)))
    jobs = [
        (f"trials/{'/'.join(c[0].loop_key)}", grid.run_chunk, (c, cfg, series_seed)) for c in chunks
    ]
    if cfg.bench:
        jobs += [
            (f"bench/{t}/{m}", time_cell, (t, m, cfg, cfg.bench_quick))
            for t, m in _bench_cells(cfg)
        ]
    return jobs


def n_trials(cfg: ComparisonConfig) -> int:
    """Progress ticks: one per job (a compiled loop's trials, or one timing cell).

    Args:
        cfg: The study's tasks, methods and seeds.

    Returns:
        Progress ticks of :func:`run` (its jobs).
    """
    return len(_jobs(cfg))


def _instruction_counts(cfg: ComparisonConfig) -> dict[str, dict]:
    """Without C timing: the step kernels' instruction counts (a deterministic cost proxy)."""
    out = {}
    for t, m in _bench_cells(cfg):
        ctrl, _ = methods.loop(m, t, cfg)
        inner = getattr(ctrl, "controller", ctrl)
        out[f"{t}/{m}"] = {
            "instructions": int(inner.kernel("step").spec.function.n_instructions()),
            "c_median_ns": None,
            "c_worst_ns": None,
        }
    return out


def run(
    cfg: ComparisonConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor=None,
    checkpoint=None,
) -> ExperimentResult:
    """The study; ``executor``: a :mod:`rehabctl.engine` executor (default: local processes,
    ``cfg.workers`` of them); ``checkpoint``: a folder for finished jobs.

    Args:
        cfg: The study's grid of tasks × methods × seeds (default: the full study).
        progress: Advanced once per finished cell job.
        executor: Distributes the jobs; a local pool when omitted.
        checkpoint: Jobs completed earlier are taken from this folder.

    Returns:
        Table II measured, the per-task tables, figures and comparative claims.
    """
    cfg = cfg or default_config()
    t0, c0 = time.perf_counter(), time.process_time()
    jobs = _jobs(cfg)
    outputs = grid.run_grid(jobs, cfg.workers, progress, executor, checkpoint)
    results: list[dict] = []
    compute: dict[str, dict] = {}
    described: dict[str, dict] = {}
    timing: dict[str, dict] = {}
    for (label, _, _), out in zip(jobs, outputs, strict=True):
        if label.startswith("bench/"):
            compute[f"{out['task']}/{out['method']}"] = out
        else:
            for r in out:
                described.update(r.pop("describe", {}))
                timing.update(r.pop("timing", {}))
            results.extend(out)
    if not cfg.bench:
        compute = _instruction_counts(cfg)
    wall = time.perf_counter() - t0
    cpu_main = time.process_time() - c0
    cells = aggregate.aggregate(results)
    series = {}
    for r in results:
        if "series" in r and r["key"]["task"] in ("ellipse", "figure8", "sphere", "bimanual"):
            series[aggregate.cell_name(r["key"])] = r.pop("series")
        else:
            r.pop("series", None)
    timing["total"] = {
        "wall_s": wall,
        "cpu_s": cpu_main + sum(v["cpu_s"] for v in timing.values()),
        "workers": cfg.workers,
    }
    return _result(cfg, cells, compute, series, timing, len(results), described)


#: the seed study's mode: each claim's criterion on the cells of one seed
SEED_MODE = "each seed alone"


def seed_study(cells: dict, compute: dict, cfg: ComparisonConfig) -> dict[str, ClaimOverSeeds]:
    """Every claim but the computation claim (timed on one recorded trial, not per seed) on
    the cells of each seed alone (:func:`aggregate.seed_cells`): seeds holding, and the
    spread of each claim's figure over the seeds.

    Args:
        cells: The aggregated cells, all seeds (:func:`aggregate.aggregate`).
        compute: ``<task>/<method>`` → the controller's timing (passed to the claims).
        cfg: The study's configuration.

    Returns:
        Claim key → its :class:`ClaimOverSeeds`; empty without cells.
    """
    seeds = sorted({s for c in cells.values() for s in c["seeds"]})
    per = {s: claims.all_claims(aggregate.seed_cells(cells, s), compute, cfg) for s in seeds}
    keys = [c.key for c in claims.claim_specs(cfg) if c.key != "computation"]
    return over_seeds(per, SEED_MODE, keys) if per else {}


def _summary(cfg, robot_tasks: list[str]) -> str:
    """The result's one-paragraph summary: methods, tasks, seeds, the loop and, if run, the
    robot table's tasks."""
    return (
        f"{len(cfg.methods)} methods × the tasks {', '.join(cfg.tasks)}, {len(cfg.seeds)} "
        f"seeds each (common random numbers), at {1 / cfg.dt:g} Hz on the same virtual "
        f"dynamics (m = {cfg.gains.mass} kg, b = {cfg.gains.damping} N·s/m in task space; "
        "Table I in joint space) behind the same safety filter"
        + (
            f"; and every method on {', '.join(robot_tasks)} with the UR10 in the loop "
            "(the robot table)"
            if robot_tasks
            else ""
        )
        + ". Each cell of the tables is the mean ± sd over the seeds."
    )


def _seed_note(cfg) -> str:
    """What the report's 'holds' and 'holds over seeds' columns mean in this study."""
    return (
        f"the 'holds' column is each criterion over all {len(cfg.seeds)} seeds of the "
        "operator noise at once (the worst seed, or the mean over seeds, as each claim "
        f"states); 'holds over seeds' is the same criterion on each seed alone "
        f"({len(cfg.seeds)} seeds, common random numbers: every method sees the same "
        "operator data), with the median and 5–95 % of its figure. The computation claim "
        "is timed on one recorded trial (seed "
        f"{cfg.seed * 1000 + cfg.seeds[0]}), so it has no per-seed row."
    )


def _files(cfg, cells, compute, header, rows, robot_tasks: list[str]) -> dict[str, str]:
    """The result's extra files: Table II (and the robot table, if run) as CSV and markdown."""
    return {
        "table2.csv": tables.csv_text(cells, compute, cfg),
        "table2.md": tables.markdown(header, rows) + "\n",
        **(
            {
                "robot_table.csv": tables.robot_csv_text(cells, cfg),
                "robot_table.md": tables.markdown(*tables.robot_table_rows(cells, cfg)) + "\n",
            }
            if robot_tasks
            else {}
        ),
    }


def _result(cfg, cells, compute, series, timing, n_results, described) -> ExperimentResult:
    wall = timing["total"]["wall_s"]
    tasks = {t: methods.task(t, cfg) for t in cfg.tasks if t != "transparency"}
    header, rows = tables.table_rows(cells, compute, cfg)
    robot_tasks = list(cfg.robot_tasks) if cfg.robot else []
    sections = report.sections(cfg, cells, compute, tasks, header, rows, robot_tasks)
    figs, caps = report.task_figures(cfg, cells, compute, series, tasks)
    robot_figs, robot_caps = report.robot_figures(
        cells, series, tasks, robot_tasks, list(cfg.methods)
    )
    figs.update(robot_figs)
    caps.update(robot_caps)
    the_claims = claims.all_claims(cells, compute, cfg)
    limits = (
        {
            m: {i: aggregate.stability_limit(cells, m, i) for i in cfg.contact.integrators}
            for m in method_list(cfg, "contact")
        }
        if "contact" in cfg.tasks
        else {}
    )
    metrics = {
        "cells": {k: {kk: vv for kk, vv in v.items()} for k, v in cells.items()},
        "table2": {"header": header, "rows": rows},
        "compute": compute,
        "contact_limits": limits,
        "wall_time_s": wall,
        "timing": timing,
        "trials": n_results,
    }
    notes = report.notes(cfg, tasks, robot_tasks, wall, timing)
    series_out = {k.replace("/", "__"): v for k, v in series.items()}
    return ExperimentResult(
        name=NAME,
        title="Comparison study: VCAC against nearest-point, tunnel, proxy and penalty guidance (paper 000 Table II, measured)",
        summary=_summary(cfg, robot_tasks),
        parameters={
            "config": asdict(cfg),
            "tasks": {t: task.describe() for t, task in tasks.items()},
            "methods": described,
            "families": FAMILY,
            "robot": robot.describe(cfg) if robot_tasks else None,
        },
        metrics=metrics,
        claims=the_claims,
        figures=figs,
        captions=caps,
        series=series_out,
        notes=notes,
        sections=sections,
        seed_study=seed_study(cells, compute, cfg),
        declared=claims.claim_specs(cfg),
        seed_note=_seed_note(cfg),
        files=_files(cfg, cells, compute, header, rows, robot_tasks),
    )

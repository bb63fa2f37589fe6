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
from . import aggregate, claims, figures, grid, methods, robot, tables
from . import tasks as tasks_mod
from .config import FAMILY, METHODS, ComparisonConfig, default_config, tiny_config
from .tasks import method_list

NAME = "comparison"
ROBOT_INTRO = (
    "Every method drives the UR10 of the vcac-ellipse reproduction: its admittance reference "
    "θ is tracked by differential IK and computed torque at 1 kHz, the operator pushes the "
    "real handle, and the method sees the F/T sensor's reading through the safety filter's "
    "guard. How to read it: *reference, robot loop* is the method's own deviation (compare it "
    "with the virtual loop's, on the left); *tracking error* ‖handle − θ‖ is the robot's share; "
    "*handle* is what the patient feels, at most their sum."
)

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
    """Progress ticks: one per job (a compiled loop's trials, or one timing cell)."""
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
    ``cfg.workers`` of them); ``checkpoint``: a folder for finished jobs."""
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
    spread of each claim's figure over the seeds."""
    seeds = sorted({s for c in cells.values() for s in c["seeds"]})
    per = {s: claims.all_claims(aggregate.seed_cells(cells, s), compute, cfg) for s in seeds}
    keys = [c.key for c in claims.claim_specs(cfg) if c.key != "computation"]
    return over_seeds(per, SEED_MODE, keys) if per else {}


def _result(cfg, cells, compute, series, timing, n_results, described) -> ExperimentResult:
    wall = timing["total"]["wall_s"]
    tasks = {t: methods.task(t, cfg) for t in cfg.tasks if t != "transparency"}
    header, rows = tables.table_rows(cells, compute, cfg)
    sections = {"Table II, quantitative (mean ± sd over seeds)": tables.markdown(header, rows)}
    for t in ("ellipse", "figure8", "sphere", "bimanual"):
        if t in cfg.tasks:
            sections[f"Task: {tasks[t].title}"] = tables.task_table(cells, t, method_list(cfg, t))
    if "contact" in cfg.tasks:
        sections["Stiff contact (stability per wall stiffness; fraction of unstable seeds)"] = (
            tables.contact_table(cells, cfg, method_list(cfg, "contact"))
        )
    if "transparency" in cfg.tasks:
        sections["Transparency along the ellipse (operator force, steady state)"] = (
            tables.transparency_table(cells, cfg, list(cfg.methods))
        )
    if compute:
        sections["Compute per tick (rehabctl bench)"] = tables.compute_table(compute)
    robot_tasks = list(cfg.robot_tasks) if cfg.robot else []
    if robot_tasks:
        r_header, r_rows = tables.robot_table_rows(cells, cfg)
        sections["Robot in the loop: the UR10 tracking each method (mean ± sd over seeds)"] = (
            ROBOT_INTRO + "\n\n" + tables.markdown(r_header, r_rows)
        )
        for t in robot_tasks:
            sections[f"Robot in the loop, task: {tasks[t].title}"] = tables.task_table(
                cells, t, list(cfg.methods), robot=True
            )
    figs, caps = {}, {}
    if "ellipse" in tasks:
        ref = tasks["ellipse"].geometry.points[::100]
        figs["trajectories_ellipse"] = figures.trajectories(
            series, "ellipse", list(cfg.methods), ref, "ellipse (seed 0): the virtual point"
        )
        caps["trajectories_ellipse"] = (
            "The virtual point on paper 000's ellipse task (one seed) for every method; grey: "
            "the constraint ellipse. The operator pulls towards the target ellipse turned 90°."
        )
    if "figure8" in tasks:
        ref = tasks["figure8"].geometry.points[::100]
        figs["trajectories_figure8"] = figures.trajectories(
            series, "figure8", list(cfg.methods), ref, "figure-eight (seed 0)"
        )
        caps["trajectories_figure8"] = (
            "Paper 002's figure-eight (one seed): the patient model drifts off the path by "
            "~15 mm; grey: the path."
        )
        figs["figure8_crossing"] = figures.crossing(
            series, list(cfg.methods), tasks["figure8"].path.length
        )
        caps["figure8_crossing"] = (
            "Top: each path-based method's position s on the figure-eight (dotted: the "
            "crossing, at s = L/4 and 3L/4); a vertical step is a jump of the closest point "
            "to the other branch. Bottom: deviation from the path."
        )
    main = [t for t in ("ellipse", "figure8", "sphere", "bimanual") if t in cfg.tasks]
    if main:
        figs["deviation_effort"] = figures.deviation_effort(cells, main, list(cfg.methods))
        caps["deviation_effort"] = (
            "RMS deviation against the operator's mean transversal effort, per task "
            "(mean ± sd over seeds): lower-left is better; γ moves VCAC along the front."
        )
    if "contact" in cfg.tasks:
        figs["contact_stability"] = figures.contact(cells, cfg, method_list(cfg, "contact"))
        caps["contact_stability"] = (
            "Stiff contact: RMS transversal speed in the last second (mean over seeds) per "
            "wall stiffness; × marks cells with an unstable seed (energy growing faster than "
            "the threshold, or an oscillation the safety limiter keeps bounding). Methods that "
            "yield (γ < 1, admittance) move across the rail with the operator's noise."
        )
    if "transparency" in cfg.tasks:
        figs["transparency"] = figures.transparency(cells, cfg, list(cfg.methods))
        caps["transparency"] = (
            "Moving along the ellipse itself: the operator's force along the motion (left) "
            "and across it (right) in the steady state, per speed."
        )
    if compute:
        figs["compute"] = figures.compute(compute)
        caps["compute"] = (
            "Compute per tick of each controller's step kernel in C on a recorded trial "
            "(median in colour, worst in grey; 'it': Newton iterations used per tick)."
        )
    if robot_tasks:
        figs["robot_split"] = figures.robot_split(cells, robot_tasks, list(cfg.methods))
        caps["robot_split"] = (
            "UR10 in the loop, per method: RMS deviation of the admittance reference in the "
            "virtual loop (grey) and in the robot loop (blue: the method's own deviation), of "
            "the robot's handle (red: what the patient feels), and the robot's RMS tracking "
            "error ‖handle − reference‖ (black: the robot's share). Mean ± sd over seeds."
        )
        figs["robot_tracking"] = figures.robot_tracking(series, robot_tasks, list(cfg.methods))
        caps["robot_tracking"] = (
            "The UR10's tracking error of each method's admittance reference over one trial "
            "(seed 0, 100 Hz samples)."
        )
        for t in robot_tasks:
            ref = tasks[t].geometry.points[::100]
            figs[f"robot_trajectories_{t}"] = figures.trajectories(
                series,
                f"robot/{t}",
                list(cfg.methods),
                ref,
                f"{t}, UR10 in the loop (seed 0): the reference (colour) over the handle (dark)",
                handle=True,
            )
            caps[f"robot_trajectories_{t}"] = (
                f"The {t} task with the UR10 in the loop (one seed): each method's admittance "
                "reference (colour) drawn over the robot's handle (dark halo; within 2 mm of it, "
                "see the robot tracking figure)."
            )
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
    not_applicable = {
        t: {m: r for m in cfg.methods if (r := tasks_mod.not_applicable(t, m))} for t in tasks
    }
    notes = [
        "Every baseline gets VCAC's restoring scale: a spring m ωₙ² = 250 N/m and a damper "
        "2ζωₙ m = 100 N·s/m along the set's normal (ωₙ = 5 rad/s, ζ = 1 on the 10 kg point); "
        "chosen once, the same on every task (docs/comparison.md).",
        "All methods integrate the same virtual dynamics (10 kg, 15 N·s/m) with RK4 and the "
        "law re-evaluated inside the step (VCAC's default); the contact sweep adds 'zoh' "
        "(force sampled once per tick and held), the usual sampled-data implementation.",
        "The virtual loop assumes perfect tracking (paper 000's analysis); the operator acts "
        "on the commanded point, behind the same safety filter for every method.",
        *(
            [
                "Robot loop (tasks "
                + ", ".join(robot_tasks)
                + "): every method, the same seeds, operators and durations as the virtual "
                "table; the UR10 of vcac-ellipse (differential IK + computed torque, ωₙ = "
                "150 rad/s) tracks the method's reference, the operator pushes the handle and "
                "the method sees the F/T reading through the safety guard. Not run with the "
                "robot: the sphere, the contact sweep and the transparency probe (kept to the "
                "virtual loop for the time budget), the bimanual task (joint space, an "
                "exoskeleton; the UR10 loop is a task-space point)."
            ]
            if robot_tasks
            else []
        ),
        "Cannot express: "
        + "; ".join(
            f"{t}: " + ", ".join(f"{m} ({r})" for m, r in d.items())
            for t, d in not_applicable.items()
            if d
        ),
        "The nearest-point search is unrolled to its iteration cap in the compiled graph, so "
        "its time per tick is the cap's; the iterations it actually needed are reported.",
        f"Wall time: {wall:.0f} s on {cfg.workers} worker(s), {timing['total']['cpu_s']:.0f} s "
        "of CPU in all (the trials' jobs and the main process; compiling kernels included).",
    ]
    series_out = {k.replace("/", "__"): v for k, v in series.items()}
    return ExperimentResult(
        name=NAME,
        title="Comparison study: VCAC against nearest-point, tunnel, proxy and penalty guidance (paper 000 Table II, measured)",
        summary=(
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
        ),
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
        seed_note=(
            f"the 'holds' column is each criterion over all {len(cfg.seeds)} seeds of the "
            "operator noise at once (the worst seed, or the mean over seeds, as each claim "
            f"states); 'holds over seeds' is the same criterion on each seed alone "
            f"({len(cfg.seeds)} seeds, common random numbers: every method sees the same "
            "operator data), with the median and 5–95 % of its figure. The computation claim "
            "is timed on one recorded trial (seed "
            f"{cfg.seed * 1000 + cfg.seeds[0]}), so it has no per-seed row."
        ),
        files={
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
        },
    )

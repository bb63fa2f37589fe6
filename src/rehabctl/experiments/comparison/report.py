"""The comparison's report: the tables' sections, the figures with their captions, the notes."""

from __future__ import annotations

from . import figures, tables
from . import tasks as tasks_mod
from .tasks import method_list

#: the robot table's introduction
ROBOT_INTRO = (
    "Every method drives the UR10 of the vcac-ellipse reproduction: its admittance reference "
    "θ is tracked by differential IK and computed torque at 1 kHz, the operator pushes the "
    "real handle, and the method sees the F/T sensor's reading through the safety filter's "
    "guard. How to read it: *reference, robot loop* is the method's own deviation (compare it "
    "with the virtual loop's, on the left); *tracking error* ‖handle − θ‖ is the robot's share; "
    "*handle* is what the patient feels, at most their sum."
)


#: the virtual loop's trajectory figures: (task, title, caption)
TRAJECTORIES = (
    (
        "ellipse",
        "ellipse (seed 0): the virtual point",
        "The virtual point on paper 000's ellipse task (one seed) for every method; grey: "
        "the constraint ellipse. The operator pulls towards the target ellipse turned 90°.",
    ),
    (
        "figure8",
        "figure-eight (seed 0)",
        "Paper 002's figure-eight (one seed): the patient model drifts off the path by "
        "~15 mm; grey: the path.",
    ),
)


def sections(cfg, cells: dict, compute, tasks: dict, header, rows, robot_tasks: list) -> dict:
    """The report's table sections: Table II, per task, contact, transparency, compute, robot.

    Args:
        cfg: The study's configuration.
        cells: The study's cells.
        compute: The compute measurements (or None).
        tasks: Task name → task (without the transparency probe).
        header: Table II's header.
        rows: Table II's rows.
        robot_tasks: The tasks run with the robot in the loop.

    Returns:
        Section title → Markdown.
    """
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
    if robot_tasks:
        r_header, r_rows = tables.robot_table_rows(cells, cfg)
        sections["Robot in the loop: the UR10 tracking each method (mean ± sd over seeds)"] = (
            ROBOT_INTRO + "\n\n" + tables.markdown(r_header, r_rows)
        )
        for t in robot_tasks:
            sections[f"Robot in the loop, task: {tasks[t].title}"] = tables.task_table(
                cells, t, list(cfg.methods), robot=True
            )
    return sections


def task_figures(cfg, cells: dict, compute, series: dict, tasks: dict) -> tuple[dict, dict]:
    """The virtual loop's figures and their captions.

    Args:
        cfg: The study's configuration.
        cells: The study's cells.
        compute: The compute measurements (or None).
        series: The recorded trials' series.
        tasks: Task name → task.

    Returns:
        (figures, captions), each keyed by figure name.
    """
    figs, caps = {}, {}
    for t, title, caption in TRAJECTORIES:
        if t in tasks:
            ref = tasks[t].geometry.points[::100]
            figs[f"trajectories_{t}"] = figures.trajectories(
                series, t, list(cfg.methods), ref, title
            )
            caps[f"trajectories_{t}"] = caption
    if "figure8" in tasks:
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
    return figs, caps


def robot_figures(
    cells: dict, series: dict, tasks: dict, robot_tasks: list, methods: list
) -> tuple[dict, dict]:
    """The robot loop's figures and their captions.

    Args:
        cells: The study's cells.
        series: The recorded trials' series.
        tasks: Task name → task.
        robot_tasks: The tasks run with the robot in the loop.
        methods: The methods.

    Returns:
        (figures, captions), each keyed by figure name (empty without robot tasks).
    """
    figs, caps = {}, {}
    if not robot_tasks:
        return figs, caps
    figs["robot_split"] = figures.robot_split(cells, robot_tasks, methods)
    caps["robot_split"] = (
        "UR10 in the loop, per method: RMS deviation of the admittance reference in the "
        "virtual loop (grey) and in the robot loop (blue: the method's own deviation), of "
        "the robot's handle (red: what the patient feels), and the robot's RMS tracking "
        "error ‖handle − reference‖ (black: the robot's share). Mean ± sd over seeds."
    )
    figs["robot_tracking"] = figures.robot_tracking(series, robot_tasks, methods)
    caps["robot_tracking"] = (
        "The UR10's tracking error of each method's admittance reference over one trial "
        "(seed 0, 100 Hz samples)."
    )
    for t in robot_tasks:
        ref = tasks[t].geometry.points[::100]
        figs[f"robot_trajectories_{t}"] = figures.trajectories(
            series,
            f"robot/{t}",
            methods,
            ref,
            f"{t}, UR10 in the loop (seed 0): the reference (colour) over the handle (dark)",
            handle=True,
        )
        caps[f"robot_trajectories_{t}"] = (
            f"The {t} task with the UR10 in the loop (one seed): each method's admittance "
            "reference (colour) drawn over the robot's handle (dark halo; within 2 mm of it, "
            "see the robot tracking figure)."
        )
    return figs, caps


def notes(cfg, tasks: dict, robot_tasks: list, wall: float, timing: dict) -> list[str]:
    """The report's notes.

    Args:
        cfg: The study's configuration.
        tasks: Task name → task.
        robot_tasks: The tasks run with the robot in the loop.
        wall: The study's wall time [s].
        timing: The study's timing (its total CPU time).

    Returns:
        The notes.
    """
    not_applicable = {
        t: {m: r for m in cfg.methods if (r := tasks_mod.not_applicable(t, m))} for t in tasks
    }
    return [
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

"""The study's grid: one trial per (task, method, variant, seed), run in parallel.

:func:`run_grid` is the one place that decides how trials run (here: a
``concurrent.futures`` process pool over the top-level :func:`run_trial`, trials of one
compiled loop sent to one worker in a chunk so that each loop is built once per process). It
is the function to swap for the distributed executor of ``rehabctl.engine`` once it exists:
the trials are pure functions of their :class:`TrialKey` and the configuration (the seed is in
the key), so any executor gives the same results.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from ...engine import Executor, LocalExecutor, Task
from . import measures, methods, robot
from .config import ComparisonConfig
from .tasks import method_list, not_applicable


@dataclass(frozen=True)
class TrialKey:
    task: str
    method: str
    seed: int
    integrator: str = "rk4"
    stiffness: float | None = None  # the contact task's wall stiffness K [N/m]
    speed: float | None = None  # the transparency probe's speed [m/s]
    loop: str = "virtual"  # "virtual" (perfect tracking) or "robot" (the UR10 in the loop)

    @property
    def cell(self) -> tuple:
        """The trial without its seed: one row of the aggregated results."""
        return (self.task, self.method, self.integrator, self.stiffness, self.speed, self.loop)

    @property
    def loop_key(self) -> tuple:
        """Trials sharing a compiled loop (sent to one worker together)."""
        task = "ellipse" if self.task == "transparency" else self.task
        if self.loop == "robot":
            return ("robot", task, self.method, self.integrator)
        return (task, self.method, self.integrator)


def trial_keys(cfg: ComparisonConfig) -> list[TrialKey]:
    """Every trial of the study, grouped by compiled loop.

    Args:
        cfg: The study's configuration (tasks, methods, seeds, contact and transparency
            sweeps, robot tasks).

    Returns:
        The keys, sorted by loop, then stiffness, speed and seed; methods that cannot express
        a task are left out.
    """
    seeds = [cfg.seed * 1000 + s for s in cfg.seeds]
    keys: list[TrialKey] = []
    for task_name in cfg.tasks:
        for m in method_list(cfg, task_name):
            if not_applicable(task_name, m) is not None:
                continue
            if task_name == "contact":
                for integ, K, s in itertools.product(
                    cfg.contact.integrators, cfg.contact.stiffnesses, seeds
                ):
                    keys.append(TrialKey(task_name, m, s, integ, stiffness=K))
            elif task_name == "transparency":
                for v, s in itertools.product(cfg.transparency_speeds, seeds):
                    keys.append(TrialKey(task_name, m, s, speed=v))
            else:
                keys.extend(TrialKey(task_name, m, s) for s in seeds)
    if cfg.robot:
        for task_name in cfg.robot_tasks:
            for m in cfg.methods:
                keys.extend(TrialKey(task_name, m, s, loop="robot") for s in seeds)
    return sorted(keys, key=lambda k: (k.loop_key, k.stiffness or 0.0, k.speed or 0.0, k.seed))


def run_trial(key: TrialKey, cfg: ComparisonConfig, keep_series: bool = False) -> dict:
    """One trial: the metrics (and, if asked, a downsampled series).

    Args:
        key: The trial.
        cfg: The study's configuration.
        keep_series: Also return the time series (every ``cfg.series_stride``-th tick).

    Returns:
        {"key": the key as a dict, "metrics": name → value} (and "series" with
        ``keep_series``).
    """
    dt = cfg.dt
    if key.loop == "robot":
        tr, task = robot.run(key.method, key.task, key.seed, cfg)
    elif key.task == "bimanual":
        tr, task = _bimanual(key, cfg)
    else:
        task = methods.task(key.task, cfg, key.speed)
        ctrl, loop = methods.loop(key.method, key.loop_key[0], cfg, key.integrator)
        if key.stiffness is not None:
            methods.set_stiffness(key.method, ctrl, key.stiffness, cfg)
        tr = loop.run(task.theta0, task.duration, key.seed, noise=task.data(key.seed, dt))
    length = task.path.length if task.path is not None and task.path.closed else None
    metrics = measures.common(key.method, tr, task, dt, length)
    if key.task == "contact":
        metrics.update(
            measures.contact_stability(tr, task, cfg.gains.mass, cfg.contact.growth_threshold)
        )
    if key.task == "transparency":
        metrics.update(measures.transparency(tr, task))
    if key.loop == "robot":
        metrics.update(robot.measures(tr, task))
    out = {"key": asdict(key), "metrics": metrics}
    if keep_series:
        out["series"] = series(key, tr, task, cfg.series_stride)
    return out


def series(key: TrialKey, tr, task, stride: int) -> dict[str, np.ndarray]:
    """The downsampled time series of a trial, with its deviation from the set and force norm.

    Args:
        key: The trial.
        tr: Its trace (the loop's result).
        task: The :class:`~rehabctl.experiments.comparison.tasks.Task` it ran.
        stride: Keep every ``stride``-th tick.

    Returns:
        Column name → float array: the trace's columns, ``deviation_m`` [m], ``force_norm_N``
        [N] (and ``grip_deviation_m`` [m] with the robot in the loop).
    """
    cols = tr.columns(stride)
    cols["deviation_m"] = task.geometry.deviation(tr.theta[::stride])
    cols["force_norm_N"] = np.linalg.norm(tr.force[::stride], axis=1)
    if key.loop == "robot":
        cols["grip_deviation_m"] = task.geometry.deviation(tr.grip[::stride])
    return {k: np.asarray(v, dtype=float) for k, v in cols.items()}


def _bimanual(key: TrialKey, cfg: ComparisonConfig):
    """Free phase by plain admittance (the same for every method), snapshot, then the method."""
    from dataclasses import replace

    from .geometry import PoseGeometry

    task = methods.task("bimanual", cfg)
    dt = cfg.dt
    steps = round(task.duration / dt)
    noise = task.data(key.seed, dt)
    i_on = round(task.extra["t_on"] / dt)
    _, free = methods.loop("admittance", "bimanual", cfg)
    seg1 = free.run(task.theta0, task.extra["t_on"], key.seed, noise=noise[:i_on])
    theta_on = seg1.final["state"][free._layout.slices["x"]]
    dtheta_on = seg1.final["state"][free._layout.slices["v"]]
    snapshot = task.constraint.snapshot(theta_on)
    ctrl, loop = methods.loop(key.method, "bimanual", cfg)
    if hasattr(ctrl, "set_constraint_params"):
        ctrl.set_constraint_params(snapshot)
    elif hasattr(ctrl, "controller"):
        ctrl.controller.set_constraint_params(snapshot)
    tr = loop.run(
        theta_on,
        task.duration - task.extra["t_on"],
        key.seed,
        dtheta0=dtheta_on,
        t0=task.extra["t_on"],
        noise=noise[i_on:steps],
    )
    held = replace(task, geometry=PoseGeometry(task.constraint.with_params(snapshot)))
    return tr, held


# ----------------------------------------------------------------------------- parallel
def run_chunk(keys: list[TrialKey], cfg: ComparisonConfig, series_seed: int) -> list[dict]:
    """Trials of one compiled loop, in order.

    The first result also carries the method's parameters (``"describe"``) and the job's wall
    and CPU time (``"timing"``: building the loop included).

    Args:
        keys: Trials sharing one compiled loop (one of :func:`chunks`).
        cfg: The study's configuration.
        series_seed: The seed whose time series is kept.

    Returns:
        The results of :func:`run_trial`, one per key.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    out = [run_trial(k, cfg, keep_series=(k.seed == series_seed)) for k in keys]
    if out:
        k = keys[0]
        if k.loop == "robot":
            ctrl = robot.loop(k.method, k.task, cfg).controller
        else:
            ctrl, _ = methods.loop(k.method, k.loop_key[0], cfg, k.integrator)
        if k.stiffness is not None:
            methods.set_stiffness(k.method, ctrl, cfg.gains.stiffness, cfg)  # nominal again
        name = "/".join(k.loop_key)
        out[0]["describe"] = {name: methods.describe(k.method, ctrl)}
        out[0]["timing"] = {
            name: {
                "wall_s": time.perf_counter() - t0,
                "cpu_s": time.process_time() - c0,
                "trials": len(keys),
            }
        }
    return out


def chunks(keys: list[TrialKey]) -> list[list[TrialKey]]:
    """The trials grouped by compiled loop (one job each).

    Args:
        keys: Trials sorted as by :func:`trial_keys` (consecutive keys of a loop are grouped).

    Returns:
        The groups.
    """
    return [list(g) for _, g in itertools.groupby(keys, key=lambda k: k.loop_key)]


def run_grid(
    jobs: list[tuple[str, Callable, tuple]],
    workers: int,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint=None,
) -> list:
    """Run ``jobs`` and return their results in order.

    Args:
        jobs: (unique key, top-level function, arguments) per job.
        workers: Processes of the default :class:`rehabctl.engine.LocalExecutor`
            (``workers == 1`` runs in this process); unused with ``executor``.
        progress: Called with a job's key when it finishes.
        executor: The executor to use instead of the default.
        checkpoint: A folder in which finished jobs are kept (a restarted run loads them).

    Returns:
        The jobs' results, in the order of ``jobs``.
    """
    tasks = [Task(key, fn, args) for key, fn, args in jobs]
    if executor is not None:
        return executor.map(tasks, progress=progress, checkpoint=checkpoint)
    with LocalExecutor(max(1, min(int(workers), len(tasks) or 1))) as ex:
        return ex.map(tasks, progress=progress, checkpoint=checkpoint)

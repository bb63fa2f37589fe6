"""Claims over many seeds: one small function that runs a task per seed on the sweep engine.

Every reproduction evaluates its paper claims on ≥ 10 seeds of the operator/patient noise
(:func:`rehabctl.experiments.results.over_seeds` summarises them: seeds holding, median and
5–95 % of each claim's figure). A seed's task is a top-level function ``task(config, seed)`` —
a frozen configuration and the integer seed of the noise, both picklable — run as one
:class:`rehabctl.engine.Task` keyed by the seed, on local processes by default or on any
:class:`rehabctl.engine.Executor` (e.g. Ray) given by the caller.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from ..engine import Executor, LocalExecutor, Task

R = TypeVar("R")


def run_seeds(
    task: Callable[[Any, int], R],
    config: Any,
    seeds: Iterable[int],
    workers: int = 2,
    executor: Executor | None = None,
) -> dict[int, R]:
    """``{seed: task(config, seed)}`` for every seed.

    Args:
        task: a module-level function of (config, seed) (it travels to workers by reference).
        config: the experiment's configuration (picklable; usually a frozen dataclass).
        seeds: the noise seeds to run (the seed is the task's argument: the operator noise of
            seed s is the same whoever runs it, and equal to ``rehabctl reproduce --seed s``).
        workers: processes of the default local executor; 1 runs in this process.
        executor: run on this executor instead (its own workers; not closed here).
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        return {}
    tasks = [Task(f"seed-{s}", task, (config, s)) for s in seeds]
    if executor is not None:
        results = executor.map(tasks)
    else:
        with LocalExecutor(max(1, min(int(workers), len(seeds)))) as ex:
            results = ex.map(tasks)
    return dict(zip(seeds, results, strict=True))

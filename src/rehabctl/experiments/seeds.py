"""Claims over many seeds: one small function that runs a task per seed on the sweep engine.

Every reproduction evaluates its paper claims on ≥ 10 seeds of the operator/patient noise
(:func:`rehabctl.experiments.results.over_seeds` summarises them: seeds holding, median and
5–95 % of each claim's figure). A seed's task is a top-level function ``task(config, seed)`` —
a frozen configuration and the integer seed of the noise, both picklable — run as one
:class:`rehabctl.engine.Task` keyed ``"<key>-<seed>"``, on local processes by default or on the
:class:`rehabctl.engine.Executor` the reproduction was given (so ``rehabctl reproduce --engine
ray`` runs the seeds on Ray too), with finished seeds checkpointed like any other task.
"""

from __future__ import annotations

import os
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
    *,
    progress: Callable[[str], None] | None = None,
    checkpoint: str | os.PathLike | None = None,
    key: str = "seed",
    label: str = "",
) -> dict[int, R]:
    """``{seed: task(config, seed)}`` for every seed.

    Args:
        task: a module-level function of (config, seed) (it travels to workers by reference).
        config: the experiment's configuration (picklable; usually a frozen dataclass).
        seeds: the noise seeds to run (the seed is the task's argument: the operator noise of
            seed s is the same whoever runs it, and equal to ``rehabctl reproduce --seed s``).
        workers: processes of the default local executor; 1 runs in this process.
        executor: run on this executor instead (its own workers; not closed here).
        progress: called as ``progress("seed s")`` (plus ``label``) once per seed, finished or
            loaded from the checkpoint.
        checkpoint: the folder of finished tasks (:meth:`rehabctl.engine.Executor.map`).
        key: prefix of the task keys, ``"<key>-<seed>"``: distinct per seed study, so that the
            studies of one experiment (e.g. virtual and robot) never share a key.
        label: appended to the progress text (e.g. ``" (robot)"``).

    Returns:
        seed → the task's result, in the order of ``seeds`` (empty for no seeds).
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        return {}
    tasks = [Task(f"{key}-{s}", task, (config, s)) for s in seeds]
    names = {t.key: f"seed {s}{label}" for t, s in zip(tasks, seeds, strict=True)}
    tick = (lambda k: progress(names[k])) if progress else None
    if executor is not None:
        results = executor.map(tasks, progress=tick, checkpoint=checkpoint)
    else:
        with LocalExecutor(max(1, min(int(workers), len(seeds)))) as ex:
            results = ex.map(tasks, progress=tick, checkpoint=checkpoint)
    return dict(zip(seeds, results, strict=True))

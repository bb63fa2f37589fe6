"""The executor (rehabctl.engine): seeds from tasks, results in task order on both engines,
failures listed, dead workers' tasks retried, interrupted sweeps resumed from checkpoints.

Every task here is a module-level function of this file: local worker processes import this
module by name (the parent's sys.path), Ray workers get it by value (cloudpickle, registered in
the ``ray_session`` fixture). Executions are counted with marker files (one file per run of a
task, named by key and process id), which is how "never re-run" and "retried" are checked.
One local Ray with 2 CPUs serves the whole module (``ray_session``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import rehabctl
from rehabctl import engine
from rehabctl.engine import (
    Checkpoint,
    LocalExecutor,
    RayExecutor,
    Task,
    executor_from_options,
    per_worker,
    task_digest,
    task_seed,
)
from rehabctl.errors import ParameterError, SweepError

CLI = CliRunner()

SRC = str(Path(rehabctl.__file__).resolve().parents[1])
HERE = str(Path(__file__).resolve().parent)


# ----------------------------------------------------------------------------- task functions
def _mark(folder: str, key: str) -> int:
    """Record one execution of ``key``; returns how many there were before this one."""
    before = len(list(Path(folder).glob(f"{key}.*.run")))
    Path(folder, f"{key}.{os.getpid()}.{time.monotonic_ns()}.run").touch()
    return before


def runs(folder: Path, key: str) -> int:
    return len(list(folder.glob(f"{key}.*.run")))


def square_after(x: int, delay: float, folder: str | None = None) -> dict:
    """x², after ``delay`` seconds, with the worker's pid and a seeded draw."""
    if folder:
        _mark(folder, f"t{x}")
    time.sleep(delay)
    rng = np.random.default_rng(task_seed(7, f"t{x}"))
    return {"x": x, "y": x * x, "draw": rng.normal(size=3), "pid": os.getpid()}


def fail_if_odd(x: int) -> int:
    if x % 2:
        raise ValueError(f"odd input {x}")
    return x


def die_on_first_attempt(x: int, folder: str) -> dict:
    """Kill this worker process the first time task ``x`` runs (SIGKILL: no cleanup, no
    exception — what an out-of-memory kill looks like), then behave like ``square_after``."""
    if _mark(folder, f"t{x}") == 0 and x == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return square_after(x, 0.05)


def always_die(x: int) -> int:
    if x == 0:
        os.kill(os.getpid(), signal.SIGKILL)
    return x


def kill_worker(x: int, folder: str) -> int:
    """Kills its worker process on every run."""
    _mark(folder, f"t{x}")
    os.kill(os.getpid(), signal.SIGKILL)
    return x


def innocent(x: int, folder: str) -> int:
    """On its first run, blocks until its worker process is terminated (the pool ends every
    worker when one dies; ``signal.pause`` returns only on a signal, so the task is certainly
    still running when the killer beside it dies — no timing involved; SIGALRM after 120 s
    guards against a hang). Returns at once on later runs."""
    if _mark(folder, f"t{x}") == 0:
        signal.alarm(120)
        signal.pause()
        raise RuntimeError("not terminated with its pool")
    return 10 * x


def seed_task(cfg: dict, seed: int) -> dict:
    """A seed study's task: records its run, returns a seeded draw."""
    _mark(cfg["folder"], f"{cfg['name']}-{seed}")
    return {"seed": seed, "draw": float(np.random.default_rng(seed).normal())}


def fail_once(x: int, folder: str) -> int:
    """Fails on the first run of task 2 (a crash in the middle of a sweep)."""
    if _mark(folder, f"t{x}") == 0 and x == 2:
        raise RuntimeError("interrupted")
    return 10 * x


_BUILDS = {"n": 0}


class Costly:
    """Per-worker state: counts how often it is built in this process."""

    def __init__(self, size: int) -> None:
        _BUILDS["n"] += 1
        self.size = size


def use_costly(x: int) -> tuple[int, int]:
    per_worker(Costly, 3)
    time.sleep(0.02)
    return os.getpid(), _BUILDS["n"]


def tasks_square(n: int, delay=lambda i: 0.0, folder: Path | None = None) -> list[Task]:
    return [
        Task(f"t{i}", square_after, (i, delay(i), str(folder) if folder else None))
        for i in range(n)
    ]


def same(a: list[dict], b: list[dict]) -> bool:
    """Equal results apart from the worker pid (bit-equal arrays)."""
    return len(a) == len(b) and all(
        (r["x"], r["y"], r["draw"].tobytes()) == (q["x"], q["y"], q["draw"].tobytes())
        for r, q in zip(a, b, strict=True)
    )


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def ray_session():
    """One local Ray for the module (2 CPUs, no dashboard); this module's functions travel
    by value, rehabctl by import (the workers inherit PYTHONPATH)."""
    import ray  # the test extra installs it (a missing Ray fails here, it is not skipped)
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def pools():
    """Two-worker local pools, one per start method (created before Ray starts: the Ray tests
    come last in this module)."""
    with (
        LocalExecutor(2, start_method="fork") as fork,
        LocalExecutor(2, start_method="spawn") as sp,
    ):
        yield {"fork": fork, "spawn": sp}


@pytest.fixture(params=["fork", "spawn"])
def local2(request, pools):
    return pools[request.param]


# ----------------------------------------------------------------------------- seeds, tasks
def test_task_seed_is_a_function_of_root_and_key():
    key = "sweep_chi100_r3"
    words = np.frombuffer(__import__("hashlib").sha256(key.encode()).digest(), dtype="<u4")
    oracle = np.random.SeedSequence(5, spawn_key=tuple(int(w) for w in words))
    assert task_seed(5, key) == int(oracle.generate_state(1, np.uint64)[0])
    seeds = {task_seed(5, f"k{i}") for i in range(200)}
    assert len(seeds) == 200  # distinct keys, distinct seeds
    assert task_seed(5, key) != task_seed(6, key)
    assert all(0 <= s < 2**64 for s in seeds)
    for bad in (-1, 1.5, "1", True):
        with pytest.raises(ParameterError, match="root_seed"):
            task_seed(bad, key)
    with pytest.raises(ParameterError, match="key"):
        task_seed(0, "")


def test_tasks_need_importable_functions_and_unique_keys():
    with pytest.raises(ParameterError, match="importable"):
        Task("a", lambda: 1)

    def local_fn():
        return 1

    with pytest.raises(ParameterError, match="importable"):
        Task("a", local_fn)
    with pytest.raises(ParameterError, match="key"):
        Task("", fail_if_odd, (0,))
    with pytest.raises(ParameterError, match="unique"):
        LocalExecutor(1).map([Task("a", fail_if_odd, (0,)), Task("a", fail_if_odd, (2,))])
    with pytest.raises(ParameterError, match="Task"):
        LocalExecutor(1).map([fail_if_odd])


def test_options_are_checked_before_any_work(monkeypatch):
    assert isinstance(executor_from_options(), LocalExecutor)
    assert executor_from_options("local", workers=3).workers == 3
    ex = executor_from_options("ray", "auto", 2)
    assert isinstance(ex, RayExecutor) and ex._ray is None  # nothing started yet
    for kwargs, match in (
        ({"engine": "dask"}, "'engine' must be one of local, ray"),
        ({"workers": 0}, "'workers' must be an integer >= 1"),
        ({"workers": -2}, "'workers'"),
        ({"workers": 1.5}, "'workers'"),
        ({"address": "auto"}, "'address'"),
    ):
        with pytest.raises(ParameterError, match=match):
            executor_from_options(**kwargs)
    monkeypatch.setattr(engine.options, "ray_available", lambda: False)
    with pytest.raises(ParameterError, match=r"rehabctl\[ray\]"):
        executor_from_options("ray")


# ----------------------------------------------------------------------------- both engines
# Each check runs on the local pools (fork and spawn) here and on Ray at the end of the module.
def check_results_in_task_order_and_one_progress_call_per_task(executor, tmp_path):
    # later tasks finish first, so completion order differs from task order
    tasks = tasks_square(6, delay=lambda i: 0.05 * (6 - i))
    seen: list[tuple[str, int]] = []
    out = executor.map(tasks, progress=lambda k: seen.append((k, os.getpid())))
    assert [r["y"] for r in out] == [i * i for i in range(6)]
    assert sorted(k for k, _ in seen) == sorted(t.key for t in tasks)  # each key once
    assert {pid for _, pid in seen} == {os.getpid()}  # the bar is driven from this process
    assert len({r["pid"] for r in out} - {os.getpid()}) >= 1  # ran in worker processes
    assert same(out, LocalExecutor(1).map(tasks))  # = in this process, one by one


def check_failures_are_listed_after_the_other_tasks_finish(executor, tmp_path):
    tasks = [Task(f"x{i}", fail_if_odd, (i,)) for i in range(6)]
    with pytest.raises(SweepError) as info:
        executor.map(tasks)
    err = info.value
    assert [f.key for f in err.failures] == ["x1", "x3", "x5"]
    assert all(f.error == f"ValueError: odd input {f.key[1]}" for f in err.failures)
    assert "fail_if_odd" in err.failures[0].traceback  # the worker's traceback
    assert err.results == {"x0": 0, "x2": 2, "x4": 4}
    assert str(err).splitlines() == [
        "3 of 6 tasks failed:",
        "  x1: ValueError: odd input 1",
        "  x3: ValueError: odd input 3",
        "  x5: ValueError: odd input 5",
    ]


def check_a_killed_worker_is_replaced_and_its_task_retried(executor, tmp_path):
    tasks = [Task(f"t{i}", die_on_first_attempt, (i, str(tmp_path))) for i in range(5)]
    out = executor.map(tasks)
    assert runs(tmp_path, "t1") == 2  # killed once, then run again
    assert same(out, LocalExecutor(1).map(tasks_square(5)))  # identical to an undisturbed run


def check_checkpointed_sweep_resumes_without_rerunning_finished_tasks(executor, tmp_path):
    marks, ckpt = tmp_path / "runs", tmp_path / "ckpt"
    marks.mkdir()
    tasks = [Task(f"t{i}", fail_once, (i, str(marks))) for i in range(5)]
    with pytest.raises(SweepError, match="t2: RuntimeError: interrupted"):
        executor.map(tasks, checkpoint=ckpt)
    assert len(list(ckpt.glob("*.pkl"))) == 4
    ticks: list[str] = []
    assert executor.map(tasks, checkpoint=ckpt, progress=ticks.append) == [0, 10, 20, 30, 40]
    assert sorted(ticks) == [t.key for t in tasks]  # loaded tasks tick the bar too
    assert [runs(marks, f"t{i}") for i in range(5)] == [1, 1, 2, 1, 1]
    assert executor.map(tasks, checkpoint=ckpt) == [0, 10, 20, 30, 40]
    assert [runs(marks, f"t{i}") for i in range(5)] == [1, 1, 2, 1, 1]  # nothing re-ran


CHECKS = [
    check_results_in_task_order_and_one_progress_call_per_task,
    check_failures_are_listed_after_the_other_tasks_finish,
    check_a_killed_worker_is_replaced_and_its_task_retried,
    check_checkpointed_sweep_resumes_without_rerunning_finished_tasks,
]


@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
def test_local_engine(check, local2, tmp_path):
    check(local2, tmp_path)


# ----------------------------------------------------------------------------- local engine
def test_a_task_that_always_kills_its_worker_fails_after_the_retries():
    with (
        LocalExecutor(2, max_retries=1, start_method="fork") as ex,
        pytest.raises(SweepError) as info,
    ):
        ex.map([Task(f"k{i}", always_die, (i,)) for i in range(4)])
    (f,) = info.value.failures
    assert f.key == "k0" and f.error == "worker process died (2 attempts)"
    assert info.value.results == {"k1": 1, "k2": 2, "k3": 3}


@pytest.mark.parametrize("max_retries", [0, 2])
@pytest.mark.parametrize("killer_first", [True, False], ids=["killer-first", "innocent-first"])
def test_an_innocent_task_beside_a_killer_always_succeeds(killer_first, max_retries, tmp_path):
    """Both tasks run at once; the killer's death also takes the innocent task (still blocked
    in its first run). Neither is charged for that break: each runs again alone, the innocent
    one finishes and the killer is charged only for its own deaths, alone (the rule used to
    charge both, so with max_retries = 0 the innocent task failed too)."""
    k, i = (0, 1) if killer_first else (1, 0)
    tasks = [None, None]
    tasks[k] = Task(f"t{k}", kill_worker, (k, str(tmp_path)))
    tasks[i] = Task(f"t{i}", innocent, (i, str(tmp_path)))
    with (
        LocalExecutor(2, max_retries=max_retries, start_method="fork") as ex,
        pytest.raises(SweepError) as info,
    ):
        ex.map(tasks)
    (f,) = info.value.failures
    assert f.key == f"t{k}" and f.error == f"worker process died ({max_retries + 1} attempts)"
    assert info.value.results == {f"t{i}": 10 * i}
    assert runs(tmp_path, f"t{i}") == 2  # lost beside the killer once, then alone: finished
    assert runs(tmp_path, f"t{k}") == 1 + max_retries + 1  # beside it, then alone each time


def test_seed_studies_run_on_the_given_executor_checkpointed_under_their_own_keys(tmp_path):
    """run_seeds (every reproduction's seed study): the tasks go to the executor passed down,
    keyed "<key>-<seed>", one progress tick per seed; two studies sharing a checkpoint folder
    never share a key, and a second run loads every seed instead of running it."""
    from rehabctl.experiments.seeds import run_seeds

    class Spy(LocalExecutor):
        def __init__(self):
            super().__init__(1)
            self.keys: list[str] = []

        def _execute(self, tasks, todo, done, failed):
            self.keys += [tasks[i].key for i in todo]
            super()._execute(tasks, todo, done, failed)

    ckpt, ex = tmp_path / "ckpt", Spy()
    virtual = {"folder": str(tmp_path), "name": "virtual"}
    robot = {"folder": str(tmp_path), "name": "robot"}
    ticks: list[str] = []
    a = run_seeds(seed_task, virtual, [1, 2], executor=ex, checkpoint=ckpt, progress=ticks.append)
    b = run_seeds(
        seed_task, robot, [1, 2], executor=ex, checkpoint=ckpt, key="seed_robot", label=" (robot)"
    )
    assert ex.keys == ["seed-1", "seed-2", "seed_robot-1", "seed_robot-2"]
    assert ticks == ["seed 1", "seed 2"]
    assert len(list(ckpt.glob("*.pkl"))) == 4
    assert a == b == {s: {"seed": s, "draw": np.random.default_rng(s).normal()} for s in (1, 2)}
    ex.keys.clear()
    assert run_seeds(seed_task, virtual, [1, 2], executor=ex, checkpoint=ckpt) == a
    assert ex.keys == []  # loaded from the checkpoint, not run again
    assert [runs(tmp_path, f"{n}-{s}") for n in ("virtual", "robot") for s in (1, 2)] == [1] * 4


def test_worker_state_is_built_once_per_process(local2):
    out = local2.map([Task(f"c{i}", use_costly, (i,)) for i in range(8)])
    builds: dict[int, set[int]] = {}
    for pid, n in out:
        builds.setdefault(pid, set()).add(n)
    assert len(builds) == 2  # both workers ran tasks
    assert all(len(b) == 1 and min(b) >= 1 for b in builds.values())  # built once, then reused
    before = _BUILDS["n"]
    LocalExecutor(1).map([Task(f"c{i}", use_costly, (i,)) for i in range(3)])
    assert _BUILDS["n"] - before <= 1


def test_checkpoint_key_covers_arguments_and_code(tmp_path, monkeypatch):
    a = Task("k", square_after, (2, 0.0))
    assert task_digest(a) == task_digest(Task("k", square_after, (2, 0.0)))
    assert task_digest(a) != task_digest(Task("k", square_after, (3, 0.0)))
    assert task_digest(a) != task_digest(Task("j", square_after, (2, 0.0)))
    assert task_digest(a) != task_digest(Task("k", fail_if_odd, (2, 0.0)))
    store = Checkpoint(tmp_path)
    p = store.path(a)
    store.save(p, {"v": np.arange(3.0)})
    assert np.array_equal(store.load(p)["v"], np.arange(3.0))
    assert list(tmp_path.iterdir()) == [p]  # no temporary file left behind
    monkeypatch.setattr(engine.task, "code_fingerprint", lambda: "other code")
    assert store.path(a) != p  # edited code: the old result is not reused
    (tmp_path / "f").write_text("")
    with pytest.raises(ParameterError, match="folder"):
        Checkpoint(tmp_path / "f")


_SWEEP = """
import sys
from rehabctl.engine import LocalExecutor, Task
from test_engine import square_after
tasks = [Task(f"t{{i}}", square_after, (i, 0.4, {marks!r})) for i in range(8)]
with LocalExecutor({workers}) as ex:
    out = ex.map(tasks, checkpoint={ckpt!r}, progress=lambda k: print(k, flush=True))
print("done", sum(r["y"] for r in out), flush=True)
"""


@pytest.mark.parametrize(
    ("workers", "sig"),
    [(1, signal.SIGKILL), (2, signal.SIGINT)],
    ids=["crash-in-process", "ctrl-c-on-a-pool"],
)
def test_a_crashed_or_interrupted_sweep_resumes_from_its_checkpoint(tmp_path, workers, sig):
    """A sweep in its own process is killed (SIGKILL: a crash) or interrupted (SIGINT: Ctrl-C)
    after 3 finished tasks; started again, it runs only the tasks without a checkpoint."""
    marks, ckpt = tmp_path / "runs", tmp_path / "ckpt"
    marks.mkdir()
    code = textwrap.dedent(_SWEEP.format(marks=str(marks), ckpt=str(ckpt), workers=workers))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([SRC, HERE])}
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env
    )
    finished = [proc.stdout.readline().strip() for _ in range(3)]
    proc.send_signal(sig)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    stored = len(list(ckpt.glob("*.pkl")))
    assert 3 <= stored < 8
    before = {f"t{i}": runs(marks, f"t{i}") for i in range(8)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[-1] == f"done {sum(i * i for i in range(8))}"
    for key in finished:  # reported finished before the kill: loaded, not run again
        assert runs(marks, key) == before[key] == 1
    assert sum(runs(marks, f"t{i}") - before[f"t{i}"] for i in range(8)) == 8 - stored


def test_pools_fork_only_while_no_other_thread_runs():
    import threading

    from rehabctl.engine.local import start_method

    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert start_method() == "spawn"  # a thread (e.g. a progress bar's) could hold a lock
    finally:
        stop.set()
        other.join()
    if sys.platform == "linux" and threading.active_count() == 1:
        assert start_method() == "fork"


def test_a_reproduction_keeps_its_checkpoint_until_written(tmp_path):
    """run_experiment (what `rehabctl reproduce` calls): an interrupted run leaves the finished
    tasks in RESULTS/NAME/.checkpoint, the next run loads them, and the folder goes once the
    results are written."""
    from dataclasses import dataclass
    from types import SimpleNamespace

    from rehabctl.experiments import ExperimentResult, run_experiment

    marks = tmp_path / "runs"
    marks.mkdir()

    @dataclass(frozen=True)
    class Cfg:
        workers: int = 1

    def run(cfg, progress=None, executor=None, checkpoint=None):
        tasks = [Task(f"t{i}", fail_once, (i, str(marks))) for i in range(4)]
        values = executor.map(tasks, checkpoint=checkpoint)
        return ExperimentResult("toy", "toy", "", {"workers": cfg.workers}, {"v": values}, [])

    module, folder = SimpleNamespace(run=run), tmp_path / "toy"
    with pytest.raises(SweepError, match="t2"):
        run_experiment(module, Cfg(), folder, executor=LocalExecutor(1))
    assert len(list((folder / ".checkpoint").glob("*.pkl"))) == 3
    res = run_experiment(module, Cfg(), folder, executor=LocalExecutor(1), workers=3)
    assert res.metrics["v"] == [0, 10, 20, 30] and res.parameters["workers"] == 3
    assert [runs(marks, f"t{i}") for i in range(4)] == [1, 1, 2, 1]
    assert not (folder / ".checkpoint").exists() and (folder / "metrics.json").exists()


# ----------------------------------------------------------------------------- CLI options
BAD_OPTIONS = [
    (["--engine", "dask"], "error: 'engine' must be one of local, ray; got 'dask'"),
    (["--workers", "0"], "error: 'workers' must be an integer >= 1, got 0"),
    (["--workers", "-3"], "error: 'workers' must be an integer >= 1, got -3"),
    (["--address", "auto"], "error: 'address' is an option of the ray engine"),
]


def sweep_commands(path_file: Path) -> list[list[str]]:
    """Every command that runs a sweep and writes to ``--out``."""
    return [
        ["reproduce", "vcac-ellipse"],
        ["reproduce", "all"],
        ["placement", "map", "--grid", "2", "2", "1"],
        ["placement", "optimise", str(path_file)],
        ["placement", "reproduce"],
    ]


@pytest.mark.parametrize(("args", "message"), BAD_OPTIONS)
def test_cli_rejects_bad_engine_options_in_one_line(args, message, tmp_path_factory):
    from rehabctl.cli import app

    path_file = tmp_path_factory.mktemp("path") / "path.npy"
    np.save(path_file, np.array([[0.5, 0.0, 0.3], [0.5, 0.1, 0.3], [0.6, 0.1, 0.3]]))
    for cmd in sweep_commands(path_file):
        out = tmp_path_factory.mktemp("out")
        r = CLI.invoke(app, [*cmd, *args, "--out", str(out)])
        assert r.exit_code == 2, (cmd, r.output)
        assert r.output.strip().splitlines() == [r.output.strip()], cmd  # one line
        assert r.output.startswith(message), (cmd, r.output)
        assert not any(out.iterdir()), cmd  # before any work


@pytest.mark.parametrize(("args", "message"), BAD_OPTIONS)
def test_cohort_and_study_commands_reject_bad_engine_options_before_any_work(
    args, message, tmp_path
):
    """The sessions layer's sweeps (a cohort, a study's virtual participants): the same checks,
    one line, exit 2, and no database created."""
    from rehabctl.cli import app

    db = tmp_path / "x.db"
    for cmd in (["cohort", "simulate", "--patients", "1"], ["study", "simulate", "paper002"]):
        r = CLI.invoke(app, [*cmd, *args, "--db", str(db)])
        assert r.exit_code == 2, (cmd, r.output)
        assert r.output.strip().splitlines() == [r.output.strip()], cmd
        assert r.output.startswith(message), (cmd, r.output)
        assert not db.exists(), cmd


def test_cli_says_how_to_install_ray(monkeypatch, tmp_path):
    from rehabctl.cli import app

    monkeypatch.setattr(engine.options, "ray_available", lambda: False)
    r = CLI.invoke(app, ["reproduce", "vcac-ellipse", "--engine", "ray", "--out", str(tmp_path)])
    assert r.exit_code == 2
    assert r.output.strip() == (
        "error: engine 'ray' needs the Ray package: pip install 'rehabctl[ray]'"
    )


def test_engine_bench_reports_a_ray_that_cannot_start_and_keeps_the_local_numbers(monkeypatch):
    """`rehabctl bench --case engine` on a machine where Ray's start times out: the error is in
    the results and the tables, the extrapolation (which needs Ray's numbers) is left out."""
    import ray
    from rich.console import Console

    from rehabctl.bench import sweep_scaling as bench

    def timeout(**kw):
        raise Exception("The current node timed out during startup.\nmore text")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", timeout)
    assert bench._start_ray() == (False, "Exception: The current node timed out during startup.")
    local = {"start_method": "fork", "t1_s": 2.0, "t2_s": 1.1, "t2_first_s": 1.2}
    result = {
        "scaling": {
            "sweep": "cobot-fixture, 2 trials (quick)",
            "repeat": 1,
            "trials": 2,
            "ray_error": "Exception: timed out",
            "two_workers": [{**local, "speedup": 2.0 / 1.1, "cpu_bound_speedup": 1.9}],
        },
        "overhead": [
            {"engine": "in process", "workers": 1, "start_s": 0.0, "per_task_ms": 0.002},
            {"engine": "ray (local, 2 CPUs)", "workers": 2, "error": "Exception: timed out"},
        ],
    }
    assert bench.cohort(result) == []
    console = Console(record=True, width=200)
    for table in bench.tables(result):
        console.print(table)
    text = console.export_text()
    assert "ray: not measured (Exception: timed out)" in text
    assert "— (Exception: timed out)" in text and "1.82×" in text


# ----------------------------------------------------------------------------- Ray (last)
# Every test from here on uses the module's Ray session.
#: metrics.json entries that are durations or timestamps (they differ between any two runs);
#: everything else must be byte-identical between engines
DURATIONS = {
    "timing": ("wall_s_by_group", "wall_s_total", "mean_trial_wall_s", "mean_step_us"),
    "trial": ("wall_s",),
    "map": ("seconds", "points_per_second"),
}


def reproducible_metrics(folder: Path) -> str:
    """metrics.json without its durations and timestamp, in the file's own formatting."""
    d = json.loads((folder / "metrics.json").read_text())
    del d["provenance"]["created_utc"]
    for key in DURATIONS["timing"]:
        del d["metrics"]["timing"][key]
    for trial in d["metrics"]["trials"].values():
        for key in DURATIONS["trial"]:
            del trial[key]
    return json.dumps(d, indent=2) + "\n"


def small_cobot_config():
    from dataclasses import replace

    from rehabctl.experiments import cobot_fixture as cf

    return replace(
        cf.default_config(seed=3),
        chis=(100.0, 2500.0),
        deltas=(0.02,),
        repetitions=2,
        condition_chi=2500.0,
        condition_delta=0.02,
        assist=(1.0,),
        laps=0.1,
        convergence_check=False,
    )


MAP_GRID = ((0.2, 0.6, 5), (-0.3, 0.3, 5), (0.1, 0.5, 3))


@pytest.fixture(scope="module")
def local_runs(tmp_path_factory):
    """The local runs, made before Ray starts in this process (so the pools can fork, as on
    the command line): the small cobot sweep with the experiment's default (2 local
    processes), written out, and a payload map on 2 local processes."""
    from rehabctl import placement as pl
    from rehabctl.experiments import cobot_fixture as cf
    from rehabctl.experiments import write
    from rehabctl.robots import panda

    folder = tmp_path_factory.mktemp("local")
    write(cf.run(small_cobot_config()), folder / "cobot")
    arm = pl.Arm.from_robot(panda())
    pmap = pl.compute_map(arm, pl.WorkspaceGrid(*MAP_GRID), "horizontal", seed=4, workers=2)
    return folder / "cobot", arm, pmap


def test_cobot_fixture_sweep_gives_the_same_bytes_on_ray_and_local(
    local_runs, ray_session, tmp_path
):
    """8 trials: today's local pool (the experiment's default) and Ray (2 workers)."""
    from rehabctl.experiments import cobot_fixture as cf
    from rehabctl.experiments import write

    cfg = small_cobot_config()
    local = local_runs[0]
    ticks: list[str] = []
    write(cf.run(cfg, ticks.append, executor=RayExecutor(workers=2)), tmp_path / "ray")
    assert len(ticks) == cf.n_trials(cfg) == 8  # the progress bar ticks once per trial on Ray
    assert reproducible_metrics(local) == reproducible_metrics(tmp_path / "ray")
    files = sorted(p.name for p in (local / "series").glob("*.parquet"))
    assert len(files) == 8
    assert files == sorted(p.name for p in (tmp_path / "ray" / "series").glob("*.parquet"))
    for name in files:
        a = (local / "series" / name).read_bytes()
        assert a == (tmp_path / "ray" / "series" / name).read_bytes(), name


def test_placement_map_gives_the_same_bytes_on_ray_and_local(local_runs, ray_session):
    from rehabctl import placement as pl

    _, arm, local = local_runs
    grid = pl.WorkspaceGrid(*MAP_GRID)
    ray_map = pl.compute_map(arm, grid, "horizontal", seed=4, executor=RayExecutor(workers=2))
    for field in ("status", "fz_down", "fz_eq3", "manipulability", "q", "iterations"):
        assert getattr(local, field).tobytes() == getattr(ray_map, field).tobytes(), field
    assert np.any(local.feasible())  # a map with reached points, not an empty one
    meta = [
        {k: v for k, v in m.meta.items() if k not in DURATIONS["map"]} for m in (local, ray_map)
    ]
    assert meta[0] == meta[1]


def small_ellipse_config(seed=None, robot=False):
    """The vcac-ellipse reproduction shortened for a test: 6 s trials, 3 seeds (its seed
    study: seeds 0–2, two of them tasks)."""
    from dataclasses import replace

    from rehabctl.experiments import vcac_ellipse

    return replace(vcac_ellipse.default_config(seed, robot), duration=6.0, seeds=3)


@pytest.fixture(scope="module")
def local_ellipse(tmp_path_factory):
    """`rehabctl reproduce vcac-ellipse --virtual --workers 2` (shortened) on the local
    engine (the same options as the Ray run but the engine: `--workers` is recorded in the
    configuration written to metrics.json)."""
    from rehabctl.cli import app
    from rehabctl.experiments import vcac_ellipse_robot

    out = tmp_path_factory.mktemp("ellipse_local")
    mp = pytest.MonkeyPatch()
    mp.setattr(vcac_ellipse_robot, "default_config", small_ellipse_config)
    try:
        r = CLI.invoke(
            app, ["reproduce", "vcac-ellipse", "--virtual", "--workers", "2", "--out", str(out)]
        )
    finally:
        mp.undo()
    assert r.exit_code == 0, r.output
    return out / "vcac-ellipse"


def test_cli_reproduction_on_ray_gives_the_local_bytes(
    local_ellipse, ray_session, tmp_path, monkeypatch
):
    """`rehabctl reproduce vcac-ellipse --virtual --engine ray` end to end: its seed study runs
    on Ray (the seeds' tasks ran in Ray workers), and metrics.json (up to its timestamp) and
    every Parquet series are the bytes of the local run."""
    from rehabctl.cli import app
    from rehabctl.experiments import vcac_ellipse_robot

    monkeypatch.setattr(vcac_ellipse_robot, "default_config", small_ellipse_config)
    on_ray: list[str] = []
    execute = RayExecutor._execute

    def spy(self, tasks, todo, done, failed):
        on_ray.extend(tasks[i].key for i in todo)
        return execute(self, tasks, todo, done, failed)

    monkeypatch.setattr(RayExecutor, "_execute", spy)
    args = ["reproduce", "vcac-ellipse", "--virtual", "--out", str(tmp_path)]
    r = CLI.invoke(app, [*args, "--engine", "ray", "--workers", "2"])
    assert r.exit_code == 0, r.output
    assert on_ray == ["seed-1", "seed-2"]  # the seed study's tasks went to Ray
    assert "vcac-ellipse: 5/5 paper claims hold" in r.output
    ray_dir = tmp_path / "vcac-ellipse"
    assert not (ray_dir / ".checkpoint").exists()  # removed once written
    metrics = [json.loads((d / "metrics.json").read_text()) for d in (local_ellipse, ray_dir)]
    assert {c["n"] for c in metrics[1]["seeds"]["claims"].values()} == {3}  # three seeds
    for m in metrics:
        del m["provenance"]["created_utc"]  # the only entry that differs
    assert metrics[0] == metrics[1]
    files = sorted(p.name for p in (local_ellipse / "series").glob("*.parquet"))
    assert len(files) == 4
    for name in files:
        assert (local_ellipse / "series" / name).read_bytes() == (
            ray_dir / "series" / name
        ).read_bytes(), name


def test_cli_sweep_on_ray_shows_one_progress_bar_over_tasks(ray_session, tmp_path):
    from rehabctl.cli import app

    args = ["placement", "map", "--grid", "4", "4", "2", "-o", "down", "--out", str(tmp_path)]
    r = CLI.invoke(app, [*args, "--engine", "ray", "--workers", "2"])
    assert r.exit_code == 0, r.output
    assert "map down" in r.output and "32/32 points" in r.output
    assert (tmp_path / "map_down.npz").exists()


# ----------------------------------------------------------------------------- Ray behaviours
@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
def test_ray_engine(check, ray_session, tmp_path):
    check(RayExecutor(workers=2), tmp_path)

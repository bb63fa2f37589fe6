"""The ``rehabctl`` command line (typer)."""

from __future__ import annotations

import contextlib
import importlib
import json
import os
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from . import cli_checks as check
from .cli_engine import AddressOpt, EngineOpt, WorkersOpt, executor_or_exit, sweep_failed

# Headless offscreen rendering (MuJoCo reads this when it is first imported).
os.environ.setdefault("MUJOCO_GL", "egl")

app = typer.Typer(
    help="rehabctl: constrained admittance control for rehabilitation robots — benchmarks, "
    "C export and reproductions of the papers' experiments.",
    no_args_is_help=True,
    add_completion=False,
    cls=check.OneLineErrors,  # user errors: one line on stderr, exit code 2 (cli_checks)
)
console = Console()

#: ``--json`` of the commands that print results (bench, soak, placement bench)
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the results as JSON.")]
#: ``--out`` of the commands that write a results folder (reproduce, placement reproduce)
ResultsOpt = Annotated[
    Path, typer.Option("--out", help="Results folder.", callback=check.output_folder)
]


def _case_names() -> list[str]:
    from .bench.cases import CASES

    return list(CASES)


def _bench_case_names() -> list[str]:
    """``rehabctl bench --case``: the controller cases and the engine's benchmark."""
    return [*_case_names(), "engine"]


def _controller_spec(spec: str) -> str:
    """A preset of rehabctl.bench.cases or an importable 'package.module:function'."""
    if spec in _case_names():
        return spec
    mod, sep, fn = spec.partition(":")
    if not sep:
        raise typer.BadParameter(
            f"unknown controller {spec!r}: use one of {', '.join(_case_names())} or "
            "'module:function'"
        )
    try:
        if not callable(getattr(importlib.import_module(mod), fn)):
            raise AttributeError(f"{fn!r} is not callable")
    except (ImportError, AttributeError, ValueError) as exc:
        raise typer.BadParameter(f"cannot load {spec!r}: {exc}") from exc
    return spec


def _load_controller(spec: str):
    """A preset name from rehabctl.bench.cases or 'package.module:function'."""
    from .bench.cases import CASES

    if spec in CASES:
        return CASES[spec]().controller
    if ":" not in spec:
        raise typer.BadParameter(
            f"unknown controller {spec!r}: use one of {sorted(CASES)} or 'module:function'"
        )
    mod, _, fn = spec.partition(":")
    try:
        return getattr(importlib.import_module(mod), fn)()
    except (ImportError, AttributeError) as exc:
        raise typer.BadParameter(f"cannot load {spec!r}: {exc}") from exc


@app.command()
def bench(
    ctx: typer.Context,
    json_out: JsonOpt = False,
    case: Annotated[
        list[str] | None,
        typer.Option(
            "--case",
            help="Only these cases (repeatable); 'engine': the sweep engine's scaling 1 → 2 "
            "workers and per-task overhead (minutes).",
            callback=check.one_of(_bench_case_names, "case"),
        ),
    ] = None,
    quick: Annotated[bool, typer.Option(help="Fewer iterations (smoke run).")] = False,
    comparison: Annotated[
        bool,
        typer.Option(
            help="Also time the comparison study's controllers (per tick; not with --case or "
            "--device)."
        ),
    ] = True,
    device: Annotated[
        str | None,
        typer.Option(
            help="Time paper 002's controller through this device URL (franka://HOST, "
            "sim:…) for 60 s (--quick: 5 s), beside sim:panda; instead of the cases (no "
            "--case, no --comparison)."
        ),
    ] = None,
) -> None:
    """Time one controller step: compiled kernel from C and from Python, and the numpy oracle.

    All numbers come from the same run on this machine (ns per step, best of several
    repetitions); compare ratios, not absolute times, across machines.
    """
    from .errors import ParameterError

    if device is not None and (ignored := check.given(ctx, "case", "comparison")):
        raise ParameterError(
            f"{ignored[0]} does not go with '--device' (which times paper 002's controller "
            "through the device, and nothing else): give one or the other"
        )
    if case and (ignored := check.given(ctx, "comparison")):
        raise ParameterError(
            f"{ignored[0]} does not go with '--case' (which times the cases named, and never "
            "the comparison): give one or the other"
        )
    if device is not None:
        from .devices.cli import bench_device

        return bench_device(device, quick=quick, json_out=json_out)
    from .bench import report

    if case and "engine" in case:
        _bench_engine(quick, json_out)
        case = [c for c in case if c != "engine"]
        if not case:
            return

    with (
        console.status("benchmarking…", spinner="dots")
        if not json_out
        else contextlib.nullcontext()
    ):
        payload = report.run(case or None, quick=quick, comparison=comparison)
    if json_out:
        typer.echo(json.dumps(payload, indent=2))
        return
    out = Console(width=max(console.width, 160))  # the tables are wider than 80 columns
    for part in report.tables(payload):
        out.print(part)


@app.command()
def export(
    controller: Annotated[
        str,
        typer.Argument(
            help="Preset ('ellipse', 'sine14') or 'module:function' returning a controller.",
            callback=_controller_spec,
        ),
    ],
    out: Annotated[
        Path,
        typer.Option("--out", help="Folder for the .c/.h pair.", callback=check.output_folder),
    ] = Path("export"),
    prefix: Annotated[
        str, typer.Option(help="C symbol prefix and file name.", callback=check.c_identifier)
    ] = "vcac",
    fast_paths: Annotated[
        bool,
        typer.Option(
            "--fast-paths/--straight-line",
            help="Skip the rare branches where they are zero (cheaper median), or evaluate "
            "everything on every call (the same cost on every call: for a worst-case budget).",
        ),
    ] = True,
) -> None:
    """Write a controller's kernels as a dependency-free C99 .c/.h pair.

    The header documents the calling convention: packed input/output buffers, the parameter
    vector (defaults in PREFIX_params) and caller-owned work memory; no allocation.
    """
    ctrl = _load_controller(controller)
    import inspect

    # controllers without fast paths export straight-line code anyway: no choice to pass on
    kw = (
        {"fast_paths": fast_paths}
        if "fast_paths" in inspect.signature(ctrl.export_c).parameters
        else {}
    )
    c, h = ctrl.export_c(out, prefix, **kw)
    console.print(f"wrote [bold]{c}[/] and [bold]{h}[/] ({ctrl!r})")


def _experiment_names() -> list[str]:
    from .experiments import REGISTRY

    return ["all", "list", *REGISTRY]


@app.command()
def reproduce(
    experiment: Annotated[
        str,
        typer.Argument(
            help="An experiment name (see `rehabctl reproduce list`) or 'all'.",
            callback=check.one_of(_experiment_names, "experiment"),
        ),
    ] = "all",
    out: ResultsOpt = Path("results"),
    seed: Annotated[
        int | None,
        typer.Option(help="Override the experiments' seed.", callback=check.non_negative),
    ] = None,
    robot: Annotated[
        bool,
        typer.Option(
            "--robot/--virtual",
            help="Robot in the loop (MuJoCo physics, the default) where the experiment has it, "
            "or the virtual dynamics only (perfect tracking, as the paper's analysis assumes).",
        ),
    ] = True,
    engine: EngineOpt = "local",
    address: AddressOpt = None,
    workers: WorkersOpt = None,
) -> None:
    """Reproduce the papers' experiments: figures (PNG), metrics.json, Parquet, report.

    `all` runs every reproduction and writes RESULTS/index.md and index.html. Sweeps run on
    --engine (finished tasks are kept in RESULTS/NAME/.checkpoint until the experiment is
    written, so an interrupted run started again resumes).
    """
    from .experiments import REGISTRY, write_index

    if experiment == "list":
        for name, mod in REGISTRY.items():
            console.print(f"[bold]{name}[/]: {(mod.__doc__ or '').strip().splitlines()[0]}")
        return
    names = list(REGISTRY) if experiment == "all" else [experiment]
    for name in names:
        if name not in REGISTRY:
            raise typer.BadParameter(f"unknown experiment {name!r}; known: {', '.join(REGISTRY)}")
    executor = executor_or_exit(engine, address, workers)
    results = []
    with check.progress_bar(console) as bar:
        for name in names:
            mod = REGISTRY[name]
            cfg = mod.default_config(seed=seed, robot=robot)
            task = bar.add_task(name, total=mod.n_trials(cfg))

            def tick(what: str, task=task, name=name) -> None:
                bar.update(task, advance=1, description=f"{name}: {what}")

            results.append(_run_experiment(mod, cfg, out / name, tick, executor, workers))
            bar.update(task, description=f"{name}: done")
    for r in results:
        console.print(f"{_claims_line(r)} → {out / r.name / 'report.md'}")
    if experiment == "all":
        md, page = write_index(results, out)
        console.print(f"index: {md} and {page}")


def _bench_engine(quick: bool, json_out: bool) -> None:
    """``bench --case engine``: the sweep engine's scaling and per-task overhead, printed as
    tables or JSON (:func:`rehabctl.bench.sweep_scaling.run`)."""
    from .bench import sweep_scaling as engine_bench

    with console.status("benchmarking the engine…") if not json_out else contextlib.nullcontext():
        r = engine_bench.run(quick=quick)
    if json_out:
        typer.echo(json.dumps(r, indent=2))
    else:
        for table in engine_bench.tables(r):
            console.print(table)


def _run_experiment(mod, cfg, folder: Path, tick, executor, workers):
    """:func:`rehabctl.experiments.run_experiment`; a failed sweep prints its failed tasks and
    exits with code 1 (:func:`rehabctl.cli_engine.sweep_failed`)."""
    from .errors import SweepError
    from .experiments import run_experiment

    try:
        return run_experiment(mod, cfg, folder, tick, executor, workers)
    except SweepError as err:
        raise sweep_failed(err) from None


def _claims_line(r) -> str:
    """One result's line: paper claims holding (green when all do), own checks apart, and how
    many claims could not be evaluated (they count as not holding, so they are named)."""
    ok, total = r.paper_claims_holding
    own = r.own_checks
    colour = "green" if ok == total else "red"
    line = (
        f"[{colour}]{r.name}: {ok}/{total} paper claims hold[/], "
        f"{sum(c.holds for c in own)}/{len(own)} own checks"
    )
    if r.not_evaluated:
        line += f" [red]({len(r.not_evaluated)} not evaluated)[/]"
    return line


@app.command()
def info() -> None:
    """Versions, kernel backend and cache folder."""
    import casadi
    import mujoco

    from . import __version__
    from .kernels.codegen import _compiler, _fastcall, cache_dir, compile_flags

    comp = _compiler()
    console.print(
        f"rehabctl {__version__}, casadi {casadi.__version__}, mujoco {mujoco.__version__}"
    )
    console.print(f"C compiler: {comp[1] if comp else 'none (interpreted kernels)'}")
    if comp:
        flags = " ".join(compile_flags("")).replace("-O3", "-O3/-O2 (by size)")
        console.print(f"kernel flags: {flags}", markup=False)
    console.print(f"fast Python call path: {'yes' if _fastcall else 'no (ctypes)'}")
    console.print(f"kernel cache: {cache_dir() / 'kernels'}")


def _soak_targets() -> tuple[str, ...]:
    from .bench import soak

    return soak.TARGETS


@app.command()
def soak(
    steps: Annotated[
        int,
        typer.Option(help="Fuzzed cycles in total (split over targets).", callback=check.positive),
    ] = 10_000_000,
    target: Annotated[
        list[str] | None,
        typer.Option(
            "--target",
            help="Only these targets (repeatable); default: all.",
            callback=check.one_of(_soak_targets, "target"),
        ),
    ] = None,
    seed: Annotated[
        int, typer.Option(help="Seed of the scenario generator.", callback=check.non_negative)
    ] = 0,
    json_out: JsonOpt = False,
) -> None:
    """Fuzz the safety layer and check every command: finite, within its limits, stops in time.

    The inputs: NaN/inf/1e9 wrenches, spikes, sign flips, frozen samples, bad readings, γ
    flipping, stops and resets, singular and flat constraints. Exit code 1 on any violation."""
    from .bench import soak as bench_soak
    from .safety import fuzz

    names = target or list(bench_soak.TARGETS)
    for name in names:
        if name not in bench_soak.TARGETS:
            raise typer.BadParameter(
                f"unknown target {name!r}; known: {', '.join(bench_soak.TARGETS)}"
            )
    results = bench_soak.run_soak(steps, names, seed, console=None if json_out else console)
    if json_out:
        typer.echo(json.dumps([r.as_dict() for r in results], indent=2))
    else:
        console.print(fuzz.soak_table(results))
    if any(r.violations for r in results):
        raise typer.Exit(1)


# ----------------------------------------------------------------------------- sessions
from .sessions.cli import register as _register_sessions  # noqa: E402

_register_sessions(app)  # patient, exercise, session, cohort

# ----------------------------------------------------------------------------- studies
from .study.cli import register as _register_study  # noqa: E402

_register_study(app)  # study run|simulate|report|status|check|list|presets
from .devices.cli import register as _register_devices  # noqa: E402

_register_devices(app)  # device check

# ----------------------------------------------------------------------------- placement
placement_app = typer.Typer(
    help="Workspace payload maps and exercise placement (paper 002 §II, eq. 3, Fig. 2).",
    no_args_is_help=True,
)
app.add_typer(placement_app, name="placement")


from .placement.cli import register as _register_placement  # noqa: E402

_register_placement(placement_app, console)  # placement map|optimise


@placement_app.command("reproduce")
def placement_reproduce(
    fine: Annotated[bool, typer.Option("--fine", help="40×40×20 maps and a 0.02 m layer.")] = False,
    out: ResultsOpt = Path("results"),
    seed: Annotated[
        int | None, typer.Option(help="Override the seed.", callback=check.non_negative)
    ] = None,
    engine: EngineOpt = "local",
    address: AddressOpt = None,
    workers: WorkersOpt = None,
) -> None:
    """`rehabctl reproduce cobot-placement`, optionally with the fine maps."""
    from .experiments import cobot_placement as cp

    cfg = cp.default_config(seed=seed, fine=fine)
    executor = executor_or_exit(engine, address, workers)
    from rich.progress import Progress

    with Progress(console=console) as bar:
        task = bar.add_task(cp.NAME, total=cp.n_trials(cfg))
        tick = lambda w: bar.update(task, advance=1, description=w)  # noqa: E731
        res = _run_experiment(cp, cfg, out / cp.NAME, tick, executor, workers)
    console.print(f"{_claims_line(res)} → {out / cp.NAME / 'report.md'}")


@placement_app.command("bench")
def placement_bench(
    quick: Annotated[bool, typer.Option(help="A 20×20×10 map grid, fewer samples.")] = False,
    json_out: JsonOpt = False,
) -> None:
    """Payload index points/s/core (warm-started IK), map times, PoseIK against mink."""
    from .bench import payload_maps as pb

    with console.status("benchmarking…") if not json_out else contextlib.nullcontext():
        r = pb.run(quick=quick)
    if json_out:
        typer.echo(json.dumps(r, indent=2))
        return
    for t in pb.tables(r):
        console.print(t)
    console.print(f"mink: {r['mink']}")


# ----------------------------------------------------------------------------- live (issue 12)
from .live.cli import live as _live  # noqa: E402

app.command("live")(_live)


def main() -> None:  # pragma: no cover
    app()

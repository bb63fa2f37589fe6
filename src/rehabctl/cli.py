"""The ``rehabctl`` command line (typer)."""

from __future__ import annotations

import importlib
import json
import os
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

# Headless offscreen rendering (MuJoCo reads this when it is first imported).
os.environ.setdefault("MUJOCO_GL", "egl")

app = typer.Typer(
    help="rehabctl: constrained admittance control for rehabilitation robots — benchmarks, "
    "C export and reproductions of the papers' experiments.",
    no_args_is_help=True,
    add_completion=False,
)
console = Console()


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
    json_out: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
    case: Annotated[
        list[str] | None, typer.Option("--case", help="Only these cases (repeatable).")
    ] = None,
    quick: Annotated[bool, typer.Option(help="Fewer iterations (smoke run).")] = False,
) -> None:
    """Time one controller step: compiled kernel from C and from Python, and the numpy oracle.

    All numbers come from the same run on this machine (ns per step, best of several
    repetitions); compare ratios, not absolute times, across machines.
    """
    from .bench import cobot, runner, trials

    with console.status("benchmarking…", spinner="dots") if not json_out else _null():
        results = runner.run(case or None, quick=quick)
        trial_results = (
            [] if case else [fn(duration=3.0 if quick else 30.0) for fn in trials.TRIALS.values()]
        )
        cobot_step = {} if case else cobot.step_timing(number=500 if quick else 5000)
    if json_out:
        payload = {"steps": results, "trials": trial_results, "cobot_tick": cobot_step}
        typer.echo(json.dumps(payload, indent=2))
        return
    out = Console(width=max(console.width, 110))  # the tables are wider than 80 columns
    table = Table(title="rehabctl bench — ns per step (lower is better)")
    for col in (
        "case",
        "n",
        "k",
        "backend",
        "C",
        "Python kernel",
        "Python step()",
        "numpy oracle",
        "oracle/step",
    ):
        if col == "case":
            table.add_column(col, no_wrap=True, min_width=18)
        else:
            table.add_column(col, justify="left" if col == "backend" else "right")
    for r in results:
        c = "—" if r["c_ns"] is None else f"{r['c_ns']:.0f}"
        table.add_row(
            r["case"],
            str(r["n"]),
            str(r["k"]),
            r["backend"],
            c,
            f"{r['python_kernel_ns']:.0f}",
            f"{r['python_step_ns']:.0f}",
            "—" if r["numpy_oracle_ns"] is None else f"{r['numpy_oracle_ns']:.0f}",
            "—" if r["speedup_vs_oracle"] is None else f"{r['speedup_vs_oracle']:.0f}×",
        )
    out.print(table)
    if trial_results:
        tt = Table(title="whole trials (1 kHz)")
        for col in ("trial", "simulated [s]", "wall [s]", "× real time"):
            tt.add_column(col, justify="left" if col == "trial" else "right")
        for r in trial_results:
            tt.add_row(
                r["trial"], f"{r['simulated_s']:g}", f"{r['wall_s']:.3f}", f"{r['x_real_time']:.0f}"
            )
        out.print(tt)
    if cobot_step:
        ct = Table(title="paper 002 controller tick from Python (µs)")
        ct.add_column("part", no_wrap=True)
        ct.add_column("µs", justify="right")
        for key, val in cobot_step.items():
            if isinstance(val, float):
                ct.add_row(key.removesuffix("_us"), f"{val:.2f}")
        out.print(ct)


class _null:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


@app.command()
def export(
    controller: Annotated[
        str,
        typer.Argument(
            help="Preset ('ellipse', 'sine14') or 'module:function' returning a controller."
        ),
    ],
    out: Annotated[Path, typer.Option("--out", help="Folder for the .c/.h pair.")] = Path("export"),
    prefix: Annotated[str, typer.Option(help="C symbol prefix and file name.")] = "vcac",
) -> None:
    """Write a controller's kernels as a dependency-free C99 .c/.h pair.

    The header documents the calling convention: packed input/output buffers, the parameter
    vector (defaults in PREFIX_params) and caller-owned work memory; no allocation.
    """
    ctrl = _load_controller(controller)
    c, h = ctrl.export_c(out, prefix)
    console.print(f"wrote [bold]{c}[/] and [bold]{h}[/] ({ctrl!r})")


@app.command()
def reproduce(
    experiment: Annotated[
        str, typer.Argument(help="An experiment name (see `rehabctl reproduce list`) or 'all'.")
    ] = "all",
    out: Annotated[Path, typer.Option("--out", help="Results folder.")] = Path("results"),
    seed: Annotated[int | None, typer.Option(help="Override the experiments' seed.")] = None,
    robot: Annotated[
        bool,
        typer.Option(
            "--robot/--virtual",
            help="Robot in the loop (MuJoCo physics, the default) where the experiment has it, "
            "or the virtual dynamics only (perfect tracking, as the paper's analysis assumes).",
        ),
    ] = True,
) -> None:
    """Reproduce the papers' experiments: figures (PNG), metrics.json, Parquet, report.

    `all` runs every reproduction and writes RESULTS/index.md and index.html.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from .experiments import REGISTRY, write, write_index

    if experiment == "list":
        for name, mod in REGISTRY.items():
            console.print(f"[bold]{name}[/]: {(mod.__doc__ or '').strip().splitlines()[0]}")
        return
    names = list(REGISTRY) if experiment == "all" else [experiment]
    for name in names:
        if name not in REGISTRY:
            raise typer.BadParameter(f"unknown experiment {name!r}; known: {', '.join(REGISTRY)}")
    results = []
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=console,
    ) as bar:
        for name in names:
            mod = REGISTRY[name]
            cfg = mod.default_config(seed=seed, robot=robot)
            task = bar.add_task(name, total=mod.n_trials(cfg))

            def tick(what: str, task=task, name=name) -> None:
                bar.update(task, advance=1, description=f"{name}: {what}")

            res = mod.run(cfg, progress=tick)
            write(res, out / name)
            results.append(res)
            bar.update(task, description=f"{name}: done")
    for r in results:
        ok = sum(c.holds for c in r.claims)
        colour = "green" if r.all_hold else "red"
        console.print(
            f"[{colour}]{r.name}: {ok}/{len(r.claims)} claims hold[/] → {out / r.name / 'report.md'}"
        )
    if experiment == "all":
        md, page = write_index(results, out)
        console.print(f"index: {md} and {page}")


@app.command()
def info() -> None:
    """Versions, kernel backend and cache folder."""
    import casadi
    import mujoco

    from . import __version__
    from .kernels.codegen import _compiler, _fastcall, cache_dir

    comp = _compiler()
    console.print(
        f"rehabctl {__version__}, casadi {casadi.__version__}, mujoco {mujoco.__version__}"
    )
    console.print(f"C compiler: {comp[1] if comp else 'none (interpreted kernels)'}")
    console.print(f"fast Python call path: {'yes' if _fastcall else 'no (ctypes)'}")
    console.print(f"kernel cache: {cache_dir() / 'kernels'}")


@app.command()
def soak(
    steps: Annotated[int, typer.Option(help="Fuzzed cycles in total (split over targets).")] = (
        10_000_000
    ),
    target: Annotated[
        list[str] | None,
        typer.Option("--target", help="Only these targets (repeatable); default: all."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the scenario generator.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the results as JSON.")] = False,
) -> None:
    """Fuzz the safety layer: NaN/inf/1e9 wrenches, spikes, sign flips, frozen samples,
    bad readings, γ flipping, stops and resets, singular and flat constraints — and check
    every command (finite, within its limits, stops in time). Exit code 1 on any violation."""
    from .safety import fuzz

    names = target or list(fuzz.TARGETS)
    for name in names:
        if name not in fuzz.TARGETS:
            raise typer.BadParameter(f"unknown target {name!r}; known: {', '.join(fuzz.TARGETS)}")
    results = fuzz.run_soak(steps, names, seed, console=None if json_out else console)
    if json_out:
        typer.echo(json.dumps([r.as_dict() for r in results], indent=2))
    else:
        console.print(fuzz.soak_table(results))
    if any(r.violations for r in results):
        raise typer.Exit(1)


def main() -> None:  # pragma: no cover
    app()

"""``rehabctl placement map`` and ``placement optimise``: the payload maps and the placement of an
exercise path from the command line (thin wrappers over :mod:`rehabctl.placement`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from .. import cli_checks as check
from ..cli_engine import AddressOpt, EngineOpt, WorkersOpt, executor_or_exit, sweep_failed

console = Console()


def register(app: typer.Typer, out: Console | None = None) -> None:
    """Add ``map`` and ``optimise`` to the ``placement`` command group.

    Args:
        app: The ``rehabctl placement`` typer group.
        out: The console the commands print on (the command line's own).
    """
    global console
    if out is not None:
        console = out
    app.command("map")(placement_map)
    app.command("optimise")(placement_optimise)


def _orientation_names() -> tuple[str, ...]:
    from .orientations import NAMES

    return tuple(NAMES)


def _check_orientations(names: list[str] | None) -> list[str]:
    from .orientations import NAMES

    names = names or list(NAMES)
    for n in names:
        if n not in NAMES:
            raise typer.BadParameter(f"unknown orientation {n!r}; use {', '.join(NAMES)}")
    return names


def placement_map(
    orientation: Annotated[
        list[str] | None,
        typer.Option(
            "--orientation",
            "-o",
            help="down, horizontal, up (repeatable; default all).",
            callback=check.one_of(_orientation_names, "orientation"),
        ),
    ] = None,
    grid: Annotated[
        tuple[int, int, int], typer.Option(help="Points along x, y, z.", callback=check.positive)
    ] = (40, 40, 20),
    x: Annotated[
        tuple[float, float], typer.Option(help="x range [m].", callback=check.increasing)
    ] = (-0.9, 0.9),
    y: Annotated[
        tuple[float, float], typer.Option(help="y range [m].", callback=check.increasing)
    ] = (-0.9, 0.9),
    z: Annotated[
        tuple[float, float], typer.Option(help="z range [m].", callback=check.increasing)
    ] = (-0.3, 1.2),
    redundancy: Annotated[
        str,
        typer.Option(
            help="'payload' or 'first' IK solution.",
            callback=check.one_of(("payload", "first"), "redundancy"),
        ),
    ] = "payload",
    out: Annotated[
        Path,
        typer.Option(
            "--out", help="Folder for map_*.npz and figures.", callback=check.output_folder
        ),
    ] = Path("results/placement-maps"),
    engine: EngineOpt = "local",
    address: AddressOpt = None,
    workers: WorkersOpt = None,
) -> None:
    """Payload maps of the Panda on a 3-D grid per flange orientation: NPZ files and figures."""
    from ..errors import SweepError
    from ..robots import panda
    from . import WorkspaceGrid, compute_map, workflow
    from .figures import figure_map_3d, figure_map_slices

    g = WorkspaceGrid((*x, grid[0]), (*y, grid[1]), (*z, grid[2]))
    names = _check_orientations(orientation)
    executor = executor_or_exit(engine, address, workers)
    robot, maps = panda(), {}
    with check.progress_bar(console, "points") as bar:
        for o in names:
            task = bar.add_task(f"map {o}", total=g.size)
            try:
                maps[o] = compute_map(
                    robot,
                    g,
                    o,
                    redundancy=redundancy,
                    progress=lambda d, t, task=task: bar.update(task, completed=d),
                    executor=executor,
                )
            except SweepError as err:
                raise sweep_failed(err) from None
    paths = workflow.save_maps(maps, out)
    figure_map_slices(maps).savefig(out / "map_slices.png", dpi=130, bbox_inches="tight")
    figure_map_3d(maps).savefig(out / "map_3d.png", dpi=130, bbox_inches="tight")
    from . import report as placement_report

    table = placement_report.maps_table(maps, f"payload maps {g.shape} → {out}")
    console.print(table)
    console.print("files: " + ", ".join(str(p) for p in paths))


def _placement_maps(maps_dir, names, points, robot, step, executor) -> dict:
    """The maps of ``names`` for the path: loaded from ``maps_dir`` (which must cover the
    path's heights) or computed at its heights (with a progress bar)."""
    from . import workflow

    if maps_dir is not None:
        maps = {o: m for o, m in workflow.load_maps(maps_dir).items() if o in names}
        bad = [o for o, m in maps.items() if not workflow.covers(m, points)]
        if not maps or bad:
            raise typer.BadParameter(
                f"maps in {maps_dir} miss orientations {names} or do not "
                f"cover the path's heights ({bad})"
            )
        return maps
    with check.progress_bar(console, "points") as bar:
        tasks = {}

        def cb(o: str, d: int, t: int) -> None:
            if o not in tasks:
                tasks[o] = bar.add_task(f"layer {o}", total=t)
            bar.update(tasks[o], completed=d)

        return workflow.maps_for_path(
            robot, points, names, step=step, progress=cb, executor=executor
        )


def placement_optimise(
    path_file: Annotated[
        Path,
        typer.Argument(
            help="Path points: .npy, .csv (x,y,z rows) or a rehabctl.path .json.",
            callback=check.input_file,
        ),
    ],
    maps_dir: Annotated[
        Path | None,
        typer.Option(
            "--maps",
            help="Folder of map_*.npz (from "
            "`placement map`); default: compute a layer at the path height.",
            callback=check.input_folder,
        ),
    ] = None,
    index: Annotated[
        str,
        typer.Option(
            help="payload, payload-eq3 or manipulability.",
            callback=check.one_of(("payload", "payload-eq3", "manipulability"), "index"),
        ),
    ] = "payload",
    orientation: Annotated[
        list[str] | None,
        typer.Option(
            "--orientation",
            "-o",
            help="Orientations to search (repeatable; default all).",
            callback=check.one_of(_orientation_names, "orientation"),
        ),
    ] = None,
    n_points: Annotated[
        int | None, typer.Option(help="Resample the path to N points.", callback=check.positive)
    ] = None,
    step: Annotated[
        float, typer.Option(help="Grid step of computed maps [m].", callback=check.positive)
    ] = 0.03,
    seed: Annotated[int, typer.Option(help="Optimiser seed.", callback=check.non_negative)] = 0,
    out: Annotated[
        Path,
        typer.Option(
            "--out", help="Folder for placement.json and the figure.", callback=check.output_folder
        ),
    ] = Path("results/placement"),
    engine: EngineOpt = "local",
    address: AddressOpt = None,
    workers: WorkersOpt = None,
) -> None:
    """Best placement (x, y shift, rotation about the centroid, orientation) of an exercise path:
    max of π = min_k P(φ_k), differential evolution checked against a brute-force grid."""
    from ..errors import ParameterError
    from ..robots import panda
    from . import SearchOptions, load_path_points, optimise_placement
    from . import report as placement_report

    try:
        points = load_path_points(path_file, n_points)
    except ParameterError as exc:
        raise typer.BadParameter(str(exc)) from exc
    names, robot = _check_orientations(orientation), panda()
    executor = executor_or_exit(engine, address, workers)
    maps = _placement_maps(maps_dir, names, points, robot, step, executor)
    with console.status("optimising…"):
        res = optimise_placement(
            points, maps, index=index, options=SearchOptions(seed=seed), executor=executor
        )
    data = placement_report.write_placement(robot, res, maps, points, index, out)
    title = f"placement of {path_file.name} ({len(points)} points), index {index}"
    console.print(placement_report.placement_table(res, title))
    for line in placement_report.summary_lines(res, data):
        console.print(line)
    console.print(f"→ {out / 'placement.json'}, {out / 'placement.png'}")

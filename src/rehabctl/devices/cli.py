"""``rehabctl device check URL``: connect to a device, print what it is, hold it still.

A robot that is unreachable or refuses the connection is one line on stderr and exit code 2
(the app's one-line errors). A check that connects but ends in a fault (a reflex, a lost
connection) prints the report and exits 1.
"""

from __future__ import annotations

import json
from typing import Annotated

import typer
from rich.console import Console

from .. import cli_checks as check

console = Console()

device_app = typer.Typer(help="Robots behind the device seam (sim:…, franka://HOST).",
                         no_args_is_help=True)  # fmt: skip


def _fmt(values, digits: int = 3) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in values) + "]"


@device_app.command("check")
def device_check(
    url: Annotated[str, typer.Argument(help="sim:panda | sim:ur10 | sim:point | franka://HOST")],
    seconds: Annotated[
        float, typer.Option(help="How long to hold the robot still [s].", callback=check.positive)
    ] = 2.0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Connect, print the versions, the state and the limits, and hold the robot still.

    The hold is a joint-space PD about the pose the robot stands in (gravity is compensated by
    the robot); the report gives the drift, the periods of the robot's clock and libfranka's
    control-command success rate.
    """
    from .. import __version__
    from . import open_device, parse_device_url
    from .timing import hold

    scheme, _ = parse_device_url(url)
    dev = open_device(url, **({"paced": True} if scheme == "sim" else {}))
    report: dict = {"device": url, "rehabctl": __version__}
    try:
        if scheme == "franka":
            info = dev.info()  # connects: DeviceUnavailable → one line, exit 2
            report.update(info)
        else:
            report.update({
                "robot": dev.name,
                "torque_limits": dev.torque_limits.tolist(),
            })  # fmt: skip
        dev.reset()
        report["hold"] = hold(dev, seconds)
    finally:
        dev.close()
    h = report["hold"]
    if json_out:
        typer.echo(json.dumps(report, indent=2, default=str))
    else:
        console.print(f"[bold]{url}[/bold]  rehabctl {report['rehabctl']}", highlight=False)
        if scheme == "franka":
            console.print(
                f"pylibfranka {report['pylibfranka']}  robot mode {report['robot_mode']}  "
                f"errors: {report['errors'] or 'none'}",
                highlight=False,
            )
            console.print(f"q [rad]          {_fmt(report['q'])}", highlight=False)
            pose = report["O_T_EE"]
            console.print(f"O_T_EE p [m]     {_fmt(pose[12:15])}", highlight=False)
            console.print(
                f"limits: τ_max {_fmt(report['torque_limits'], 0)} N·m, dτ/dt ≤ "
                f"{report['max_torque_rate']:.0f} N·m/s, low-pass {report['cutoff_frequency']:.0f}"
                " Hz",
                highlight=False,
            )
        else:
            console.print(f"τ_max {_fmt(report['torque_limits'], 0)}", highlight=False)
        p = h["period_ms"]
        line = (
            f"held {h['seconds']:.2f} s: drift {h['max_drift_rad']:.2e} rad, period p50/p99/max "
            f"{p['p50']:.2f}/{p['p99']:.2f}/{p['max']:.2f} ms, real-time factor "
            f"{h['realtime_factor']:.2f}"
        )
        if "success_rate" in h:
            line += (f", success rate {h['success_rate']:.3f} (mean {h['mean_success_rate']:.4f}, "
                     f"min {h['min_success_rate']:.3f})")  # fmt: skip
        console.print(line, highlight=False)
        console.print(f"state {h['state']}, faults {h['faults']}"
                      + (f" ({h['error']})" if h.get("error") else ""), highlight=False)  # fmt: skip
        if h.get("error") and "longest_wait_ms" in h:
            console.print(f"longest wait between two states {h['longest_wait_ms']:.1f} ms, "
                          f"{h['longest_wait_cpu_ms']:.1f} ms of it on the CPU, "
                          f"{h['longest_wait_thread_cpu_ms']:.1f} ms in the driving thread",
                          highlight=False)  # fmt: skip
    if h["state"] != "RUNNING":
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``rehabctl device …`` to the app.

    Args:
        app: The top-level Typer app.
    """
    app.add_typer(device_app, name="device")


def bench_lines(results: list[dict]) -> list[str]:
    """The report of ``rehabctl bench --device``, one block per device.

    Args:
        results: The result dicts of :func:`rehabctl.devices.timing.run` (timings in ms).

    Returns:
        The report's lines, a heading first.
    """
    out = ["rehabctl bench --device: paper 002's Cartesian impedance holding a pose, "
           "state in → torque out [ms]"]  # fmt: skip
    for r in results:
        c, w, p = r["compute_ms"], r["write_ms"], r["period_ms"]
        out.append(f"{r['device']}  ({r['seconds']:.1f} s of robot time, {c['n']} cycles)")
        out.append(f"  compute p50/p99/max {c['p50']:.3f}/{c['p99']:.3f}/{c['max']:.3f}")
        out.append(f"  write   p50/p99/max {w['p50']:.3f}/{w['p99']:.3f}/{w['max']:.3f}")
        out.append(f"  period  p50/p99/max {p['p50']:.2f}/{p['p99']:.2f}/{p['max']:.2f}")
        line = f"  real-time factor {r['realtime_factor']:.2f}"
        if "success_rate" in r:
            line += (f", success rate {r['success_rate']:.3f} (mean {r['mean_success_rate']:.4f},"
                     f" min {r['min_success_rate']:.3f}), late cycles {r['late_cycles']}")  # fmt: skip
        out.append(line)
        out.append(f"  state {r['state']}, faults {r['faults']}"
                   + (f" ({r['error']})" if r.get("error") else ""))  # fmt: skip
    return out


def bench_device(url: str, *, quick: bool = False, json_out: bool = False) -> None:
    """``rehabctl bench --device URL``: :func:`rehabctl.devices.timing.run`, printed.

    Args:
        url: The device URL (``sim:NAME`` or ``franka://HOST``).
        quick: Run for 5 s of robot time instead of 60 s.
        json_out: Print the results as JSON instead of the report.

    Raises:
        ParameterError: ``url`` is not a device URL (named as the ``--device`` option).
    """
    from ..errors import ParameterError
    from . import parse_device_url
    from .timing import run

    try:
        parse_device_url(url)
    except ParameterError as exc:  # the option's name, as session run and study run say it
        raise ParameterError(f"'--device': {exc}") from None
    results = run(url, 5.0 if quick else 60.0)
    if json_out:
        typer.echo(json.dumps(results, indent=2, default=str))
    else:
        for line in bench_lines(results):
            typer.echo(line)
    if any(r["state"] != "RUNNING" for r in results):
        raise typer.Exit(1)

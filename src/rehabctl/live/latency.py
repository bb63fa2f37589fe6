"""Benchmark of the live app with a real browser attached (``rehabctl live --bench SECONDS``).

Not a test: it measures this machine, now. Two numbers:

* **Loop timing** over ``seconds`` (default 300 s) while a headless Chromium (Playwright,
  Debian's ``/usr/bin/chromium``) shows the app and a simulated patient drives the robot round
  the VCAC ellipse (so the loop, the scene and the plots all work): the period error
  |(t_k − t_{k−1}) − 1 ms| — p50, p99, p99.9, max — and the periods beyond 0.2, 1 and 2 ms
  (from the loop's own histogram, :meth:`rehabctl.live.loop.LoopProcess.timing`), beside the
  same numbers of the platform floor (:mod:`.floor`) measured at the same time, and the cause
  of every period late by > 2 ms (:func:`classify`, from the loop's per-cycle records).
* **Drag → display latency**, ``drags`` times: a real mouse drag of the gizmo's y arrow by a
  step; t₀ is the browser's time stamp of the pointer event, t₁ the time at which the browser
  shows the moved handle (its position read-out, sent in the same update as the robot's meshes,
  first changed by more than 0.5 mm). In between, from the loop's per-cycle records: when the
  set-point reached the loop and when the handle had moved 0.5 mm (the admittance's own
  response: with a 10 kg virtual mass this takes tens of ms whatever the software does). The
  software part is total − response.

Browser and server clocks are the same machine's (epoch time in both); the loop's records use
``perf_counter`` and are mapped to epoch time by the offset measured at the start.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from .latency_results import (  # noqa: F401  (re-exported: where they were)
    CAUSES,
    TARGET_LATENCY_MS,
    TARGET_OVER_2MS,
    TARGET_P99_MS,
    OverrunTap,
    _causes,
    classify,
    summary,
    verdict,
)
from .layouts import RECORD

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
Y_AXIS_RGB = (120, 216, 155)  # the gizmo's y arrow as rendered (drei PivotControls, lit)
X_AXIS_RGB = (249, 45, 104)  # its x-axis parts (the red plane handle near the origin)
PANEL_PX = 380  # width of the control panel on the right of a screenshot

_WATCH = """() => {
  // browser time stamps in epoch ms with sub-ms resolution
  const now = () => performance.timeOrigin + performance.now();
  window.__ptr = []; window.__readout = []; window.__frames = []; window.__framing = true;
  window.addEventListener('pointermove',
    e => window.__ptr.push(performance.timeOrigin + e.timeStamp), true);
  let last = '';
  const find = () => [...document.querySelectorAll('p')].find(p => p.textContent.startsWith('handle (x, y, z)'));
  const tick = () => { const el = find(); if (el && el.textContent !== last) {
      last = el.textContent; window.__readout.push([now(), last]); }
    if (window.__framing) window.__frames.push(now());
    requestAnimationFrame(tick); };
  requestAnimationFrame(tick);
}"""


def launch(playwright, viewport=(1100, 720)):
    """Headless Debian Chromium with a fresh user-data dir (never a browser download).

    Args:
        playwright: the started Playwright (``sync_playwright()``).
        viewport: the page's size (width, height) [px].

    Returns:
        The browser context.
    """
    return playwright.chromium.launch_persistent_context(
        tempfile.mkdtemp(prefix="rehabctl-chromium-"),
        executable_path=CHROMIUM,
        headless=True,
        args=CHROMIUM_ARGS,
        viewport={"width": viewport[0], "height": viewport[1]},
    )


def axis_pixels(png: bytes, rgb: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    """(row, col) of the pixels near an axis colour of the gizmo, in the 3-D view.

    Args:
        png: a screenshot of the page (PNG).
        rgb: the axis colour.
        tol: the largest sum of absolute channel differences to the colour.

    Returns:
        The pixels' (row, col), shape (n, 2), the control panel excluded.
    """
    import io

    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
    d = np.abs(img - np.array(rgb)).sum(axis=2)
    rows, cols = np.nonzero(d < tol)
    keep = cols < img.shape[1] - PANEL_PX
    return np.column_stack([rows[keep], cols[keep]])


def y_arrow(png: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Where to grab the gizmo's y arrow, and which way it points on the screen.

    Args:
        png: a screenshot of the page (PNG).

    Returns:
        The grab point (row, col) on the y arrow's shaft [px] and the unit screen direction
        base → tip.

    Raises:
        RuntimeError: the y arrow is not visible.
    """
    px = axis_pixels(png, Y_AXIS_RGB)
    if len(px) < 30:
        raise RuntimeError(f"the gizmo's y arrow is not visible ({len(px)} pixels)")
    c = px.mean(axis=0)
    u = np.linalg.svd(px - c, full_matrices=False)[2][0]
    proj = (px - c) @ u
    red = axis_pixels(png, X_AXIS_RGB)
    origin = red.mean(axis=0) if len(red) else c
    a, b = px[np.argmax(proj)], px[np.argmin(proj)]
    tip = a if np.linalg.norm(a - origin) > np.linalg.norm(b - origin) else b
    base = 2 * c - tip
    return base + 0.7 * (tip - base), (tip - base) / np.linalg.norm(tip - base)


def _steal_ticks() -> int:
    """CPU time taken by the hypervisor from this VM, all CPUs (1/100 s; Linux /proc/stat)."""
    try:
        with open("/proc/stat") as f:
            return int(f.readline().split()[8])
    except (OSError, IndexError, ValueError):
        return 0


def _look_along_x(app) -> None:
    c = app.loop.center
    for client in app.server.get_clients().values():
        client.camera.position = tuple(c + np.array([-0.75, 0.0, 0.35]))
        client.camera.look_at = tuple(c)


def _wait(cond, timeout: float) -> bool:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return True
        time.sleep(0.02)
    return bool(cond())


#: a drag "arrives" when the handle has moved this far [m]
MOVED_M = 5e-4


def _first(mask: np.ndarray) -> int | None:
    i = int(np.argmax(mask)) if len(mask) else 0
    return i if len(mask) and mask[i] else None


def _trial(app, rows, x0, t0: float, read: list, offset: float, robot: str):
    """One drag's latency parts [ms] from its records, the scene log and the browser's
    read-out changes, or the reason it cannot be measured.

    Args:
        app: the live app (its scene and drag logs).
        rows: the trial's record rows.
        x0: the handle before the drag [m].
        t0: the pointer event [epoch s].
        read: the browser's read-out changes (ms, text).
        offset: perf_counter → epoch [s].
        robot: the robot's state, for the reason.

    Returns:
        (parts, None) or (None, reason).
    """
    R = RECORD.slices
    wall = rows[:, R["wall"]][:, 0] + offset
    i_sp = _first(np.linalg.norm(rows[:, R["setpoint"]] - rows[0, R["setpoint"]], axis=1) > 1e-9)
    i_mv = _first(np.linalg.norm(rows[:, R["x"]] - x0, axis=1) > MOVED_M)
    if i_sp is None:
        return None, f"the drag did not reach the loop ({robot})"
    if i_mv is None:
        return None, f"the handle did not move ({robot})"
    t_apply, t_moved = float(wall[i_sp]), float(wall[i_mv])
    shown = [
        (tr + offset, ts + offset)
        for tr, ts, xs in list(app.scene_log)
        if tr + offset >= t_moved and np.linalg.norm(xs - x0) > MOVED_M
    ]
    t_display = None
    for t_ms, text in read:
        inside = text.split("(")[-1].split(")")[0]  # "x, y, z" of "... = (x, y, z) mm"
        vals = [float(v) for v in inside.split(",")]
        if np.linalg.norm(np.array(vals) * 1e-3 - x0) > MOVED_M:
            t_display = t_ms / 1e3
            break
    if not shown:
        return None, f"no scene update held the moved handle ({robot})"
    if t_display is None:
        return None, f"the browser's read-out never showed the moved handle ({len(read)} changes)"
    t_read, t_sent = shown[0]
    recv = [t for _, t in app.drag_log if t >= t0 - 0.5]
    t_recv = recv[0] if recv else None
    ms = lambda a, b: None if a is None or b is None else (b - a) * 1e3  # noqa: E731
    parts = {
        "pointer_to_server_ms": ms(t0, t_recv),
        "server_to_loop_ms": ms(t_recv, t_apply),
        "response_ms": ms(t_apply, t_moved),
        "loop_to_scene_ms": ms(t_moved, t_read),
        "scene_to_sent_ms": ms(t_read, t_sent),
        "sent_to_display_ms": ms(t_sent, t_display),
        "total_ms": ms(t0, t_display),
    }
    return parts, None


def _summary(drags: int, trials: list, skipped: list, frames: np.ndarray) -> dict:
    """The latency result: counts, the browser's frame times, the parts' medians and maxima."""
    gaps = np.diff(frames) if len(frames) > 1 else np.zeros(1)
    span = (frames[-1] - frames[0]) / 1e3 if len(frames) > 1 else 1.0
    out: dict = {
        "drags": drags,
        "measured": len(trials),
        "skipped": skipped,
        "browser_frames_per_s": (len(frames) - 1) / span if len(frames) > 1 else 0.0,
        "browser_frame_ms": {
            "median": float(np.median(gaps)),
            "p90": float(np.percentile(gaps, 90)),
            "max": float(gaps.max()),
        },
        "trials": trials,
    }
    if trials:
        parts = {}
        for key in trials[0]:
            v = np.array([t[key] for t in trials if t[key] is not None], dtype=float)
            if len(v):
                parts[key.removesuffix("_ms")] = {
                    "median": float(np.median(v)),
                    "max": float(v.max()),
                }
        out["parts_ms"] = parts
        tot = np.array([t["total_ms"] for t in trials])
        sw = np.array([t["total_ms"] - t["response_ms"] for t in trials])
        out.update(
            total_ms={"median": float(np.median(tot)), "max": float(tot.max())},
            software_ms={"median": float(np.median(sw)), "max": float(sw.max())},
        )
    return out


def latency(app, page, drags: int = 10, step_px: float = 60.0) -> dict:
    """Drag → display latency (module doc), free mode, ``drags`` steps of the y arrow.

    Each trial is split at the moments the software can see (epoch seconds, one clock):
    the browser's pointer event t₀ → the server's gizmo callback → the loop's first cycle
    with the new set-point → the loop's first cycle with the handle moved 0.5 mm (the robot's
    own response: a 10 kg admittance accelerating) → the UI's scene thread reading a snapshot
    that holds it (snapshots at 250 Hz, read at 30 Hz) → that scene update sent to the
    browser → the browser showing it (its position read-out, applied with the meshes in one
    frame). The browser's frame times during the
    trials are reported too: the last part is waiting for and rendering frames.

    Args:
        app: the running :class:`~rehabctl.live.app.LiveApp`.
        page: the Playwright page showing the app.
        drags: the number of trials.
        step_px: the length of each drag [px].

    Returns:
        The counts, the browser's frame times, and the medians and maxima of each part and of
        the total [ms], with every trial.
    """
    loop = app.loop
    offset = time.time() - time.perf_counter()  # perf_counter → epoch
    got: list[np.ndarray] = []
    app.row_taps.append(got.append)  # the app drains the ring; we read its blocks
    trials = []
    skipped: list[str] = []
    page.evaluate(_WATCH)
    try:
        for i in range(drags):
            _look_along_x(app)
            time.sleep(1.5)
            png = page.screenshot(timeout=90_000)
            grab, u = y_arrow(png)
            sign = 1.0 if i % 2 == 0 else -1.0
            y, x = grab
            page.mouse.move(x, y)
            page.mouse.down()
            time.sleep(0.5)
            got.clear()  # start of this trial's records
            n_ptr = page.evaluate("window.__ptr.length")
            n_read = page.evaluate("window.__readout.length")
            x0 = loop.snapshot()["x"].copy()
            yy, xx = grab + sign * step_px * u
            page.mouse.move(xx, yy)  # one pointer event: one step of the set-point
            time.sleep(2.0)
            page.mouse.up()
            time.sleep(0.2)
            rows = np.concatenate(got) if got else np.zeros((0, RECORD.size))
            ptr = page.evaluate("window.__ptr")[n_ptr:]
            read = page.evaluate("window.__readout")[n_read:]
            robot = f"robot {loop.snapshot()['safety_mode'][0]:g}"
            if not ptr:
                skipped.append("no pointer event")
                continue
            t0 = ptr[0] / 1e3
            if len(rows) == 0:
                skipped.append(f"no records ({robot})")
                continue
            parts, why = _trial(app, rows, x0, t0, read, offset, robot)
            if why is not None:
                skipped.append(why)
            else:
                trials.append(parts)
        frames = np.array(page.evaluate("window.__frames"))
        page.evaluate("window.__framing = false")
    finally:
        app.row_taps.remove(got.append)
    return _summary(drags, trials, skipped, frames)


def _patient_on(app, duration: float) -> None:
    """The simulated patient drives round the VCAC ellipse for ``duration`` [s]."""
    from .shm import _Block

    app.mode.value = "vcac"
    drive = app._patient_drive(duration=duration)
    blk = _Block(drive.size, None, create=True)
    blk.buf[:] = drive.ravel()
    app._drive_block = blk
    app.loop.send("hand", "patient", blk.name, len(drive))


def _sync_playwright():
    """Playwright's ``sync_playwright`` (an extra: the benchmark drives the page in a real
    browser).

    Raises:
        ParameterError: Playwright is not installed (the message says how to install it).
    """
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        from ..errors import ParameterError

        raise ParameterError(
            "the live benchmark drives the page in Chromium through Playwright: "
            "pip install 'rehabctl[bench]' (and a Chromium, e.g. Debian's 'chromium')"
        ) from None
    return sync_playwright


def _started_page(app, pw):
    """A headless Chromium showing ``app``, its tab driving and the robot started: the
    browser context and the page."""
    ctx = launch(pw)
    page = ctx.new_page()
    page.goto(app.url)
    if not _wait(lambda: app.driver is not None, 60.0):
        raise RuntimeError("the browser did not connect")
    page.locator("button:visible", has_text="Start").first.click(timeout=60_000)
    _wait(lambda: app.loop.snapshot()["safety_mode"][0] == 0, 30.0)
    return ctx, page


def _timed(app, tap, floor, seconds: float) -> dict:
    """The loop timed for ``seconds`` with the platform floor beside it (the late periods
    between the two ticks go to ``tap``): ``timing``, ``hypervisor_steal_s``,
    ``load_average``, ``events`` and the floor's result, in this order."""
    loop = app.loop
    time.sleep(2.0)
    tap.start_tick = loop.reset_timing()
    steal0 = _steal_ticks()
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        time.sleep(1.0)
    out = {"timing": loop.timing()}
    tap.end_tick = float(loop.snapshot()["tick"][0])
    out["hypervisor_steal_s"] = (_steal_ticks() - steal0) / 100.0
    out["load_average"] = list(os.getloadavg())
    out["events"] = int(loop.snapshot()["events"][0])
    out["floor"] = floor.result(timeout=30.0)
    return out


def run(robot: str = "point", seconds: float = 300.0, drags: int = 10, out: Path | None = None):
    """The benchmark of the module doc; returns (and writes to ``out``/bench.json) the numbers.

    While the loop is timed, the platform floor (:mod:`.floor`: the same schedule with a
    fixed 0.2 ms of work) runs beside it, so both see the same load.

    Args:
        robot: the simulated robot (``point``, ``panda`` or ``ur10``).
        seconds: how long the loop is timed [s].
        drags: the number of latency trials (:func:`latency`).
        out: the folder of bench.json (default: the run's default folder's ``bench``).

    Returns:
        The results, as written to bench.json (``verdict`` among them).
    """
    sync_playwright = _sync_playwright()
    from .app import LiveApp, default_out
    from .floor import FloorProcess
    from .loop import LoopProcess

    out = Path(out or default_out(robot) / "bench")
    loop = LoopProcess(robot)
    app = LiveApp(loop, "127.0.0.1", 0, out)
    result: dict = {
        "robot": robot,
        "scheduler": loop.info["scheduler"],
        "realtime": loop.info.get("realtime", {}),
        "seconds": seconds,
    }
    tap = OverrunTap()
    app.row_taps.append(tap)
    floor = None
    try:
        with sync_playwright() as pw:
            ctx, page = _started_page(app, pw)
            result["load_average_before"] = list(os.getloadavg())
            result["latency"] = latency(app, page, drags)
            # timing: the simulated patient drives round the VCAC ellipse, browser attached
            loop.send("mode", "vcac", "ellipse")
            _wait(
                lambda: loop.snapshot()["mode"][0] == 1 and loop.snapshot()["safety_mode"][0] == 0,
                30.0,
            )
            _patient_on(app, seconds + 30.0)
            floor = FloorProcess(seconds + 2.0)
            result.update(_timed(app, tap, floor, seconds))
            ctx.close()
    finally:
        if floor is not None:
            floor.close()
        app.close()
    time.sleep(0.2)
    result["over_2ms_causes"] = _causes(tap)
    result["verdict"] = verdict(result)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(result, indent=2) + "\n")
    return result

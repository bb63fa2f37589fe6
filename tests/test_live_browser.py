"""The live app in a real browser (Playwright driving Debian's Chromium, headless, no download).

One app (point robot: the fastest to build) and one browser serve all tests of this module;
each test leaves the robot running in free mode with the hand at rest. Timings use the loop's
own bounds: a controlled stop takes at most ``stop_cycles`` cycles (0.316 s for the live
safety configuration), the watchdog adds at most its timeout (0.25 s).
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from playwright import sync_api as playwright_api
from playwright.sync_api import expect

from live_browser import (
    canvas_variance,
    click_button,
    free_port,
    input_for,
    launch,
    select,
    set_number,
    wait_for,
    y_arrow,
)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    from rehabctl.live.app import LiveApp
    from rehabctl.live.loop import LoopProcess

    out = tmp_path_factory.mktemp("live")
    loop = LoopProcess("point")
    app = LiveApp(loop, "127.0.0.1", free_port(), out)
    with playwright_api.sync_playwright() as pw:
        ctx = launch(pw)
        page = ctx.new_page()
        external: list[str] = []
        page.on(
            "request",
            lambda r: (
                external.append(r.url)
                if not r.url.startswith(("http://127.0.0.1", "ws://127.0.0.1", "data:", "blob:"))
                else None
            ),
        )
        # readiness waits, not timed checks: a cold Chromium's first page load was measured at
        # 55 s with the machine's load average at 19 (8–11 s at 10–17)
        page.goto(app.url, timeout=180_000)
        assert wait_for(lambda: app.driver is not None, 120.0), "the page never connected"
        page.locator("button:visible", has_text="Start").first.wait_for(timeout=180_000)
        yield {"app": app, "loop": loop, "page": page, "ctx": ctx, "external": external, "out": out}
        ctx.close()
    app.close()


def snap(loop):
    return wait_for(loop.snapshot, 2.0)


def running(loop) -> bool:
    s = loop.snapshot()
    return s is not None and s["safety_mode"][0] == 0 and not s["pending"][0]


def start_free(live) -> None:
    """Free mode, hand at the handle, robot running."""
    page, loop, app = live["page"], live["loop"], live["app"]
    if app.mode.value != "free":
        select(page, "Mode", "free")
    s = snap(loop)
    loop.set_hand_target(s["x"])
    app._hand_target = s["x"].copy()
    app.gizmo.position = tuple(s["x"])
    click_button(page, "Start")
    assert wait_for(lambda: running(loop), 5.0), "the robot did not start"


def test_a_fresh_page_shows_no_safety_events_the_user_did_not_cause(live):
    """The loop stops itself at start-up (no tab yet: its watchdog) and logs that stop; the
    page counts from the start-up rest, so a fresh page shows 0 events and no last stop."""
    page, loop, app = live["page"], live["loop"], live["app"]
    line = page.locator("p", has_text="safety events").first
    expect(line).to_have_text("safety events 0 · device faults 0", timeout=90_000)
    s = snap(loop)
    # the loop's own count holds the start-up's events (soft start, braking, stop triggered,
    # stopped), all before the baseline, and its stop reason is the start-up stop's
    assert int(s["events"][0]) == app._events_base > 0
    assert int(s["stop_reason"][0]) == 16  # REQUESTED: the watchdog's stop input


def test_page_loads_and_scene_renders(live):
    page = live["page"]
    start_free(live)
    time.sleep(1.0)
    png = page.screenshot(timeout=90_000)
    # the 3-D view shows the robot, grid and gizmo: a blank canvas has variance 0; the
    # rendered scene of the point robot measured ~200 (grey levels²) — 20 is far from both
    assert canvas_variance(png) > 20.0
    page.locator("text=point · mode").first.wait_for(timeout=30_000)  # the status line
    assert page.locator("canvas").count() >= 1
    assert live["external"] == [], f"the page fetched from outside: {live['external']}"


def test_gamma_slider_changes_gamma_in_the_loop(live):
    page, loop = live["page"], live["loop"]
    start_free(live)
    select(page, "Mode", "vcac")
    assert wait_for(lambda: running(loop) and snap(loop)["mode"][0] == 1, 5.0)
    assert snap(loop)["gamma"][0] == pytest.approx(1.0)
    set_number(page, "gamma", "0.35")
    assert wait_for(lambda: abs(snap(loop)["gamma"][0] - 0.35) < 1e-12, 3.0)
    set_number(page, "gamma", "1")
    assert wait_for(lambda: abs(snap(loop)["gamma"][0] - 1.0) < 1e-12, 3.0)


def test_typed_nan_is_rejected_and_the_loop_unaffected(live):
    page, loop, app = live["page"], live["loop"], live["app"]
    before = snap(loop)["gamma"][0]
    box = input_for(page, "name = value")
    box.fill("gamma = nan")
    box.press("Enter")
    click_button(page, "Apply")
    assert wait_for(lambda: "must be in [0, 1]" in " ".join(app.messages), 10.0)
    page.locator("text=must be in [0, 1]").first.wait_for(timeout=20_000)  # shown to the user
    assert snap(loop)["gamma"][0] == before
    assert running(loop)


def _drag_y_arrow(page, pixels: float):
    """Press on the gizmo's y arrow (found by its colour), move ``pixels`` along it, release."""
    grab, direction = y_arrow(page.screenshot(timeout=90_000))
    y, x = grab
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 21):
        yy, xx = grab + direction * pixels * i / 20
        page.mouse.move(xx, yy)
        time.sleep(0.03)
    page.mouse.up()


def test_drag_moves_the_handle_along_the_constraint(live):
    page, loop, app = live["page"], live["loop"], live["app"]
    start_free(live)
    select(page, "Mode", "vcac")
    select(page, "Constraint", "ellipse")
    assert wait_for(lambda: running(loop) and snap(loop)["mode"][0] == 1, 10.0), (
        loop.timing(),
        snap(loop)["watchdog"],
    )
    # look along +x so that the y arrow lies across the screen
    for client in app.server.get_clients().values():
        client.camera.position = tuple(loop.center + np.array([-0.75, 0.0, 0.35]))
        client.camera.look_at = tuple(loop.center)
    time.sleep(1.0)
    x0 = snap(loop)["x"].copy()
    target0 = app._hand_target.copy()
    _drag_y_arrow(page, 130.0)
    moved = app._hand_target - target0
    assert abs(moved[1]) > 0.03, f"the drag did not move the gizmo along y: {moved}"
    assert np.abs(moved[[0, 2]]).max() < 1e-9  # an axis drag moves along that axis only
    time.sleep(2.5)
    s = snap(loop)
    dy = s["x"][1] - x0[1]
    # the hand pulled along y from the ellipse's −x vertex; with γ = 1 the handle slid along
    # the ellipse: it moved in y (same sign as the drag) and, following the curve, in +x,
    # and stayed on Ω to within the tracking error (hand force / K_t ≤ 60 N / 3000 N/m = 2 cm)
    info = {k: s[k] for k in ("watchdog", "safety_mode")} | loop.timing()
    assert np.sign(dy) == np.sign(moved[1]) and abs(dy) > 0.02, (x0, moved, info)
    assert s["x"][0] - x0[0] > 1e-3
    assert s["metrics"][0] < 0.02
    # the set-point itself is off the ellipse (a straight line from the vertex)
    a, b = loop.cfg.ellipse_axes
    c = loop.center
    sp = s["setpoint"]
    assert abs(((sp[0] - c[0]) / a) ** 2 + ((sp[1] - c[1]) / b) ** 2 - 1) > 0.05
    live["drag"] = {
        "dy": float(dy),
        "target_dy": float(moved[1]),
        "deviation": float(s["metrics"][0]),
    }


def test_teach_save_gives_a_loadable_path_file(live):
    from rehabctl.paths import Path
    from rehabctl.placement import load_path_points

    page, loop, app = live["page"], live["loop"], live["app"]
    start_free(live)
    click_button(page, "Record demonstration")
    assert wait_for(lambda: app.teaching, 3.0)
    c = snap(loop)["x"].copy()
    r = 0.06  # a circle of 6 cm radius traced by the hand set-point in 4 s (0.1 m/s)
    t0 = time.monotonic()
    while (t := time.monotonic() - t0) < 4.0:
        ph = 2 * np.pi * t / 4.0
        loop.set_hand_target(c + r * np.array([np.cos(ph) - 1.0, np.sin(ph), 0.0]))
        time.sleep(0.02)
    time.sleep(0.5)
    click_button(page, "Stop recording and fit")
    assert wait_for(lambda: app.taught is not None, 30.0), app.messages
    f = live["out"] / "paths" / "taught.json"
    click_button(page, "Save taught path")
    assert wait_for(f.is_file, 5.0), app.messages
    path = Path.load(f)
    assert json.loads(f.read_text())["format"] == "rehabctl.path"
    assert path.closed
    # the hand traced ~2π·6 cm = 0.38 m; the handle follows it through the coupling with a
    # lag, so its loop is smaller: accept 0.15–0.45 m
    assert 0.15 < path.length < 0.45, path.length
    pts = load_path_points(f, 50)  # what `rehabctl placement optimise` reads
    assert pts.shape == (50, 3) and np.all(np.isfinite(pts))
    loop.set_hand_target(snap(loop)["x"])


def test_stop_button_stops_the_robot(live):
    page, loop = live["page"], live["loop"]
    start_free(live)
    s = snap(loop)
    loop.set_hand_target(s["x"] + np.array([0.0, 0.1, 0.0]))  # pull: the robot moves
    assert wait_for(lambda: np.linalg.norm(snap(loop)["x"] - s["x"]) > 0.01, 3.0)
    click_button(page, "Stop")
    assert wait_for(lambda: snap(loop)["safety_mode"][0] == 2, 10.0)
    # from the cycle the stop reached the loop to rest: within the safety filter's bound
    # (the browser → server → loop path comes on top; it is not a property of the loop)
    assert 0 < snap(loop)["last_stop_cycles"][0] <= loop.info["stop_cycles"] + 1
    x1 = snap(loop)["command"].copy()
    time.sleep(0.5)
    assert np.allclose(snap(loop)["command"], x1, atol=0.0)  # the command is frozen at rest
    # the page names this stop: the user's, after the start-up
    expect(page.locator("p", has_text="safety events").first).to_contain_text(
        "last stop: REQUESTED (stop button)", timeout=90_000
    )


_PLOTS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(
  u => { const t = u.chart.data[0]; return t.length > 1 && u.chart.width > 0 ? t[t.length - 1] : 0; })"""


def _plots(page) -> list[float]:
    """Per uPlot chart on ``page`` (viser's test point): its newest time [s] (0: not drawn —
    fewer than 2 samples or no width)."""
    return page.evaluate(_PLOTS)


def test_a_second_tab_watches_and_cannot_drive(live):
    page, loop, app, ctx = live["page"], live["loop"], live["app"], live["ctx"]
    start_free(live)
    select(page, "Mode", "vcac")
    assert wait_for(lambda: running(loop) and snap(loop)["mode"][0] == 1, 10.0)
    driver = app.driver
    watcher = ctx.new_page()
    watcher.goto(app.url)
    assert wait_for(lambda: len(app.server.get_clients()) == 2, 30.0)
    watcher.locator("button:visible", has_text="Start").first.wait_for(timeout=60_000)
    # the watcher's three plots are drawn and follow the loop: each chart holds more than one
    # sample, and its newest time grows (0.1 s per update, 10 s shown)
    assert wait_for(lambda: len(_plots(watcher)) == 3 and min(_plots(watcher)) > 1.0, 90.0), _plots(
        watcher
    )
    first = _plots(watcher)
    assert wait_for(lambda: min(_plots(watcher)) > max(first) + 0.5, 90.0), (first, _plots(watcher))
    before = snap(loop)["gamma"][0]
    set_number(watcher, "gamma", "0.2")  # the watcher tries to change γ
    # refused: the server shows the applied value again (in every tab) and the loop keeps γ
    assert wait_for(lambda: app.params["gamma"].value == before, 20.0)
    time.sleep(1.0)
    assert app.driver == driver
    assert snap(loop)["gamma"][0] == before  # the loop did not take it
    watcher.close()
    assert wait_for(lambda: len(app.server.get_clients()) == 1, 20.0)
    assert running(loop)  # a watcher leaving does not stop the robot


def test_a_switch_the_loop_refused_is_said_on_the_page(live, monkeypatch):
    """A robot's loop refuses an exercise whose start it cannot reach from where the arm stands
    at the switch (the page checks the reach first, at the request; the arm may move
    meanwhile). The refusal count grows in the snapshot; the page fetches the loop's reason,
    says it, and shows the mode the loop kept. The point robot never refuses, so the loop's
    reply is the one a robot's loop gives (``tests/test_live_controller.py`` has the loop's
    side)."""
    page, loop, app = live["page"], live["loop"], live["app"]
    start_free(live)
    why = "the path's start is out of the arm's reach (IK residual 0.31 m)"
    send = loop.send
    monkeypatch.setattr(
        loop,
        "send",
        lambda *cmd, **kw: ("ok", "refused", why) if cmd == ("refused",) else send(*cmd, **kw),
    )
    with app.lock:
        app.mode.value = "exercise"  # as the page shows it after the request was accepted
    s = dict(snap(loop))
    s["refusals"] = s["refusals"] + app._refusals_seen + 1
    app._update_status(s)
    assert app.mode.value == "free" and app._applied_mode[0] == "free"
    page.get_by_text("the exercise was refused", exact=False).first.wait_for(timeout=30_000)
    assert why in app.messages[-1] and "stays in free mode" in app.messages[-1]
    app._update_status(s)  # the same count again: said once
    assert sum("refused" in m for m in app.messages) == 1


def test_closing_the_page_triggers_the_watchdog(live):
    loop, ctx, app = live["loop"], live["ctx"], live["app"]
    start_free(live)
    page = live["page"]
    page.close()
    assert wait_for(lambda: snap(loop)["watchdog"][0] == 1.0, 10.0)
    assert wait_for(lambda: snap(loop)["safety_mode"][0] == 2, 5.0)
    # the disconnect is seen in the next cycle; rest within the filter's bound after it
    assert 0 < snap(loop)["last_stop_cycles"][0] <= loop.info["stop_cycles"] + 1
    assert app.driver is None
    # a new tab can take control and restart
    page = ctx.new_page()
    page.goto(app.url)
    assert wait_for(lambda: app.driver is not None, 20.0)
    live["page"] = page

"""The live app driven in Chromium on the franka device: rehabctl live --device
franka://127.0.0.1 against franka-sim (started here, on loopback, communication constraints and
motion limits enforced), the simulated hand as the robot's wrench source.

What is checked, with numbers:

* the page loads with the run's key, a tab drives and Start runs the robot (the loop paced by
  the robot's clock: libfranka's readOnce);
* a drag of the gizmo's y arrow in the browser moves the handle through libfranka: the
  handle's y follows the drag's sign by more than 2 cm in free mode;
* franka-sim killed mid-run: the device faults (CONNECTION_LOST | TIMEOUT after libfranka's
  1 s timeout), the loop stops the controller (safety mode stopped), the page shows the robot
  fault and the Recover button;
* with franka-sim back, nothing restarts by itself (the fault stays, Start is refused); Recover
  reconnects and holds the robot until Start; the run is kept and metrics.json marks it aborted
  with its records.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from playwright import sync_api as playwright_api

from live_browser import click_button, free_port, launch, select, wait_for, y_arrow
from rehabctl.devices import Fault
from rehabctl.paths import Path as ExercisePath

pytest.importorskip("pylibfranka")
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    from rehabctl.devices.franka_sim import FrankaSim
    from rehabctl.live.app import LiveApp
    from rehabctl.live.loop import LoopProcess

    sim = FrankaSim(enforce_comm_constraints=True, enforce_motion_limits=True).start()
    out = tmp_path_factory.mktemp("live-franka")
    try:
        # real-time, as `rehabctl live` runs a robot's loop by default: at normal priority the
        # page's start-up (Chromium on 2 cores) held the loop > 20 ms, and the robot (franka-sim
        # enforcing the FCI's communication constraints) aborted the motion, as a real one would
        loop = LoopProcess("franka://127.0.0.1", realtime=True, hand="simulated")
        app = LiveApp(loop, "127.0.0.1", free_port(), out)
        with playwright_api.sync_playwright() as pw:
            ctx = launch(pw)
            page = ctx.new_page()
            page.goto(app.url, timeout=180_000)
            assert wait_for(lambda: app.driver is not None, 120.0), "the page never connected"
            page.locator("button:visible", has_text="Start").first.wait_for(timeout=180_000)
            state = {"app": app, "loop": loop, "page": page, "sim": sim, "out": out}
            yield state
            ctx.close()
        if not state.get("closed"):
            app.close()
    finally:
        sim.stop()


def snap(loop):
    return wait_for(loop.snapshot, 2.0)


def state(app) -> dict:
    """Why the robot is where it is, for a failed wait: the page's status and device lines,
    the snapshot's stop fields and the app's last messages."""
    s = snap(app.loop)
    keys = ("mode", "safety_mode", "stop_reason", "user_stopped", "watchdog", "pending")
    return {
        "status": app.status.content,
        "device": app.fault_text(s),
        **{k: float(s[k][0]) for k in (*keys, "faults", "device_state", "heartbeat_age_max")},
        "messages": app.messages,
    }


def test_the_robot_moves_under_a_drag_of_the_handle(live):
    page, loop, app = live["page"], live["loop"], live["app"]
    s = snap(loop)
    assert loop.info["clock"] == "the robot's"
    assert loop.info["scheduler"] == "SCHED_FIFO 50"  # the CI runs as root: granted
    why = (app.fault_text(s), live["sim"].log_path.read_text()[-1500:])
    assert int(s["device_state"][0]) == 1 and int(s["faults"][0]) == 0, why  # RUNNING, no fault
    loop.set_hand_target(s["x"])
    app._hand_target = s["x"].copy()
    app.gizmo.position = tuple(s["x"])
    click_button(page, "Start")
    assert wait_for(lambda: snap(loop)["safety_mode"][0] == 0, 10.0), state(app)
    for client in app.server.get_clients().values():  # look along +x: the y arrow lies across
        client.camera.position = tuple(loop.center + np.array([-0.75, 0.0, 0.35]))
        client.camera.look_at = tuple(loop.center)
    time.sleep(1.0)
    x0 = snap(loop)["x"].copy()
    target0 = app._hand_target.copy()
    grab, direction = y_arrow(page.screenshot(timeout=90_000))
    page.mouse.move(grab[1], grab[0])
    page.mouse.down()
    for i in range(1, 21):
        yy, xx = grab + direction * 130.0 * i / 20
        page.mouse.move(xx, yy)
        time.sleep(0.03)
    page.mouse.up()
    moved = app._hand_target - target0
    assert abs(moved[1]) > 0.03, f"the drag did not move the gizmo along y: {moved}"
    robot_seconds(loop, 3.0)
    s = snap(loop)
    dy = s["x"][1] - x0[1]
    # free mode (γ = 0): the admittance follows the hand's coupling force; in 3 s of the
    # robot's time more than 2 cm of the drag
    assert np.sign(dy) == np.sign(moved[1]) and abs(dy) > 0.02, (x0, moved, s["x"])
    assert int(s["device_state"][0]) == 1 and int(s["faults"][0]) == 0
    assert s["safety_mode"][0] == 0
    live["drag"] = {"dy": float(dy), "target_dy": float(moved[1])}


def robot_seconds(loop, seconds: float, each=None) -> None:
    """Wait until the robot's clock (the snapshot's ``t_sim``) has advanced ``seconds``,
    calling ``each(snapshot)`` every 50 ms of wall time: what the assertions after it measure
    is the robot's time, whatever franka-sim's real-time factor. The wall-clock bound (20 ×)
    only catches a robot whose clock stopped."""
    t0 = snap(loop)["t_sim"][0]
    t_end = time.monotonic() + 20.0 * seconds
    while snap(loop)["t_sim"][0] - t0 < seconds:
        assert time.monotonic() < t_end, f"the robot's clock did not advance {seconds} s"
        time.sleep(0.05)
        if each is not None:
            each(snap(loop))


def wrapped_progress(loop, seconds: float) -> tuple[float, float]:
    """Sample the proxy's arc length and the deviation over ``seconds`` of the robot's time:
    (how far the proxy went along the closed path [m], the largest deviation from it [m])."""
    L = ExercisePath.from_dict(loop.info["path"]).length
    acc = {"s": snap(loop)["proxy"][0], "went": 0.0, "dev": 0.0, "stopped": []}

    def sample(s) -> None:
        ds = (s["proxy"][0] - acc["s"] + 0.5 * L) % L - 0.5 * L
        acc.update(s=s["proxy"][0], went=acc["went"] + ds, dev=max(acc["dev"], s["metrics"][0]))
        if s["safety_mode"][0] != 0 and not acc["stopped"]:
            acc["stopped"] = [float(s[k][0]) for k in ("t_sim", "safety_mode", "stop_reason")]
            acc["stopped"] += [s["x"].tolist(), s["command"].tolist(), s["reference"].tolist()]

    robot_seconds(loop, seconds, sample)
    print(
        "first stop in the exercise (t, safety mode, reason, x, command, reference):",
        acc["stopped"],
    )
    return acc["went"], float(acc["dev"])


#: the robot's abort on 20 lost commands (ROBOT_ERROR | LATE_CYCLE), the one fault the exercise
#: test runs again after: on a shared 2-core machine the host can stall franka-sim or the loop
#: for 20 ms (tests/robot_timing.py); a reflex or any other fault fails the test
COMM_FAULT = int(Fault.ROBOT_ERROR | Fault.LATE_CYCLE)


def faulted(loop) -> int:
    """The device's fault bits now (0: none); a fault other than COMM_FAULT fails here."""
    bits = int(snap(loop)["faults"][0])
    assert bits in (0, COMM_FAULT), f"device fault {bits}"
    return bits


def exercise(page, loop, app, live) -> int:
    """One exercise on the built-in figure-eight (the test's doc); 0, or COMM_FAULT."""
    events = snap(loop)["events"][0]
    click_button(page, "Exercise on built-in figure-eight")
    assert wait_for(lambda: snap(loop)["pending"][0] == 2, 60.0), "no move to the start"
    t0 = time.monotonic()
    assert wait_for(lambda: snap(loop)["pending"][0] == 0 or faulted(loop), 60.0), "no end"
    live["approach_s"] = time.monotonic() - t0
    if faulted(loop):
        return COMM_FAULT
    s = snap(loop)
    assert int(s["mode"][0]) == 2, s["mode"]
    assert s["events"][0] >= events  # the run's safety events are kept through the move
    assert wait_for(lambda: snap(loop)["safety_mode"][0] == 0, 10.0), state(app)
    delta = app.applied["delta"]
    assert snap(loop)["metrics"][0] < 0.25 * delta, state(app)  # the move ended on the path
    select(page, "Hand", "patient")
    assert wait_for(lambda: snap(loop)["hand"][0] == 1, 30.0), app.messages
    went, dev = wrapped_progress(loop, 12.0)
    if faulted(loop):
        return COMM_FAULT
    assert int(snap(loop)["device_state"][0]) == 1
    # the patient's plan walks the path at ~0.07 m/s: in 12 s of the robot's time more than
    # 0.25 m of the 0.9 m figure-eight
    assert abs(went) > 0.25, went
    assert dev < delta + 0.01, (dev, delta)  # inside the channel (the band's barrier at δ)
    live["exercise"] = {"went_m": went, "max_deviation_m": dev, "delta_m": delta}
    return 0


def test_an_exercise_on_the_figure_eight_with_the_patient_through_libfranka(live):
    """The issue's "done when": the exercise on the built-in figure-eight through libfranka.
    The switch stops the robot, releases it while the fixture is built, and moves the arm to
    the path point nearest the handle (pending = 2 meanwhile); the simulated patient then
    drives the handle round the figure-eight inside the fixture's channel. Run again (once),
    after Recover and Start as a user would, only if the robot aborted on lost commands."""
    page, loop, app = live["page"], live["loop"], live["app"]
    assert snap(loop)["safety_mode"][0] == 0
    for attempt in range(2):
        if exercise(page, loop, app, live) == 0:
            break
        print(f"attempt {attempt + 1}: the robot aborted on 20 lost commands; Recover, again")
        select(page, "Hand", "mouse")
        click_button(page, "Recover")
        assert wait_for(lambda: int(snap(loop)["device_state"][0]) == 1, 30.0), app.messages
        click_button(page, "Start")
        assert wait_for(lambda: snap(loop)["safety_mode"][0] == 0, 10.0), state(app)
    else:
        raise AssertionError("the robot aborted both exercises on lost commands")
    x = snap(loop)["x"].copy()  # the mouse takes the handle where the patient left it
    loop.set_hand_target(x)
    app._hand_target = x
    select(page, "Hand", "mouse")
    select(page, "Mode", "free")
    assert wait_for(lambda: int(snap(loop)["mode"][0]) == 0, 30.0), state(app)
    assert wait_for(lambda: snap(loop)["safety_mode"][0] == 0, 10.0), state(app)
    assert int(snap(loop)["faults"][0]) == 0, state(app)


def test_a_killed_simulator_ends_in_a_controlled_stop_shown_on_the_page(live):

    page, loop, sim = live["page"], live["loop"], live["sim"]
    assert snap(loop)["safety_mode"][0] == 0
    t_kill = time.monotonic()
    sim.kill()
    assert wait_for(lambda: int(snap(loop)["device_state"][0]) == 2, 15.0), "no device fault"
    faults = Fault(int(snap(loop)["faults"][0]))
    assert faults & (Fault.CONNECTION_LOST | Fault.TIMEOUT), faults
    assert wait_for(lambda: snap(loop)["safety_mode"][0] == 2, 5.0), "the controller ran on"
    assert snap(loop)["aborted"][0] == 1.0
    page.locator("text=robot fault").first.wait_for(timeout=30_000)
    page.locator("button:visible", has_text="Recover").first.wait_for(timeout=30_000)
    live["fault_after_s"] = time.monotonic() - t_kill
    print(f"exercise {live.get('exercise')}, approach {live.get('approach_s')} s")
    print(f"drag {live.get('drag')}, fault shown {live['fault_after_s']:.2f} s after the kill")


def test_recovery_only_on_recover_then_start_and_the_run_stays_aborted(live):
    page, loop, app, sim = live["page"], live["loop"], live["app"], live["sim"]
    sim.start()  # the robot is back, but nothing restarts by itself
    time.sleep(1.0)
    assert int(snap(loop)["device_state"][0]) == 2
    assert loop.send("start")[0] == "error"  # Start is refused while the fault lasts
    click_button(page, "Recover")
    assert wait_for(lambda: int(snap(loop)["device_state"][0]) == 1, 30.0), app.messages
    assert int(snap(loop)["faults"][0]) == 0
    time.sleep(0.5)
    assert snap(loop)["safety_mode"][0] == 2  # held where it stands until Start
    click_button(page, "Start")
    assert wait_for(lambda: snap(loop)["safety_mode"][0] == 0, 10.0), "no restart after Recover"
    page.locator("text=run aborted by a robot fault").first.wait_for(timeout=30_000)
    live["closed"] = True
    path = app.close()
    metrics = json.loads(path.read_text())["metrics"]
    assert metrics["aborted"] is True
    assert metrics["rows"] > 1000  # the records up to the fault, and after, are kept
    assert (live["out"] / "series" / "live.parquet").stat().st_size > 0

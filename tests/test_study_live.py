"""The live repetition source (rehabctl.study.in_app) on a running live app, without a browser:
the hand is driven by scripted set-points through the mouse's seam
(``LoopProcess.set_hand_target``, what a drag of the gizmo calls), the questionnaire is
answered by a scripted respondent. The checks, the path's placement and the lap's series
are tested without the app."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from live_browser import free_port, wait_for
from rehabctl.errors import ParameterError
from rehabctl.live.loop import RECORD
from rehabctl.sessions import SessionStore
from rehabctl.sessions import measures as sm
from rehabctl.sessions.exercises import BUILTIN, Exercise
from rehabctl.study.in_app import LiveSource, check_live, lap_series, live_parameters, place
from rehabctl.study.protocol import Protocol
from rehabctl.study.respondents import StudyStopped
from rehabctl.study.runner import run_participant
from rehabctl.study.store import StudyStore
from study_helpers import ScriptedHand, circle_exercise, live_protocol

R = RECORD.slices


# ----------------------------------------------------------------------------- no app
def test_conditions_are_checked_against_what_the_live_app_can_set():
    p = Protocol.from_dict(live_protocol())
    values = check_live(p.bind(circle_exercise()))
    assert values["B"] == {"chi": 2000.0, "delta": 0.03, "proxy_mass": 3.0,
                           "proxy_damping": 10.0, "assist": 0.5}  # fmt: skip
    bad = live_protocol()
    bad["conditions"][1]["params"]["chi"] = 6000  # the live range is 10–5000 N/m
    with pytest.raises(ParameterError, match=r"condition 'B': 'chi' .* must be in \[10, 5000\]"):
        check_live(Protocol.from_dict(bad).bind(circle_exercise()))
    kappa = live_protocol(controller={"kappa": 800})
    with pytest.raises(ParameterError, match=r"condition 'A': 'kappa' = 800 N/m cannot be set"):
        check_live(Protocol.from_dict(kappa).bind(circle_exercise()))
    with pytest.raises(ParameterError, match="runs fixture exercises"):
        live_parameters(BUILTIN["ellipse"], 1000.0, 50.0)


def test_the_path_is_placed_in_the_workspace_through_the_handles_home():
    path = BUILTIN["figure-eight"].arc_path
    home, center = np.array([0.5, 0.0, 0.35]), np.array([0.62, 0.0, 0.35])
    moved, offset = place(path, home, center, np.array([0.35, 0.35, 0.3]))
    assert np.linalg.norm(moved.position(moved.closest_arc_length(home)) - home) < 1e-9
    _, pts = moved.sample(4000)  # centred, then shifted by a few cm
    assert np.linalg.norm(0.5 * (pts.min(0) + pts.max(0)) - center) < 0.05
    np.testing.assert_allclose(moved.position(0.3), path.position(0.3) + offset, atol=1e-12)
    assert moved.length == pytest.approx(path.length, rel=1e-12)
    with pytest.raises(ParameterError, match="does not fit the live workspace"):
        place(path, home, center, np.array([0.1, 0.1, 0.1]))


def test_a_lap_on_the_path_gives_the_sessions_series_and_measures():
    """A synthetic lap exactly on a placed path: the series in the exercise's frame, every
    10th row, unwrapped s; measured against the exercise's own reference its deviation is
    the reference's discretisation (< 1e-6 m) and the lap is complete."""
    ex = Exercise.from_dict({**circle_exercise().to_dict(), "controller": {"delta": 0.02}})
    c = np.array([0.6, 0.1, 0.3])
    path, offset = place(ex.arc_path, c, c, np.array([0.3, 0.3, 0.3]))
    L, n = path.length, 2001  # 2 s for one lap, starting at s = 0.2 L
    s = np.mod(0.2 * L + (L - 0.004) * np.arange(n) / (n - 1), L)
    rows = np.zeros((n, RECORD.size))
    rows[:, R["t"].start] = 5.0 + 1e-3 * np.arange(n)
    rows[:, R["s"].start] = s
    rows[:, R["s_dot"].start] = (L - 0.004) / 2.0
    rows[:, R["x"]] = path.position(s)
    rows[:, R["x_dot"]] = path.tangent(s) * (L - 0.004) / 2.0
    rows[:, R["hand_force"]] = 2.0 * path.tangent(s)
    rows[:, R["f_el"]] = [0.0, 0.0, 1.5]
    rows[1500:, R["events"]] = 1.0  # one safety event at 1.5 s
    series = lap_series(rows, path, offset, 0.25)
    assert len(series["t"]) == 201 and series["t"][0] == 0.0
    np.testing.assert_allclose(np.diff(series["t"]), 0.01, atol=1e-12)
    np.testing.assert_allclose(series["s"][-1] - series["s"][0], L - 0.004, atol=1e-12)
    np.testing.assert_allclose(series["f_patient_path"], 2.0, atol=1e-9)
    np.testing.assert_allclose(series["f_robot_3"], -1.5)
    assert series["safety_event"].sum() == 1 and series["safety_event"][150] == 1
    m = sm.compute(series, ex.reference, channel=ex.channel, travel=ex.travel)
    assert m["max_deviation_m"] < 1e-6 and m["time_in_channel"] == 1.0
    assert m["completed"] and m["completion_time_s"] == pytest.approx(2.0, abs=0.01)
    assert m["safety_events"] == 1
    with pytest.raises(ParameterError, match="multiple of 10"):
        lap_series(rows[:-1], path, offset, 0.0)


# ----------------------------------------------------------------------------- on the app
@pytest.fixture(scope="module")
def live(tmp_path_factory):
    from rehabctl.live.app import LiveApp
    from rehabctl.live.loop import LoopProcess

    out = tmp_path_factory.mktemp("live-study-source")
    loop = LoopProcess("point")
    app = LiveApp(loop, "127.0.0.1", free_port(), out)
    app.driver = 0  # no browser here: a driving tab is simulated, the watchdog fed
    loop.set_connected(True)
    hand = ScriptedHand(app)
    hand.start()
    yield app
    hand.halt.set()
    app.close()


class Scripted:
    """Answers 3 to everything and notes what the app holds while it is asked."""

    kind = "scripted"

    def __init__(self, app) -> None:
        self.app, self.seen = app, []

    def answer(self, questionnaire, context):
        app = self.app
        held = dict(app.held)
        # a change from the driving tab is refused while the condition holds
        app._set_param(SimpleNamespace(client_id=app.driver, client=None), "chi", 4321.0)
        self.seen.append((context.condition.id, held, app.applied["chi"],
                          app.params["chi"].disabled, app.mode.disabled))  # fmt: skip
        return dict.fromkeys(questionnaire.keys, 3)


def _study(tmp_path, **changes):
    store = SessionStore.open(f"sqlite:///{tmp_path / 'study.db'}")
    store.add_exercise(circle_exercise())
    p = Protocol.from_dict(live_protocol(**changes))
    ex = p.bind(store.exercise(p.exercise))
    studies = StudyStore(store)
    return store, studies, p, ex


def test_a_person_runs_two_conditions_in_the_live_app(live, tmp_path):
    app = live
    store, studies, p, ex = _study(tmp_path)
    with store:
        part = studies.enrol(p, "P-21", ex, virtual=False)
        source = LiveSource(app, p, ex, part)
        who = Scripted(app)
        events = []
        try:
            run_participant(studies, p, part, source, who, events.append)
        finally:
            source.close("done")
        runs = studies.runs(part.id)
        sessions = {r.condition: store.session(r.session_id) for r in runs}
        reps = {r.condition: store.repetitions(r.session_id) for r in runs}
        series = store.load_series(reps["B"][0])
    assert [r.status for r in runs] == ["answered", "answered"]
    assert {s.source for s in sessions.values()} == {"live"}
    assert [e.kind for e in events] == ["repetition", "answered"] * 2
    for cid, fixed in (("A", {"chi": 300.0, "delta": 0.02}),
                       ("B", {"chi": 2000.0, "delta": 0.03, "proxy_mass": 3.0,
                              "proxy_damping": 10.0, "assist": 0.5})):  # fmt: skip
        (rep,) = reps[cid]
        c = rep.params["controller"]
        assert c["kind"] == "fixture" and c["chi"] == fixed["chi"] and c["delta"] == fixed["delta"]
        assert rep.params["live"]["driver"] == "mouse"  # set-points through the mouse's seam
        assert rep.params["study"] == {"position": p.condition_ids.index(cid), "repetition": 0}
        assert rep.measures["completed"] and rep.measures["mean_hand_force_N"] > 0
        assert rep.measures["completion_time_s"] <= rep.duration_s + 1e-9
        # what the app held during the questionnaire: the condition's values, the slider
        # disabled, a change from the page refused, the mode fixed
        seen = next(s for s in who.seen if s[0] == cid)
        assert {k: seen[1][k] for k in fixed} == fixed and seen[2] == fixed["chi"]
        assert seen[3] and seen[4]
    assert sessions["B"].condition == "B" and reps["B"][0].params["controller"]["mass"] == 3.0
    np.testing.assert_allclose(series["f_assist_path"], 0.5)
    assert np.all(series["hand"] == 0)
    assert app.held == {} and not app.params["chi"].disabled  # released at the end


def test_pause_and_stop_lose_nothing_committed_and_resume_runs_the_condition_again(live, tmp_path):
    app = live
    store, studies, p, ex = _study(tmp_path, study="live-stop", repetitions=2)
    with store:
        part = studies.enrol(p, "P-22", ex, virtual=False)
        source = LiveSource(app, p, ex, part)

        def stop_after_first(ev) -> None:
            if ev.kind == "repetition":
                source.stop()  # the page's "Stop study" during the condition

        with pytest.raises(StudyStopped):
            run_participant(studies, p, part, source, Scripted(app), stop_after_first)
        source.close()
        (run,) = studies.runs(part.id)
        assert run.status == "running" and len(store.repetitions(run.session_id)) == 1
        assert store.session(run.session_id).status == "aborted"
        kept = store.repetitions(run.session_id)[0].id

        # resume: the interrupted attempt is given up, the condition runs again (attempt 2);
        # a pause during the first lap gives that lap up and it starts again
        source = LiveSource(app, p, ex, part)

        def pause_once() -> None:
            if wait_for(lambda: source.cutter.state == "lap" and source.cutter.fraction > 0.2,
                        120.0, 0.01):  # fmt: skip
                source.toggle_pause()
                wait_for(lambda: source.cutter.state == "ready", 30.0)
                source.toggle_pause()

        pauser = threading.Thread(target=pause_once, daemon=True)
        pauser.start()
        events = []
        try:
            run_participant(studies, p, part, source, Scripted(app), events.append)
        finally:
            source.close()
        pauser.join(5)
        runs = studies.runs(part.id)
        attempts = [(r.position, r.attempt, r.status) for r in runs]
        first = store.repetitions(runs[1].session_id)
        assert store.repetitions(runs[0].session_id)[0].id == kept  # nothing committed lost
    assert events[0].kind == "aborted"
    assert attempts == [(0, 1, "aborted"), (0, 2, "answered"), (1, 1, "answered")]
    assert len(first) == 2 and first[0].params["live"]["lap"]["interruptions"] >= 1

"""The study questionnaire on the live app's page, in a real browser (Playwright driving
Debian's Chromium, headless, no download): a two-condition study whose answers are given by
clicking — an incomplete Submit is refused in the page, valid answers are stored as the
participant's — the raw TLX's 21 marks as buttons, a 101-point scale as sliders (typed), a
timeout that stores nothing, and a whole study run in the live app (``study.in_app.run_live``:
scripted set-points through the mouse's seam drive the laps, the page holds each
condition's parameters, the questionnaires are clicked)."""

from __future__ import annotations

import threading

import pytest
from playwright import sync_api as playwright_api
from playwright.sync_api import expect

from live_browser import click_button, free_port, input_for, launch, wait_for
from rehabctl.sessions import SessionStore
from rehabctl.sessions.exercises import BUILTIN
from rehabctl.study.protocol import Condition, Protocol
from rehabctl.study.questionnaire import NASA_TLX, AnswerError, Questionnaire
from rehabctl.study.respondents import ConditionContext
from rehabctl.study.runner import SimulatedSource, condition_runtimes, run_participant
from rehabctl.study.store import StudyStore
from rehabctl.study.virtual import VirtualParticipant
from study_helpers import ScriptedHand, circle_exercise, live_protocol, small


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    from rehabctl.live.app import LiveApp
    from rehabctl.live.loop import LoopProcess

    out = tmp_path_factory.mktemp("live-study")
    loop = LoopProcess("point")
    app = LiveApp(loop, "127.0.0.1", free_port(), out)
    with playwright_api.sync_playwright() as pw:
        ctx = launch(pw)
        page = ctx.new_page()
        page.goto(app.url)
        assert wait_for(lambda: app.driver is not None, 30.0), "the page never connected"
        yield {"app": app, "page": page, "out": out}
        ctx.close()
    app.close()


@pytest.fixture(autouse=True)
def questionnaires(live, monkeypatch):
    """Every questionnaire a test opens is cancelled when the test ends, passed or failed: a
    failing test leaves no modal open over the next test's page (and no thread waiting)."""
    app, page = live["app"], live["page"]
    opened: list = []
    ended = threading.Event()  # the cancel of questionnaires opened without one
    ask = app.questionnaire

    def questionnaire(timeout=None, cancel=None):
        opened.append(ask(timeout, cancel if cancel is not None else ended))
        return opened[-1]

    monkeypatch.setattr(app, "questionnaire", questionnaire)
    yield opened
    ended.set()
    for r in opened:
        r.cancel.set()  # run_live's own: its "Stop study" event
    # the page shows no modal any more (each closes within 0.1 s of its cancel)
    page.locator(".mantine-Modal-content").first.wait_for(state="detached", timeout=120_000)


def _modal(page, title: str):
    """The questionnaire modal titled ``title``, once complete (its Submit shown); the only
    modal on the page."""
    modal = page.locator(".mantine-Modal-content").filter(has_text=title)
    modal.get_by_role("button", name="Submit", exact=True).wait_for(timeout=120_000)
    assert page.locator(".mantine-Modal-content").count() == 1, "another modal is open"
    return modal


def _item(modal, label: str):
    """The row of the item labelled ``label`` (its label and its buttons or slider)."""
    return modal.locator(f"label:text-is('{label}')").locator(
        "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]"
    )


def _answered(modal, label: str, value: str) -> None:
    """Wait until the page shows ``value`` as the item's answer (the line under its row)."""
    shown = _item(modal, label).locator("xpath=parent::div/following-sibling::div[1]")
    expect(shown).to_have_text(f"answer: {value}", timeout=90_000)


def _rate(modal, label: str, value: str) -> None:
    """Click rating ``value`` of an item as a person would (Playwright's actionability checks
    on: visible, stable, not covered) and wait until the page shows it as the answer."""
    _item(modal, label).get_by_role("button", name=value, exact=True).click(timeout=90_000)
    _answered(modal, label, value)


def _type(modal, label: str, value: str) -> None:
    """Type ``value`` into the number box of a slider item (Enter) and wait for the answer."""
    box = _item(modal, label).locator(".mantine-NumberInput-root input").first
    box.fill(value, timeout=90_000)
    box.press("Enter", timeout=90_000)
    _answered(modal, label, value)


def _submit(modal) -> None:
    modal.get_by_role("button", name="Submit", exact=True).click(timeout=90_000)


def test_a_study_answered_on_the_live_page(live, tmp_path):
    app, page = live["app"], live["page"]
    p = Protocol.from_dict(small())
    ex = p.bind(BUILTIN[p.exercise])
    with SessionStore.open(f"sqlite:///{tmp_path / 'study.db'}") as store:
        studies = StudyStore(store)
        part = studies.enrol(p, "P-07", ex, virtual=False)
        vp = VirtualParticipant.sample(7)  # the movement is simulated; the answers are clicked
        source = SimulatedSource(vp.patient, condition_runtimes(ex))
        errors: list[BaseException] = []

        def run() -> None:
            try:
                run_participant(studies, p, part, source, app.questionnaire(timeout=240))
            except BaseException as exc:  # reported by the test below
                errors.append(exc)

        worker = threading.Thread(target=run, daemon=True)
        worker.start()
        modal = _modal(page, "Questionnaire 1/2")
        for label, v in (("Physical Demand", "2"), ("Performance", "5"), ("Effort", "3")):
            _rate(modal, label, v)
        _submit(modal)  # Frustration is missing: refused in the page
        modal.get_by_text("no answer for 'frustration'").wait_for(timeout=90_000)
        assert worker.is_alive() and studies.runs(part.id)[0].status == "recorded"
        _rate(modal, "Frustration", "1")
        _rate(modal, "Effort", "4")  # a changed mind: the last click counts
        _submit(modal)
        modal = _modal(page, "Questionnaire 2/2")
        for label in ("Physical Demand", "Performance", "Effort", "Frustration"):
            _rate(modal, label, "3")
        _submit(modal)
        worker.join(120)
        assert not worker.is_alive() and not errors, errors
        runs = studies.runs(part.id)
    assert [r.status for r in runs] == ["answered", "answered"]
    assert runs[0].answers == {"physical_demand": 2, "performance": 5, "effort": 4,
                               "frustration": 1}  # fmt: skip
    assert runs[1].answers == dict.fromkeys(p.questionnaire.keys, 3.0)
    assert {r.respondent for r in runs} == {"live"}


def test_tlx_marks_as_buttons_a_long_scale_as_sliders_and_a_timeout_stores_nothing(live):
    app, page = live["app"], live["page"]
    ctx = ConditionContext("s", "P-08", Condition("T", "γ = 1", {}), 0, 1, [])
    got: dict = {}
    resp = app.questionnaire(timeout=240)
    worker = threading.Thread(target=lambda: got.update(resp.answer(NASA_TLX, ctx)), daemon=True)
    worker.start()
    modal = _modal(page, "Questionnaire 1/1")
    values = {"Mental Demand": "35", "Physical Demand": "10", "Temporal Demand": "55",
              "Performance": "20", "Effort": "45", "Frustration": "0"}  # fmt: skip
    for label, v in values.items():
        _rate(modal, label, v)
    _submit(modal)
    worker.join(120)
    assert got == {"mental_demand": 35, "physical_demand": 10, "temporal_demand": 55,
                   "performance": 20, "effort": 45, "frustration": 0}  # fmt: skip
    # a 101-point scale: sliders, which count only once moved
    q = Questionnaire.from_spec({"name": "fine", "scale": {"low": 0, "high": 100, "step": 1},
                                 "items": [{"key": "comfort", "label": "Comfort",
                                            "question": "How comfortable?"},
                                           {"key": "ease", "label": "Ease",
                                            "question": "How easy?"}]})  # fmt: skip
    got.clear()
    resp = app.questionnaire(timeout=240)
    worker = threading.Thread(target=lambda: got.update(resp.answer(q, ctx)), daemon=True)
    worker.start()
    modal = _modal(page, "Questionnaire 1/1")
    _type(modal, "Comfort", "73")
    _submit(modal)
    modal.get_by_text("no answer for 'ease'").wait_for(timeout=90_000)
    _type(modal, "Ease", "12")
    _submit(modal)
    worker.join(120)
    assert got == {"comfort": 73, "ease": 12}
    quick = app.questionnaire(timeout=0.5)
    with pytest.raises(AnswerError, match=r"no answer from the page within 0\.5 s"):
        quick.answer(NASA_TLX, ctx)


_FIRST_SIGHT = """() => { window.__first = null; const seen = () => {
  const m = document.querySelector('.mantine-Modal-content');
  if (m && window.__first === null) window.__first = [m.querySelectorAll('button').length,
    [...m.querySelectorAll('button')].some(b => b.textContent === 'Submit')]; };
  new MutationObserver(seen).observe(document.body, {subtree: true, childList: true}); }"""


def _arrive_together(app, *messages) -> None:
    """Hand ``messages`` to the live app's viser server as its websocket reader does with
    messages that arrive together: one task per message and handler, created in arrival order
    in one turn of viser's event loop (``viser/infra/_infra.py``, ``handle_incoming``). A page
    cannot send two GUI messages this close: its sender holds back every message within 50 ms
    of the last one and then sends only the latest, so a script's burst loses all but the
    first and the last, and which ones depends on the timing of the previous click."""
    ws = app.server._websock_server
    client = app.server.get_clients()[app.driver]
    loop = ws._background_event_loop

    def feed() -> None:
        for m in messages:
            loop.create_task(ws._handle_incoming_message(client.client_id, m))
            loop.create_task(
                client._websock_connection._handle_incoming_message(client.client_id, m)
            )

    loop.call_soon_threadsafe(feed)


def test_the_modal_arrives_whole_and_a_rating_just_before_submit_counts(live, monkeypatch):
    """Built slowly (every markdown 50 ms late: a busy server thread), the modal still reaches
    the page in one piece: at first sight it has every rating and Submit. (Shown piece by
    piece, the centred modal grew and moved its buttons up by 176 px while the pointer was on
    its way: a click aimed at a rating landed beside it.) A rating and Submit arriving
    together both count: the callbacks run in the order the messages arrived, so that Submit
    sees the rating (callbacks on viser's thread pool could run the Submit first)."""
    import time

    import viser._gui_api
    from viser._messages import GuiUpdateMessage

    app, page = live["app"], live["page"]
    slow = viser._gui_api.GuiApi.add_markdown

    def late(self, *args, **kwargs):
        h = slow(self, *args, **kwargs)
        time.sleep(0.05)
        return h

    monkeypatch.setattr(viser._gui_api.GuiApi, "add_markdown", late)
    q = Protocol.from_dict(small()).questionnaire
    ctx = ConditionContext("s", "P-09", Condition("A", "γ = 1", {}), 0, 1, [])
    page.evaluate(_FIRST_SIGHT)
    got: dict = {}
    resp = app.questionnaire(timeout=240)
    worker = threading.Thread(target=lambda: got.update(resp.answer(q, ctx)), daemon=True)
    worker.start()
    modal = _modal(page, "Questionnaire 1/1")
    assert page.evaluate("() => window.__first") == [len(q.items) * q.scale.points + 1, True]
    for label in ("Physical Demand", "Performance", "Effort"):
        _rate(modal, label, "4")
    inputs = app.server.get_clients()[app.driver].gui._gui_input_handle_from_uuid
    uuid = {h.label: u for u, h in inputs.items() if not h._impl.removed}
    _arrive_together(
        app,
        GuiUpdateMessage(uuid["Frustration"], {"value": "4"}),
        GuiUpdateMessage(uuid["Submit"], {"value": True}),
    )
    worker.join(120)
    assert got == dict.fromkeys(q.keys, 4.0)


def test_a_study_run_in_the_live_app_laps_and_answers_recorded(live, tmp_path):
    """Two conditions, one lap each, on a 0.25 m circle: the hand is driven by scripted
    set-points through the mouse's seam (what a drag of the gizmo calls), the page shows the
    progress and refuses a typed χ while condition A holds it; each questionnaire is answered
    by clicking; the database then holds both conditions' laps with their parameters and the
    answers."""
    from rehabctl.study.in_app import run_live

    app, page = live["app"], live["page"]
    p = Protocol.from_dict(live_protocol(study="live-page"))
    with SessionStore.open(f"sqlite:///{tmp_path / 'study.db'}") as store:
        store.add_exercise(circle_exercise())
        ex = p.bind(store.exercise(p.exercise))
        studies = StudyStore(store)
        part = studies.enrol(p, "P-31", ex, virtual=False)
        errors: list[BaseException] = []

        def run() -> None:
            try:
                run_live(studies, p, part, app, ex, timeout=240)
            except BaseException as exc:  # reported below
                errors.append(exc)

        hand = ScriptedHand(app)
        worker = threading.Thread(target=run, daemon=True)
        worker.start()
        try:
            # condition A holds its parameters: the page shows it, a typed χ is refused (the
            # hand starts moving only then, so the lap is still in progress here)
            assert wait_for(lambda: app.held.get("chi") == 300.0 or errors, 120.0) and not errors
            page.get_by_text("fixed for this condition").first.wait_for(timeout=120_000)
            box = input_for(page, "name = value")
            box.fill("chi = 4000", timeout=90_000)
            box.press("Enter", timeout=90_000)
            click_button(page, "Apply")
            page.get_by_text("is fixed at 300").first.wait_for(timeout=90_000)
            assert app.applied["chi"] == 300.0
            hand.start()
            modal = _modal(page, "Questionnaire 1/2")
            for label, v in (("Physical Demand", "2"), ("Performance", "5"), ("Effort", "3"),
                             ("Frustration", "1")):  # fmt: skip
                _rate(modal, label, v)
            _submit(modal)
            modal = _modal(page, "Questionnaire 2/2")
            for label, v in (("Physical Demand", "4"), ("Performance", "3"), ("Effort", "5"),
                             ("Frustration", "2")):  # fmt: skip
                _rate(modal, label, v)
            _submit(modal)
            page.get_by_text("thank you").first.wait_for(timeout=90_000)
        finally:
            hand.halt.set()
            if worker.is_alive() and not errors:  # failed midway: stop the study as a user
                stop = page.locator("button:visible", has_text="Stop study").first
                if stop.count():
                    stop.click(timeout=90_000)
        worker.join(120)
        assert not worker.is_alive() and not errors, errors
        runs = studies.runs(part.id)
        reps = {r.condition: store.repetitions(r.session_id) for r in runs}
        sources = {store.session(r.session_id).source for r in runs}
    assert [(r.condition, r.status, r.respondent) for r in runs] == [
        ("A", "answered", "live"), ("B", "answered", "live")]  # fmt: skip
    assert runs[0].answers == {"physical_demand": 2, "performance": 5, "effort": 3,
                               "frustration": 1}  # fmt: skip
    assert runs[1].answers == {"physical_demand": 4, "performance": 3, "effort": 5,
                               "frustration": 2}  # fmt: skip
    assert sources == {"live"}
    for cid, chi, delta, mass, assist in (("A", 300, 0.02, 5.0, 0.0), ("B", 2000, 0.03, 3.0, 0.5)):
        (rep,) = reps[cid]
        c = rep.params["controller"]
        assert (c["chi"], c["delta"], c["mass"], c["f_assist"]) == (chi, delta, mass, assist)
        assert rep.params["live"]["driver"] == "mouse"  # the mouse's seam
        assert rep.measures["completed"]
    assert app.held == {}

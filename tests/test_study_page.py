"""The study questionnaire on the live app's page, in a real browser (Playwright driving
Debian's Chromium, headless, no download): a two-condition study whose answers are given by
clicking — an incomplete Submit is refused in the page, valid answers are stored as the
participant's — the raw TLX's 21 marks as buttons, a 101-point scale as sliders (typed), and a
timeout that stores nothing."""

from __future__ import annotations

import threading

import pytest
from playwright import sync_api as playwright_api

from live_browser import click_button, free_port, launch, set_number, wait_for
from rehabctl.sessions import SessionStore
from rehabctl.sessions.exercises import BUILTIN
from rehabctl.study.protocol import Condition, Protocol
from rehabctl.study.questionnaire import NASA_TLX, AnswerError, Questionnaire
from rehabctl.study.respondents import ConditionContext
from rehabctl.study.runner import SimulatedSource, condition_runtimes, run_participant
from rehabctl.study.store import StudyStore
from rehabctl.study.virtual import VirtualParticipant
from study_helpers import small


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


def _rate(page, label: str, value: str) -> None:
    row = page.locator(f"label:text-is('{label}')").first.locator(
        "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]"
    )
    row.get_by_role("button", name=value, exact=True).click(timeout=60_000, force=True)


def _modal(page, title: str):
    page.get_by_text(title).first.wait_for(timeout=90_000)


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
        _modal(page, "Questionnaire 1/2")
        for label, v in (("Physical Demand", "2"), ("Performance", "5"), ("Effort", "3")):
            _rate(page, label, v)
        click_button(page, "Submit")  # Frustration is missing: refused in the page
        page.get_by_text("no answer for 'frustration'").first.wait_for(timeout=60_000)
        assert worker.is_alive() and studies.runs(part.id)[0].status == "recorded"
        _rate(page, "Frustration", "1")
        _rate(page, "Effort", "4")  # a changed mind: the last click counts
        click_button(page, "Submit")
        _modal(page, "Questionnaire 2/2")
        for label in ("Physical Demand", "Performance", "Effort", "Frustration"):
            _rate(page, label, "3")
        click_button(page, "Submit")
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
    _modal(page, "Questionnaire 1/1")
    values = {"Mental Demand": "35", "Physical Demand": "10", "Temporal Demand": "55",
              "Performance": "20", "Effort": "45", "Frustration": "0"}  # fmt: skip
    for label, v in values.items():
        _rate(page, label, v)
    click_button(page, "Submit")
    worker.join(60)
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
    _modal(page, "Questionnaire 1/1")
    set_number(page, "Comfort", "73")
    click_button(page, "Submit")
    page.get_by_text("no answer for 'ease'").first.wait_for(timeout=60_000)
    set_number(page, "Ease", "12")
    click_button(page, "Submit")
    worker.join(60)
    assert got == {"comfort": 73, "ease": 12}
    quick = app.questionnaire(timeout=0.5)
    with pytest.raises(AnswerError, match=r"no answer from the page within 0\.5 s"):
        quick.answer(NASA_TLX, ctx)

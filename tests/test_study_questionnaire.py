"""Questionnaires: the scale's grid, answers validated (range, grid, every item, nothing else),
the built-in raw NASA-TLX and paper 002's four-item 6-point version."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rehabctl.errors import ParameterError
from rehabctl.study.questionnaire import (
    NASA_TLX,
    PAPER002,
    AnswerError,
    Item,
    Questionnaire,
    Scale,
    preset,
)


def test_raw_nasa_tlx_has_the_six_subscales_on_0_to_100_in_steps_of_5():
    q = NASA_TLX
    assert q.keys == (
        "mental_demand",
        "physical_demand",
        "temporal_demand",
        "performance",
        "effort",
        "frustration",
    )
    assert (q.scale.low, q.scale.high, q.scale.step, q.scale.points) == (0, 100, 5, 21)
    perf = q.item("performance")
    assert perf.anchors == ("perfect", "failure") and perf.polarity == -1
    assert q.score == "raw-tlx"
    answers = dict(zip(q.keys, (10, 20, 30, 40, 50, 60), strict=True))
    assert q.overall(q.validate(answers)) == pytest.approx(35.0)  # the unweighted mean


def test_paper002_preset_is_four_subscales_on_a_6_point_scale():
    q = preset("paper002")
    assert q is PAPER002
    assert [i.label for i in q.items] == ["Physical Demand", "Performance", "Effort", "Frustration"]
    assert q.scale.values() == [1, 2, 3, 4, 5, 6]
    assert q.item("performance").polarity == 1  # perceived quality: high = good
    assert q.overall({k: 3 for k in q.keys}) is None


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (7, r"'effort' must be within 1\.\.6"),
        (0, r"within 1\.\.6"),
        (2.5, r"on the scale 1, 2, 3, 4, 5, 6"),
        ("three", r"must be a number"),
        (math.nan, r"within"),
        (math.inf, r"within"),
        (True, r"must be a number"),
        (None, r"no answer for 'effort'"),
    ],
)
def test_an_answer_off_the_scale_is_one_line_naming_the_item(value, match):
    answers = {"physical_demand": 2, "performance": 5, "effort": value, "frustration": 1}
    with pytest.raises(AnswerError, match=match) as exc:
        PAPER002.validate(answers)
    assert "\n" not in str(exc.value)


def test_every_item_must_be_answered_and_nothing_else():
    full = {"physical_demand": 2, "performance": 5, "effort": 3, "frustration": 1}
    assert PAPER002.validate(full) == {k: float(v) for k, v in full.items()}
    with pytest.raises(AnswerError, match="no answer for 'frustration'"):
        PAPER002.validate({k: v for k, v in full.items() if k != "frustration"})
    with pytest.raises(AnswerError, match="unknown questionnaire item 'mood'"):
        PAPER002.validate({**full, "mood": 3})
    assert PAPER002.validate({k: str(v) for k, v in full.items()}) == PAPER002.validate(full)


@given(st.integers(0, 20))
def test_every_grid_point_of_the_tlx_scale_is_accepted_and_nothing_between(k):
    sc = NASA_TLX.scale
    assert sc.check("x", 5 * k) == 5.0 * k
    if k < 20:
        with pytest.raises(AnswerError):
            sc.check("x", 5 * k + 2.5)


@given(st.floats(-2.0, 3.0, allow_nan=False))
def test_snap_stays_on_the_scale(fraction):
    v = PAPER002.scale.snap(fraction)
    assert v in PAPER002.scale.values()


def test_a_custom_questionnaire_from_data_and_its_errors():
    spec = {
        "name": "comfort",
        "scale": {"low": 0, "high": 10, "step": 1},
        "items": [
            {"key": "comfort", "label": "Comfort", "question": "How comfortable was it?",
             "anchors": ["not at all", "very"], "construct": "frustration", "polarity": -1},
        ],
    }  # fmt: skip
    q = Questionnaire.from_spec(spec)
    assert q.keys == ("comfort",) and q.scale.points == 11
    assert Questionnaire.from_spec(q.to_dict()) == q
    with pytest.raises(ParameterError, match="unknown questionnaire key 'itemz'"):
        Questionnaire.from_spec({**spec, "itemz": []})
    with pytest.raises(ParameterError, match="must be an integer"):
        Questionnaire.from_spec({**spec, "scale": {"low": 0, "high": 10, "step": 3}})
    bad = dict(spec["items"][0], construct="mood")
    with pytest.raises(ParameterError, match="unknown construct 'mood'"):
        Questionnaire.from_spec({**spec, "items": [bad]})
    with pytest.raises(ParameterError, match="repeated"):
        Questionnaire.from_spec({**spec, "items": spec["items"] * 2})
    with pytest.raises(ParameterError, match="unknown questionnaire preset 'sus'"):
        Questionnaire.from_spec("sus")
    with pytest.raises(ParameterError, match="lower-case identifier"):
        Item("Comfort", "Comfort", "How?")
    with pytest.raises(ParameterError, match="high > low"):
        Scale(5, 1)

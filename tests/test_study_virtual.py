"""The virtual participant's answer model: seeded, on the scale for any measures, and
monotone in the measured error and effort as its stated model says."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rehabctl.errors import ParameterError
from rehabctl.study.questionnaire import NASA_TLX, PAPER002, Item, Questionnaire, Scale
from rehabctl.study.virtual import DEFAULTS, AnswerModel, VirtualParticipant

REF = {
    "rms_deviation_m": DEFAULTS["error_ref_m"],
    "mean_hand_force_N": DEFAULTS["force_ref_N"],
    "peak_guidance_force_N": DEFAULTS["peak_force_ref_N"],
    "progress_speed_m_per_s": DEFAULTS["speed_ref_m_per_s"],
}
EXACT = {"sensitivity_sd": 0.0, "bias_sd": 0.0, "rating_noise": 0.0}  # the bare model


def _reps(scale=1.0, **factor):
    return [{k: v * factor.get(k, 1.0) * scale for k, v in REF.items()} for _ in range(3)]


def test_at_the_references_every_construct_sits_mid_scale():
    m = AnswerModel.sample(1, EXACT)
    assert m.answer(NASA_TLX, _reps(), "C1") == dict.fromkeys(NASA_TLX.keys, 50.0)


def test_ratings_follow_error_and_effort_in_the_stated_directions():
    m = AnswerModel.sample(1, EXACT)
    tlx = [m.answer(NASA_TLX, _reps(rms_deviation_m=f), "C") for f in (0.3, 1.0, 3.0)]
    perf_fail = [a["performance"] for a in tlx]  # TLX performance: 0 perfect, 100 failure
    assert perf_fail[0] < perf_fail[1] < perf_fail[2]
    assert tlx[0]["mental_demand"] < tlx[2]["mental_demand"]
    assert tlx[0]["physical_demand"] == tlx[2]["physical_demand"]  # force only
    paper = [m.answer(PAPER002, _reps(rms_deviation_m=f), "C")["performance"] for f in (0.3, 3.0)]
    assert paper[0] > paper[1]  # paper 002's performance: high = good
    force = [m.answer(PAPER002, _reps(mean_hand_force_N=f), "C") for f in (0.5, 4.0)]
    assert force[0]["physical_demand"] < force[1]["physical_demand"]
    assert force[0]["effort"] < force[1]["effort"]
    peak = [m.answer(PAPER002, _reps(peak_guidance_force_N=f), "C") for f in (0.2, 5.0)]
    assert peak[0]["frustration"] < peak[1]["frustration"]
    # the latent of the model, exactly: effort = ½ ln f̂ + ½ ln ê
    feats = m.features(_reps(mean_hand_force_N=4.0, rms_deviation_m=0.25))
    assert m.latent("effort", feats) == pytest.approx(0.5 * math.log(4.0) + 0.5 * math.log(0.25))


def test_answers_are_seeded_by_participant_and_condition():
    a = VirtualParticipant.sample(3)
    b = VirtualParticipant.sample(3)
    assert a.describe() == b.describe()
    reps = _reps(rms_deviation_m=1.7)
    assert a.answers.answer(PAPER002, reps, "C2") == b.answers.answer(PAPER002, reps, "C2")
    others = {
        tuple(VirtualParticipant.sample(s).answers.answer(NASA_TLX, reps, "C2").values())
        for s in range(12)
    }
    assert len(others) > 6  # participants differ (sensitivity, bias, noise)


measure = st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True), st.just(0.0))


@given(st.lists(st.fixed_dictionaries({k: measure for k in REF}), min_size=0, max_size=4),
       st.integers(0, 2**31))  # fmt: skip
def test_any_measures_give_valid_answers(reps, seed):
    m = AnswerModel.sample(seed)
    for q in (NASA_TLX, PAPER002):
        assert q.validate(m.answer(q, reps, "C")) is not None


def test_items_without_a_construct_and_bad_settings_are_refused():
    q = Questionnaire("q", (Item("comfort", "Comfort", "How comfortable?"),), Scale(1, 5))
    with pytest.raises(ParameterError, match="'comfort' has no 'construct'"):
        AnswerModel.sample(0).answer(q, _reps(), "C")
    with pytest.raises(ParameterError, match="unknown 'virtual' setting 'gain'"):
        AnswerModel.sample(0, {"gain": 1.0})
    with pytest.raises(ParameterError, match="'force_ref_N' must be a number > 0"):
        AnswerModel.sample(0, {"force_ref_N": 0.0})

"""Study protocols as data: the presets, parsing, validation against the exercise (unknown
parameter, bad value, missing condition → one clear error), the normalised snapshot."""

from __future__ import annotations

import json

import pytest

from rehabctl.errors import ParameterError
from rehabctl.sessions.exercises import BUILTIN
from rehabctl.study.protocol import Protocol, from_snapshot, load, presets
from rehabctl.study.runner import condition_runtimes
from study_helpers import small, write


def test_paper002_preset_is_the_six_conditions_in_the_papers_order():
    p = load("paper002")
    grid = [(c.params["chi"], c.params["delta"]) for c in p.conditions]
    assert grid == [(100, 0.01), (500, 0.01), (2500, 0.01), (100, 0.03), (500, 0.03), (2500, 0.03)]
    assert p.order.design == "fixed" and p.order_for(3, "x") == p.condition_ids
    assert p.questionnaire.name == "paper002"
    assert p.controller == {"mass": 5.0, "damping": 15.0, "f_assist": 0.0}  # paper 002 §V
    ex = p.bind(BUILTIN["figure-eight"])
    assert ex["C4"].controller["chi"] == 100 and ex["C4"].controller["delta"] == 0.03
    assert ex["C4"].channel == 0.03 and ex["C4"].bounds == {}  # no adaptation in a study
    assert ex["C4"].name == "paper002.C4" and ex["C4"].repetitions == p.repetitions
    latin = load("paper002-latin")
    assert latin.conditions == p.conditions and latin.order.design == "latin"
    assert set(presets()) >= {"paper002", "paper002-latin", "vcac-gamma"}
    assert load("vcac-gamma").questionnaire.name == "nasa-tlx"


def test_the_snapshot_round_trips_and_its_hash_follows_the_content():
    p = load("paper002")
    again = from_snapshot(json.loads(json.dumps(p.to_dict())))
    assert again == p and again.sha256 == p.sha256
    changed = Protocol.from_dict({**small(), "repetitions": 2})
    assert changed.sha256 != Protocol.from_dict(small()).sha256


def test_a_file_in_yaml_or_json_loads(tmp_path):
    y = load(write(tmp_path, small()))
    (tmp_path / "p.json").write_text(json.dumps(small()))
    assert load(tmp_path / "p.json") == y


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"condtions": []}, r"unknown protocol key 'condtions'"),
        ({"repetitions": 0}, r"'repetitions' must be an integer >= 1"),
        ({"conditions": []}, r"'conditions' must be a non-empty list"),
        ({"study": "a b"}, r"'study' must be"),
        ({"order": {"design": "fixed", "sequence": ["A"]}}, r"lacks condition 'B'"),
        ({"order": {"design": "fixed", "sequence": ["A", "C"]}}, r"names condition 'C'"),
        ({"order": {"design": "zigzag"}}, r"order 'design' must be one of"),
        ({"order": {"design": "latin", "seed": 3}}, r"'seed' is for the random design"),
        ({"questionnaire": "sus"}, r"unknown questionnaire preset 'sus'"),
        ({"virtual": {"noise": 1}}, r"unknown 'virtual' setting 'noise'"),
    ],
)
def test_malformed_protocols_are_one_line_errors(tmp_path, change, match):
    spec = small()
    for k, v in change.items():
        spec[k] = v
    if "condtions" in change:
        del spec["conditions"]
    with pytest.raises(ParameterError, match=match) as exc:
        load(write(tmp_path, spec))
    assert "\n" not in str(exc.value)


def test_conditions_are_checked_against_the_exercises_parameters():
    spec = small()
    spec["conditions"][1]["params"] = {"chii": 2500}
    p = Protocol.from_dict(spec)
    with pytest.raises(ParameterError, match=r"condition 'B': unknown fixture parameter 'chii'"):
        p.bind(BUILTIN["figure-eight"])
    spec = small()
    spec["conditions"][0]["id"] = "B"
    with pytest.raises(ParameterError, match="repeated: B"):
        Protocol.from_dict(spec)
    spec = small(controller={"gamma": 1.0})
    with pytest.raises(ParameterError, match=r"controller: unknown fixture parameter 'gamma'"):
        Protocol.from_dict(spec).bind(BUILTIN["figure-eight"])
    spec = small()
    spec["conditions"][0]["params"] = {"chi": "stiff"}
    with pytest.raises(ParameterError, match="'chi' must be a number"):
        Protocol.from_dict(spec)


def test_a_value_the_controller_refuses_fails_when_the_loops_are_built():
    spec = small()
    spec["conditions"][1]["params"] = {"chi": 0.0, "delta": 0.02}
    exercises = Protocol.from_dict(spec).bind(BUILTIN["figure-eight"])
    with pytest.raises(ParameterError, match=r"condition 'B': 'chi' must be in \(0"):
        condition_runtimes(exercises)


def test_unknown_presets_and_unparsable_files(tmp_path):
    with pytest.raises(ParameterError, match=r"neither a \.yaml/\.yml/\.json file nor a preset"):
        load("paper003")
    bad = tmp_path / "bad.yaml"
    bad.write_text("study: [unclosed\n")
    with pytest.raises(ParameterError, match="cannot be parsed") as exc:
        load(bad)
    assert "\n" not in str(exc.value)
    with pytest.raises(ParameterError, match="cannot be read"):
        load(tmp_path / "missing.yaml")

"""Small protocols for the study tests (short: a few conditions, one or two laps each)."""

from __future__ import annotations

from pathlib import Path

import yaml

SMALL = {
    "study": "small",
    "title": "two fixture conditions",
    "exercise": "figure-eight",
    "controller": {"f_assist": 0.0},
    "repetitions": 1,
    "conditions": [
        {"id": "A", "label": "χ = 100 N/m, δ = 0.01 m", "params": {"chi": 100, "delta": 0.01}},
        {"id": "B", "label": "χ = 2500 N/m, δ = 0.03 m", "params": {"chi": 2500, "delta": 0.03}},
    ],
    "order": {"design": "fixed"},
    "questionnaire": "paper002",
}


def small(**changes) -> dict:
    d = {**SMALL, **changes}
    d["conditions"] = [dict(c) for c in d["conditions"]]
    return d


def write(tmp_path: Path, spec: dict, name: str = "protocol.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(spec, allow_unicode=True), encoding="utf-8")
    return p

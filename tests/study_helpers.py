"""Small protocols for the study tests (short: a few conditions, one or two laps each)."""

from __future__ import annotations

import copy
import threading
from pathlib import Path

import numpy as np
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
    """A fresh copy of SMALL with ``changes``: deep, so a test may edit nested parts (a
    condition's params) without leaking into the next test."""
    return copy.deepcopy({**SMALL, **changes})


def write(tmp_path: Path, spec: dict, name: str = "protocol.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(spec, allow_unicode=True), encoding="utf-8")
    return p


def circle_exercise(radius: float = 0.04, name: str = "circle-4cm"):
    """A small closed fixture exercise (a circle, 0.25 m round): short laps for the live
    study tests."""
    from rehabctl.sessions.exercises import Exercise, ellipse_path

    path = ellipse_path((0.0, 0.0), (radius, radius), 0.0)
    return Exercise(name=name, kind="fixture", path={"path": path.to_dict()},
                    controller={}, bounds={})  # fmt: skip


LIVE = {
    "study": "live2",
    "title": "two fixture conditions on a small circle, in the live app",
    "exercise": "circle-4cm",
    "controller": {"f_assist": 0.0},
    "repetitions": 1,
    "conditions": [
        {"id": "A", "label": "χ = 300 N/m, δ = 0.02 m", "params": {"chi": 300, "delta": 0.02}},
        {"id": "B", "label": "χ = 2000 N/m, δ = 0.03 m, m = 3 kg, F_a = 0.5 N",
         "params": {"chi": 2000, "delta": 0.03, "mass": 3, "damping": 10, "f_assist": 0.5}},
    ],
    "order": {"design": "fixed"},
    "questionnaire": "paper002",
}  # fmt: skip


def live_protocol(**changes) -> dict:
    """A fresh (deep) copy of LIVE with ``changes``, as :func:`small`."""
    return copy.deepcopy({**LIVE, **changes})


class ScriptedHand(threading.Thread):
    """Scripted set-points through the mouse's seam: in exercise mode the hand aims ``lead``
    ahead, along the exercise path, of the path point closest to the handle (a person
    tracing the path)."""

    def __init__(self, app, lead: float = 0.012, period: float = 0.005) -> None:
        super().__init__(name="scripted-hand", daemon=True)
        self.app, self.lead, self.period = app, lead, period
        self.halt = threading.Event()

    def run(self) -> None:
        while not self.halt.wait(self.period):
            s = self.app.loop.snapshot()
            if s is None or s["mode"][0] != 2 or s["pending"][0]:
                continue
            path = self.app.exercise_path
            s_h = path.closest_arc_length(s["x"])
            target = np.ravel(path.position(path.wrap(s_h + self.lead)))
            self.app.loop.set_hand_target(target)

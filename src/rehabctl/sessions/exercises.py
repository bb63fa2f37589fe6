"""Exercises: a path or constraint, the controller's parameters, the therapist's assistance
bounds and the adaptation schedule — stored as JSON in the ``exercises`` table.

Two kinds:

* ``fixture`` — the guiding virtual fixture of paper 002 on an arc-length path (proxy mass m,
  damping b, channel χ, δ, tangential spring κ, assist force F_a); adaptable: ``chi`` and
  ``f_assist``. The channel radius of the measures is δ.
* ``vcac`` — virtually constrained admittance control (paper 000) on an ellipse in a plane
  (virtual point m, b; restoring field ωₙ, ζ; strength γ); adaptable: ``gamma``.

Paths: ``{"builtin": "figure-eight"}`` (the demonstrated figure-eight of the paper 002
reproduction, in the Panda's base frame), ``{"ellipse": {center, semi_axes, height}}`` or
``{"path": <a rehabctl.paths.Path dict>}`` (a taught path, :meth:`rehabctl.paths.Path.to_dict`).

Built-in exercises (:data:`BUILTIN`): ``figure-eight`` (fixture) and ``ellipse`` (VCAC, the
ellipse of paper 000 §IV-A). Each starts at its bounds' most assistive setting (χ = 2500 N/m and
F_a = 1 N; γ = 1), the usual clinical start: guided first, faded as the patient improves.
"""

from __future__ import annotations

import copy
import functools
import json
import math
import re
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import make_interp_spline

from .._validate import positive, scalar
from ..errors import ParameterError
from ..paths import Path
from .measures import Reference

KINDS = ("fixture", "vcac")
#: the parameters assist-as-needed may change, per kind
ADAPTABLE = {"fixture": ("chi", "f_assist"), "vcac": ("gamma",)}
#: controller parameters per kind and their defaults
CONTROLLER_DEFAULTS = {
    "fixture": {
        "mass": 5.0,  # kg, proxy (paper 002)
        "damping": 15.0,  # N·s/m
        "chi": 2500.0,  # N/m
        "delta": 0.02,  # m
        "kappa": 1000.0,  # N/m
        "f_assist": 1.0,  # N
        "max_force": 50.0,  # N, barrier saturation
    },
    "vcac": {
        "mass": 10.0,  # kg (paper 000 §III-A)
        "damping": 15.0,  # N·s/m
        "gamma": 1.0,
        "omega_n": 5.0,  # rad/s, restoring field
        "zeta": 1.0,
        "max_correction": 200.0,  # N
    },
}
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class Schedule:
    """Assist-as-needed for one parameter (see :mod:`rehabctl.sessions.adaptation`).

    ``error``: the measure driving it — ``"rms_deviation_m"`` (path error) or
    ``"speed_deficit"`` (max(0, 1 − progress speed / target speed)); ``reference``: the error
    that counts as 1 after normalisation (ê = e/reference); ``forgetting`` f and ``gain`` g
    of a_{i+1} = f a_i + g ê_i on the normalised assistance a ∈ [0, 1].
    """

    error: str
    reference: float
    forgetting: float = 0.7
    gain: float = 0.15

    def __post_init__(self) -> None:
        if self.error not in ("rms_deviation_m", "speed_deficit"):
            raise ParameterError(
                f"'error' must be 'rms_deviation_m' or 'speed_deficit', got {self.error!r}"
            )
        positive("reference", self.reference)
        scalar("forgetting", self.forgetting, low=0.0, high=1.0)
        scalar("gain", self.gain, low=0.0)


DEFAULT_SCHEDULES = {
    "chi": Schedule("rms_deviation_m", 0.005),
    "f_assist": Schedule("speed_deficit", 0.2),
    "gamma": Schedule("rms_deviation_m", 0.005),
}


@dataclass(frozen=True)
class Exercise:
    """One exercise (module doc). ``bounds`` maps each adaptable parameter to the therapist's
    [low, high]; ``controller`` holds every controller parameter (the adaptable ones at their
    starting values); ``speed`` is the target speed along the path [m/s] and ``repetitions``
    the default number per session."""

    name: str
    kind: str
    path: dict[str, Any]
    controller: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    schedules: dict[str, Schedule] = field(default_factory=dict)
    speed: float = 0.1
    repetitions: int = 5
    channel: float | None = None  # m; fixture: δ
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ParameterError(
                f"'name' must be 1-64 letters, digits, '_', '-' or '.', got {self.name!r}"
            )
        if self.kind not in KINDS:
            raise ParameterError(f"'kind' must be one of {KINDS}, got {self.kind!r}")
        ctrl = dict(CONTROLLER_DEFAULTS[self.kind])
        for key, value in self.controller.items():
            if key not in ctrl:
                raise ParameterError(
                    f"unknown {self.kind} controller parameter {key!r}; known: {sorted(ctrl)}"
                )
            ctrl[key] = scalar(key, value)
        object.__setattr__(self, "controller", ctrl)
        bounds = {}
        for key, lohi in self.bounds.items():
            if key not in ADAPTABLE[self.kind]:
                raise ParameterError(
                    f"{key!r} is not adaptable for a {self.kind} exercise; "
                    f"use {ADAPTABLE[self.kind]}"
                )
            lo, hi = (scalar(f"bounds[{key}]", v) for v in lohi)
            if not lo <= hi:
                raise ParameterError(f"'bounds[{key}]' must have low <= high, got {lohi}")
            if not lo <= ctrl[key] <= hi:
                raise ParameterError(
                    f"the starting {key} = {ctrl[key]} must lie in its bounds [{lo}, {hi}]"
                )
            bounds[key] = (lo, hi)
        object.__setattr__(self, "bounds", bounds)
        scheds = {k: DEFAULT_SCHEDULES[k] for k in bounds}
        for key, s in self.schedules.items():
            if key not in bounds:
                raise ParameterError(f"a schedule for {key!r} needs bounds for it")
            scheds[key] = s if isinstance(s, Schedule) else Schedule(**s)
        object.__setattr__(self, "schedules", scheds)
        positive("speed", self.speed)
        if not isinstance(self.repetitions, int) or self.repetitions < 1:
            raise ParameterError(f"'repetitions' must be an integer >= 1, got {self.repetitions!r}")
        channel = self.controller["delta"] if self.kind == "fixture" else self.channel
        object.__setattr__(
            self, "channel", positive("channel", 0.01 if channel is None else channel)
        )
        _check_path(self.kind, self.path)

    # ------------------------------------------------------------------ geometry
    @property
    def arc_path(self) -> Path:
        """The arc-length path of the exercise (the fixture's path; for VCAC the ellipse as a
        path, which the patient's intent follows)."""
        return _build_path(json.dumps(self.path, sort_keys=True))

    @property
    def reference(self) -> Reference:
        """The dense polyline the measures use (0.2 mm vertex spacing)."""
        return _build_reference(json.dumps(self.path, sort_keys=True))

    @property
    def travel(self) -> float:
        """Distance to cover per repetition [m]: one lap."""
        return self.arc_path.length

    def assistance(self) -> dict[str, float]:
        """The starting values of the adaptable parameters.

        Returns:
            Parameter name → its value in ``controller``.
        """
        return {k: self.controller[k] for k in self.bounds}

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """The exercise as JSON-ready data (the inverse of :meth:`from_dict`).

        Returns:
            The fields as a dict (bounds as lists, schedules as dicts).
        """
        d = asdict(self)
        d["bounds"] = {k: list(v) for k, v in self.bounds.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Exercise:
        """An exercise from :meth:`to_dict`'s data (checked as the constructor checks it).

        Args:
            d: the fields; ``d`` itself is not changed.

        Returns:
            The exercise.

        Raises:
            ParameterError: unknown or missing fields, or invalid values.
        """
        d = copy.deepcopy(d)
        d["bounds"] = {k: tuple(v) for k, v in d.get("bounds", {}).items()}
        d["schedules"] = {k: Schedule(**v) for k, v in d.get("schedules", {}).items()}
        try:
            return cls(**d)
        except TypeError as exc:
            raise ParameterError(f"invalid exercise specification: {exc}") from exc


def _check_path(kind: str, path: dict[str, Any]) -> None:
    if not isinstance(path, dict) or len(path) != 1:
        raise ParameterError(
            "'path' must be {'builtin': 'figure-eight'}, {'ellipse': {...}} or {'path': {...}}"
        )
    ((key, value),) = path.items()
    if kind == "vcac" and key != "ellipse":
        raise ParameterError("a vcac exercise needs an 'ellipse' path (the constraint)")
    if key == "builtin":
        if value != "figure-eight":
            raise ParameterError(f"unknown built-in path {value!r}; known: 'figure-eight'")
    elif key == "ellipse":
        e = dict(value)
        c, ax = e.get("center"), e.get("semi_axes")
        if c is None or ax is None or len(c) != 2 or len(ax) != 2 or min(ax) <= 0:
            raise ParameterError("'ellipse' needs center (2) and semi_axes (2, > 0) in metres")
    elif key == "path":
        Path.from_dict(value)  # raises ParameterError when malformed
    else:
        raise ParameterError(f"unknown path source {key!r}")


@functools.lru_cache(maxsize=16)
def _build_path(key: str) -> Path:
    ((kind, value),) = json.loads(key).items()
    if kind == "builtin":
        from ..paths.demo import DemoConfig, build_path

        return build_path(DemoConfig())
    if kind == "path":
        return Path.from_dict(value)
    return ellipse_path(value["center"], value["semi_axes"], value.get("height", 0.0))


@functools.lru_cache(maxsize=16)
def _build_reference(key: str) -> Reference:
    path = _build_path(key)
    n = max(200, math.ceil(path.length / 2e-4))
    _, pts = path.sample(n + 1)
    return Reference(pts[:-1] if path.closed else pts, path.closed)


def ellipse_path(center, semi_axes, height: float = 0.0) -> Path:
    """The ellipse (x − c)²/a² + (y − c_y)²/b² = 1 in the plane z = height as a closed
    arc-length path starting at its left-most point and running counter-clockwise (the start
    and direction of paper 000's operator). A periodic quintic interpolant of 4096 exact points,
    reparameterised by arc length (:func:`rehabctl.paths.reparameterize`).

    Args:
        center: (c_x, c_y) [m].
        semi_axes: (a, b) along x and y [m].
        height: z of the plane [m].

    Returns:
        The closed path.
    """
    from ..paths import reparameterize

    (cx, cy), (a, b) = center, semi_axes
    u = np.linspace(0.0, 1.0, 4097)
    phi = np.pi + 2 * np.pi * u
    pts = np.column_stack([cx + a * np.cos(phi), cy + b * np.sin(phi), np.full_like(u, height)])
    pts[-1] = pts[0]
    curve = make_interp_spline(u, pts, k=5, bc_type="periodic")
    return reparameterize(
        curve, True, metadata={"source": "ellipse", "center": [cx, cy], "semi_axes": [a, b]}
    )


BUILTIN = {
    "figure-eight": Exercise(
        name="figure-eight",
        kind="fixture",
        path={"builtin": "figure-eight"},
        controller={},
        bounds={"chi": (100.0, 2500.0), "f_assist": (0.0, 1.5)},
        description="Guiding virtual fixture on the demonstrated figure-eight (paper 002), "
        "one lap per repetition",
    ),
    "ellipse": Exercise(
        name="ellipse",
        kind="vcac",
        path={"ellipse": {"center": [0.0, -0.45], "semi_axes": [0.15, 0.20], "height": 0.0}},
        controller={},
        bounds={"gamma": (0.0, 1.0)},
        channel=0.01,
        description="VCAC on the ellipse of paper 000 (a = 0.15 m, b = 0.20 m), one lap per "
        "repetition",
    ),
}

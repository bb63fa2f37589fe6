"""The study's tasks: geometry, operator, safety limits, and which methods can express them.

Every task gives each method the same constraint set in the method's own representation — a
level set h(θ) = 0 for VCAC and the penalty, an arc-length path for the path-based fixtures,
a parameterisation for the nearest-point search — the same operator data per seed (common
random numbers) and the same safety filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ... import constraints, paths
from ...constraints.base import Constraint
from ...control.baselines import Parameterization, PathParameterization, SphereParameterization
from ...safety import SafetyConfig, presets
from ...sim.intents import LineIntent, Ramped, SphereIntent, sample
from ...sim.operator import BandLimitedNoise, EllipseIntent
from ...sim.patient import PatientModel
from ...sim.safe_loop import DriveOperator
from .config import METHODS, PATH_METHODS, ComparisonConfig
from .geometry import CurveGeometry, LineGeometry, PoseGeometry, SphereGeometry

ELLIPSE_CENTER = (0.0, -0.45)
ELLIPSE_AXES = (0.15, 0.20)  # paper 000 eq. (20)
TARGET_AXES = (0.20, 0.15)  # the target ellipse turned by 90°
ELLIPSE_START = (-0.20, -0.45, 0.0)  # the target's left-most point
FIGURE8_CENTER = (0.5, 0.0, 0.3)  # paper 002: the figure-eight in the Panda's frame
FIGURE8_SIZE = (0.30, 0.15)  # W × H [m]
SPHERE_CENTER = (0.0, -0.45, 0.0)
SPHERE_RADIUS = 0.15
RAIL_START, RAIL_END = (-0.25, -0.45, 0.0), (0.35, -0.45, 0.0)
NOISE = BandLimitedNoise(2.0, 2.0)  # the operators' force noise: 2 N per axis below 2 Hz
OPERATOR = DriveOperator(300.0, 30.0, 60.0)  # K_h, B_h, F_max of every Cartesian operator


# ----------------------------------------------------------------------------- tasks
#: Tasks whose set is a 1-D path (the path-based fixtures can express them) and those with a
#: low-dimensional parameterisation (the nearest-point search can).
PATH_TASKS = ("ellipse", "figure8", "contact", "transparency")
PARAMETERISED_TASKS = (*PATH_TASKS, "sphere")


def not_applicable(task: str, method: str) -> str | None:
    """None if ``method`` can express ``task``, else the reason it cannot.

    Args:
        task: A task name (:func:`make_task`).
        method: A method name (``config.METHODS``).

    Returns:
        The reason, or None.
    """
    if method == "nearest-point" and task not in PARAMETERISED_TASKS:
        return (
            "needs a low-dimensional parameterisation of the set (a 1-D path or a 2-D "
            "surface); the 8-D relative-pose manifold in 14-D has none to hand"
        )
    if method in ("tunnel", "proxy") and task not in PATH_TASKS:
        return "needs a 1-D path parameterised by arc length; the set is not a path"
    return None


@dataclass
class Task:
    """One task of the study (the module doc)."""

    name: str
    title: str
    n: int
    duration: float
    theta0: NDArray
    settle: float  # statistics from here on [s]
    safety: SafetyConfig
    operator: Any  # DriveOperator or BimanualOperator
    geometry: Any
    constraint: Constraint  # h(θ) for VCAC and the penalty
    path: paths.Path | None = None  # for the path-based fixtures
    parameterization: Parameterization | None = None  # for the nearest-point search
    intent: Any = None
    extra: dict = field(default_factory=dict)

    def applicable(self, method: str) -> str | None:
        """None if ``method`` can express this task, else the reason it cannot.

        Args:
            method: A method name (``config.METHODS``).

        Returns:
            The reason, or None.
        """
        return not_applicable(self.name, method)

    def data(self, seed: int, dt: float) -> NDArray:
        """The operator's per-cycle data for a seed (the same for every method).

        Args:
            seed: The trial's seed (noise and, for ``figure8``, the patient's plan).
            dt: Control period [s].

        Returns:
            One row per cycle of ``duration``: the operator's drive (or, for ``bimanual``, the
            noise sequence).
        """
        steps = round(self.duration / dt)
        if self.name == "bimanual":
            return self.operator.noise_sequence(steps, dt, seed)
        if self.name == "figure8":
            return self.extra["patient"].plan(self.path, 0.0, self.duration, dt, seed).drive
        t = np.arange(steps) * dt
        p, v = sample(self.intent, t)
        return self.operator.drive(p, v, NOISE.sample(steps, dt, 3, seed))

    def describe(self) -> dict:
        """The task for the results' metadata.

        Returns:
            A JSON-serialisable dict: title, size, duration [s], start, constraint, path,
            parameterisation, the methods that cannot express it (with the reason) and the operator.
        """
        out: dict[str, Any] = {
            "title": self.title,
            "n": self.n,
            "duration_s": self.duration,
            "start": self.theta0.tolist(),
            "statistics_from_s": self.settle,
            "constraint": repr(self.constraint),
            "path": repr(self.path) if self.path is not None else None,
            "parameterization": (
                self.parameterization.describe() if self.parameterization is not None else None
            ),
            "not_applicable": {m: r for m in METHODS if (r := self.applicable(m))},
        }
        if self.name == "figure8":
            out["operator"] = self.extra["patient"].describe()
        elif self.name == "bimanual":
            out["operator"] = self.operator.describe()
        else:
            out["operator"] = {
                **self.operator.describe(),
                "noise": {"std_N": NOISE.std, "cutoff_hz": NOISE.cutoff_hz},
                "intent": self.intent.describe(),
            }
        return out


def gerono(x, p=None):
    """The figure-eight as a level set: h₁ = v² − 4u²(1 − u²) with u = (x₁ − c₁)/(W/2),
    v = (x₂ − c₂)/(H/2) (zero on the lemniscate of Gerono, singular at its crossing),
    h₂ = x₃ − c₃ (the horizontal plane).

    Args:
        x: Position θ [m] (3), symbolic.
        p: Constraint parameters; unused (the ``constraints.Implicit`` signature).

    Returns:
        [h₁ (dimensionless), h₂ [m]].
    """
    (cx, cy, cz), (w, h) = FIGURE8_CENTER, FIGURE8_SIZE
    u = (x[0] - cx) / (0.5 * w)
    v = (x[1] - cy) / (0.5 * h)
    return [v * v - 4 * u * u * (1 - u * u), x[2] - cz]


def _dense_ellipse(axes, count: int = 5001) -> NDArray:
    return constraints.Ellipse(ELLIPSE_CENTER, axes).points(count)[:-1]


@cache
def ellipse_path() -> paths.Path:
    """The constraint ellipse of eq. (20) as a closed arc-length path (a fit of 4000 exact
    samples; within a few µm of the ellipse).

    Returns:
        The path (cached).
    """
    pts = constraints.Ellipse(ELLIPSE_CENTER, ELLIPSE_AXES).points(4001)[:-1]
    return paths.path_from_demonstration(pts, 1e-3, closed=True, cutoff=20.0)


@cache
def figure8_path() -> paths.Path:
    """Paper 002's figure-eight taught by demonstration (clean recording, so that the path
    and the level set of :func:`gerono` are the same curve to within the fit).

    Returns:
        The closed path (cached).
    """
    demo = paths.figure_eight_demonstration(
        width=FIGURE8_SIZE[0], height=FIGURE8_SIZE[1], center=FIGURE8_CENTER, noise=0.0
    )
    return paths.path_from_demonstration(demo.positions, demo.sample_period, closed=True)


@cache
def rail_path() -> paths.Path:
    """The contact task's straight rail from ``RAIL_START`` to ``RAIL_END`` as an open arc-length path.

    Returns:
        The path (cached).
    """
    a, b = np.array(RAIL_START), np.array(RAIL_END)
    s = np.linspace(0.0, 1.0, 601)[:, None]
    return paths.path_from_demonstration(a + s * (b - a), 1e-3, closed=False, cutoff=20.0)


def _figure8_points(count: int = 5000) -> NDArray:
    th = np.linspace(0, 2 * math.pi, count, endpoint=False)
    ab = paths.gerono(th, *FIGURE8_SIZE)
    c = np.array(FIGURE8_CENTER)
    return np.column_stack([c[0] + ab[:, 0], c[1] + ab[:, 1], np.full(count, c[2])])


def _box(cfg: ComparisonConfig, center, half) -> SafetyConfig:
    """The filter's limits of the vcac-ellipse robot trials, with a workspace box of
    half-widths ``half`` around ``center``."""
    c = np.asarray(center)
    return presets.cartesian_robot(cfg.dt, c - half, c + half, cfg.baselines.max_correction)


def _ellipse_task(cfg: ComparisonConfig) -> Task:
    """The ``"ellipse"`` task of :func:`make_task`."""
    return Task(
        "ellipse",
        "paper 000's ellipse (eq. 20), operator on the target ellipse turned 90°",
        3,
        cfg.ellipse_duration,
        np.array(ELLIPSE_START),
        cfg.settle,
        *_on_the_ellipse(cfg),
        EllipseIntent(ELLIPSE_CENTER, TARGET_AXES, period=30.0, phase=math.pi),
    )


def _on_the_ellipse(cfg: ComparisonConfig) -> tuple:
    """What the ``ellipse`` and ``transparency`` tasks share, in :class:`Task`'s order: the
    workspace box, the operator, the geometry, paper 000's ellipse, its path and the path's
    parameterization.

    Args:
        cfg: the comparison's configuration.

    Returns:
        The six fields, to be unpacked into :class:`Task`.
    """
    path = ellipse_path()
    return (
        _box(cfg, (0.0, -0.45, 0.0), (0.4, 0.4, 0.2)),
        OPERATOR,
        CurveGeometry(_dense_ellipse(ELLIPSE_AXES), True),
        constraints.Ellipse(ELLIPSE_CENTER, ELLIPSE_AXES),
        path,
        PathParameterization(path),
    )


def _transparency_task(cfg: ComparisonConfig, speed: float | None) -> Task:
    """The ``"transparency"`` task of :func:`make_task`."""
    path = ellipse_path()
    v = float(speed if speed is not None else cfg.transparency_speeds[0])
    return Task(
        "transparency",
        f"transparency probe: the intent moves along the ellipse itself at {v:g} m/s",
        3,
        cfg.transparency_duration,
        np.array([-ELLIPSE_AXES[0], ELLIPSE_CENTER[1], 0.0]),
        5.0,
        *_on_the_ellipse(cfg),
        Ramped(EllipseIntent(ELLIPSE_CENTER, ELLIPSE_AXES, period=path.length / v, phase=math.pi)),
        extra={"speed": v},
    )


def _figure8_task(cfg: ComparisonConfig) -> Task:
    """The ``"figure8"`` task of :func:`make_task`."""
    path = figure8_path()
    con = constraints.Implicit(gerono, 3, row_names=["h1 (Gerono)", "h2 (plane)"])
    return Task(
        "figure8",
        "paper 002's figure-eight (self-crossing), patient model following the path",
        3,
        cfg.figure8_duration,
        path.position(0.0),
        1.0,
        _box(cfg, FIGURE8_CENTER, (0.35, 0.25, 0.2)),
        OPERATOR,
        CurveGeometry(_figure8_points(), True),
        con,
        path,
        PathParameterization(path),
        extra={"patient": PatientModel()},
    )


def _sphere_task(cfg: ComparisonConfig) -> Task:
    """The ``"sphere"`` task of :func:`make_task`."""
    intent = Ramped(SphereIntent(SPHERE_CENTER, SPHERE_RADIUS, 0.8, cfg.sphere_duration, 0.02))
    return Task(
        "sphere",
        "a sphere (2-D manifold), the intent round a tilted great circle, ±2 cm radially",
        3,
        cfg.sphere_duration,
        np.array(SPHERE_CENTER) + np.array([SPHERE_RADIUS, 0.0, 0.0]),
        cfg.settle,
        _box(cfg, SPHERE_CENTER, (0.35, 0.35, 0.35)),
        OPERATOR,
        SphereGeometry(SPHERE_CENTER, SPHERE_RADIUS),
        constraints.Sphere(SPHERE_CENTER, SPHERE_RADIUS),
        None,
        SphereParameterization(SPHERE_CENTER, SPHERE_RADIUS),
        intent,
    )


def _contact_task(cfg: ComparisonConfig) -> Task:
    """The ``"contact"`` task of :func:`make_task`."""
    c = cfg.contact
    path = rail_path()
    con = constraints.Affine([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [RAIL_START[1], 0.0])
    intent = LineIntent(c.start, (1.0, 0.0, 0.0), (0.0, -1.0, 0.0), c.speed, c.offset)
    return Task(
        "contact",
        "stiff contact: a rigid straight rail, pressed sideways (15 N) while sliding along",
        3,
        c.duration,
        np.array(c.start),
        c.settle,
        _box(cfg, (0.05, -0.45, 0.0), (0.4, 0.3, 0.2)),
        OPERATOR,
        LineGeometry(RAIL_START, RAIL_END),
        con,
        path,
        PathParameterization(path),
        intent,
    )


def make_task(name: str, cfg: ComparisonConfig, speed: float | None = None) -> Task:
    """The task ``name``.

    Args:
        name: ``"ellipse"``, ``"transparency"``, ``"figure8"``, ``"sphere"``, ``"contact"`` or
            ``"bimanual"``.
        cfg: The study's configuration (durations, dt, contact protocol, …).
        speed: The transparency probe's speed [m/s]; default ``cfg.transparency_speeds[0]``.

    Returns:
        The :class:`Task`.

    Raises:
        KeyError: an unknown task name.
    """
    if name == "transparency":
        return _transparency_task(cfg, speed)
    for task, build in (
        ("ellipse", _ellipse_task),
        ("figure8", _figure8_task),
        ("sphere", _sphere_task),
        ("contact", _contact_task),
        ("bimanual", bimanual_task),
    ):
        if name == task:
            return build(cfg)
    raise KeyError(f"unknown task {name!r}")


@cache
def _bimanual_parts():
    from .. import vcac_bimanual as vb

    bcfg = vb.BimanualConfig()
    robot, con, ctrl, op = vb.build(bcfg)
    return bcfg, robot, con, ctrl, op


def bimanual_task(cfg: ComparisonConfig) -> Task:
    """Paper 000 §III-B: both hands hold a virtual object; the free phase (γ = 0, 5 s) is run
    once per seed by plain admittance, then each method holds the relative pose snapshot at
    5 s until 30 s (the vcac-bimanual protocol without the release).

    Args:
        cfg: The study's configuration (unused: the task follows ``BimanualConfig()``).

    Returns:
        The ``"bimanual"`` :class:`Task` (θ ∈ R¹⁴).
    """
    from .. import vcac_bimanual_exo as vbe

    bcfg, robot, con, ctrl, op = _bimanual_parts()
    return Task(
        "bimanual",
        "the bimanual relative pose (8-D manifold in 14-D joint space), paper 000 §III-B",
        14,
        bcfg.t_off,
        np.array(robot.home),
        bcfg.t_on + 0.5,
        vbe.safety_config(bcfg, robot),
        op,
        PoseGeometry(con),
        con,
        extra={"config": bcfg, "robot": robot, "t_on": bcfg.t_on, "vcac": ctrl},
    )


def method_list(cfg: ComparisonConfig, task: str) -> list[str]:
    """The methods run on ``task``: ``cfg.methods``, plus ``"vcac-1-K"`` on ``contact``.

    ``vcac-1-K`` is VCAC with its transversal stiffness m ωₙ² set to the wall's.

    Args:
        cfg: The study's configuration.
        task: A task name.

    Returns:
        The method names.
    """
    ms = list(cfg.methods)
    if task == "contact" and "vcac-1" in ms:
        ms.append("vcac-1-K")  # VCAC with its transversal stiffness m ωₙ² set to the wall's
    return ms


__all__ = ["PATH_METHODS", "Task", "make_task", "method_list"]

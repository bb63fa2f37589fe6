"""The numbers of docs/hardening.md: convergence from critical points, the sustained push.

``python -m rehabctl.bench.hardening [--quick]`` prints both tables as JSON. The tests
(tests/test_critical_points.py, tests/test_speed_rule.py) run the same functions on subsets.

* :func:`critical_point_run` — the README's 10 kg / 15 N·s/m point with the DEFAULT settings
  (only the gains given: the default bound B = 20 m/s²·‖M‖_F = 346 N, escape, speed rule),
  started at rest at, or ``offset`` from, the centre of an ellipse, circle or sphere, with no
  or a constant operator force; reports the time to max|h| < 1e-6 (and staying there), the
  final max|h|, the largest ‖u − τ‖ against B and whether everything stayed finite.
* :func:`sustained_push` — the README ellipse with ``max_correction=200``: a 100 N push whose
  direction turns in the plane at ``freq`` Hz, γ = 1, 20 s at 1 kHz; max|h|, the speed reached,
  max ‖u − τ‖ and the speed rule's activity — with the rule, and without it for comparison.
"""

from __future__ import annotations

import json
import math
import sys
from functools import cache

import casadi as ca
import numpy as np

from .. import constraints
from ..control import VirtualConstraintController
from ..control.vcac import STEP_INFO
from ..dynamics import MassDamper
from ..kernels import KernelSpec, Port, build

CENTRE = np.array([0.0, -0.45, 0.0])
GAINS = (25.0, 10.0)  # ωn = 5 rad/s, ζ = 1
MASS, DAMPING = 10.0, 15.0
SHAPES = ("ellipse", "circle", "sphere")
#: the constant operator force of the runs with force [N]: 50 N with tangential and normal parts
CONSTANT_FORCE = 50.0 * np.array([0.6, -0.64, 0.48])
#: the direction of the start offsets from the centre (a unit vector, generic)
OFFSET_DIRECTION = np.array([0.8, 0.36, 0.48])


def shape(name: str) -> constraints.Constraint:
    """The constraint of a shape of the module doc, about ``CENTRE``.

    Args:
        name: ``"ellipse"`` (semi-axes 0.15, 0.20 m), ``"circle"`` or ``"sphere"`` (radius
            0.15 m).

    Returns:
        The constraint.

    Raises:
        ValueError: ``name`` is not one of ``SHAPES``.
    """
    if name == "ellipse":  # paper 000 eq. (20), the README's
        return constraints.Ellipse(CENTRE[:2], (0.15, 0.20))
    if name == "circle":
        return constraints.Circle(CENTRE, 0.15, normal=(0.0, 0.0, 1.0))
    if name == "sphere":
        return constraints.Sphere(CENTRE, 0.15)
    raise ValueError(f"unknown shape {name!r}; known: {SHAPES}")


@cache
def controller(name: str, **kw) -> VirtualConstraintController:
    """The shape's controller with the default settings (and ``kw``), built once.

    Args:
        name: One of ``SHAPES``.
        **kw: Passed to :class:`~rehabctl.control.VirtualConstraintController` (e.g.
            ``max_correction``, ``speed_rule``).

    Returns:
        The controller for the 10 kg / 15 N·s/m point with gains ``GAINS`` (cached: the same
        object for the same arguments).
    """
    dyn = MassDamper([MASS] * 3, [DAMPING] * 3)
    return VirtualConstraintController(dyn, shape(name), GAINS, **kw)


@cache
def _rollout(ctrl: VirtualConstraintController):
    """The controller's step as a rollout kernel: state (θ, θ̇), per step (τ, γ, dt) → per
    step (u, h(θ⁺), events, θ̇⁺), iterated in C."""
    step = ctrl.function("step")
    n, n_p = ctrl.n, ctrl.params.shape[0]
    x, w, p = ca.SX.sym("x", 2 * n), ca.SX.sym("w", n + 2), ca.SX.sym("p", n_p)
    th1, dth1, u, info = step(x[:n], x[n:], w[:n], w[n], w[n + 1], p)
    h = ca.Function("h", [x[:n], p], [ctrl.kernel("h").spec.function(x[:n], p)])
    y = ca.vertcat(u, h(th1, p), info[STEP_INFO.index("events")], dth1)
    spec = KernelSpec(
        "loop",
        ca.Function("loop", [x, w, p], [ca.vertcat(th1, dth1), y]),
        (Port("x", 2 * n), Port("w", n + 2)),
        (Port("x", 2 * n), Port("y", int(y.shape[0]))),
        n_p,
        rollout=True,
    )
    return build([spec], ctrl.params, ctrl.backend)["loop"]


def critical_point_run(
    name: str,
    dt: float,
    offset: float,
    force: bool,
    duration: float = 8.0,
    direction=OFFSET_DIRECTION,
) -> dict:
    """One run from rest at ``CENTRE + offset·direction`` (module doc), γ = 1.

    Args:
        name: The shape, one of ``SHAPES``.
        dt: The time step [s].
        offset: The start's distance from the centre [m].
        force: Whether the operator pushes with ``CONSTANT_FORCE`` (else no force).
        duration: The run's duration [s].
        direction: The offset's unit direction, shape (3,).

    Returns:
        The run's row: the time to max|h| < 1e-6 and staying there [s] (None if not
        reached), the final max|h|, the largest ‖u − τ‖ and the bound B [N], whether all
        stayed finite, and the steps with each event (saturated, speed limited, escaping).
    """
    ctrl = controller(name)
    ctrl.strength = 1.0
    bound = float(ctrl.params[ctrl.param_slices["limits"]][1])
    tau = CONSTANT_FORCE.copy() if force else np.zeros(3)
    steps = round(duration / dt)
    w = np.column_stack([np.tile(tau, (steps, 1)), np.full(steps, 1.0), np.full(steps, dt)])
    x0 = np.concatenate([CENTRE + offset * np.asarray(direction, float), np.zeros(3)])
    y, status, _ = _rollout(ctrl).rollout(x0, w)
    n, k = ctrl.n, ctrl.k
    u, h, ev = y[:, :n], np.max(np.abs(y[:, n : n + k]), axis=1), y[:, n + k].astype(int)
    above = np.flatnonzero(h >= 1e-6)
    converged = None
    if status == 0 and (not len(above) or above[-1] < steps - 1):
        converged = (int(above[-1]) + 2 if len(above) else 1) * dt
    return {
        "shape": name,
        "dt_s": dt,
        "offset_m": offset,
        "force_N": float(np.linalg.norm(tau)),
        "time_to_h_below_1e-6_s": converged,
        "final_h": float(h[-1]) if status == 0 else None,
        "max_correction_N": float(np.max(np.linalg.norm(u - tau, axis=1))),
        "bound_N": bound,
        "finite": status == 0 and bool(np.all(np.isfinite(y))),
        "events": {
            name: int(np.sum(ev & (1 << i) > 0))
            for i, name in enumerate(("saturated", "speed_limited", "escaping"))
        },
    }


def critical_point_table(quick: bool = False) -> list[dict]:
    """Every shape × dt ∈ {1e-4, 1e-3, 1e-2, 0.1} × offset ∈ {0, 1e-12, 1e-9, 1e-6, 1e-3} ×
    (no force, constant force); ``quick``: dt ≥ 1e-3 and offsets 0, 1e-12, 1e-3.

    Args:
        quick: Run the smaller grid.

    Returns:
        One :func:`critical_point_run` row per combination.
    """
    dts = (1e-3, 1e-2, 0.1) if quick else (1e-4, 1e-3, 1e-2, 0.1)
    offsets = (0.0, 1e-12, 1e-3) if quick else (0.0, 1e-12, 1e-9, 1e-6, 1e-3)
    return [
        critical_point_run(name, dt, off, force)
        for name in SHAPES
        for dt in dts
        for off in offsets
        for force in (False, True)
    ]


def sustained_push(
    freq: float,
    speed_rule: bool = True,
    duration: float = 20.0,
    force: float = 100.0,
    bound: float = 200.0,
    dt: float = 1e-3,
) -> dict:
    """The README ellipse, a ``force`` N push turning at ``freq`` Hz in the plane (module doc).

    Args:
        freq: The push direction's turning rate [Hz].
        speed_rule: Whether the controller's speed rule acts.
        duration: The run's duration [s].
        force: The push's magnitude [N].
        bound: B, the controller's ``max_correction`` [N].
        dt: The time step [s].

    Returns:
        The run's row: max|h|, the top speed [m/s], the largest ‖u − τ‖ and B [N], the
        steps speed-limited and saturated, the number of steps and whether it stayed finite.
    """
    ctrl = controller("ellipse", max_correction=bound, speed_rule=speed_rule)
    ctrl.strength = 1.0
    steps = round(duration / dt)
    a = 2.0 * math.pi * freq * np.arange(steps) * dt
    tau = force * np.column_stack([np.cos(a), np.sin(a), np.zeros(steps)])
    w = np.column_stack([tau, np.ones(steps), np.full(steps, dt)])
    x0 = np.array([-0.15, -0.45, 0.0, 0.0, 0.0, 0.0])  # on Ω, at rest (the README's start)
    y, status, _ = _rollout(ctrl).rollout(x0, w)
    n, k = ctrl.n, ctrl.k
    ev = y[:, n + k].astype(int)
    return {
        "freq_Hz": freq,
        "speed_rule": speed_rule,
        "max_h": float(np.max(np.abs(y[:, n : n + k]))) if status == 0 else None,
        "max_speed_m_s": float(np.max(np.linalg.norm(y[:, n + k + 1 :], axis=1))),
        "max_correction_N": float(np.max(np.linalg.norm(y[:, :n] - tau, axis=1))),
        "bound_N": bound,
        "speed_limited_steps": int(np.sum(ev & 2 > 0)),
        "saturated_steps": int(np.sum(ev & 1 > 0)),
        "steps": steps,
        "finite": status == 0,
    }


def main(argv: list[str] | None = None) -> None:
    """``python -m rehabctl.bench.hardening [--quick]``: print both tables as JSON.

    Args:
        argv: The command-line arguments (default ``sys.argv[1:]``); ``--quick`` runs the
            smaller critical-point grid.
    """
    quick = "--quick" in (argv if argv is not None else sys.argv[1:])
    pushes = [sustained_push(f, rule) for f in (0.1, 0.2, 0.3) for rule in (True, False)]
    report = {"sustained_push": pushes, "critical_points": critical_point_table(quick)}
    print(json.dumps(report, indent=2))


if __name__ == "__main__":  # pragma: no cover
    main()

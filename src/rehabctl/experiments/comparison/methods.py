"""Each method of the study as a controller on a task, with its documented parameters.

Controllers (and their compiled loops) are built once per process and task; the per-trial
parameters (the contact task's stiffness K) are written into their parameter vectors, so a
sweep never recompiles.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from ... import MassDamper
from ...control import GuidingFixture, LinearTransversal, VirtualConstraintController
from ...control.baselines import (
    NearestPointFixture,
    PenaltySpring,
    PlainAdmittance,
    ProxyFixture,
    TunnelFixture,
    VCACTick,
)
from ...sim.safe_loop import SafeLoop
from .config import ComparisonConfig
from .tasks import Task, make_task

#: Table I's mean joint inertia [kg·m²]: the bimanual penalty's stiffness scale.
TABLE_I_MEAN_INERTIA = 0.24642857142857144


def gamma_of(method: str) -> float:
    """γ of a VCAC method name, ``"vcac-<γ>"`` (e.g. ``"vcac-0.5"`` → 0.5).

    Args:
        method: A VCAC method's name.

    Returns:
        γ.
    """
    return float(method.split("-")[1])


def build(method: str, task: Task, cfg: ComparisonConfig, integrator: str = "rk4"):
    """The controller of ``method`` on ``task`` (tick interface), nominal parameters.

    Args:
        method: ``"vcac-<γ>"``, ``"vcac-1-K"``, ``"penalty"``, ``"admittance"``,
            ``"nearest-point"``, ``"tunnel"`` or ``"proxy"``.
        task: The task (its constraint, path or parameterisation, by method).
        cfg: The study's configuration (gains and the baselines' parameters).
        integrator: The virtual dynamics' integrator (Cartesian tasks; the bimanual task uses
            the vcac-bimanual configuration's).

    Returns:
        The tick controller.

    Raises:
        KeyError: an unknown method, or one that cannot express the task.
    """
    g, b = cfg.gains, cfg.baselines
    K, B = g.stiffness, g.normal_damping
    if task.name == "bimanual":
        return _bimanual(method, task, cfg)
    dyn = MassDamper([g.mass] * 3, [g.damping] * 3)
    if method.startswith("vcac"):
        gains = LinearTransversal.from_natural_frequency(g.omega_n, g.zeta, task.constraint.k)
        ctrl = VirtualConstraintController(
            dyn,
            task.constraint,
            gains.gains,
            1.0,
            integrator=integrator,
            max_correction=b.max_correction,
        )
        return VCACTick(ctrl, 1.0 if method == "vcac-1-K" else gamma_of(method))
    if method == "penalty":
        return PenaltySpring(
            dyn, task.constraint, K, B, integrator=integrator, max_correction=b.max_correction
        )
    if method == "admittance":
        return PlainAdmittance(dyn, integrator=integrator)
    if method == "nearest-point":
        return NearestPointFixture(
            dyn,
            task.parameterization,
            K,
            B,
            iterations=b.newton_iterations,
            integrator=integrator,
            max_correction=b.max_correction,
        )
    if method == "tunnel":
        return TunnelFixture(
            dyn,
            task.path,
            b.tunnel_radius,
            K,
            B,
            samples=b.tunnel_samples,
            integrator=integrator,
            max_correction=b.max_correction,
        )
    if method == "proxy":
        fx = GuidingFixture(
            task.path,
            b.proxy_mass,
            b.proxy_damping,
            chi=K,
            delta=b.proxy_delta,
            kappa=K,
            max_force=b.proxy_max_force,
        )
        return ProxyFixture(dyn, fx, B, integrator=integrator, max_correction=b.max_correction)
    raise KeyError(f"unknown method {method!r}")


def _bimanual(method: str, task: Task, cfg: ComparisonConfig):
    """Joint space (Table I dynamics with the joint-range bounds, midpoint integration as the
    vcac-bimanual reproduction): VCAC at ωₙ = 10 rad/s, the penalty at the same ωₙ on Table I's
    mean inertia, plain admittance."""
    vcac: VirtualConstraintController = task.extra["vcac"]
    bcfg = task.extra["config"]
    if method.startswith("vcac"):
        ctrl = VirtualConstraintController(
            vcac.dynamics,
            vcac.constraint,
            vcac.gains,
            1.0,
            bcfg.inverse,
            integrator=bcfg.integrator,
            max_correction=bcfg.max_correction,
        )
        return VCACTick(ctrl, gamma_of(method))
    if method == "penalty":
        w = bcfg.omega_n
        return PenaltySpring(
            vcac.dynamics,
            vcac.constraint,
            TABLE_I_MEAN_INERTIA * w * w,
            2.0 * bcfg.zeta * w * TABLE_I_MEAN_INERTIA,
            integrator=bcfg.integrator,
            max_correction=bcfg.max_correction,
        )
    if method == "admittance":
        return PlainAdmittance(vcac.dynamics, integrator=bcfg.integrator)
    raise KeyError(f"method {method!r} cannot express the bimanual task")


def set_stiffness(method: str, ctrl, K: float, cfg: ComparisonConfig) -> None:
    """The contact sweep: the method's wall stiffness is K; its damping stays nominal.

    ``penalty``, ``nearest-point`` and ``tunnel`` take K as their stiffness, ``proxy`` as its χ;
    ``vcac-1-K`` gets ωₙ = √(K/m), so its gains become (K/m, 2ζ√(K/m)) (the damping scales
    with K there). Other methods are left unchanged.

    Args:
        method: The method's name.
        ctrl: Its controller (from :func:`build`), changed in place.
        K: The wall stiffness [N/m].
        cfg: The study's configuration (m and ζ for ``vcac-1-K``).
    """
    if method in ("penalty", "nearest-point", "tunnel"):
        ctrl.stiffness = K
    elif method == "proxy":
        ctrl.set_fixture_param("chi", K)
    elif method == "vcac-1-K":
        w = math.sqrt(K / cfg.gains.mass)
        ctrl.controller.gains = (w * w, 2.0 * cfg.gains.zeta * w)


def describe(method: str, ctrl) -> dict:
    """The controller's parameters, JSON-ready.

    Args:
        method: The method's name (unused).
        ctrl: The controller; one without ``describe()`` gives an empty dict.

    Returns:
        ``ctrl.describe()`` with arrays turned into lists.
    """
    d = ctrl.describe() if hasattr(ctrl, "describe") else {}
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


# ----------------------------------------------------------------------------- per process
_LOOPS: dict = {}


@cache
def task(name: str, cfg: ComparisonConfig, speed: float | None = None) -> Task:
    """:func:`~rehabctl.experiments.comparison.tasks.make_task`, cached per process.

    Args:
        name: The task's name.
        cfg: The study's configuration.
        speed: The transparency probe's speed [m/s].

    Returns:
        The task.
    """
    return make_task(name, cfg, speed)


def loop(method: str, task_name: str, cfg: ComparisonConfig, integrator: str = "rk4"):
    """(controller, SafeLoop) for a method on a task, built once per process.

    Args:
        method: The method's name (:func:`build`).
        task_name: The task's name (with its default speed).
        cfg: The study's configuration (dt, gains and baselines are part of the cache key).
        integrator: The virtual dynamics' integrator.

    Returns:
        The controller and the :class:`~rehabctl.sim.safe_loop.SafeLoop` that runs it.
    """
    key = (method, task_name, integrator, cfg.dt, cfg.gains, cfg.baselines)
    if key not in _LOOPS:
        t = task(task_name, cfg)
        ctrl = build(method, t, cfg, integrator)
        _LOOPS[key] = (ctrl, SafeLoop(ctrl, t.operator, cfg.dt, t.safety))
    return _LOOPS[key]

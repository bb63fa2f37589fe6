"""Benchmark cases: each builds a controller and its independent numpy reference."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..control import presets
from . import reference


@dataclass
class Case(presets.ControllerCase):
    """A controller case (:class:`~rehabctl.control.presets.ControllerCase`) with what the
    benchmark adds.

    Attributes:
        reference: The independent numpy oracle of the controller, or None.
        dt: The step's Δt [s].
        targets: The project's speed targets for this case (docs/kernels.md): result key → bound
            (``"speedup_vs_oracle"`` is a lower bound, the ns figures upper bounds); reported by
            ``rehabctl bench``, never a test.
    """

    reference: Any = None
    dt: float = 1e-3
    targets: dict[str, float] = field(default_factory=dict)


def _case(pc: presets.ControllerCase, ref: Any, targets: dict[str, float]) -> Case:
    """A benchmark case of a controller case, with its oracle and speed targets."""
    return Case(**{f.name: getattr(pc, f.name) for f in fields(pc)}, reference=ref, targets=targets)


def ellipse(backend: str = "auto", inverse: str = "dynamic", rules: bool = True) -> Case:
    """Paper 000 §III-A (:func:`rehabctl.control.presets.ellipse`) with its oracle.

    Args:
        backend: Kernel backend of the controller.
        inverse: Generalized inverse ("dynamic" or "moore-penrose").
        rules: With the default bound, escape and speed rule (False: without the escape and
            the speed rule, i.e. the law of before them, for the overhead comparison; no oracle
            then).

    Returns:
        The benchmark case.
    """
    pc = presets.ellipse(backend, inverse, rules)
    # re-measured after the hardening (bound, escape, speed rule, fast paths), best of N in
    # CPU time on the shared 2-core VM (docs/kernels.md, "Speed"): C step 164–167 ns, C law
    # 71–76 ns, step() 1.48–1.54 µs at a load of 5–6 (157–190 / 70–83 ns at 8–12); the
    # targets leave 20–30 % above that so the verdict does not flip with the load. The
    # escape's and the rule's cost is bounded by the same-run ratio instead
    # (runner.MAX_OVERHEAD); the oracle ratio is the one set for the first kernels.
    targets = (
        {"c_ns": 200.0, "c_law_ns": 100.0, "python_step_ns": 2000.0, "speedup_vs_oracle": 20.0}
        if rules
        else {}
    )
    ref = reference.EllipseRef(presets.ELLIPSE_CENTER, presets.ELLIPSE_AXES) if rules else None
    return _case(pc, ref, targets)


def sine14(backend: str = "auto", inverse: str = "dynamic") -> Case:
    """The 14-joint trigonometric case (:func:`rehabctl.control.presets.sine14`) with its
    hand-derivable oracle.

    Args:
        backend: Kernel backend of the controller.
        inverse: Generalized inverse ("dynamic" or "moore-penrose").

    Returns:
        The benchmark case.
    """
    pc = presets.sine14(backend, inverse)
    ref = reference.SineQuadraticRef(pc.data["A"], pc.data["B"], pc.data["c"])
    return _case(pc, ref, {"speedup_vs_oracle": 20.0})


def relpose14(backend: str = "auto", inverse: str = "dynamic", integrator: str = "rk4") -> Case:
    """Paper 000 §III-B: relative wrist pose of two 7-joint human-model arms — FK of both chains,
    J and drift in closed form (frame_motion), eq. 12 — on Table I dynamics; the bimanual
    reproduction's own configuration. No numpy oracle (FK would be MuJoCo's; the constraint's
    derivatives are checked against AD and MuJoCo in the tests).

    Args:
        backend: Accepted for the case registry's common signature; unused (the controller
            is the bimanual reproduction's, built from its configuration).
        inverse: Generalized inverse ("dynamic" or "moore-penrose").
        integrator: The controller's integrator (``"rk4"``, ``"midpoint"``, ``"zoh"``);
            targets are set for all but RK4.

    Returns:
        The benchmark case.
    """
    from dataclasses import replace

    from ..experiments import vcac_bimanual as vb

    cfg = replace(vb.BimanualConfig(), integrator=integrator, inverse=inverse)
    robot, _, ctrl, _ = vb.build(cfg)
    ctrl.strength = 1.0
    rng = np.random.default_rng(7)
    return Case(
        f"relpose14-{integrator}",
        f"n=14, k=6: relative pose (SO(3) log), Table I, {integrator} step",
        ctrl,
        np.tile(vb.TABLE_I_INERTIA, 2),
        np.tile(vb.TABLE_I_DAMPING, 2),
        ctrl.gains,
        np.array(robot.home),
        rng.normal(scale=0.1, size=14),
        rng.normal(scale=2.0, size=14),
        # the relative-pose step (FK of both chains, J, drift, eq. 12): ≤ 2 µs C, ≤ 4 µs Python;
        # RK4 evaluates eq. (12) four times and is reported without a target
        targets={} if integrator == "rk4" else {"c_ns": 2000.0, "python_step_ns": 4000.0},
    )


CASES = {
    "ellipse": ellipse,
    "ellipse-no-rules": lambda **kw: ellipse(rules=False, **kw),
    "sine14": sine14,
    "relpose14-zoh": lambda **kw: relpose14(integrator="zoh", **kw),
    "relpose14-midpoint": lambda **kw: relpose14(integrator="midpoint", **kw),
    "relpose14-rk4": lambda **kw: relpose14(integrator="rk4", **kw),
}

"""Benchmark cases: each builds a controller and its independent numpy reference."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .. import constraints
from ..control import VirtualConstraintController
from ..dynamics import MassDamper
from . import reference


@dataclass
class Case:
    name: str
    description: str
    controller: VirtualConstraintController
    reference: Any
    mass: NDArray
    damping: NDArray
    gains: NDArray
    theta: NDArray
    dtheta: NDArray
    tau: NDArray
    dt: float = 1e-3
    # the issues' speed targets for this case: result key -> bound ("speedup_vs_oracle" is a
    # lower bound, the ns figures upper bounds); reported by `rehabctl bench`, never a test
    targets: dict[str, float] = field(default_factory=dict)


def ellipse(backend: str = "auto", inverse: str = "dynamic", rules: bool = True) -> Case:
    """Paper 000 §III-A: 10 kg / 15 N s/m point mass in 3-D on the ellipse of eq. (20), with the
    default bound, escape and speed rule (``rules=False``: without the escape and the speed
    rule, i.e. the law of before them, for the overhead comparison; no oracle then)."""
    center, axes = (0.0, -0.45), (0.15, 0.20)
    m, b = np.full(3, 10.0), np.full(3, 15.0)
    gains = np.tile([25.0, 10.0], (2, 1))  # omega_n = 5 rad/s, zeta = 1
    ctrl = VirtualConstraintController(
        MassDamper(m, b),
        constraints.Ellipse(center, axes),
        gains,
        1.0,
        inverse,
        escape=rules,
        speed_rule=rules,
        backend=backend,
    )
    return Case(
        "ellipse" if rules else "ellipse-no-rules",
        "n=3, k=2: paper 000 eq. (20), RK4 step"
        + ("" if rules else ", without escape and speed rule"),
        ctrl,
        reference.EllipseRef(center, axes) if rules else None,
        m,
        b,
        gains,
        np.array([0.0, -0.25, 0.0]),
        np.array([0.1, 0.0, 0.0]),
        np.array([3.0, -2.0, 1.0]),
        # re-measured after the hardening (bound, escape, speed rule, fast paths), best of N in
        # CPU time on the shared 2-core VM (docs/kernels.md, "Speed"): C step 164–167 ns, C law
        # 71–76 ns, step() 1.48–1.54 µs at a load of 5–6 (157–190 / 70–83 ns at 8–12); the
        # targets leave 20–30 % above that so the verdict does not flip with the load. The
        # escape's and the rule's cost is bounded by the same-run ratio instead
        # (runner.MAX_OVERHEAD); the oracle ratio is the first issue's.
        targets={
            "c_ns": 200.0,
            "c_law_ns": 100.0,
            "python_step_ns": 2000.0,
            "speedup_vs_oracle": 20.0,
        }
        if rules
        else {},
    )


def sine14(backend: str = "auto", inverse: str = "dynamic") -> Case:
    """n=14 (two Table I arms), k=6 smooth trigonometric constraint: a stand-in of the size of
    the bimanual relative-pose case with a hand-derivable oracle."""
    rng = np.random.default_rng(14)
    n, k = 14, 6
    A = rng.normal(size=(k, n))
    B = 0.3 * rng.normal(size=(k, n))
    theta0 = rng.uniform(-0.5, 0.5, n)
    c = A @ np.sin(theta0) + 0.5 * B @ (theta0**2)  # θ0 on Ω

    def h(th, p):
        Ap = ca.reshape(p[: k * n], n, k).T
        Bp = ca.reshape(p[k * n : 2 * k * n], n, k).T
        return ca.mtimes(Ap, ca.sin(th)) + 0.5 * ca.mtimes(Bp, th * th) - p[2 * k * n :]

    con = constraints.Implicit(h, n, params=np.concatenate([A.ravel(), B.ravel(), c]))
    from ..experiments.vcac_bimanual import TABLE_I_DAMPING, TABLE_I_INERTIA  # paper 000 Table I

    m = np.tile(TABLE_I_INERTIA, 2)
    b = np.tile(TABLE_I_DAMPING, 2)
    gains = np.tile([100.0, 20.0], (k, 1))
    ctrl = VirtualConstraintController(MassDamper(m, b), con, gains, 1.0, inverse, backend=backend)
    return Case(
        "sine14",
        "n=14, k=6: trigonometric constraint, Table I dynamics, RK4 step",
        ctrl,
        reference.SineQuadraticRef(A, B, c),
        m,
        b,
        gains,
        theta0,
        rng.normal(scale=0.1, size=n),
        rng.normal(scale=2.0, size=n),
        targets={"speedup_vs_oracle": 20.0},
    )


def relpose14(backend: str = "auto", inverse: str = "dynamic", integrator: str = "rk4") -> Case:
    """Paper 000 §III-B: relative wrist pose of two 7-joint human-model arms — FK of both chains,
    J and drift in closed form (frame_motion), eq. 12 — on Table I dynamics; the bimanual
    reproduction's own configuration. No numpy oracle (FK would be MuJoCo's; the constraint's
    derivatives are checked against AD and MuJoCo in the tests)."""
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
        None,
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

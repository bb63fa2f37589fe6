"""Controller cases that several layers use: the paper's ellipse and the 14-joint sine case.

The safety layer's fuzzers and demonstrations and the benchmarks (:mod:`rehabctl.bench.cases`,
which adds the numpy oracle and the speed targets) build their controllers from here, so each
case is written once. Every case also carries a seeded start state (θ, θ̇, τ).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .. import constraints
from ..dynamics import MassDamper
from .vcac import VirtualConstraintController

#: Paper 000 Table I: joint inertias of one 7-joint human arm [kg·m²].
TABLE_I_INERTIA = np.array([0.5, 0.5, 0.25, 0.25, 0.125, 0.05, 0.05])
#: Paper 000 Table I: joint damping of one 7-joint human arm [N·m·s/rad].
TABLE_I_DAMPING = np.array([2.5, 2.0, 1.0, 1.0, 1.0, 2.0, 2.0])

#: The ellipse of paper 000 eq. (20): centre [m] and semi-axes [m].
ELLIPSE_CENTER = (0.0, -0.45)
ELLIPSE_AXES = (0.15, 0.20)


@dataclass
class ControllerCase:
    """A controller with its virtual dynamics, gains and a start state.

    Attributes:
        name: Short name of the case.
        description: One line on what the case is.
        controller: The VCAC controller.
        mass: Virtual inertias, one per coordinate.
        damping: Virtual damping, one per coordinate.
        gains: Transversal gains (k×2).
        theta: Start position.
        dtheta: Start velocity.
        tau: An input wrench for the step.
        data: Arrays the case was built from (the sine case's A, B, c), for an oracle.
    """

    name: str
    description: str
    controller: VirtualConstraintController
    mass: NDArray
    damping: NDArray
    gains: NDArray
    theta: NDArray
    dtheta: NDArray
    tau: NDArray
    data: dict[str, NDArray] = field(default_factory=dict)


def ellipse(backend: str = "auto", inverse: str = "dynamic", rules: bool = True) -> ControllerCase:
    """Paper 000 §III-A: a 10 kg / 15 N·s/m point mass in 3-D on the ellipse of eq. (20).

    Args:
        backend: Kernel backend of the controller ("auto", "compiled", "interpreted").
        inverse: Generalized inverse ("dynamic" or "moore-penrose").
        rules: With the default bound, escape and speed rule; False gives the law of before
            them (for the overhead comparison).

    Returns:
        The case, started at θ = (0, −0.25, 0) with θ̇ = (0.1, 0, 0), τ = (3, −2, 1).
    """
    m, b = np.full(3, 10.0), np.full(3, 15.0)
    gains = np.tile([25.0, 10.0], (2, 1))  # omega_n = 5 rad/s, zeta = 1
    ctrl = VirtualConstraintController(
        MassDamper(m, b),
        constraints.Ellipse(ELLIPSE_CENTER, ELLIPSE_AXES),
        gains,
        1.0,
        inverse,
        escape=rules,
        speed_rule=rules,
        backend=backend,
    )
    return ControllerCase(
        "ellipse" if rules else "ellipse-no-rules",
        "n=3, k=2: paper 000 eq. (20), RK4 step"
        + ("" if rules else ", without escape and speed rule"),
        ctrl,
        m,
        b,
        gains,
        np.array([0.0, -0.25, 0.0]),
        np.array([0.1, 0.0, 0.0]),
        np.array([3.0, -2.0, 1.0]),
    )


def sine14(backend: str = "auto", inverse: str = "dynamic") -> ControllerCase:
    """n = 14 (two Table I arms), k = 6 smooth trigonometric constraint.

    h(θ) = A sin θ + ½ B θ² − c with seeded A, B (seed 14) and c chosen so that θ₀ is on Ω: a
    stand-in of the size of the bimanual relative-pose case with a hand-derivable oracle.

    Args:
        backend: Kernel backend of the controller.
        inverse: Generalized inverse ("dynamic" or "moore-penrose").

    Returns:
        The case at θ₀, with seeded θ̇ and τ; ``data`` holds A, B and c.
    """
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
    m = np.tile(TABLE_I_INERTIA, 2)
    b = np.tile(TABLE_I_DAMPING, 2)
    gains = np.tile([100.0, 20.0], (k, 1))
    ctrl = VirtualConstraintController(MassDamper(m, b), con, gains, 1.0, inverse, backend=backend)
    return ControllerCase(
        "sine14",
        "n=14, k=6: trigonometric constraint, Table I dynamics, RK4 step",
        ctrl,
        m,
        b,
        gains,
        theta0,
        rng.normal(scale=0.1, size=n),
        rng.normal(scale=2.0, size=n),
        data={"A": A, "B": B, "c": c},
    )

"""Any constraint runs: every class of :mod:`rehabctl.constraints`, random valid parameters,
θ with more coordinates than h uses, constant rows, stacks of mixed classes (issue 11 item 1).

A strategy draws a point θ* and builds each constraint *through* it (a sphere whose radius is
the distance to θ*, an ellipse centred so that θ* is on it, a box around θ*, a frame pose
snapshotted at θ*, …), so a stack of any two has a known common point. For each draw the
controller (defaults: bound, escape, speed rule) must

* build (no sparsity error: h may ignore coordinates or be constant),
* give finite outputs at random states and forces,
* give u = τ exactly at γ = 0,
* keep Ω invariant at γ = 1 from θ* under random forces: max |h| ≤ 1e-6 over 0.5 s at 1 kHz
  (RK4 with the law in every stage keeps h at ~1e-10 on these smooth h; 1e-6 leaves room for
  the curvature of the kinematic chains and for h in m²). Not for the rows of regions
  (Interval, Box, a Segment's end bounds): eq. (28) makes ∇h vanish on the region's edge, so
  the law cannot feedback-linearise a crossing and only pushes back once the state is out (at
  the bound); those rows are checked by the convergence below instead. In a stack with a
  region, such a crossing takes the whole bound (the correction is scaled as one vector), so
  the other rows are not held either while it lasts — a stated limitation (docs/hardening.md);
  those stacks are checked for convergence only,
* bring a start off Ω to it: |h| ≤ 1e-6 within 8 s at ωn = 5 rad/s, ζ = 1 (e^{−5t}(1 + 5t)
  reaches 1e-9 at 5 s). Where the geometry allows it: from 0.3 m / 0.3 rad away for shapes,
  regions with the cubic profile and user h; within 0.05 rad of θ* for the kinematic
  constraints (their charts and the chains' singularities are local properties); the exp
  profile is only attracted near its region (its gradient fades far away, by design), so it is
  started close.

Kernels compile once per structure (the compiled-kernel cache is keyed by the generated C),
and the number of examples is small (``max_examples`` below, derandomised in CI).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rehabctl as rc
from rehabctl import constraints as C

GAINS = (25.0, 10.0)  # ωn = 5 rad/s, ζ = 1 on every row


def _rot(axis: int, q):
    c, s = ca.cos(q), ca.sin(q)
    if axis == 0:
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == 1:
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def chain_fk(axes, lengths, name="fk") -> ca.Function:
    """q -> (p, R) of a serial chain: joint j rotates about ``axes[j]``, then a link of
    ``lengths[j]`` along its local x."""
    q = ca.SX.sym("q", len(axes))
    R, p = ca.SX.eye(3), ca.SX.zeros(3)
    for j, (ax, length) in enumerate(zip(axes, lengths, strict=True)):
        R = ca.mtimes(R, _rot(ax, q[j]))
        p = p + ca.mtimes(R, ca.vertcat(length, 0, 0))
    return ca.Function(name, [q], [p, R])


def _unit(rng, n):
    v = rng.normal(size=n)
    return v / np.linalg.norm(v)


# Builders: (rng, θ*, n) -> (constraint, how far a start off Ω may be). Each puts θ* on Ω.
def _affine(rng, x, n):
    k = int(rng.integers(1, 3))
    A = rng.normal(size=(k, n))
    A[:, -1] = 0.0  # the last coordinate is not used
    return C.Affine(A, A @ x), 0.3


def _plane(rng, x, n):
    return C.Plane(x + 0.0, _unit(rng, n)), 0.3


def _sphere(rng, x, n):
    c = x + rng.uniform(0.1, 0.3) * _unit(rng, n)
    return C.Sphere(c, float(np.linalg.norm(x - c))), 0.3


def _circle(rng, x, n):
    nrm = _unit(rng, 3)
    u = np.cross(nrm, _unit(rng, 3))
    u /= np.linalg.norm(u)
    r = rng.uniform(0.1, 0.3)
    return C.Circle(x - r * u, r, nrm), 0.3


def _ellipse(rng, x, n):
    a, b = rng.uniform(0.1, 0.3, 2)
    phi, t = rng.uniform(0, 2 * np.pi, 2)
    cs, sn = np.cos(phi), np.sin(phi)
    local = np.array([a * np.cos(t), b * np.sin(t)])
    centre = x[:2] - np.array([cs * local[0] - sn * local[1], sn * local[0] + cs * local[1]])
    return C.Ellipse(centre, (a, b), plane_height=float(x[2]), angle=float(phi)), 0.3


def _interval(rng, x, n, profile="cubic"):
    i = int(rng.integers(0, n - 1))  # never the last coordinate
    lo, hi = x[i] - rng.uniform(0.01, 0.1), x[i] + rng.uniform(0.01, 0.1)
    scale = rng.uniform(0.05, 0.5)
    return C.Interval(
        i, lo, hi, n, profile=profile, scale=scale
    ), 0.3 if profile == "cubic" else 0.01


def _box(rng, x, n, profile="cubic"):
    lo, hi = x - rng.uniform(0.01, 0.1, n), x + rng.uniform(0.01, 0.1, n)
    lo[-1], hi[-1] = -np.inf, np.inf  # an unbounded coordinate: no row
    return C.Box(
        lo, hi, profile=profile, scale=rng.uniform(0.05, 0.5)
    ), 0.3 if profile == "cubic" else 0.01


def _segment(rng, x, n):
    t = _unit(rng, 3)
    a, b = rng.uniform(0.05, 0.2, 2)
    return C.Segment(x - a * t, x + b * t), 0.3


def _implicit(rng, x, n):
    kind = int(rng.integers(0, 3))
    if kind == 0:  # a circle in the first two coordinates, written by the user
        c = x[:2] + rng.uniform(0.1, 0.3) * _unit(rng, 2)
        r2 = float(np.sum((x[:2] - c) ** 2))
        return C.Implicit(lambda th: (th[0] - c[0]) ** 2 + (th[1] - c[1]) ** 2 - r2, n=n), 0.3
    if kind == 1:  # with parameters, and a constant row
        w = _unit(rng, 2)
        p = np.concatenate([w, [w @ x[:2]]])
        return C.Implicit(
            lambda th, q: [q[0] * th[0] + q[1] * th[1] - q[2], 0.0], n=n, params=p
        ), 0.3
    s0 = float(np.sin(x[0]) + 0.5 * x[1] ** 2)  # nonlinear in two coordinates
    return C.Implicit(lambda th: ca.sin(th[0]) + 0.5 * th[1] ** 2 - s0, n=n), 0.3


def _frame_pose(rng, x, n):
    position = bool(rng.uniform() < 0.5)
    # a z-y-y arm reaches a 3-D set of positions; z-y-x joints a 3-D set of orientations
    fk = chain_fk((2, 1, 1) if position else (2, 1, 0), rng.uniform(0.2, 0.4, 3))
    if rng.uniform() < 0.5:
        fk = C.motion_from_fk(fk)  # the closed-form derivative path
    return C.FramePose(fk, range(3), n, x, position=position, orientation=not position), 0.05


def _relative_pose(rng, x, n):
    fa = chain_fk((2, 1, 1), rng.uniform(0.2, 0.4, 3), "fa")
    fb = chain_fk((2, 1, 0), rng.uniform(0.2, 0.4, 3), "fb")
    return C.RelativePose(fa, range(3), fb, range(3, 6), n, x, orientation=False), 0.05


BUILDERS = {
    "Affine": (_affine, (3, 4, 7)),
    "Plane": (_plane, (3, 4, 7)),
    "Sphere": (_sphere, (3, 4, 7)),
    "Circle": (_circle, (3,)),
    "Ellipse": (_ellipse, (3,)),
    "Interval": (_interval, (3, 4, 7)),
    "Interval-exp": (lambda r, x, n: _interval(r, x, n, "exp"), (3, 4)),
    "Box": (_box, (3, 4)),
    "Box-exp": (lambda r, x, n: _box(r, x, n, "exp"), (3,)),
    "Segment": (_segment, (3,)),
    "Implicit": (_implicit, (3, 4, 7)),
    "FramePose": (_frame_pose, (4, 7)),
    "RelativePose": (_relative_pose, (7,)),
}


def test_every_exported_constraint_class_is_covered():
    exported = {
        name
        for name in C.__all__
        if isinstance(getattr(C, name), type) and issubclass(getattr(C, name), C.Constraint)
    }
    covered = {name.split("-")[0] for name in BUILDERS} | {"Stack", "Constraint"}
    # Constraint is the abstract base (covered through every subclass), Stack by the stacks
    assert exported <= covered, exported - covered


@st.composite
def problems(draw):
    names = sorted(BUILDERS)
    first = draw(st.sampled_from(names))
    n = draw(st.sampled_from(BUILDERS[first][1]))
    second = draw(st.one_of(st.none(), st.sampled_from([m for m in names if n in BUILDERS[m][1]])))
    seed = draw(st.integers(0, 2**31 - 1))
    return first, second, n, seed


_CACHE: dict = {}


def region_rows(con) -> np.ndarray:
    """Rows of h that are bump functions of a region (eq. 28)."""
    if isinstance(con, C.Stack):
        return np.concatenate([region_rows(c) for c in con.parts])
    if isinstance(con, C.Interval | C.Box):
        return np.ones(con.k, bool)
    if isinstance(con, C.Segment):
        return np.array([False, False, True])
    return np.zeros(con.k, bool)


def build(first, second, n, seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.5, 0.5, n)
    cons, reach = [], []
    for name in (first, second):
        if name is not None:
            c, r = BUILDERS[name][0](rng, x, n)
            cons.append(c)
            reach.append(r)
    if sum(c.k for c in cons) > n:
        return None  # more rows than coordinates: refused by Stack (tested in test_constraints)
    con = cons[0] if len(cons) == 1 else cons[0] & cons[1]
    mass = rng.uniform(1.0, 10.0, n)
    damping = rng.uniform(1.0, 15.0, n)
    dyn = rc.MassDamper(mass, damping)
    ctrl = rc.VirtualConstraintController(dyn, con, GAINS)
    return ctrl, con, x, min(reach), rng


@settings(max_examples=16, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems())
def test_any_constraint_builds_runs_and_is_invariant_and_attractive(problem):
    first, second, n, seed = problem
    built = build(first, second, n, seed)
    if built is None:
        return
    ctrl, con, x, reach, rng = built
    assert np.max(np.abs(con.h(x))) < 1e-9, "the builders put θ* on Ω"
    # a stack can be rank-deficient (e.g. three rows that use two coordinates): not a valid
    # constraint, so only finiteness and γ = 0 are required of it. The rank is taken where
    # every region row is live (outside every interval).
    far = x + 2.0 + rng.uniform(0.0, 0.1, n)
    full_rank = np.linalg.matrix_rank(con.jacobian(far), tol=1e-9) == con.k
    # finite outputs and γ = 0 ⇒ u = τ
    for _ in range(20):
        th = x + rng.normal(scale=0.3, size=n)
        dth, tau = rng.normal(size=n), rng.uniform(-50, 50, n)
        ctrl.strength = 1.0
        t = ctrl.evaluate(th, dth, tau)
        for v in (t.u, t.h, t.hdot, t.restoring, t.removed, t.transversal_force, t.held):
            assert np.all(np.isfinite(v))
        ctrl.strength = 0.0
        assert np.array_equal(ctrl.input(th, dth, tau), tau)
    if not full_rank:
        return
    # γ = 1: Ω invariant under random forces (rows of regions: see the module docstring)
    smooth = ~region_rows(con)
    if not smooth.all():
        smooth[:] = False  # a region in the stack (module docstring): convergence only
    ctrl.strength = 1.0
    th, dth = x.copy(), np.zeros(n)
    worst = 0.0
    for i in range(500):
        if i % 50 == 0:
            tau = rng.uniform(-20, 20, n)
        th, dth = ctrl.step(th, dth, tau, 1e-3)
        worst = max(worst, float(np.max(np.abs(ctrl.h(th)[smooth]), initial=0.0)))
    assert worst <= 1e-6, (first, second, worst)
    # off Ω: attracted, τ = 0 (where the geometry allows, see the module docstring)
    th, dth = x + reach * _unit(rng, n), np.zeros(n)
    for _ in range(800):  # 8 s at 10 ms (ωn·dt = 0.05)
        th, dth = ctrl.step(th, dth, np.zeros(n), 1e-2)
        assert np.all(np.isfinite(th)) and np.all(np.isfinite(dth))
    assert np.max(np.abs(ctrl.h(th))) <= 1e-6, (first, second, ctrl.h(th))


@pytest.mark.parametrize(
    "make",
    [
        lambda: C.Implicit(lambda x: x[0] ** 2 + x[1] ** 2 - 1, n=3),  # the README's
        lambda: C.Interval(index=0, lower=-0.1, upper=0.1, n=3),
        lambda: C.Implicit(lambda x: [x[0], 0.0], n=3),  # a constant row
        lambda: C.Implicit(lambda x: [x[0], 0 * x[1]], n=3),  # a structurally zero row
    ],
    ids=["readme-implicit", "interval", "constant-row", "zero-row"],
)
def test_the_issue_examples_build_and_run(make):
    """The examples of the issue: 'output restoring must be dense' before."""
    ctrl = rc.VirtualConstraintController(rc.MassDamper([10.0] * 3, [15.0] * 3), make(), GAINS)
    th, dth = np.array([0.5, 0.2, 0.1]), np.zeros(3)
    for _ in range(3000):
        th, dth = ctrl.step(th, dth, np.zeros(3), 1e-3)
    assert np.max(np.abs(ctrl.h(th))) < 1e-4  # 3 s at ωn = 5: e^{−15}·16 ≈ 5e-6 of the start

"""Virtual dynamics: exact ZOH of the mass–damper, rigid-body form, bounds."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from rehabctl import MassDamper, ParameterError, RigidBody, VirtualBounds
from rehabctl.dynamics.models import reciprocal, spd_solve


def test_mass_damper_zoh_is_exact(rng):
    m, b = np.array([10.0, 2.0, 0.5]), np.array([15.0, 1.0, 4.0])
    dyn = MassDamper(m, b)
    th, dth, u = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    dt = 0.037
    th1, dth1 = dyn.step(th, dth, u, dt)
    for i in range(3):  # independent oracle: matrix exponential of the augmented system
        A = np.array([[0, 1, 0], [0, -b[i] / m[i], 1 / m[i]], [0, 0, 0]])
        z = expm(A * dt) @ np.array([th[i], dth[i], u[i]])
        assert th1[i] == pytest.approx(z[0], abs=1e-13)
        assert dth1[i] == pytest.approx(z[1], abs=1e-13)


def test_kernels_multiply_by_precomputed_quotients():
    """The mass–damper's parameters carry 1/m, b/m, m/b, 1/b, so neither the law nor the ZOH
    step divides; spd_solve's pivots are reciprocals CasADi cannot fold back into divisions."""
    dyn = MassDamper([2.0, 4.0], [1.0, 8.0])
    np.testing.assert_allclose(
        dyn.params, [2, 4, 1, 8, 0.5, 0.25, 0.5, 2, 2, 0.5, 1, 0.125], rtol=1e-15
    )
    th, dth, u = (ca.SX.sym(x, 2) for x in ("th", "dth", "u"))
    dt = ca.SX.sym("dt")
    p = ca.SX.sym("p", dyn.n_params)
    t = dyn.terms(th, dth, p)
    f = ca.Function("f", [th, dth, u, dt, p], [*dyn.zoh_step(th, dth, u, dt, p), t.acceleration(u)])
    ops = {f.instruction_id(i) for i in range(f.n_instructions())}
    assert ca.OP_DIV not in ops and ca.OP_INV not in ops
    G, B = ca.SX.sym("G", 3, 3), ca.SX.sym("B", 3, 2)
    g = ca.Function("g", [G, B], [spd_solve(G, B)])
    divisions = [g.instruction_id(i) for i in range(g.n_instructions())].count(ca.OP_INV)
    assert divisions == 3  # one per pivot, no OP_DIV
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    # y·(1/x) alone is folded into y/x; the capped reciprocal (a compare-and-select, no libm
    # call) stays one inversion that products reuse
    f = ca.Function("f", [x, y], [y * reciprocal(x)])
    ops = [f.instruction_id(i) for i in range(f.n_instructions())]
    assert ops.count(ca.OP_DIV) == 0 and ops.count(ca.OP_INV) == 1
    folded = ca.Function("g", [x, y], [y * (1 / x)])
    assert ca.OP_DIV in [folded.instruction_id(i) for i in range(folded.n_instructions())]
    assert float(ca.Function("r", [x], [reciprocal(x)])(0.0)) == 1e300  # finite at 0


def test_rigid_body_equals_mass_damper():
    m, b = np.array([2.0, 3.0]), np.array([0.5, 1.5])
    rb = RigidBody(2, lambda th: ca.diag(ca.DM(m)), lambda th, dth: ca.DM(b) * dth)
    md = MassDamper(m, b)
    th, dth, u = np.array([0.1, 0.2]), np.array([-0.3, 0.4]), np.array([1.0, -2.0])
    np.testing.assert_allclose(rb.acceleration(th, dth, u), md.acceleration(th, dth, u), rtol=1e-14)
    np.testing.assert_allclose(rb.mass_matrix(th), np.diag(m))


def test_spd_solve_against_numpy(rng):
    for k in (1, 2, 3, 6):
        X = rng.normal(size=(k, k))
        G = X @ X.T + k * np.eye(k)
        B = rng.normal(size=(k, 2))
        Gs, Bs = ca.SX.sym("G", k, k), ca.SX.sym("B", k, 2)
        f = ca.Function("f", [Gs, Bs], [spd_solve(Gs, Bs)])
        np.testing.assert_allclose(np.array(f(G, B)), np.linalg.solve(G, B), rtol=1e-12, atol=1e-12)


def test_bounds_clamp_and_remove_outward_velocity():
    dyn = MassDamper([1.0, 1.0], [1.0, 1.0], bounds=VirtualBounds([-1.0, -np.inf], [0.1, np.inf]))
    th, dth = dyn.step([0.09, 0.0], [5.0, 5.0], [0.0, 0.0], 0.1)
    assert th[0] == 0.1 and dth[0] == 0.0  # stopped at the bound
    assert th[1] > 0.0 and dth[1] > 0.0  # unbounded coordinate untouched


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: MassDamper([1.0, -1.0], [1.0, 1.0]), "mass"),
        (lambda: MassDamper([1.0, 1.0], [1.0, 0.0]), "damping"),
        (lambda: MassDamper([1.0, 1.0], [1.0, 1.0, 1.0]), "damping"),
        (lambda: MassDamper([1.0, np.nan], [1.0, 1.0]), "mass"),
        (lambda: VirtualBounds([0.0, 1.0], [1.0, 0.0]), "lower"),
        (lambda: MassDamper([1.0], [1.0], bounds=VirtualBounds([0, 0], [1, 1])), "bounds"),
        (lambda: RigidBody(2, lambda th: ca.SX.eye(3)), "mass_matrix"),
    ],
)
def test_bad_parameters(make, words):
    with pytest.raises(ParameterError, match=words):
        make()


def test_step_rejects_nonfinite_and_bad_dt():
    dyn = MassDamper([1.0], [1.0])
    with pytest.raises(ValueError, match="u"):
        dyn.step([0.0], [0.0], [np.inf], 0.1)
    with pytest.raises(ValueError, match="dt"):
        dyn.step([0.0], [0.0], [0.0], -0.1)

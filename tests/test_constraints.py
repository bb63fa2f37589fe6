"""Constraint library: values, AD derivatives against hand-derived ones, validation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rehabctl import ParameterError, constraints
from rehabctl.bench.reference import EllipseRef

finite = st.floats(-2.0, 2.0, allow_nan=False)
vec3 = st.lists(finite, min_size=3, max_size=3).map(np.array)


def fd_jacobian(c, x, eps=1e-6):
    return np.column_stack([(c.h(x + eps * e) - c.h(x - eps * e)) / (2 * eps) for e in np.eye(c.n)])


def fd_drift(c, x, v, eps=1e-5):
    # d²/dt² h(x + t v) at t = 0
    return (c.h(x + eps * v) - 2 * c.h(x) + c.h(x - eps * v)) / eps**2


@given(vec3, vec3)
def test_ellipse_matches_hand_derivation(x, v):
    c = constraints.Ellipse(center=(0.1, -0.45), semi_axes=(0.15, 0.2), plane_height=0.3)
    ref = EllipseRef((0.1, -0.45), (0.15, 0.2), 0.3)
    np.testing.assert_allclose(c.h(x), ref.h(x), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(c.jacobian(x), ref.jacobian(x), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(c.drift(x, v), ref.drift(x, v), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(c.hdot(x, v), ref.jacobian(x) @ v, rtol=1e-13, atol=1e-12)


def test_ellipse_points_lie_on_it_and_rotation():
    c = constraints.Ellipse((0.0, -0.45), (0.2, 0.15), angle=np.pi / 2)
    for p in c.points(50):
        assert np.max(np.abs(c.h(p))) < 1e-12
    # turned by 90°, the long axis is along x2: (0, -0.45 + 0.2) is on it
    assert abs(c.h([0.0, -0.25, 0.0])[0]) < 1e-12


SHAPES = [
    constraints.Plane(point=[0.1, 0.2, 0.3], normal=[1, 2, 2]),
    constraints.Sphere(center=[0.1, 0.0, -0.2], radius=0.5),
    constraints.Circle(center=[0.0, 0.1, 0.2], radius=0.3, normal=[0, 1, 1]),
    constraints.Affine([[1.0, 2.0, 0.0], [0.0, 1.0, -1.0]], [0.5, 0.1]),
    constraints.Segment(start=[0, 0, 0], end=[0.3, 0.1, 0.0]),
    constraints.Interval(1, -0.1, 0.2, n=3),
    constraints.Interval(0, -0.1, 0.2, n=3, profile="exp", scale=0.1),
    constraints.Box([-0.1, -np.inf, -0.2], [0.1, np.inf, 0.2]),
    constraints.Implicit(lambda x: ca.sin(x[0]) * x[1] + x[2] ** 3, n=3),
    constraints.stack(constraints.Plane([0, 0, 0], [0, 0, 1]), constraints.Sphere([0, 0, 0], 1.0)),
]


@pytest.mark.parametrize("c", SHAPES, ids=lambda c: type(c).__name__)
def test_autodiff_matches_finite_differences(c, rng):
    for _ in range(5):
        x = rng.uniform(-0.5, 0.5, c.n)
        v = rng.normal(size=c.n)
        # FD error ~ eps² h''' ≈ 1e-8 (central, eps = 1e-6) for J; drift FD error ~ 1e-5
        np.testing.assert_allclose(c.jacobian(x), fd_jacobian(c, x), atol=1e-6)
        np.testing.assert_allclose(c.drift(x, v), fd_drift(c, x, v), atol=2e-4, rtol=1e-4)


def test_sphere_gradient_is_unit_normal_on_surface():
    c = constraints.Sphere([0.1, 0.2, 0.3], 0.4)
    p = np.array([0.1, 0.2, 0.3]) + 0.4 * np.array([0.6, 0.0, 0.8])
    assert abs(c.h(p)[0]) < 1e-14
    np.testing.assert_allclose(c.jacobian(p)[0], [0.6, 0.0, 0.8], atol=1e-14)


def test_segment_rows():
    c = constraints.Segment(start=[0, 0, 0], end=[0.3, 0, 0])
    assert np.allclose(c.h([0.15, 0.0, 0.0]), 0.0)  # on the segment
    assert c.h([0.4, 0, 0])[2] > 0 and c.h([-0.1, 0, 0])[2] > 0  # beyond the ends
    assert np.allclose(c.h([0.1, 0.0, 0.0])[2], 0.0)
    assert abs(c.h([0.1, 0.02, 0.0])[:2]).max() == pytest.approx(0.02)


@pytest.mark.parametrize("profile", ["cubic", "exp"])
def test_region_is_flat_inside_and_positive_outside(profile):
    c = constraints.Interval(0, -0.1, 0.2, n=2, profile=profile, scale=0.1)
    for x in np.linspace(-0.1, 0.2, 13):
        p = np.array([x, 0.7])
        assert c.h(p)[0] == 0.0
        assert np.all(c.jacobian(p) == 0.0)
        assert np.all(c.drift(p, np.array([1.0, 1.0])) == 0.0)
    for x in (-0.3, -0.15, 0.25, 0.5):
        assert c.h([x, 0.0])[0] > 0.0


def test_exp_bump_fades_far_away_cubic_does_not():
    exp = constraints.Interval(0, 0.0, 1.0, n=1, profile="exp")
    cub = constraints.Interval(0, 0.0, 1.0, n=1, profile="cubic")
    # docs/math.md, “Region functions”: e^{1/(x-a)} → 1 far from [a, b], so its gradient vanishes there
    assert abs(exp.jacobian([-100.0])[0, 0]) < 1e-3
    assert abs(exp.h([-100.0])[0] - 1.0) < 0.02
    assert abs(cub.jacobian([-100.0])[0, 0]) > 1e3


def test_exp_bump_never_nan_near_edge():
    c = constraints.Interval(0, 0.0, 1.0, n=1, profile="exp")
    for x in (-1e-300, -1e-200, -1e-12, 0.0, 1.0, 1.0 + 1e-300, 1.0 + 1e-15):
        vals = [c.h([x]), c.jacobian([x]), c.drift([x], [1.0])]
        assert all(np.all(np.isfinite(v)) for v in vals)


def test_stack_and_operator():
    a = constraints.Plane([0, 0, 0], [0, 0, 1])
    b = constraints.Sphere([0, 0, 0], 1.0)
    s = a & b
    assert (s.n, s.k) == (3, 2)
    x = np.array([0.3, 0.4, 0.5])
    np.testing.assert_allclose(s.h(x), np.concatenate([a.h(x), b.h(x)]))
    assert s.row_names == ("plane", "sphere")


def test_with_params_changes_values_not_structure():
    c = constraints.Sphere([0, 0, 0], 1.0)
    c2 = c.with_params([0, 0, 0, 2.0])
    assert c2.structure_key() == c.structure_key()
    assert c2.h([2.0, 0, 0])[0] == pytest.approx(0.0)
    assert c.h([1.0, 0, 0])[0] == pytest.approx(0.0)


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: constraints.Ellipse((0, 0), (0.0, 0.2)), "semi_axes"),
        (lambda: constraints.Ellipse((0, 0), (-1, 0.2)), "semi_axes"),
        (lambda: constraints.Ellipse((0, 0, 0), (0.1, 0.2)), "center"),
        (lambda: constraints.Ellipse((0, 0), (0.1, 0.2), plane_height=np.nan), "plane_height"),
        (lambda: constraints.Sphere([0, 0], -1.0), "radius"),
        (lambda: constraints.Plane([0, 0, 0], [0, 0, 0]), "normal"),
        (lambda: constraints.Affine(np.ones((4, 3)), np.zeros(4)), "k <= n"),
        (lambda: constraints.Affine([[1, 0], [2, 0]], [0, 0]), "row rank"),
        (lambda: constraints.Implicit(lambda x: [x[0], x[1], x[0] * x[1]], n=2), "k <= n"),
        (lambda: constraints.Interval(3, 0, 1, n=3), "index"),
        (lambda: constraints.Interval(0, 1, 0, n=3), "lower"),
        (lambda: constraints.Interval(0, 0, 1, n=3, profile="quartic"), "profile"),
        (lambda: constraints.Segment([0, 0, 0], [0, 0, 0]), "distinct"),
        (
            lambda: constraints.stack(
                constraints.Plane([0, 0], [1, 0]), constraints.Plane([0, 0, 0], [1, 0, 0])
            ),
            "share n",
        ),
    ],
)
def test_bad_parameters_are_named(make, words):
    with pytest.raises(ParameterError, match=words):
        make()


def test_runtime_inputs_checked():
    c = constraints.Sphere([0, 0, 0], 1.0)
    with pytest.raises(ValueError, match="theta"):
        c.h([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="theta"):
        c.h([0.0, 0.0])

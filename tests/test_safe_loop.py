"""The safe virtual loop (operator → SafetyFilter guard → any controller → limiter) and the
comparison's intents.

Tolerances: with no limit binding, the loop reproduces the controller's own loop
(rehabctl.sim.VirtualLoop) to 1e-12 m [~1e-16: the same graph, reordered operations]; the
intents' velocities equal the finite-difference derivative of their positions to 5e-4 m/s
(central differences at 1 ms on motions of ≤ 1 rad/s err by O(h²) ≈ 1e-7; at the end of a
ramp the second derivative jumps, and there they err by h·|Δp̈|/2 ≈ 2.5e-4 m/s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import rehabctl as rc
from rehabctl import constraints
from rehabctl.control import baselines as bl
from rehabctl.errors import ParameterError
from rehabctl.safety import SafetyConfig
from rehabctl.safety.events import N_KERNEL_KINDS
from rehabctl.sim.intents import LineIntent, Ramped, SphereIntent, sample
from rehabctl.sim.operator import BandLimitedNoise, EllipseIntent, ImpedanceOperator
from rehabctl.sim.safe_loop import DriveOperator, SafeLoop
from rehabctl.sim.virtual import VirtualLoop

CENTER, AXES = (0.0, -0.45), (0.15, 0.20)
DYN = rc.MassDamper([10.0] * 3, [15.0] * 3)


def safety(**kw):
    base = dict(
        n=3,
        cycle_time=1e-3,
        lower=[-0.4, -0.85, -0.2],
        upper=[0.4, -0.05, 0.2],
        velocity_limit=0.5,
        acceleration_limit=5.0,
        jerk_limit=2500.0,
        sensor_range=500.0,
        max_force=100.0,
        max_force_change=5.0,
        max_correction=200.0,
        soft_start_time=0.0,
    )
    base.update(kw)
    return SafetyConfig(**base)


@pytest.fixture(scope="module")
def vcac():
    return rc.VirtualConstraintController(
        DYN, constraints.Ellipse(CENTER, AXES), (25.0, 10.0), 1.0, max_correction=200.0
    )


@pytest.fixture(scope="module")
def operator():
    return ImpedanceOperator(
        EllipseIntent(CENTER, (0.20, 0.15), period=30.0, phase=math.pi),
        noise=BandLimitedNoise(2.0, 2.0),
    )


def test_without_binding_limits_the_loop_is_the_controllers_own(vcac, operator):
    loop = SafeLoop(bl.VCACTick(vcac, 0.7), operator, 1e-3, safety())
    tr = loop.run((-0.2, -0.45, 0.0), 3.0, seed=4)
    ref = VirtualLoop(vcac, operator, 1e-3).run((-0.2, -0.45, 0.0), 3.0, 0.7, seed=4)
    np.testing.assert_allclose(tr.theta, ref.theta, atol=1e-12)
    np.testing.assert_allclose(tr.u, ref.u, atol=1e-9)
    assert tr.events["events"] == 0
    # one latched bit and one count per kind of safety event
    assert tr.flags.shape == (3000, 2 * N_KERNEL_KINDS)
    assert not tr.flags.any()


def test_the_limiter_bounds_every_controller(operator):
    """A soft penalty pushed by the operator, with a velocity limit below the motion's: the
    command never exceeds it and the interventions are counted."""
    pen = bl.PenaltySpring(DYN, constraints.Ellipse(CENTER, AXES), 250.0, 100.0)
    loop = SafeLoop(pen, operator, 1e-3, safety(velocity_limit=0.02))
    tr = loop.run((-0.2, -0.45, 0.0), 3.0, seed=1)
    assert np.max(np.abs(tr.dtheta)) <= 0.02 * (1 + 1e-9)
    assert tr.events["by_kind"]["VELOCITY_LIMITED"]["events"] >= 1


def test_drive_operator_is_the_impedance_operator(vcac, operator):
    """The same hand from data: F = sat(K p* + B v* + n − K x − B ẋ)."""
    steps, dt = 2000, 1e-3
    t = np.arange(steps) * dt
    p, v = sample(operator.intent, t)
    noise = operator.noise_sequence(steps, dt, 3)
    drive = DriveOperator().drive(p, v, noise)
    a = SafeLoop(bl.VCACTick(vcac, 0.3), operator, dt, None).run((-0.2, -0.45, 0), 2.0, seed=3)
    b = SafeLoop(bl.VCACTick(vcac, 0.3), DriveOperator(), dt, None).run(
        (-0.2, -0.45, 0), 2.0, seed=0, noise=drive
    )
    np.testing.assert_allclose(a.theta, b.theta, atol=1e-12)


def test_bad_arguments(vcac, operator):
    with pytest.raises(ParameterError, match="cycle_time"):
        SafeLoop(bl.VCACTick(vcac, 1.0), operator, 2e-3, safety())
    loop = SafeLoop(bl.VCACTick(vcac, 1.0), DriveOperator(), 1e-3, None)
    with pytest.raises(ParameterError, match="noise"):
        loop.run((0.0, -0.25, 0.0), 1.0, seed=0)
    with pytest.raises(ParameterError, match="noise"):
        loop.run((0.0, -0.25, 0.0), 1.0, seed=0, noise=np.zeros((10, 3)))


@pytest.mark.parametrize(
    "intent",
    [
        LineIntent((-0.2, -0.45, 0.0), (1, 0, 0), (0, -1, 0), 0.1, 0.05),
        SphereIntent((0, -0.45, 0), 0.15, 0.8, 20.0, 0.02),
        Ramped(EllipseIntent(CENTER, AXES, period=11.0, phase=math.pi), 1.0),
    ],
)
def test_intent_velocity_is_the_derivative_of_its_position(intent):
    t = np.arange(0.0, 4.0, 1e-3)
    p, v = sample(intent, t)
    fd = np.gradient(p, t, axis=0)
    np.testing.assert_allclose(v[1:-1], fd[1:-1], atol=5e-4)


def test_ramped_intent_starts_at_rest_where_its_base_starts():
    base = EllipseIntent(CENTER, AXES, period=11.0, phase=math.pi)
    p, v = sample(Ramped(base, 1.0), np.array([0.0, 2.0]))
    p0, _ = sample(base, np.array([0.0]))
    np.testing.assert_allclose(p[0], p0[0], atol=1e-15)
    assert np.all(v[0] == 0.0)
    _, vb = sample(base, np.array([1.5]))  # after the ramp, at the base's pace: σ = t − T/2
    np.testing.assert_allclose(v[1], vb[0], atol=1e-12)

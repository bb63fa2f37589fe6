"""Simulated operator and the virtual-only closed loop."""

from __future__ import annotations

import numpy as np
import pytest

import rehabctl as rc
from rehabctl import constraints
from rehabctl.sim import BandLimitedNoise, EllipseIntent, ImpedanceOperator, VirtualLoop


def test_noise_is_seeded_band_limited_and_scaled():
    noise = BandLimitedNoise(std=2.0, cutoff_hz=2.0)
    a = noise.sample(200_000, 1e-3, 3, seed=7)
    b = noise.sample(200_000, 1e-3, 3, seed=7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, noise.sample(200_000, 1e-3, 3, seed=8))
    # std from the filter's impulse response: the sample std matches within its own error
    # (~2 s correlation time → ~100 independent samples per 200 s → ±15 %)
    assert np.std(a, axis=0) == pytest.approx([2.0, 2.0, 2.0], rel=0.2)
    spec = np.abs(np.fft.rfft(a[:, 0])) ** 2
    f = np.fft.rfftfreq(len(a), 1e-3)
    assert spec[f > 20].mean() < 1e-4 * spec[f < 1].mean()  # 2nd-order roll-off: -40 dB/dec


def test_intent_moves_round_the_ellipse():
    it = EllipseIntent((0.0, -0.45), (0.2, 0.15), period=30.0, phase=np.pi)
    p0, v0 = it(0.0)
    np.testing.assert_allclose(p0, [-0.2, -0.45, 0.0], atol=1e-15)
    assert v0[1] < 0  # counter-clockwise from the left-most point goes down
    p, _ = it(30.0)
    np.testing.assert_allclose(p, p0, atol=1e-12)
    eps = 1e-6
    (pa, _), (pb, _) = it(5.0 - eps), it(5.0 + eps)
    np.testing.assert_allclose((pb - pa) / (2 * eps), it(5.0)[1], rtol=1e-6)


def test_operator_force_law_and_saturation():
    op = ImpedanceOperator(
        EllipseIntent((0, 0), (0.2, 0.1), 10.0), stiffness=300, damping=30, max_force=20
    )
    p, v = op.intent(1.0)
    x, xd = p + np.array([0.01, 0, 0]), v
    np.testing.assert_allclose(op.force(1.0, x, xd, np.zeros(3)), [-3.0, 0.0, 0.0], atol=1e-12)
    far = op.force(1.0, p + np.array([1.0, 0, 0]), v, np.zeros(3))
    assert np.linalg.norm(far) == pytest.approx(20.0)
    with pytest.raises(rc.ParameterError, match="max_force"):
        ImpedanceOperator(op.intent, max_force=0.0)


def make_loop(gamma_ctrl=1.0):
    ctrl = rc.VirtualConstraintController(
        rc.MassDamper([10.0] * 3, [15.0] * 3),
        constraints.Ellipse((0.0, -0.45), (0.15, 0.2)),
        (25.0, 10.0),
        gamma_ctrl,
        max_correction=200.0,
    )
    op = ImpedanceOperator(EllipseIntent((0.0, -0.45), (0.2, 0.15), 30.0))
    return ctrl, op, VirtualLoop(ctrl, op, 1e-3)


def test_rollout_matches_python_loop():
    """The compiled rollout is the same loop as stepping the controller from Python."""
    ctrl, op, loop = make_loop()
    tr = loop.run([-0.2, -0.45, 0.0], 1.0, 0.7, seed=3)
    noise = op.noise_sequence(1000, 1e-3, 3)
    ctrl.strength = 0.7
    th, dth = np.array([-0.2, -0.45, 0.0]), np.zeros(3)
    for i in range(1000):
        tau = op.force(i * 1e-3, th, dth, noise[i])
        np.testing.assert_allclose(tr.tau[i], tau, atol=1e-12)
        np.testing.assert_allclose(tr.theta[i], th, atol=1e-12)
        th, dth = ctrl.step(th, dth, tau, 1e-3)


def test_gamma_schedule_and_validation():
    _, _, loop = make_loop()
    g = np.r_[np.zeros(500), np.ones(500)]
    tr = loop.run([-0.2, -0.45, 0.0], 1.0, g, seed=0)
    assert np.array_equal(tr.gamma, g)
    assert np.all(tr.restoring[:500] == 0) and np.any(tr.restoring[500:] != 0)
    with pytest.raises(rc.ParameterError, match="gamma"):
        loop.run([-0.2, -0.45, 0.0], 1.0, 1.5, seed=0)
    cols = tr.columns()
    assert {"t", "theta_1", "h_2", "transversal_force_1"} <= set(cols)


def test_loop_picks_up_runtime_parameter_changes():
    ctrl, _, loop = make_loop()
    ctrl.set_constraint_params(constraints.Ellipse((0.0, -0.40), (0.15, 0.2)).params)
    tr = loop.run([-0.2, -0.45, 0.0], 6.0, 1.0, seed=0)
    # converged to the moved ellipse
    x = tr.theta[-1]
    assert ((x[0] / 0.15) ** 2 + ((x[1] + 0.40) / 0.2) ** 2 - 1) == pytest.approx(0.0, abs=1e-8)

"""A bound that binds slows the motion and never gives up Ω (issue 11 item 3), and the rule
acts only where speed is the cause (issue 23).

The README ellipse (10 kg, 15 N·s/m, ωn = 5 rad/s, ζ = 1) with ``max_correction=200``: a
100 N push whose direction turns in the plane at 0.1–0.3 Hz, γ = 1, 20 s at 1 kHz. Without the
speed rule the curvature term (∝ speed²) needs more than the bound and the point leaves Ω by
|h| = 1.6–1.7 (the issue's report); with it max|h| must stay ≤ 1e-3 (observed 1.5–2.2e-10: RK4
with the law in every stage, the bound never reached) at a speed of ~1.1 m/s instead of 1.8 m/s.

The rule measures only the curvature term A#(∂(Jθ̇)/∂θ)θ̇, never the restoring term of an
offset from Ω: on a plane (whose curvature term is 0) started 1 m off under a constant force,
it used to take the operator's tangential force away (x, y 4.4 cm behind the γ = 0 system
after 100 s at dt = 0.1 s, 9.5 mm at 1 ms); now x, y are γ = 0's.
"""

from __future__ import annotations

import numpy as np
import pytest

import rehabctl as rc
from rehabctl import constraints
from rehabctl.bench import hardening as H
from rehabctl.safety import EventKind, SafeController, presets


@pytest.mark.parametrize("freq", [0.1, 0.2, 0.3])
def test_sustained_push_keeps_omega_and_slows_down(freq):
    ruled = H.sustained_push(freq, speed_rule=True)
    assert ruled["finite"]
    assert ruled["max_h"] <= 1e-3, ruled
    assert ruled["max_correction_N"] <= 200.0 * (1 + 1e-12)
    assert ruled["speed_limited_steps"] > 0 and ruled["saturated_steps"] == 0
    free = H.sustained_push(freq, speed_rule=False)
    assert free["max_h"] > 0.1, free  # the failure the rule removes
    assert ruled["max_speed_m_s"] < 0.8 * free["max_speed_m_s"]


def _pair():
    md = rc.MassDamper([10.0] * 3, [15.0] * 3)
    make = lambda **kw: rc.VirtualConstraintController(  # noqa: E731
        md, H.shape("ellipse"), H.GAINS, max_correction=200.0, **kw
    )
    return make(), make(speed_rule=False)


def test_the_rule_is_exactly_inactive_below_its_onset(rng):
    """Below the onset σ = 0 and u is the law without the rule, bit for bit."""
    ruled, free = _pair()
    pts = H.shape("ellipse").points(50)
    n_checked = 0
    for th in pts:
        tau = rng.uniform(-30, 30, 3)
        dth = 0.2 * rng.normal(size=3)
        t = ruled.evaluate(th, dth, tau)
        if t.speed_limited == 0.0:
            assert np.array_equal(t.u, free.input(th, dth, tau))
            assert np.array_equal(t.held, np.zeros(3))
            n_checked += 1
    assert n_checked >= 40


def test_the_rule_force_is_tangential_and_within_the_bound(rng):
    """Where it acts: A·t = 0 (it does not disturb ḧ) and ‖u − τ‖ ≤ B."""
    ruled, _ = _pair()
    ref = H.shape("ellipse")
    acted = 0
    for th in ref.points(200):
        dth = rng.normal(scale=2.0, size=3)
        dth -= ref.jacobian(th).T @ np.linalg.lstsq(ref.jacobian(th).T, dth, rcond=None)[0]
        tau = rng.uniform(-100, 100, 3)
        t = ruled.evaluate(th, dth, tau)
        assert np.linalg.norm(t.u - tau) <= 200.0 * (1 + 1e-12)
        if t.speed_limited > 0:
            acted += 1
            A = ref.jacobian(th) / 10.0
            assert np.max(np.abs(A @ t.held)) <= 1e-12 * max(1.0, np.linalg.norm(t.held))
    assert acted > 20


def test_the_same_rule_in_the_safe_controller():
    """SafeController evaluates the controller's law, at min(its bound, the config's): the
    sustained push through the safety layer (limits above the task's envelope, no tank, no
    soft start) keeps Ω the same way, the rule reported as SPEED_LIMITED events, and the
    command equals the controller's own steps to rounding."""
    ctrl = H.controller("ellipse", max_correction=1e6)  # the safety config's 200 N binds
    cfg = presets.ellipse(
        velocity_limit=5.0,
        acceleration_limit=100.0,
        jerk_limit=1e5,
        max_force=100.0,
        max_force_change=100.0,
        max_correction=200.0,
        soft_start_time=0.0,
        tank_energy=None,
    )
    safe = SafeController(ctrl, cfg)
    th0 = np.array([-0.15, -0.45, 0.0])
    safe.reset(th0, gamma=1.0)
    ref = H.controller("ellipse", max_correction=200.0)
    th, dth = th0.copy(), np.zeros(3)
    worst, gap = 0.0, 0.0
    for i in range(20_000):
        a = 2 * np.pi * 0.3 * i * 1e-3
        tau = 100.0 * np.array([np.cos(a), np.sin(a), 0.0])
        cmd, _ = safe.step(None, None, tau, i + 1)
        th, dth = ref.step(th, dth, tau, 1e-3)
        worst = max(worst, float(np.max(np.abs(ctrl.h(cmd)))))
        gap = max(gap, float(np.max(np.abs(cmd - th))))
    assert worst <= 1e-3
    assert gap <= 1e-9
    assert safe.events.cycles(EventKind.SPEED_LIMITED) > 0
    assert safe.events.cycles(EventKind.CORRECTION_SATURATED) == 0


def _plane_run(gamma: float, dt: float, duration: float = 100.0, **kw) -> tuple[np.ndarray, int]:
    """h = z, mass 1, damping 1, the default bound (20·√3 N), gains (25, 10); from 1 m off Ω
    at rest under a constant (1, 1, 1) N: the final θ and the steps the rule acted in."""
    ctrl = rc.VirtualConstraintController(
        rc.MassDamper([1.0] * 3, [1.0] * 3),
        constraints.Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        H.GAINS,
        gamma,
        **kw,
    )
    th, dth, tau = np.array([0.0, 0.0, 1.0]), np.zeros(3), np.ones(3)
    for _ in range(round(duration / dt)):
        th, dth = ctrl.step(th, dth, tau, dt)
    return th, ctrl.event_counts["speed_limited"]


@pytest.mark.parametrize("dt", [0.1, 1e-3])
def test_an_offset_from_a_plane_leaves_the_tangential_force_alone(dt):
    """A plane needs no curvature compensation at any speed: the rule never acts, so the
    operator's force moves x and y exactly as at γ = 0, while γ = 1 still brings z to Ω."""
    ruled, acted = _plane_run(1.0, dt)
    free, _ = _plane_run(0.0, dt)
    assert acted == 0
    np.testing.assert_allclose(ruled[:2], free[:2], rtol=0, atol=1e-9)
    assert free[0] > 90.0  # (1 N on 1 kg with 1 N·s/m: ~1 m/s for 100 s) — the lag would show
    assert abs(ruled[2]) <= 1e-9 and free[2] > 90.0  # γ = 1 holds z = 0; γ = 0 lets it go


def test_an_offset_at_rest_never_starts_the_rule(rng):
    """At rest the curvature term is 0, so no offset from the ellipse — however large its
    restoring correction — and no operator force within the bound starts the rule."""
    ruled, _ = _pair()
    centre = np.array([0.0, -0.45, 0.0])
    for _ in range(200):
        th = centre + rng.uniform(-2.0, 2.0, 3)
        tau = rng.uniform(-100.0, 100.0, 3)
        t = ruled.evaluate(th, np.zeros(3), tau)
        assert t.speed_limited == 0.0
        assert np.array_equal(t.held, np.zeros(3))

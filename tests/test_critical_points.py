"""Critical points of h with the DEFAULT settings (issue 11 item 2).

The README's 10 kg / 15 N·s/m point, only the gains given (ωn = 5 rad/s, ζ = 1): the default
bound B = 20 m/s²·‖M‖_F = 346 N, the escape and the speed rule. Started at rest exactly at, and
1e-12 … 1e-3 m from, the centre of an ellipse, a circle (whose whole axis is critical) and a
sphere — where ∇h₁ = 0 with h₁ ≠ 0 — with no operator force and with a constant 50 N one, for
dt from 1e-4 s to 0.1 s (ωn·dt ≤ 0.5). Required and checked: every state finite, ‖u − τ‖ ≤ B
at every step (to one rounding, 1e-12 relative) and max|h| < 1e-6 reached and kept. The time
it takes (~2.8–3.5 s; e^{−5t}(1 + 5t) = 1e-6 at t ≈ 3.3 s) is the transversal law's, the
escape itself takes a few steps. The numbers per run are in docs/hardening.md
(``python -m rehabctl.bench.hardening``).
"""

from __future__ import annotations

import numpy as np
import pytest

import rehabctl as rc
from rehabctl.bench import hardening as H
from rehabctl.control.vcac import default_max_correction

OFFSETS = (0.0, 1e-12, 1e-9, 1e-6, 1e-3)


def test_default_bound_is_stated_and_scales_with_the_inertia():
    """B = 20 m/s² × ‖M‖_F: 346 N for the paper's 10 kg point, 22.7 N·m for two Table I arms."""
    md = rc.MassDamper([10.0] * 3, [15.0] * 3)
    assert default_max_correction(md) == pytest.approx(20.0 * np.sqrt(300.0), rel=1e-12)
    arms = rc.MassDamper(np.tile([0.5, 0.5, 0.25, 0.25, 0.125, 0.05, 0.05], 2), [1.0] * 14)
    assert default_max_correction(arms) == pytest.approx(22.72, abs=0.01)
    ctrl = H.controller("ellipse")
    assert ctrl.params[ctrl.param_slices["limits"]][1] == pytest.approx(346.41, abs=0.01)


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 1e-2, 0.1])
@pytest.mark.parametrize("shape", H.SHAPES)
def test_default_settings_leave_the_centre_and_converge(shape, dt):
    for offset in OFFSETS:
        for force in (False, True):
            r = H.critical_point_run(shape, dt, offset, force, duration=6.0)
            where = f"{shape}, dt {dt}, offset {offset}, force {force}: {r}"
            assert r["finite"], where
            assert r["max_correction_N"] <= r["bound_N"] * (1 + 1e-12), where
            assert r["time_to_h_below_1e-6_s"] is not None, where
            assert r["final_h"] < 1e-6, where
            if offset == 0.0:
                assert r["events"]["escaping"] >= 1, where  # exactly at the centre


def test_the_whole_axis_of_a_circle_is_escaped():
    """Every point of the circle's axis is critical (∇h₁ = P(θ − c)/r = 0): started on it."""
    for z in (0.0, 1e-6, 0.3):
        r = H.critical_point_run("circle", 1e-2, z, False, duration=6.0, direction=(0, 0, 1))
        assert r["finite"] and r["final_h"] < 1e-6, r
        assert r["max_correction_N"] <= r["bound_N"] * (1 + 1e-12)


@pytest.mark.parametrize("distance", [1.0, 10.0, 100.0])
def test_far_starts_converge_at_the_bound(distance):
    """Far away the correction is saturated: the point comes at ≤ B/m and B/b = 23 m/s."""
    ctrl = H.controller("sphere")
    th, dth = H.CENTRE + distance * H.OFFSET_DIRECTION, np.zeros(3)
    u = ctrl.kernel("step").outputs["u"]
    worst = 0.0
    for _ in range(int((6.0 + 2.0 * distance / 23.0) / 0.01)):
        th, dth = ctrl.step(th, dth, np.zeros(3), 0.01)
        worst = max(worst, float(np.linalg.norm(u)))
    assert np.max(np.abs(ctrl.h(th))) < 1e-6
    assert worst <= H.controller("sphere").params[ctrl.param_slices["limits"]][1] * (1 + 1e-12)


def test_absurd_starts_stay_finite_and_bounded():
    """1e6 m away: h ≈ 3e12; every output finite, the force at the bound, moving inwards."""
    ctrl = H.controller("ellipse")
    th, dth = H.CENTRE + 1e6 * H.OFFSET_DIRECTION, np.zeros(3)
    d0 = np.linalg.norm(th - H.CENTRE)
    for _ in range(200):
        th, dth = ctrl.step(th, dth, np.zeros(3), 0.1)
        u = ctrl.last_step_info["u"]
        assert np.all(np.isfinite(th)) and np.linalg.norm(u) <= 346.5
    assert np.linalg.norm(th - H.CENTRE) < d0 - 100.0


def test_a_masking_threshold_alone_leaves_the_state_at_the_centre():
    """Why the escape: the peer library's threshold (rows with ‖A_i‖² < 1.7e-3 dropped) or a
    damped inverse give no force at all where ∇h = 0 — started there, the state stays."""
    md = rc.MassDamper([10.0] * 3, [15.0] * 3)
    for kw in (dict(row_threshold=1.7e-3), dict(inverse_damping=1e-3)):
        ctrl = rc.VirtualConstraintController(md, H.shape("ellipse"), H.GAINS, escape=False, **kw)
        th, dth = H.CENTRE.copy(), np.zeros(3)
        for _ in range(2000):
            th, dth = ctrl.step(th, dth, np.zeros(3), 1e-3)
        np.testing.assert_array_equal(th, H.CENTRE)
        assert ctrl.h(th)[0] == -1.0


def test_flat_regions_are_left_alone_with_the_defaults(rng):
    """Inside a Box (h = 0, ∇h = 0) nothing asks for motion: u = τ exactly, no escape."""
    box = rc.constraints.Box([-0.2, -0.2, -0.2], [0.2, 0.2, 0.2])
    ctrl = rc.VirtualConstraintController(rc.MassDamper([10.0] * 3, [15.0] * 3), box, H.GAINS)
    for _ in range(50):
        th, dth, tau = rng.uniform(-0.2, 0.2, 3), rng.normal(size=3), rng.uniform(-100, 100, 3)
        t = ctrl.evaluate(th, dth, tau)
        assert np.array_equal(t.u, tau) and not t.escaping and t.speed_limited == 0.0

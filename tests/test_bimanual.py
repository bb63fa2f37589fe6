"""The bimanual virtual-object reproduction (paper 000 §IV-B) on short runs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rehabctl.experiments import vcac_bimanual as vb
from rehabctl.experiments import vcac_bimanual_exo as vx
from rehabctl.sim.bimanual import ObjectTask


def short(robot: bool = False) -> vb.BimanualConfig:
    # the tray's pitch peaks 2.5 s after the grasp: one wrist-limit contact inside the window
    task = replace(ObjectTask(), t_grasp=2.0, t_release=6.5)
    return replace(
        vb.BimanualConfig(), duration=9.0, t_on=2.0, t_off=6.5, task=task, robot=robot, seeds=1
    )


@pytest.fixture(scope="module")
def virtual_result():
    return vb.run(short())


def test_virtual_claims(virtual_result):
    res = virtual_result
    bad = [c for c in res.claims if not c.holds]
    assert not bad, bad
    m = res.metrics
    assert m["max_abs_h_away_from_limits"] < 1e-6
    assert m["max_abs_h_with_limit_contact"] > 1e-3  # the wrist limit breaks the constraint
    # the excluded share of the held window is stated and split into its two causes
    assert m["fraction_of_window_excused"] == pytest.approx(
        m["fraction_of_window_at_limits"] + m["fraction_of_window_recovering"]
    )
    assert "left out" in res.claims[0].text and f"{m['fraction_of_window_excused']:.0%}" in (
        res.claims[0].text
    )
    assert "right_wrist_Z" in m["joints_at_limit"]
    # then ë = v again: the midpoint step follows the closed-form decay to O(dt²) of the
    # transient (measured 2.2e-7 after a 0.13 deviation; RK4 below, 1e-8)
    assert m["recovery_max_error_vs_closed_form"] < 1e-6
    assert abs(m["tangent_work_dynamic_J"]) < 1e-9 < abs(m["tangent_work_moore_penrose_J"])
    assert m["tangent_space_dimension"] == 8


def test_recovery_follows_the_linear_error_dynamics_to_rk4_accuracy():
    """The recovery error against the closed form is the integrator's: RK4 brings it < 1e-8."""
    m = vb.run(replace(short(), integrator="rk4", duration=6.6)).metrics
    assert m["recovery_max_error_vs_closed_form"] < 1e-8
    assert m["max_abs_h_away_from_limits"] < 1e-6


def test_model_has_the_exo_wrist_limit():
    robot = vb.exo_arms(vb.BimanualConfig())
    j = robot.joint_names.index(vb.WRIST_FLEXION)
    assert robot.joint_ranges[j, 0] == pytest.approx(np.radians(-30.0))
    assert robot.model.jnt_range[robot.joint_ids[j], 0] == pytest.approx(np.radians(-30.0))


def test_fk_of_the_wrists_matches_mujoco():
    import mujoco

    robot = vb.exo_arms(vb.BimanualConfig())
    rng = np.random.default_rng(4)
    d = mujoco.MjData(robot.model)
    for _ in range(5):
        q = rng.uniform(robot.joint_ranges[:, 0], robot.joint_ranges[:, 1])
        d.qpos[:] = robot.qpos(q)
        mujoco.mj_kinematics(robot.model, d)
        for side, sl in (("right", slice(0, 7)), ("left", slice(7, 14))):
            p, R = vb.wrist_fk(robot, side)(q[sl])
            np.testing.assert_allclose(
                np.array(p).ravel(), d.site(f"{side}_wrist").xpos, atol=1e-12
            )
            np.testing.assert_allclose(
                np.array(R), d.site(f"{side}_wrist").xmat.reshape(3, 3), atol=1e-12
            )


def test_exo_in_the_loop_short():
    cfg = replace(
        short(robot=True),
        duration=4.0,
        t_on=1.5,
        t_off=3.5,
        task=replace(ObjectTask(), t_grasp=1.5, t_release=3.5),
    )
    ticks: list[str] = []
    res = vx.run(cfg, ticks.append)
    assert len(ticks) == vx.n_trials(cfg) and ticks[-1] == "seed 0 (virtual)"  # the bar's total
    m = res.metrics
    assert res.parameters["mode"] == "exo"
    assert m["max_abs_h_away_from_limits"] < 1e-6  # the virtual state, fed by fused sensors
    assert m["joint_tracking_error_max_rad"] < 0.05
    assert m["fused_torque_error_rms_Nm"] < 0.5  # sensor noise and cuff dynamics
    assert "q_1" in res.series["trial"]
    # the inverse comparison is part of every mode's outputs (virtual run of the same task)
    assert abs(m["tangent_work_dynamic_J"]) < 1e-9 < abs(m["tangent_work_moore_penrose_J"])


def test_experiment_constraint_uses_closed_form_derivatives_equal_to_ad():
    """The experiment's RelativePose gets frame_motion functions (closed-form J and drift);
    the same constraint on plain FK functions differentiates h by AD. Equal to 1e-12 on the
    human model, at a fraction of the instructions (the speed target of the issue rests on it)."""
    import casadi as ca

    from rehabctl import constraints

    robot, con, ctrl, _ = vb.build(vb.BimanualConfig())
    home = np.array(robot.home)
    ad = constraints.RelativePose(
        vb.wrist_fk(robot, "right"), range(7), vb.wrist_fk(robot, "left"), range(7, 14), 14, home
    )
    np.testing.assert_allclose(con.params, ad.params, atol=1e-15)
    th, dth = ca.SX.sym("th", 14), ca.SX.sym("dth", 14)
    p = ca.SX.sym("p", con.n_params)
    geo_f = ca.Function("g", [th, dth, p], list(con.derivatives(th, dth, p)))
    ad_f = ca.Function("a", [th, dth, p], list(ad.derivatives(th, dth, p)))
    assert geo_f.n_instructions() < 0.4 * ad_f.n_instructions()  # measured 1,797 vs 6,149
    rng = np.random.default_rng(11)
    lo, hi = robot.joint_ranges[:, 0], robot.joint_ranges[:, 1]
    for scale in (0.0, 1e-6, 0.03, 0.3):
        q = np.clip(home + scale * rng.normal(size=14), lo, hi)
        dq = rng.normal(size=14)
        for a, b in zip(geo_f(q, dq, con.params), ad_f(q, dq, con.params), strict=True):
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=0, atol=1e-12)
    assert ctrl.integrator == "midpoint"  # the benchmarked step is the reproduction's step

"""Robot models (rehabctl.robots): asset lookup, loaders, sensors, symbolic kinematics vs MuJoCo.

Oracles are MuJoCo itself (``mj_kinematics``, ``mj_jacSite``, ``mj_inverse``, the URDF importer's
``jnt_actfrcrange``) and the URDF XML read with ElementTree here, independently of the package.
"""

from __future__ import annotations

import importlib.metadata
import site
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np
import pytest

from rehabctl.errors import ParameterError
from rehabctl.robots import (
    AssetNotFoundError,
    KinematicChain,
    asset_path,
    forward_kinematics,
    frame_motion,
    geometric_jacobian,
    human_arms,
    panda,
    resolve_package_uris,
    robots_dir,
    ur10,
    urdf_joint_limits,
    urdf_spec,
)
from rehabctl.robots import assets as assets_module

FK_TOL = 1e-12  # m and rotation-matrix entries


@pytest.fixture(scope="module")
def robots():
    return {
        "panda": panda(),
        "panda_gripper": panda(gripper=True),
        "ur10": ur10(),
        "human_arms": human_arms(visual=False),
    }


def _random_q(robot, rng, margin=0.05):
    lo, hi = robot.joint_ranges[:, 0], robot.joint_ranges[:, 1]
    lo, hi = np.maximum(lo, -np.pi) + margin, np.minimum(hi, np.pi) - margin
    return rng.uniform(lo, hi)


# ----------------------------------------------------------------------------- assets
def test_robots_dir_is_the_installed_package_data():
    root = robots_dir()
    assert root.is_dir()
    assert root.parts[-4:] == ("cmeel.prefix", "share", "example-robot-data", "robots")
    for rel in (
        "panda_description/urdf/panda_collision.urdf",
        "ur_description/urdf/ur10_robot.urdf",
        "human_description/robots/human.urdf",
    ):
        assert asset_path(rel).is_file()


def test_missing_distribution_names_the_package(monkeypatch):
    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", missing)
    monkeypatch.setattr(site, "getsitepackages", lambda: [])
    monkeypatch.setattr(site, "getusersitepackages", lambda: "")
    monkeypatch.setattr(sys, "path", [])
    robots_dir.cache_clear()
    try:
        with pytest.raises(AssetNotFoundError, match="example-robot-data"):
            robots_dir()
    finally:
        robots_dir.cache_clear()
    monkeypatch.undo()
    assert robots_dir().is_dir()


def test_package_uris_resolve_to_existing_files():
    root = robots_dir()
    text = (
        '<mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/'
        'collision/base.stl"/><mesh filename="package://panda_description/meshes/collision/'
        'hand.stl"/>'
    )
    out = resolve_package_uris(text)
    assert "package://" not in out
    paths = [s.split('"')[0] for s in out.split('filename="')[1:]]
    assert paths == [
        str(root / "ur_description/meshes/ur10/collision/base.stl"),
        str(root / "panda_description/meshes/collision/hand.stl"),
    ]
    assert all(Path(p).is_file() for p in paths)
    with pytest.raises(AssetNotFoundError, match="no_such_description"):
        resolve_package_uris('filename="package://no_such_description/x.stl"')


def test_asset_errors_are_clear():
    with pytest.raises(AssetNotFoundError, match="available folders"):
        asset_path("pandas_description/urdf/panda.urdf")
    with pytest.raises(AssetNotFoundError, match=r"panda_nope\.urdf"):
        asset_path("panda_description/urdf/panda_nope.urdf")
    with pytest.raises(ParameterError, match="relative"):
        asset_path("../secrets.txt")


def test_raw_panda_urdf_has_nine_joints_and_meshes_load_for_ur10():
    m = urdf_spec("panda_description/urdf/panda_collision.urdf").compile()
    assert m.njnt == 9  # 7 arm + 2 fingers, as shipped
    m = urdf_spec("ur_description/urdf/ur10_robot.urdf").compile()
    assert m.nmesh == 7 and m.njnt == 6  # collision STLs found through the resolved URIs


# ----------------------------------------------------------------------------- torque limits
def _urdf_efforts(relative):
    root = ET.parse(asset_path(relative)).getroot()
    return {
        j.get("name"): float(j.find("limit").get("effort"))
        for j in root.findall("joint")
        if j.find("limit") is not None
    }


def test_panda_torque_limits_come_from_the_urdf(robots):
    r = robots["panda"]
    np.testing.assert_array_equal(r.torque_limits, [87, 87, 87, 87, 12, 12, 12])
    efforts = _urdf_efforts("panda_description/urdf/panda_collision.urdf")
    np.testing.assert_array_equal(r.torque_limits, [efforts[j] for j in r.joint_names])
    lim = urdf_joint_limits("panda_description/urdf/panda_collision.urdf")
    assert lim["panda_joint4"].lower == -3.0718 and lim["panda_joint4"].upper == -0.0698
    # the actuators enforce them; MuJoCo's own URDF importer read the same numbers
    np.testing.assert_array_equal(r.model.actuator_ctrlrange[r.actuator_ids, 1], r.torque_limits)
    np.testing.assert_array_equal(r.model.actuator_ctrlrange[r.actuator_ids, 0], -r.torque_limits)
    np.testing.assert_array_equal(r.model.jnt_actfrcrange[r.joint_ids, 1], r.torque_limits)


@pytest.mark.parametrize(
    "name, relative",
    [
        ("ur10", "ur_description/urdf/ur10_robot.urdf"),
        ("human_arms", "human_description/robots/human.urdf"),
    ],
)
def test_other_torque_limits_come_from_the_urdf(robots, name, relative):
    r = robots[name]
    efforts = _urdf_efforts(relative)  # <joint> children of <robot>, not <transmission> refs
    np.testing.assert_array_equal(r.torque_limits, [efforts[j] for j in r.joint_names])
    np.testing.assert_array_equal(r.model.jnt_actfrcrange[r.joint_ids, 1], r.torque_limits)
    np.testing.assert_array_equal(r.model.actuator_ctrlrange[r.actuator_ids, 1], r.torque_limits)
    if name == "ur10":
        np.testing.assert_array_equal(r.torque_limits, [330, 330, 150, 54, 54, 54])


# ----------------------------------------------------------------------------- loaders
@pytest.mark.parametrize("name", ["panda", "panda_gripper", "ur10", "human_arms"])
def test_loader_structure(robots, name):
    r = robots[name]
    m = r.model
    n = {"panda": 7, "panda_gripper": 7, "ur10": 6, "human_arms": 14}[name]
    assert r.n == n == m.nq == m.nv == m.nu
    assert m.opt.timestep == 1e-3
    np.testing.assert_array_equal(m.jnt_range[r.joint_ids], r.joint_ranges)
    assert np.all(r.home >= r.joint_ranges[:, 0]) and np.all(r.home <= r.joint_ranges[:, 1])
    np.testing.assert_array_equal(m.key("home").qpos[r.qpos_ids], r.home)
    for s in r.ee_sites:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) >= 0
    data = r.make_data()
    assert data.ncon == 0  # no self-contact at home
    assert not r.torque_limits.flags.writeable


@pytest.mark.parametrize("name", ["panda", "panda_gripper", "ur10"])
def test_sensor_and_handle_exist(robots, name):
    r = robots[name]
    m = r.model
    assert m.sensor(r.force_sensor).type == mujoco.mjtSensor.mjSENS_FORCE
    assert m.sensor(r.torque_sensor).type == mujoco.mjtSensor.mjSENS_TORQUE
    sid = m.site(r.sensor_site).id
    assert m.sensor_objid[m.sensor(r.force_sensor).id] == sid
    hb = m.body(r.handle_body).id
    assert m.site_bodyid[sid] == hb
    assert m.body_mass[hb] == pytest.approx(0.2)
    assert m.body_weldid[hb] != hb  # welded to the flange, no joint of its own
    data = r.make_data()
    # the flange site and the sensor site coincide when the handle sits on the flange
    if name != "panda_gripper":
        np.testing.assert_allclose(data.site(r.flange_site).xpos, data.site(r.sensor_site).xpos)


def test_panda_flange_is_link8_and_points_down_at_home(robots):
    r = robots["panda"]
    data = r.make_data()
    link7 = data.body("panda_link7")
    expected = link7.xpos + link7.xmat.reshape(3, 3) @ [0.0, 0.0, 0.107]
    np.testing.assert_allclose(data.site("flange").xpos, expected, atol=1e-15)
    np.testing.assert_allclose(data.site("flange").xmat.reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-12)


def test_human_frames_are_z_up_and_right_arm_on_minus_y(robots):
    r = robots["human_arms"]
    data = r.make_data(np.zeros(14))  # arms hanging
    right, left = data.site("right_wrist").xpos, data.site("left_wrist").xpos
    r_sh = data.body("right_upperarm").xpos
    assert right[1] < -0.1 < 0.1 < left[1]
    assert right[2] == pytest.approx(r_sh[2] - 0.276 - 0.287, abs=1e-12)  # hangs straight down
    arm = ("shoulder_Z", "shoulder_X", "shoulder_Y", "elbow_Z", "elbow_Y", "wrist_Z", "wrist_X")
    assert r.joint_names == tuple(f"{side}_{j}" for side in ("right", "left") for j in arm)
    assert r.groups["left"] == tuple(range(7, 14))
    # the zero-mass virtual links were bounded; the segments keep their URDF masses
    m = r.model
    assert m.body("right_upperarm_virtual").mass[0] == pytest.approx(1e-4)
    assert m.body("right_upperarm").mass[0] == pytest.approx(1.8)


def test_human_visual_meshes_are_massless_and_do_not_collide():
    with_mesh, bare = human_arms(visual=True), human_arms(visual=False)
    m = with_mesh.model
    assert m.ngeom > 0 and bare.model.ngeom == 0
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    np.testing.assert_allclose(m.body_mass, bare.model.body_mass, rtol=0, atol=0)


@pytest.mark.parametrize("name", ["panda", "panda_gripper", "ur10", "human_arms"])
def test_gravity_compensation_holds_the_arm(robots, name, rng):
    r = robots[name]
    m = r.model
    q0 = _random_q(r, rng)
    held, free = r.make_data(q0), r.make_data(q0)
    for _ in range(300):
        bias = held.qfrc_bias[r.dof_ids]
        assert np.all(np.abs(bias) <= r.torque_limits)  # reachable by the actuators
        held.ctrl[r.actuator_ids] = bias
        mujoco.mj_step(m, held)
        mujoco.mj_step(m, free)
    assert np.abs(held.qpos[r.qpos_ids] - q0).max() < 1e-9
    assert np.abs(free.qpos[r.qpos_ids] - q0).max() > 1e-3  # without it the arm falls


@pytest.mark.parametrize("name", ["panda", "panda_gripper", "ur10"])
def test_sensor_reads_the_static_wrench(robots, name, rng):
    """An operator wrench (f, t) at the grip point (world frame) in static equilibrium reads
    R_sᵀ(−f − m g) and R_sᵀ(−t − (c − s) × (f + m g)): the flange's wrench on the handle."""
    r = robots[name]
    m = r.model
    data = r.make_data(_random_q(r, rng, margin=0.3))
    hb = m.body(r.handle_body).id
    for _ in range(3):
        f, t = rng.normal(0, 5.0, 3), rng.normal(0, 0.3, 3)
        data.xfrc_applied[:] = 0.0
        data.xfrc_applied[hb] = np.r_[f, t]  # at the handle's centre of mass = grip point
        data.qacc[:] = 0.0
        mujoco.mj_inverse(m, data)
        ext = np.zeros(m.nv)
        mujoco.mj_applyFT(m, data, f, t, data.xipos[hb], hb, ext)
        data.ctrl[r.actuator_ids] = (data.qfrc_inverse - ext)[r.dof_ids]
        mujoco.mj_forward(m, data)
        assert np.abs(data.qacc).max() < 1e-8  # static
        Rs = data.site(r.sensor_site).xmat.reshape(3, 3)
        s, c = data.site(r.sensor_site).xpos, data.site(r.ee_site).xpos
        np.testing.assert_allclose(c, data.xipos[hb], atol=1e-15)
        w = m.body_mass[hb] * m.opt.gravity
        wrench = r.sensor_wrench(data)
        np.testing.assert_allclose(wrench[:3], Rs.T @ (-f - w), atol=1e-9)
        np.testing.assert_allclose(wrench[3:], Rs.T @ (-t - np.cross(c - s, f + w)), atol=1e-9)
        # and the sensor really is in the sensor frame: world and local readings differ
        if abs(Rs[0, 0]) < 0.99:
            assert np.abs(Rs @ wrench[:3] - wrench[:3]).max() > 1e-6


def test_bad_loader_arguments():
    with pytest.raises(ParameterError, match="handle_mass"):
        panda(handle_mass=0.0)
    with pytest.raises(ParameterError, match="handle_radius"):
        ur10(handle_radius=-1)
    with pytest.raises(ParameterError, match="base_height"):
        human_arms(base_height=float("nan"), visual=False)


def test_robot_without_sensor_says_so(robots):
    r = robots["human_arms"]
    with pytest.raises(ParameterError, match="no force/torque sensor"):
        r.sensor_wrench(r.make_data())


# ----------------------------------------------------------------------------- kinematics
def _mujoco_frame(m, d, name, kind):
    if kind == "site":
        i = m.site(name).id
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, i)
        return d.site_xpos[i], d.site_xmat[i].reshape(3, 3), np.vstack([jp, jr])
    i = m.body(name).id
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jp, jr, i)
    return d.xpos[i], d.xmat[i].reshape(3, 3), np.vstack([jp, jr])


@pytest.mark.parametrize("name", ["panda", "panda_gripper", "ur10", "human_arms"])
def test_fk_matches_mujoco_on_every_frame(robots, name, rng):
    r = robots[name]
    m = r.model
    d = mujoco.MjData(m)
    frames = [(m.site(i).name, "site") for i in range(m.nsite)]
    frames += [(m.body(i).name, "body") for i in range(1, m.nbody)]
    worst = 0.0
    for frame, kind in frames:
        f = forward_kinematics(m, frame, r.joint_names, frame_type=kind, jacobian=True)
        for _ in range(5):
            q = rng.uniform(-np.pi, np.pi, r.n)  # any angle, limits do not matter to FK
            d.qpos[r.qpos_ids] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            p, R, J = (np.array(x) for x in f(q))
            p_mj, R_mj, J_mj = _mujoco_frame(m, d, frame, kind)
            worst = max(worst, np.abs(p.ravel() - p_mj).max(), np.abs(R - R_mj).max())
            np.testing.assert_allclose(J, J_mj[:, r.dof_ids], rtol=0, atol=FK_TOL)
    assert worst < FK_TOL


def test_fk_same_vector_drives_both_wrists(robots, rng):
    r = robots["human_arms"]
    right = forward_kinematics(r.model, "right_wrist", r.joint_ids, jacobian=True)
    left = forward_kinematics(r.model, "left_wrist", r.joint_ids, jacobian=True)
    q = _random_q(r, rng)
    Jr, Jl = np.array(right(q)[2]), np.array(left(q)[2])
    assert np.all(Jr[:, 7:] == 0) and np.all(Jl[:, :7] == 0)
    assert np.all(np.abs(Jr[:, :7]).sum(axis=0) > 0)
    chain = KinematicChain(r.model, "left_wrist", r.joint_ids)
    assert chain.moving == tuple(r.joint_ids[7:])


def test_robot_fk_and_jacobian_helpers(robots, rng):
    r = robots["panda"]
    q = _random_q(r, rng)
    data = r.make_data(q)
    p, R = r.fk()(q)
    np.testing.assert_allclose(np.array(p).ravel(), data.site("grip").xpos, atol=FK_TOL)
    np.testing.assert_allclose(np.array(R), data.site("grip").xmat.reshape(3, 3), atol=FK_TOL)
    J = np.array(geometric_jacobian(r.model, "grip", r.joint_ids)(q))
    _, _, J_mj = _mujoco_frame(r.model, data, "grip", "site")
    np.testing.assert_allclose(J, J_mj, atol=FK_TOL)
    # symbolic use: the SX function inlines into a bigger graph, derivatives by AD
    qs = ca.SX.sym("q", 7)
    ps, _ = r.fk()(qs)
    Jp = ca.Function("Jp", [qs], [ca.jacobian(ps, qs)])
    np.testing.assert_allclose(np.array(Jp(q)), J[:3], atol=1e-12)


_GENERIC = """
<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <body name="floating" pos="1 2 3">
      <freejoint name="free"/>
      <geom size="0.1"/>
      <body name="b1" pos="0.1 0.2 0.3" quat="0.9 0.1 -0.3 0.2">
        <joint name="slide" type="slide" axis="0.3 -0.5 0.8" ref="0.05" pos="0.1 0 0"/>
        <joint name="hinge_a" axis="1 1 0" ref="0.4" pos="0.05 -0.02 0.1"/>
        <geom size="0.1"/>
        <body name="b2" pos="0 0 0.4" euler="0.2 0.3 0.5">
          <joint name="ball" type="ball" pos="0.02 0.03 0.0"/>
          <geom size="0.1"/>
          <body name="b3" pos="0.2 0 0">
            <joint name="hinge_b" axis="0 0 -1" pos="0 0.1 0"/>
            <joint name="hinge_c" axis="0 1 0"/>
            <geom size="0.1"/>
            <site name="tip" pos="0.1 0.2 -0.3" quat="0.5 0.5 -0.5 0.5"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_fk_generic_tree_free_ball_slide_ref_oblique_axes(rng):
    m = mujoco.MjModel.from_xml_string(_GENERIC)
    d = mujoco.MjData(m)
    assert m.qpos0[m.joint("hinge_a").qposadr[0]] == pytest.approx(0.4)
    joints = ["hinge_c", "slide", "hinge_a", "hinge_b"]  # any order, not the tree order
    adr = [m.joint(j).qposadr[0] for j in joints]
    dof = [m.joint(j).dofadr[0] for j in joints]
    for _ in range(10):
        qpos = rng.normal(size=m.nq)
        qpos[3:7] /= np.linalg.norm(qpos[3:7])
        qpos[m.joint("ball").qposadr[0] : m.joint("ball").qposadr[0] + 4] /= np.linalg.norm(
            qpos[m.joint("ball").qposadr[0] : m.joint("ball").qposadr[0] + 4]
        )
        f = forward_kinematics(m, "tip", joints, qpos=qpos, jacobian=True)
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        p, R, J = (np.array(x) for x in f(qpos[adr]))
        p_mj, R_mj, J_mj = _mujoco_frame(m, d, "tip", "site")
        np.testing.assert_allclose(p.ravel(), p_mj, rtol=0, atol=FK_TOL)
        np.testing.assert_allclose(R, R_mj, rtol=0, atol=FK_TOL)
        np.testing.assert_allclose(J, J_mj[:, dof], rtol=0, atol=FK_TOL)
    # the fixed joints really are taken from qpos: another configuration moves the tip
    f0 = forward_kinematics(m, "tip", joints)
    assert np.abs(np.array(f0(qpos[adr])[0]).ravel() - p_mj).max() > 1e-3


def _mujoco_motion(m, d, frame: str, qpos, qvel):
    """MuJoCo's twist and classical acceleration (q̈ = 0, no gravity) of a site, (lin; ang)."""
    d.qpos[:], d.qvel[:], d.qacc[:] = qpos, qvel, 0.0
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_comVel(m, d)
    mujoco.mj_rnePostConstraint(m, d)  # cacc from qacc = 0
    sid = m.site(frame).id
    vel, acc = np.zeros(6), np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sid, vel, 0)
    mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_SITE, sid, acc, 0)
    return np.r_[vel[3:], vel[:3]], np.r_[acc[3:], acc[:3]]


@pytest.mark.parametrize("name", ["panda", "ur10", "human_arms"])
def test_frame_motion_matches_mujoco_and_ad(robots, name, rng):
    """twist = J q̇ and bias = J̇ q̇ against MuJoCo (mj_objectVelocity/Acceleration with q̈ = 0
    and gravity off) and against AD of J q̇ — both exact, so to 1e-12."""
    r = robots[name]
    m = r.model
    gravity = m.opt.gravity.copy()
    m.opt.gravity[:] = 0.0
    try:
        d = mujoco.MjData(m)
        for site_name in r.ee_sites:
            f = frame_motion(m, site_name, r.joint_ids)
            q, dq = ca.SX.sym("q", r.n), ca.SX.sym("dq", r.n)
            _, _, J, _, _ = f(q, dq)
            ad = ca.Function("ad", [q, dq], [ca.jtimes(ca.mtimes(J, dq), q, dq)])
            for _ in range(5):
                qv, dqv = _random_q(r, rng), rng.normal(scale=2.0, size=r.n)
                p, R, Jn, twist, bias = (np.array(x) for x in f(qv, dqv))
                qpos, qvel = np.array(m.qpos0), np.zeros(m.nv)
                qpos[r.qpos_ids], qvel[r.dof_ids] = qv, dqv
                v_mj, a_mj = _mujoco_motion(m, d, site_name, qpos, qvel)
                np.testing.assert_allclose(twist.ravel(), Jn @ dqv, atol=FK_TOL)
                np.testing.assert_allclose(twist.ravel(), v_mj, atol=FK_TOL)
                np.testing.assert_allclose(bias.ravel(), a_mj, atol=FK_TOL)
                np.testing.assert_allclose(bias.ravel(), np.array(ad(qv, dqv)).ravel(), atol=FK_TOL)
                p_fk, R_fk = forward_kinematics(m, site_name, r.joint_ids)(qv)
                assert np.array_equal(p, np.array(p_fk)) and np.array_equal(R, np.array(R_fk))
    finally:
        m.opt.gravity[:] = gravity


def test_frame_motion_slide_and_oblique_axes(rng):
    """The slide rule (Coriolis 2 ω × z q̇) and oblique hinge axes, on the generic tree."""
    m = mujoco.MjModel.from_xml_string(_GENERIC)
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    joints = ["hinge_c", "slide", "hinge_a", "hinge_b"]
    adr = [m.joint(j).qposadr[0] for j in joints]
    dof = [m.joint(j).dofadr[0] for j in joints]
    for _ in range(5):
        qpos = rng.normal(size=m.nq)
        qpos[3:7] /= np.linalg.norm(qpos[3:7])
        b = m.joint("ball").qposadr[0]
        qpos[b : b + 4] /= np.linalg.norm(qpos[b : b + 4])
        qvel = np.zeros(m.nv)
        qvel[dof] = rng.normal(scale=2.0, size=4)
        f = frame_motion(m, "tip", joints, qpos=qpos)
        _, _, _, twist, bias = (np.array(x).ravel() for x in f(qpos[adr], qvel[dof]))
        v_mj, a_mj = _mujoco_motion(m, d, "tip", qpos, qvel)
        np.testing.assert_allclose(twist, v_mj, atol=FK_TOL)
        np.testing.assert_allclose(bias, a_mj, atol=FK_TOL)
    with pytest.raises(ParameterError, match="'dq' must be a \\(4, 1\\)"):
        KinematicChain(m, "tip", joints).motion(ca.SX.sym("q", 4), ca.SX.sym("dq", 3))


def test_fk_is_compact(robots):
    """cos and sin once per moving revolute joint, and no more than a stated instruction budget
    (including the I/O instructions; measured 168 / 192 / 143)."""
    budget = {"panda": 200, "ur10": 220, "human_arms": 170}
    for name, limit in budget.items():
        r = robots[name]
        for site_name in r.ee_sites:
            f = forward_kinematics(r.model, site_name, r.joint_ids)
            ops = [f.instruction_id(k) for k in range(f.n_instructions())]
            moving = len(KinematicChain(r.model, site_name, r.joint_ids).moving)
            assert ops.count(ca.OP_COS) == moving and ops.count(ca.OP_SIN) == moving
            assert f.n_instructions() <= limit, (name, f.n_instructions())


def test_zero_tol_trades_exactness_for_size(robots, rng):
    """The UR10 URDF writes π/2 as 1.57079632679; folding the resulting 5e-12 entries shrinks
    the graph but moves the result by ~1e-11 from MuJoCo's."""
    r = robots["ur10"]
    exact = forward_kinematics(r.model, "grip", r.joint_ids)
    folded = forward_kinematics(r.model, "grip", r.joint_ids, zero_tol=1e-10)
    assert folded.n_instructions() < exact.n_instructions()
    q = _random_q(r, rng)
    diff = np.abs(np.array(exact(q)[0]) - np.array(folded(q)[0])).max()
    assert 0 < diff < 1e-10


def test_fk_errors_name_the_problem(robots):
    m = robots["panda"].model
    with pytest.raises(ParameterError, match=r"'frame' 'nope' is not a site or body.*grip"):
        forward_kinematics(m, "nope", [0])
    with pytest.raises(ParameterError, match=r"'joints': 'panda_joint9' is not a joint"):
        forward_kinematics(m, "grip", ["panda_joint1", "panda_joint9"])
    with pytest.raises(ParameterError, match="out of range"):
        forward_kinematics(m, "grip", [7])
    with pytest.raises(ParameterError, match="appears twice"):
        forward_kinematics(m, "grip", [0, "panda_joint1"])
    with pytest.raises(ParameterError, match="'qpos' must have length 7"):
        forward_kinematics(m, "grip", [0], qpos=np.zeros(3))
    with pytest.raises(ParameterError, match="'frame_type'"):
        forward_kinematics(m, "grip", [0], frame_type="geom")
    with pytest.raises(ParameterError, match="is not a body"):
        forward_kinematics(m, "grip", [0], frame_type="body")
    with pytest.raises(ParameterError, match=r"'model' must be a mujoco\.MjModel"):
        forward_kinematics("panda", "grip", [0])
    with pytest.raises(ParameterError, match="sequence of joint ids"):
        forward_kinematics(m, "grip", "panda_joint1")
    generic = mujoco.MjModel.from_xml_string(_GENERIC)
    with pytest.raises(ParameterError, match="'ball' is a ball joint"):
        forward_kinematics(generic, "tip", ["ball"])
    both = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="x"><joint/><geom size="1"/><site name="x"/></body>'
        "</worldbody></mujoco>"
    )
    with pytest.raises(ParameterError, match="both a site and a body"):
        forward_kinematics(both, "x", [0])
    assert forward_kinematics(both, "x", [0], frame_type="site").n_out() == 2


def test_assets_module_does_not_import_the_pinocchio_loader():
    assert "example_robot_data" not in sys.modules
    assert "pinocchio" not in sys.modules
    assert assets_module.DISTRIBUTION == "example-robot-data"

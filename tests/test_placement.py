"""Payload index (paper 002 eq. 3), IK, workspace maps and exercise placement.

Tolerances: forces to 1e-9 N (closed-form cases) or 1e-9 relative (model vs independent
statics), IK poses to the solver's tolerances (1e-5 m, 1e-4 rad).
"""

from __future__ import annotations

import json
import math
from pathlib import Path as FsPath

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from rehabctl import placement as pl
from rehabctl.cli import app
from rehabctl.errors import ParameterError
from rehabctl.placement.maps import PayloadMap, WorkspaceGrid
from rehabctl.placement.payload import Status
from rehabctl.robots import panda

G = 9.81


@pytest.fixture(scope="module")
def robot():
    return panda()


@pytest.fixture(scope="module")
def arm(robot):
    return pl.Arm.from_robot(robot)


# ----------------------------------------------------------------------------- a worked example
#: a planar 2-link arm pitching about +y: link 1 (0.5 m) carries 2 kg at its end; link 2 carries
#: a 3 kg counterweight 0.2 m *behind* its joint and the grip 0.4 m in front of it
TWO_LINK = """
<mujoco>
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="l1">
      <joint name="j1" type="hinge" axis="0 1 0"/>
      <inertial pos="0.5 0 0" mass="2" diaginertia="1e-6 1e-6 1e-6"/>
      <body name="l2" pos="0.5 0 0">
        <joint name="j2" type="hinge" axis="0 1 0"/>
        <inertial pos="-0.2 0 0" mass="3" diaginertia="1e-6 1e-6 1e-6"/>
        <site name="grip" pos="0.4 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
TWO_LINK_TAU = (30.0, 10.0)


def two_link_arm() -> pl.Arm:
    m = mujoco.MjModel.from_xml_string(TWO_LINK)
    ids = np.array([m.joint("j1").id, m.joint("j2").id])
    return pl.Arm(
        name="two-link",
        model=m,
        site="grip",
        joint_ids=ids,
        qpos_ids=np.array(m.jnt_qposadr[ids]),
        dof_ids=np.array(m.jnt_dofadr[ids]),
        lower=np.array([-3.0, -3.0]),
        upper=np.array([3.0, 3.0]),
        torque_limits=np.array(TWO_LINK_TAU),
        home=np.zeros(2),
        qpos0=np.zeros(2),
    )


def test_worked_example_two_link_arm():
    """Horizontal posture q = 0. By hand (z of a point at horizontal distance d in front of a
    +y hinge changes by −d per radian):
      g₁ = 9.81·(2·(−0.5) + 3·(−0.3)) = −18.639 N·m,  g₂ = 9.81·3·(+0.2) = +5.886 N·m,
      J₃ = (−0.9, −0.4) m/rad,
      τ = g + J₃F:  joint 1: |−18.639 − 0.9F| ≤ 30 → F ≤ 11.361/0.9 = 12.6233 N,
                    joint 2: |5.886 − 0.4F| ≤ 10 → F ≤ 15.886/0.4 = 39.715 N,
      F_z,max = 12.6233 N (joint 1); eq. (3) as printed: min(12.6233, 4.114/0.4 = 10.285) N."""
    pt = pl.PayloadIndex(two_link_arm()).at([0.0, 0.0])
    assert pt.gravity == pytest.approx([-18.639, 5.886], abs=1e-12)
    assert pt.jacobian[2] == pytest.approx([-0.9, -0.4], abs=1e-12)
    assert pt.status == Status.OK
    assert pt.fz_down == pytest.approx(11.361 / 0.9, abs=1e-9)
    assert pt.binding_joint == 0
    assert pt.fz_eq3 == pytest.approx(4.114 / 0.4, abs=1e-9)
    assert pt.manipulability == 0.0  # a 2-joint arm: J Jᵀ (6×6) has rank 2


def test_worked_example_holds_exactly_the_limit_under_the_load():
    """Independent check of the sign convention with MuJoCo's own external-force mapping: at
    F = F_z,max pushing down at the grip, the holding torque τ = g − Jᵀf (f = (0, 0, −F))
    reaches the binding joint's limit exactly and keeps the other within its limit."""
    arm = two_link_arm()
    m, d = arm.model, arm.make_data([0.0, 0.0])
    F = pl.PayloadIndex(arm).at([0.0, 0.0]).fz_down
    mujoco.mj_forward(m, d)
    qfrc = np.zeros(m.nv)
    body = m.site_bodyid[arm.site_id]
    mujoco.mj_applyFT(m, d, [0.0, 0.0, -F], np.zeros(3), d.site_xpos[arm.site_id], body, qfrc)
    tau = d.qfrc_bias - qfrc
    assert abs(tau[0]) == pytest.approx(TWO_LINK_TAU[0], abs=1e-9)
    assert abs(tau[1]) < TWO_LINK_TAU[1]


def test_vertical_force_bound_cases():
    # joint 1: J₃ = 0, no bound; joint 2: g = −10, J₃ = +0.5 → (87 + 10)/0.5 = 194 N (the load
    # works against gravity: eq. (3) gives (87 − 10)/0.5 = 154 N); joint 3: g = 2, J₃ = −0.1 →
    # (12 + 2)/0.1 = 140 N (eq. 3: (12 − 2)/0.1 = 100 N)
    b = pl.vertical_force_bound([0.0, -10.0, 2.0], [0.0, 0.5, -0.1], [87.0, 87.0, 12.0])
    assert b.status == Status.OK
    assert b.per_joint == pytest.approx([math.inf, 194.0, 140.0])
    assert b.fz_down == pytest.approx(140.0) and b.binding_joint == 2
    assert b.fz_eq3 == pytest.approx(100.0)
    # gravity alone over a limit: no number
    over = pl.vertical_force_bound([0.0, 90.0], [0.0, 0.3], [87.0, 87.0])
    assert over.status == Status.OVERLOAD and math.isnan(over.fz_down)
    # no joint sees the vertical force: unbounded, no number
    unb = pl.vertical_force_bound([0.0, 1.0], [0.0, 1e-12], [87.0, 87.0])
    assert unb.status == Status.UNBOUNDED and math.isnan(unb.fz_down)
    with pytest.raises(ParameterError, match="torque_limits"):
        pl.vertical_force_bound([0.0], [1.0], [0.0])


def independent_statics(robot, q):
    """g and J₃ of the Panda's grip from the kinematic tree (no RNE, no mj_jac): for hinge k
    with world axis z_k through a_k, g_k = −z_k·Σ_{b below k} (c_b − a_k) × m_b g⃗ and
    J_{3,k} = (z_k × (p − a_k))_z."""
    m = robot.model
    d = robot.make_data(q)
    gvec = m.opt.gravity
    p = d.site_xpos[m.site(robot.ee_site).id]
    g, j3 = [], []
    for jid in robot.joint_ids:
        z, a = d.xaxis[jid], d.xanchor[jid]
        root = m.jnt_bodyid[jid]
        below = [b for b in range(m.nbody) if _descends(m, b, root)]
        torque = sum(np.cross(d.xipos[b] - a, m.body_mass[b] * gvec) for b in below)
        g.append(-z @ torque)
        j3.append(np.cross(z, p - a)[2])
    return np.array(g), np.array(j3)


def _descends(m, b, root) -> bool:
    while b != 0:
        if b == root:
            return True
        b = int(m.body_parentid[b])
    return False


def test_panda_payload_matches_independent_statics(robot, rng):
    """F_z,max from MuJoCo (mj_rne, mj_jacSite) equals the one from independent statics, the
    third Jacobian row equals the symbolic CasADi Jacobian, at random configurations."""
    index = pl.PayloadIndex(robot)
    fk = robot.fk(jacobian=True)
    lo, hi = robot.joint_ranges[:, 0], robot.joint_ranges[:, 1]
    for _ in range(10):
        q = rng.uniform(lo, hi)
        pt = index.at(q)
        g, j3 = independent_statics(robot, q)
        assert pt.gravity == pytest.approx(g, rel=1e-9, abs=1e-9)
        assert pt.jacobian[2] == pytest.approx(j3, abs=1e-12)
        assert pt.jacobian == pytest.approx(np.array(fk(q)[2]), abs=1e-12)
        ref = pl.vertical_force_bound(g, j3, robot.torque_limits)
        assert pt.fz_down == pytest.approx(ref.fz_down, rel=1e-9)
        assert pt.fz_eq3 <= pt.fz_down + 1e-12
        J = pt.jacobian
        assert pt.manipulability == pytest.approx(math.sqrt(np.linalg.det(J @ J.T)), rel=1e-9)
    # joint 1 (vertical axis) never sees a vertical force; with the handle down neither does 7
    pt = index.at(robot.home)
    assert pt.jacobian[2, 0] == pytest.approx(0.0, abs=1e-12)
    assert pt.jacobian[2, 6] == pytest.approx(0.0, abs=1e-12)
    assert np.isinf(
        pl.vertical_force_bound(pt.gravity, pt.jacobian[2], robot.torque_limits).per_joint[[0, 6]]
    ).all()


# ----------------------------------------------------------------------------- IK
def test_ik_round_trips(arm, rng):
    """FK(q) → IK from a perturbed seed → FK again: back to the pose within tolerance, inside
    the limits, for random configurations away from the limits."""
    ik = pl.PoseIK(arm)
    lo, hi = np.asarray(arm.lower), np.asarray(arm.upper)
    margin = 0.1 * (hi - lo)
    for _ in range(25):
        q = rng.uniform(lo + margin, hi - margin)
        p, R = arm.site_pose(q)
        sol = ik.solve(p, R, seed=q + rng.normal(0.0, 0.2, arm.n))
        assert sol.converged, sol
        assert np.all(sol.q >= lo) and np.all(sol.q <= hi)
        p2, R2 = arm.site_pose(sol.q)
        assert np.linalg.norm(p2 - p) <= ik.options.position_tol
        assert np.linalg.norm(pl.rotation_log(R @ R2.T)) <= ik.options.rotation_tol


def test_ik_agrees_with_mink(arm, rng):
    """PoseIK and mink from the same seeds reach the same targets to 1e-4 m."""
    pytest.importorskip("mink")
    lm, mk = pl.PoseIK(arm), pl.MinkIK(arm)
    lo, hi = np.asarray(arm.lower), np.asarray(arm.upper)
    margin = 0.1 * (hi - lo)
    for _ in range(6):
        q = rng.uniform(lo + margin, hi - margin)
        p, R = arm.site_pose(q)
        seed = q + rng.normal(0.0, 0.1, arm.n)
        a, b = lm.solve(p, R, seed), mk.solve(p, R, seed)
        assert a.converged and a.position_error < 1e-4
        assert b.position_error < 1e-4 and b.rotation_error < 1e-3


def test_rotation_log_near_pi():
    for axis in (np.array([1.0, 0, 0]), np.array([0, 0.6, 0.8]), np.array([-0.48, 0.6, 0.64])):
        for th in (1e-9, 0.5, math.pi - 1e-3, math.pi):
            K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            R = np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K
            w = pl.rotation_log(R)
            assert np.linalg.norm(w) == pytest.approx(th, abs=1e-7)
            if th < math.pi:
                assert w == pytest.approx(th * axis, abs=1e-7)


def test_unreachable_points_are_flagged(arm):
    """A point 2 m away: beyond the reach bound, IK does not converge, and a map containing it
    gives it no number."""
    solver = pl.LayerSolver(arm)
    R = pl.orientation(arm, "down").rotation
    far = np.array([2.0, 0.0, 0.3])
    assert solver.beyond_reach(far, R)
    assert not solver.ik.solve(far, R).converged
    grid = WorkspaceGrid((0.4, 2.0, 3), (0.0, 0.0, 1), (0.3, 0.3, 1))
    m = pl.compute_map(arm, grid, "down", workers=1)
    assert m.status[-1, 0, 0] == Status.BEYOND_REACH
    assert math.isnan(m.fz_down[-1, 0, 0]) and math.isnan(m.fz_eq3[-1, 0, 0])
    assert m.status[0, 0, 0] == Status.OK and np.isfinite(m.fz_down[0, 0, 0])


def test_reach_bound_is_never_wrong(arm, rng):
    """Poses of random configurations always satisfy the bound (it may only be loose)."""
    a1, r, c = arm.reach_bound()
    lo, hi = np.asarray(arm.lower), np.asarray(arm.upper)
    for _ in range(200):
        p, R = arm.site_pose(rng.uniform(lo, hi))
        assert np.linalg.norm(p + R @ c - a1) <= r + 1e-12


# ----------------------------------------------------------------------------- maps
@pytest.fixture(scope="module")
def small_map(arm):
    grid = WorkspaceGrid((-0.8, 0.8, 9), (-0.8, 0.8, 9), (0.0, 0.6, 3))
    return pl.compute_map(arm, grid, "horizontal", workers=1)


def test_map_values_exist_exactly_where_the_status_says(small_map, arm):
    m = small_map
    has = (m.status == Status.OK) | (m.status == Status.AT_LIMIT)
    assert np.array_equal(has, np.isfinite(m.fz_down))
    assert np.array_equal(has, np.isfinite(m.fz_eq3))
    assert np.all(m.fz_eq3[has] <= m.fz_down[has] + 1e-9)
    assert np.any(m.status == Status.BEYOND_REACH) and np.any(m.status == Status.OK)
    # every stored configuration reproduces its grid point and orientation
    pts = m.grid.points()
    for idx in np.argwhere(has)[:15]:
        p, R = arm.site_pose(m.q[tuple(idx)])
        assert np.linalg.norm(p - pts[tuple(idx)]) <= 1e-5
        assert np.linalg.norm(pl.rotation_log(m.rotation @ R.T)) <= 1e-4
    lim = m.status == Status.AT_LIMIT
    qd = np.minimum(m.q - np.asarray(arm.lower), np.asarray(arm.upper) - m.q).min(axis=-1)
    assert np.all(qd[lim] <= 1e-3) and np.all(qd[m.status == Status.OK] > 1e-3)


def test_map_save_load_and_workers(small_map, arm, tmp_path):
    f = tmp_path / "m.npz"
    small_map.save(f)
    back = PayloadMap.load(f)
    assert back.grid == small_map.grid and back.orientation == "horizontal"
    assert np.array_equal(back.status, small_map.status)
    assert np.array_equal(back.fz_down, small_map.fz_down, equal_nan=True)
    par = pl.compute_map(arm, small_map.grid, "horizontal", workers=2)
    assert np.array_equal(par.status, small_map.status)
    assert np.array_equal(par.fz_down, small_map.fz_down, equal_nan=True)


# ----------------------------------------------------------------------------- placement
def synthetic_map(peak=(0.3, 0.2), value=100.0, slope=100.0, hole=None) -> PayloadMap:
    """A map without IK: P(x) = value − slope·‖(x, y) − peak‖ on a single layer at z = 0.3."""
    grid = WorkspaceGrid((-0.5, 0.5, 51), (-0.5, 0.5, 51), (0.3, 0.3, 1))
    pts = grid.points()
    v = value - slope * np.hypot(pts[..., 0] - peak[0], pts[..., 1] - peak[1])
    st = np.full(grid.shape, Status.OK, dtype=np.uint8)
    if hole is not None:
        st[hole] = Status.UNREACHABLE
        v = np.where(st == Status.OK, v, np.nan)
    nan = np.full(grid.shape, np.nan)
    return PayloadMap(
        grid,
        "down",
        np.eye(3),
        st,
        v,
        v.copy(),
        v.copy(),
        np.zeros(grid.shape, np.int8),
        np.full((*grid.shape, 7), np.nan),
        nan,
        nan,
        np.zeros(grid.shape, np.int32),
    )


def segment(length=0.2, n=21, center=(0.0, 0.0, 0.3)) -> np.ndarray:
    t = np.linspace(-length / 2, length / 2, n)
    return np.column_stack([center[0] + t, np.full(n, center[1]), np.full(n, center[2])])


def test_optimiser_finds_the_known_optimum():
    """P peaks at (0.3, 0.2) with slope 100 N/m: the best placement of a 0.2 m segment puts
    its centre on the peak (any ψ) with π = 100 − 100·0.1 = 90 N."""
    res = pl.optimise_placement(
        segment(),
        {"down": synthetic_map()},
        interpolation="linear",
        options=pl.SearchOptions(grid_step=0.05, popsize=15, maxiter=100),
    )
    b = res.best
    assert res.pi_opt == pytest.approx(90.0, abs=0.3)
    assert (b.dx, b.dy) == pytest.approx((0.3, 0.2), abs=0.01)
    assert res.beats_grid


def test_optimiser_beats_or_equals_the_brute_force_grid(arm):
    """On a real (small) Panda layer: the optimiser's π ≥ every placement of an independent,
    finer brute-force grid evaluated with the same objective."""
    grid = WorkspaceGrid((-0.8, 0.8, 17), (-0.8, 0.8, 17), (0.3, 0.3, 1))
    maps = {o: pl.compute_map(arm, grid, o, workers=1) for o in ("down", "up")}
    pts, _ = pl.figure_eight(24, width=0.2, height=0.1)
    opts = pl.SearchOptions(grid_step=0.1, grid_angle=math.radians(30), popsize=15, maxiter=80)
    res = pl.optimise_placement(pts, maps, options=opts)
    assert res.beats_grid and res.pi_opt is not None
    for o, r in res.per_orientation.items():
        obj = pl.PlacementObjective(pts, pl.IndexField(maps[o]), o)
        (xl, xh), (yl, yh), _ = r.bounds
        X, Y, S = np.meshgrid(
            np.arange(xl, xh, 0.07),
            np.arange(yl, yh, 0.07),
            np.radians(np.arange(-180, 180, 20)),
            indexing="ij",
        )
        brute = obj.scores(np.column_stack([X.ravel(), Y.ravel(), S.ravel()]))
        assert r.pi >= brute.max() - 1e-9
    # the answer is a real placement: re-computed by IK at every path point it is not worse
    # than 95 % of the map estimate (the estimate is conservative)
    best = res.best
    ev = pl.evaluate_path(
        arm,
        best.apply(pts, res.centroid),
        maps[best.orientation].rotation,
        pmap=maps[best.orientation],
    )
    assert ev.pi() is not None and ev.pi() >= 0.95 * res.pi_opt
    # runner-ups are distinct placed paths, best first
    vals = [v for _, v in res.runner_ups]
    assert vals == sorted(vals, reverse=True) and vals[0] <= res.pi_opt + 1e-9


def test_index_field_never_bridges_an_unreachable_corner():
    m = synthetic_map(hole=(slice(24, 27), slice(24, 27), 0))  # around (0, 0)
    f = pl.IndexField(m)
    v, ok = f(np.array([[0.0, 0.0, 0.3], [0.015, 0.035, 0.3], [0.3, 0.2, 0.3], [0.9, 0, 0.3]]))
    assert list(ok) == [False, False, True, False]
    assert v[2] == pytest.approx(100.0)
    lin = pl.IndexField(m, interpolation="linear")
    q = np.array([[0.31, 0.23, 0.3], [-0.27, 0.11, 0.3]])
    assert np.all(f(q)[0] <= lin(q)[0] + 1e-12)  # corner-min is conservative
    _, ok2 = f(np.array([[0.3, 0.2, 0.31]]))
    assert not ok2[0]
    res = pl.optimise_placement(
        segment(center=(0.0, 0.0, 0.3)),
        {"down": m},
        options=pl.SearchOptions(grid_step=0.1, popsize=10, maxiter=30),
    )
    assert res.pi_opt is not None  # the hole is avoided


# ----------------------------------------------------------------------------- files and CLI
def test_path_files_round_trip(tmp_path):
    pts, info = pl.figure_eight(40)
    assert pts.shape == (40, 3) and info["width_m"] == 0.30
    assert np.ptp(pts[:, 0]) == pytest.approx(0.30, abs=2e-3)
    assert np.ptp(pts[:, 1]) == pytest.approx(0.15, abs=2e-3)
    for ext in (".npy", ".csv"):
        f = tmp_path / f"p{ext}"
        pl.save_points(pts, f)
        assert pl.load_path_points(f) == pytest.approx(pts, abs=1e-12)
    assert pl.load_path_points(tmp_path / "p.csv", 25).shape == (25, 3)
    from rehabctl import paths

    demo = paths.figure_eight_demonstration(noise=0.0)
    path = paths.path_from_demonstration(demo.positions, demo.sample_period, closed=True)
    path.save(tmp_path / "p.json")
    loaded = pl.load_path_points(tmp_path / "p.json", 50)
    assert loaded.shape == (50, 3)
    assert np.ptp(loaded[:, 0]) == pytest.approx(0.30, abs=2e-3)
    (tmp_path / "p.xyz").write_text("1 2 3\n")
    with pytest.raises(ParameterError, match="extension"):
        pl.load_path_points(tmp_path / "p.xyz")
    with pytest.raises(ParameterError, match="shape"):
        pl.path_points(np.zeros((4, 2)))


def test_cli_map_and_optimise(tmp_path):
    runner = CliRunner()
    maps = tmp_path / "maps"
    r = runner.invoke(
        app,
        [
            "placement",
            "map",
            "--grid",
            "7",
            "7",
            "1",
            "--z",
            "0.3",
            "0.3",
            "-o",
            "down",
            "--workers",
            "1",
            "--out",
            str(maps),
        ],
    )
    assert r.exit_code == 0, r.output
    assert (maps / "map_down.npz").exists() and (maps / "map_slices.png").exists()
    pts, _ = pl.figure_eight(16, width=0.2, height=0.1)
    pl.save_points(pts, tmp_path / "p.csv")
    out = tmp_path / "opt"
    r = runner.invoke(
        app,
        ["placement", "optimise", str(tmp_path / "p.csv"), "--maps", str(maps), "--out", str(out)],
    )
    assert r.exit_code == 0, r.output
    data = json.loads((out / "placement.json").read_text())
    assert data["beats_grid"] is True and data["pi_opt"] > 0
    assert FsPath(out / "placement.png").stat().st_size > 10_000


def test_reproduction_on_a_tiny_configuration(tmp_path):
    """The experiment end to end on a tiny grid: claims with evidence, outputs written."""
    from dataclasses import replace

    from rehabctl.experiments import REGISTRY, cobot_placement, write

    assert REGISTRY["cobot-placement"] is cobot_placement
    cfg = replace(
        cobot_placement.default_config(),
        grid=((-0.8, 0.8, 7), (-0.8, 0.8, 7), (0.0, 0.6, 3)),
        layer_step=0.2,
        grid_step=0.2,
        grid_angle_deg=45.0,
        popsize=8,
        maxiter=15,
        audit_samples=5,
        audit_seeds=5,
        workers=1,
    )
    ticks = []
    res = cobot_placement.run(cfg, progress=ticks.append)
    assert len(ticks) == cobot_placement.n_trials(cfg)
    texts = " ".join(c.text for c in res.claims)
    assert "brute-force" in texts and "unreachable" in texts
    assert all(c.evidence for c in res.claims)
    assert res.metrics["consistency"]["value_status_mismatches"] == 0
    write(res, tmp_path / res.name)
    data = json.loads((tmp_path / res.name / "metrics.json").read_text())
    assert data["metrics"]["placement_payload"]["index"] == "payload"
    assert (tmp_path / res.name / "fig2_map_slices.png").exists()
    assert (tmp_path / res.name / "series" / "map_down.parquet").exists()


def test_mink_comparison_reports_both_setups():
    """The benchmark's comparison runs mink as its examples set it up and with a posture task,
    on the same targets as PoseIK, and reports limit respect, pose errors and times."""
    from rehabctl.bench.payload_maps import mink_comparison

    r = mink_comparison(samples=8)
    assert set(r["solvers"]) == {"poseik", "mink", "mink_posture"}
    for name, s in r["solvers"].items():
        assert s["limit_violations"] == 0 and s["min_limit_distance_rad"] >= 0.0, name
        assert s["ms_per_solve"] > 0 and s["iterations_mean"] >= 1
        if s["reached"]:
            assert s["position_error_max_reached_m"] <= r["reach_tol_m"]
    assert r["reached_only_by_mink"] == 0  # what the module doc states for 200 targets
    assert pl.MinkIK(pl.Arm.from_robot(panda())).posture_cost is None  # no competing task

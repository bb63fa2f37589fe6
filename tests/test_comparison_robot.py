"""The comparison study's robot table on a tiny configuration, and its claims failing.

Two methods (the proxy, VCAC γ = 1), both robot tasks, two seeds, 3 s trials. The claims'
thresholds are the full study's (docs/comparison.md). The broken variants are the study's
own robot loop with one thing deliberately wrong: a soft arm (joint tracking at ωₙ = 20
instead of 150 rad/s: it lags its reference by ~2ζv/ωₙ ≈ 1 cm at 0.1 m/s), an F/T reading
not rotated into the task frame (the sensor's axes taken for the world's: with the tool
pointing down, y and z flip), and a VCAC whose correction is bounded at 3 N (it saturates, a
regime change). Each must make the claim about that property fail.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pyarrow.parquet as pq
import pytest

from rehabctl.devices.mujoco_device import MujocoDevice
from rehabctl.errors import ParameterError
from rehabctl.experiments import comparison, write
from rehabctl.experiments.comparison import aggregate, claims, grid, robot
from rehabctl.experiments.comparison.config import BaselineConfig, default_config, tiny_config
from rehabctl.sim.arm import ArmGains

CFG = tiny_config(
    tasks=("ellipse", "figure8"),
    methods=("proxy", "vcac-1"),
    ellipse_duration=3.0,
    figure8_duration=3.0,
    robot=True,
)


@pytest.fixture(scope="module")
def study():
    return comparison.run(CFG)


def test_robot_trials_only_when_asked():
    keys = grid.trial_keys(CFG)
    rob = [k for k in keys if k.loop == "robot"]
    assert len(rob) == len(CFG.robot_tasks) * len(CFG.methods) * len(CFG.seeds)
    assert not any(k.loop == "robot" for k in grid.trial_keys(replace(CFG, robot=False)))
    assert default_config(robot=True).robot and not default_config().robot
    with pytest.raises(ParameterError, match="robot_tasks"):
        tiny_config(robot_tasks=("sphere",))


def test_outputs(study, tmp_path):
    report = write(study, tmp_path).read_text()
    assert "Robot in the loop: the UR10 tracking each method" in report
    csv = (tmp_path / "robot_table.csv").read_text().splitlines()
    assert len(csv) == 1 + len(CFG.methods)
    assert "ellipse.robot.tracking_error_rms_m.mean" in csv[0]
    cells = json.loads((tmp_path / "metrics.json").read_text())["metrics"]["cells"]
    c = cells["robot/figure8/proxy"]
    assert c["seeds"] == [0, 1] and c["key"]["loop"] == "robot"
    for stem in ("robot_split", "robot_tracking", "robot_trajectories_ellipse"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 10_000
    t = pq.read_table(tmp_path / "series" / "robot__ellipse__vcac-1.parquet")
    assert {"theta_1", "grip_1", "force_measured_1", "grip_deviation_m"} <= set(t.column_names)


def test_the_robot_adds_its_own_error_only(study):
    """The same operator data and controller: the method's reference deviates as in the
    virtual loop (within the claim's 10 %), the handle by at most that plus the tracking
    error, and the arm at ωₙ = 150 rad/s tracks to within millimetres."""
    cells = study.metrics["cells"]
    for t in CFG.robot_tasks:
        for m in CFG.methods:
            r = cells[f"robot/{t}/{m}"]["per_seed"]
            v = cells[f"{t}/{m}"]["per_seed"]
            assert max(r["tracking_error_max_m"]) < 5e-3
            for a, b, g, e in zip(
                r["deviation_rms_m"],
                v["deviation_rms_m"],
                r["grip_deviation_rms_m"],
                r["tracking_error_rms_m"],
                strict=True,
            ):
                assert abs(a - b) <= max(0.1 * b, 0.5e-3)
                assert g <= a + e + 1e-12  # Minkowski: ‖d_grip‖ ≤ ‖d_ref‖ + ‖p_g − θ‖


def test_robot_claims_are_made_with_sources(study):
    keys = {c.key: c for c in study.claims}
    assert list(keys) == [c.key for c in claims.claim_specs(CFG)]  # the 13 declared claims
    assert len(keys) == 13
    for k in ("generalizability_robot", "switching_robot", "robot_carries_over", "crossing_robot"):
        assert keys[k].source and keys[k].evidence and keys[k].evaluated
        assert study.seed_study[k].n == 2
    assert keys["robot_carries_over"].holds
    assert keys["crossing_robot"].holds


# ----------------------------------------------------------------------------- broken variants
def _cells(cfg) -> dict:
    keys = [k for k in grid.trial_keys(cfg) if k.loop == "robot"]
    return aggregate.aggregate([grid.run_trial(k, cfg) for k in keys])


ONE = replace(CFG, robot_tasks=("figure8",), seeds=(0,))


def test_handle_claim_fails_for_a_soft_arm(monkeypatch):
    cfg = replace(ONE, methods=("vcac-1",))
    assert claims.generalizability_robot(_cells(cfg), ["figure8"]).holds
    monkeypatch.setattr(robot, "ArmGains", lambda: ArmGains(omega_n=20.0))
    monkeypatch.setattr(robot, "_LOOPS", {})
    bad = claims.generalizability_robot(_cells(cfg), ["figure8"])
    assert not bad.holds and "handle max" in bad.evidence


def test_carry_over_claim_fails_for_an_unrotated_force_reading(monkeypatch, study):
    cfg = replace(ONE, methods=("proxy",))
    virtual = {k: v for k, v in study.metrics["cells"].items() if not k.startswith("robot/")}

    class Unrotated(MujocoDevice):  # the F/T force taken in the sensor's axes, not the task's
        def read(self):
            r = super().read()
            r.pose[:3, :3] = np.eye(3)
            return r

    seed0 = lambda cells: aggregate.seed_cells(cells, 0)  # noqa: E731 (as the robot cells)

    good = claims.robot_carries_over({**seed0(virtual), **_cells(cfg)}, cfg, ["figure8"])
    assert good.holds
    monkeypatch.setattr(robot, "MujocoDevice", Unrotated)
    monkeypatch.setattr(robot, "_LOOPS", {})
    bad = claims.robot_carries_over({**seed0(virtual), **_cells(cfg)}, cfg, ["figure8"])
    assert not bad.holds and "outside" in bad.evidence


def test_switching_claim_fails_for_a_saturating_vcac():
    cfg = replace(CFG, robot_tasks=("ellipse",), methods=("vcac-1",), seeds=(0,))
    assert claims.switching_robot(_cells(cfg), ["ellipse"]).holds
    bad_cfg = replace(cfg, baselines=BaselineConfig(max_correction=3.0))
    bad = claims.switching_robot(_cells(bad_cfg), ["ellipse"])
    assert not bad.holds and bad.figure > 0
    # the reason, not only the numbers: which regime flag changed
    assert "Fails: VCAC changes regime on ellipse: the force bound ‖u − τ‖ reached" in bad.evidence

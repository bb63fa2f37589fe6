"""The vcac-bimanual trials: the arms, the relative-pose constraint, the controller and the virtual trial's segments."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np

from ... import constraints
from ...control import LinearTransversal, VirtualConstraintController
from ...dynamics import MassDamper, VirtualBounds
from ...robots import human_arms
from ...robots.kinematics import forward_kinematics, frame_motion
from ...robots.models import Robot
from ...sim.bimanual import BimanualOperator
from ...sim.virtual import Trace, VirtualLoop
from .config import TABLE_I_DAMPING, TABLE_I_INERTIA, WRIST_FLEXION, BimanualConfig, _other


def exo_arms(cfg: BimanualConfig) -> Robot:
    """The human model's arms with the right wrist's flexion limit of the EXO-UL8.

    Args:
        cfg: The configuration (``wrist_flexion_lower_deg`` [deg]).

    Returns:
        The ``human_arms`` robot, recompiled with that lower limit.
    """
    base = human_arms(visual=False)
    spec = base.spec.copy() if hasattr(base.spec, "copy") else base.spec
    j = spec.joint(WRIST_FLEXION)
    lo = np.radians(cfg.wrist_flexion_lower_deg)
    j.range = [lo, j.range[1]]
    model = spec.compile()
    ranges = np.array(base.joint_ranges)
    ranges[base.joint_names.index(WRIST_FLEXION), 0] = lo
    ranges.setflags(write=False)
    return replace(base, model=model, spec=spec, joint_ranges=ranges)


def wrist_fk(robot: Robot, side: str, jacobian: bool = False):
    """Forward kinematics of a wrist in its arm's 7 joints (:func:`rehabctl.robots.forward_kinematics`).

    Args:
        robot: The two arms.
        side: ``"right"`` or ``"left"``.
        jacobian: Also return the 6×7 geometric Jacobian.

    Returns:
        The CasADi function ``q -> (p, R)`` (``(p, R, J)`` with ``jacobian``).
    """
    idx = robot.groups[side]
    joints = [int(robot.joint_ids[i]) for i in idx]
    return forward_kinematics(robot.model, f"{side}_wrist", joints, jacobian=jacobian)


def wrist_motion(robot: Robot, side: str):
    """(q, dq) -> (p, R, J, twist, bias) of a wrist: the constraint's closed-form derivatives.

    Args:
        robot: The two arms.
        side: ``"right"`` or ``"left"``.

    Returns:
        The CasADi function of :func:`rehabctl.robots.frame_motion` in that arm's 7 joints.
    """
    idx = robot.groups[side]
    joints = [int(robot.joint_ids[i]) for i in idx]
    return frame_motion(robot.model, f"{side}_wrist", joints)


def build(cfg: BimanualConfig):
    """The two Table I arms, the relative-pose constraint, the VCAC controller and the operator.

    Args:
        cfg: The configuration.

    Returns:
        (robot, constraint, controller, operator).
    """
    robot = exo_arms(cfg)
    fk_r, fk_l = wrist_motion(robot, "right"), wrist_motion(robot, "left")
    home = np.array(robot.home)
    con = constraints.RelativePose(fk_r, range(7), fk_l, range(7, 14), 14, home, chart=cfg.chart)
    bounds = VirtualBounds(robot.joint_ranges[:, 0], robot.joint_ranges[:, 1])
    dyn = MassDamper(np.tile(TABLE_I_INERTIA, 2), np.tile(TABLE_I_DAMPING, 2), bounds=bounds)
    gains = LinearTransversal.from_natural_frequency(cfg.omega_n, cfg.zeta, 6).gains
    ctrl = VirtualConstraintController(
        dyn,
        con,
        gains,
        0.0,
        cfg.inverse,
        integrator=cfg.integrator,
        max_correction=cfg.max_correction,
    )
    rest = []
    for fk, q in ((fk_r, home[:7]), (fk_l, home[7:])):
        p, R = fk(q, np.zeros(7))[:2]
        rest.append((np.array(p).ravel(), np.array(R)))
    op = BimanualOperator(
        wrist_fk(robot, "right", True), wrist_fk(robot, "left", True), rest[0], rest[1], cfg.task
    )
    return robot, con, ctrl, op


def concat(traces: list[Trace]) -> Trace:
    """Consecutive trace segments as one trace.

    Args:
        traces: The segments, in time order.

    Returns:
        The trace with every series concatenated; its final state is the last segment's.
    """
    keys = [k for k in Trace.__dataclass_fields__ if not k.startswith("final_")]
    return Trace(
        **{k: np.concatenate([getattr(t, k) for t in traces]) for k in keys},
        final_theta=traces[-1].final_theta,
        final_dtheta=traces[-1].final_dtheta,
    )


def run_virtual(
    cfg: BimanualConfig,
    robot: Robot,
    ctrl,
    con,
    op,
    inverse_ctrl=None,
    progress=None,
    loops: tuple[VirtualLoop, VirtualLoop | None] | None = None,
):
    """One trial in three segments: free, held (snapshot at t_on), released.

    Returns the trace, the snapshot parameters, and the γ = 1 segment re-run with
    ``inverse_ctrl`` (another controller, e.g. Moore–Penrose) from the same state, if given.
    ``loops``: the compiled loops of ``ctrl`` and ``inverse_ctrl`` if already built.

    Args:
        cfg: The configuration.
        robot: The two arms.
        ctrl: The controller.
        con: The relative-pose constraint.
        op: The operator.
        inverse_ctrl: A controller with the other inverse for the held segment's re-run, or
            None.
        progress: Called after each segment.
        loops: Prebuilt loops of ``ctrl`` and ``inverse_ctrl`` (default: built here).

    Returns:
        (trace, snapshot, re-run trace or None).
    """
    loop = loops[0] if loops else VirtualLoop(ctrl, op, cfg.dt)
    steps = round(cfg.duration / cfg.dt)
    noise = op.noise_sequence(steps, cfg.dt, cfg.seed)
    i_on, i_off = round(cfg.t_on / cfg.dt), round(cfg.t_off / cfg.dt)
    seg1 = loop.run(robot.home, cfg.t_on, 0.0, cfg.seed, noise=noise[:i_on])
    snapshot = con.snapshot(seg1.final_theta)
    ctrl.set_constraint_params(snapshot)
    if progress:
        progress("free motion")
    held = dict(dtheta0=seg1.final_dtheta, t0=cfg.t_on, noise=noise[i_on:i_off])
    seg2 = loop.run(seg1.final_theta, cfg.t_off - cfg.t_on, 1.0, cfg.seed, **held)
    if progress:
        progress("object held (γ = 1)")
    seg3 = loop.run(
        seg2.final_theta,
        cfg.duration - cfg.t_off,
        0.0,
        cfg.seed,
        dtheta0=seg2.final_dtheta,
        t0=cfg.t_off,
        noise=noise[i_off:],
    )
    other = None
    if inverse_ctrl is not None:
        inverse_ctrl.set_constraint_params(snapshot)
        loop_other = loops[1] if loops and loops[1] else VirtualLoop(inverse_ctrl, op, cfg.dt)
        other = loop_other.run(seg1.final_theta, cfg.t_off - cfg.t_on, 1.0, cfg.seed, **held)
        if progress:
            progress("held, Moore–Penrose")
    return concat([seg1, seg2, seg3]), snapshot, other


@functools.lru_cache(maxsize=2)
def _virtual_setup(cfg: BimanualConfig):
    """(robot, constraint, controller, operator, other-inverse controller, their two loops) of
    a configuration, built once per process (the seed only selects the noise: call with
    ``seed = 0``)."""
    robot, con, ctrl, op = build(cfg)
    ctrl_mp = build(replace(cfg, inverse=_other(cfg.inverse)))[2]
    loops = (VirtualLoop(ctrl, op, cfg.dt), VirtualLoop(ctrl_mp, op, cfg.dt))
    return robot, con, ctrl, op, ctrl_mp, loops

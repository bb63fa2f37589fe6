"""Paper 000 §III-B / §IV-B: two hands holding a rigid virtual object (Fig. 6–8, Table I).

Two anthropomorphic 7-joint arms (example-robot-data's human model, right wrist flexion
limited to −30° as on the EXO-UL8) with joint-space virtual dynamics from Table I. The operator
moves both hands freely (γ = 0) for 5 s, then the relative pose of the wrists is snapshot and
held (γ = 1, eq. 22 with the SO(3)-log chart) while the operator carries the object around for
25 s, then γ = 0 again and the hands let go. The virtual joints are bounded at the model's joint
limits (the physical limits of the exoskeleton), which is what makes the relative pose deviate
when the right wrist reaches its limit (paper Fig. 8).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .. import constraints
from ..control import LinearTransversal, VirtualConstraintController
from ..dynamics import MassDamper, VirtualBounds
from ..engine import Executor
from ..errors import ParameterError
from ..robots import human_arms
from ..robots.kinematics import forward_kinematics, frame_motion
from ..robots.models import Robot
from ..sim.bimanual import BimanualOperator, ObjectTask
from ..sim.virtual import Trace, VirtualLoop
from .results import (
    Claim,
    ClaimOverSeeds,
    ClaimSpec,
    ExperimentResult,
    Source,
    over_seeds,
    settle,
)
from .seeds import run_seeds

NAME = "vcac-bimanual"
WRIST_FLEXION = "right_wrist_Z"  # joint 6 of the right arm (flexion/extension)

#: Paper 000 Table I, per arm, joints 1…7: virtual inertia [kg·m²] and damping [N·m·s/rad]
TABLE_I_INERTIA = np.array([0.5, 0.5, 0.25, 0.25, 0.125, 0.05, 0.05])
TABLE_I_DAMPING = np.array([2.5, 2.0, 1.0, 1.0, 1.0, 2.0, 2.0])


@dataclass(frozen=True)
class BimanualConfig:
    duration: float = 35.0  # s
    t_on: float = 5.0  # γ: 0 → 1, snapshot (p₀, α₀)
    t_off: float = 30.0  # γ: 1 → 0
    dt: float = 1e-3
    omega_n: float = 10.0  # rad/s, transversal law on every row of h (not printed in the paper)
    zeta: float = 1.0
    max_correction: float = 100.0  # N·m, bound on ‖u − τ‖
    wrist_flexion_lower_deg: float = -30.0  # paper 000 §V-B
    chart: str = "log"
    inverse: str = "dynamic"
    # midpoint: the same claim metric as RK4 (max |h| away from limits 1.06e-7 vs 9.98e-8 on the
    # default trial, threshold 1e-6) at half the cost (1.3 vs 3.1 µs per step from C), so the
    # benchmarked step (`rehabctl bench`, relpose14-midpoint) is the one this reproduction runs.
    # ZOH is cheaper still (0.8 µs) but lets h drift to 1.8e-4.
    integrator: str = "midpoint"
    # claim bound on |h_i| during γ = 1 away from limits [m for the position rows, rad for the
    # orientation rows]: 100× the midpoint step's drift (1e-7), 20× below ZOH's (1.8e-4)
    h_tol: float = 1e-5
    seed: int = 0
    seeds: int = 10  # the claims are evaluated on seeds seed … seed + seeds − 1 (virtual)
    workers: int = 2  # processes for the seeds (when run without an executor)
    robot: bool = False  # exoskeleton in the loop (MuJoCo) instead of perfect tracking
    task: ObjectTask = field(default_factory=ObjectTask)


def default_config(seed: int | None = None, robot: bool = False) -> BimanualConfig:
    cfg = BimanualConfig()
    return replace(cfg, seed=cfg.seed if seed is None else seed, robot=robot)


def n_trials(cfg: BimanualConfig) -> int:
    """Progress ticks: free / held / Moore–Penrose (virtual); free / held / released /
    inverse comparison (exoskeleton); then one per seed of the seed study (the main seed's
    claims are reused when the run is virtual)."""
    seeds = max(cfg.seeds, 1)
    return (4 + seeds) if cfg.robot else (3 + seeds - 1)


def exo_arms(cfg: BimanualConfig) -> Robot:
    """The human model's arms with the right wrist's flexion limit of the EXO-UL8."""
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
    idx = robot.groups[side]
    joints = [int(robot.joint_ids[i]) for i in idx]
    return forward_kinematics(robot.model, f"{side}_wrist", joints, jacobian=jacobian)


def wrist_motion(robot: Robot, side: str):
    """(q, dq) -> (p, R, J, twist, bias) of a wrist: the constraint's closed-form derivatives."""
    idx = robot.groups[side]
    joints = [int(robot.joint_ids[i]) for i in idx]
    return frame_motion(robot.model, f"{side}_wrist", joints)


def build(cfg: BimanualConfig):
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


# ----------------------------------------------------------------------------- analysis
def at_limit_mask(robot: Robot, theta: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """(steps, 14) True where a virtual joint sits on its bound."""
    lo, hi = robot.joint_ranges[:, 0], robot.joint_ranges[:, 1]
    return (np.abs(theta - lo) <= tol) | (np.abs(theta - hi) <= tol)


def intervals(mask: np.ndarray, merge_gap: int = 0) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True in ``mask``; runs separated by at most
    ``merge_gap`` samples are merged (a joint chattering on its limit is one contact)."""
    edges = np.diff(np.r_[0, mask.astype(int), 0])
    runs = list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))
    merged: list[tuple[int, int]] = []
    for a, b in runs:
        if merged and a - merged[-1][1] <= merge_gap:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return merged


def closed_form_h(
    e0: np.ndarray, de0: np.ndarray, k1: float, k2: float, t: np.ndarray
) -> np.ndarray:
    """Solution of ë = −k₁e − k₂ė per row, from (e0, de0) at t = 0 (critically damped or not)."""
    # e^{At}, A = [[0, 1], [−k₁, −k₂]], in closed form (Putzer): with σ = −k₂/2 and
    # q = √(σ² − k₁) (imaginary when underdamped), e^{At} = e^{σt}[(cosh qt − σ sinh(qt)/q) I +
    # sinh(qt)/q A]; sinh(qt)/q → t as q → 0 (critical damping, the default). A per-sample
    # scipy.linalg.expm costs 1000× more here.
    t = np.asarray(t, dtype=float)[:, None]
    sigma = -0.5 * k2
    q = np.sqrt(complex(sigma * sigma - k1))
    if abs(q) * max(float(np.max(t, initial=0.0)), 1.0) < 1e-9:
        shq, chq = t, np.ones_like(t)
    else:
        shq, chq = (np.sinh(q * t) / q).real, np.cosh(q * t).real
    decay = np.exp(sigma * t)
    return decay * ((chq - sigma * shq) * e0 + shq * de0)


#: a recovery window ends when the predicted decay stays below this share of ``h_tol``: 1e-7,
#: the midpoint step's own drift level
RECOVERY_END = 0.01


def recovery_windows(tr: Trace, starts: list[int], stops: list[int], cfg: BimanualConfig, k1, k2):
    """After each event (the switch to γ = 1, the end of a limit contact) the transversal error
    must decay as the linear error system predicts (eq. 17–19). A window lasts until that
    prediction stays below :data:`RECOVERY_END` × ``h_tol`` for good (the integrator's level,
    so the boundary does not decide the rigid-object claim); the comparison with the
    prediction runs until the window ends or the next limit contact starts (``stops``).

    Returns [(i0, i1, max |h − prediction|, scale)], scale = max_i max(|e0_i|, |ė0_i|/ωₙ) the
    size of the deviation the window starts from (ωₙ = √k₁)."""
    out = []
    horizon = np.arange(round(6.0 / cfg.dt)) * cfg.dt
    wn = math.sqrt(k1)
    for i0 in starts:
        e0, de0 = tr.h[i0], tr.hdot[i0]
        coarse = np.max(np.abs(closed_form_h(e0, de0, k1, k2, horizon[::10])), axis=1)
        above = np.flatnonzero(coarse >= RECOVERY_END * cfg.h_tol)
        i1 = min(i0 + (above[-1] + 1) * 10 if len(above) else i0, len(tr.t))
        i_cmp = min([i1, *[b for b in stops if b > i0]])
        pred = closed_form_h(e0, de0, k1, k2, tr.t[i0:i_cmp] - tr.t[i0])
        err = float(np.max(np.abs(tr.h[i0:i_cmp] - pred))) if i_cmp > i0 else 0.0
        scale = float(max(np.max(np.abs(e0)), np.max(np.abs(de0)) / wn))
        out.append((i0, i1, err, scale))
    return out


def tangent_work(
    ctrl, tr: Trace, mask: np.ndarray, dt: float, stride: int = 5
) -> tuple[float, float, float]:
    """(∫ (u−τ)ᵀ P θ̇ dt, ∫ τᵀ P θ̇ dt, max ‖Jθ̇‖/(‖J‖‖θ̇‖)) over ``mask``, P = I − J⁺J the
    projector on the tangent space of Ω: the work the constraint forces and the operator do on
    motion along Ω [J], sampled every ``stride`` steps (×stride in the sum)."""
    import casadi as ca

    con = ctrl.constraint.with_params(ctrl.constraint_params)
    idx = np.flatnonzero(mask)[::stride]
    if len(idx) == 0:
        return 0.0, 0.0, 0.0
    th = ca.SX.sym("theta", con.n)
    fJ = ca.Function("J", [th], [ca.jacobian(con.expression(th, ca.DM(con.params)), th)]).map(
        len(idx)
    )
    Js = np.array(fJ(tr.theta[idx].T)).reshape(con.k, len(idx), con.n).transpose(1, 0, 2)
    v = tr.dtheta[idx]
    Jv = np.einsum("skn,sn->sk", Js, v)
    v_t = v - np.einsum("snk,sk->sn", np.linalg.pinv(Js), Jv)  # P θ̇ (batched pseudo-inverse)
    work = float(np.einsum("sn,sn->", tr.u[idx] - tr.tau[idx], v_t)) * dt * stride
    operator = float(np.einsum("sn,sn->", tr.tau[idx], v_t)) * dt * stride
    nv = np.linalg.norm(v, axis=1)
    moving = nv > 1e-9
    rel = 0.0
    if moving.any():
        nJ = np.linalg.norm(Js[moving], ord=2, axis=(1, 2))
        rel = float(np.max(np.linalg.norm(Jv[moving], axis=1) / (nJ * nv[moving])))
    return work, operator, rel


def correction_work(tr: Trace, dt: float) -> float:
    """∫ θ̇ᵀ(u − τ) dt: the energy the constraint forces put into the virtual system [J]."""
    return float(np.sum(np.einsum("ij,ij->i", tr.dtheta, tr.u - tr.tau)) * dt)


def hand_positions(robot: Robot, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    fr, fl = wrist_fk(robot, "right"), wrist_fk(robot, "left")
    fr_map, fl_map = fr.map(theta.shape[0]), fl.map(theta.shape[0])
    pr = np.array(fr_map(theta[:, :7].T)[0]).T
    pl = np.array(fl_map(theta[:, 7:].T)[0]).T
    return pr, pl


def intended_separation(op: BimanualOperator, t: np.ndarray) -> np.ndarray:
    """p*_l(t) − p*_r(t): the operator's intended left-minus-right hand position [m]."""
    import casadi as ca

    ts = ca.SX.sym("t")
    f = ca.Function("sep", [ts], [op.intent(ts, "left")[0] - op.intent(ts, "right")[0]])
    return np.array(f.map(len(t))(np.asarray(t, dtype=float)[None, :])).T


def path_length(p: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def _contact_joints(robot: Robot, theta: np.ndarray, contacts) -> list[list[str]]:
    """The joints on a bound in each contact interval (a, b)."""
    at = at_limit_mask(robot, theta)
    return [
        sorted(robot.joint_names[j] for j in np.flatnonzero(at[a:b].any(axis=0)))
        for a, b in contacts
    ]


def analyse(
    cfg: BimanualConfig,
    robot: Robot,
    ctrl,
    tr: Trace,
    mp: Trace | None,
    mp_ctrl=None,
    op: BimanualOperator | None = None,
) -> dict:
    """The metrics of one trial (``tr``: free, held, released) and, if given, the held segment
    re-run with another inverse (``mp`` with ``mp_ctrl``); ``op`` gives the operator's intent
    (for the release claim)."""
    k1, k2 = ctrl.gains[0]
    held = (tr.t >= cfg.t_on) & (tr.t < cfg.t_off)
    lim = at_limit_mask(robot, tr.theta).any(axis=1) & held
    contacts = intervals(lim, merge_gap=round(0.05 / cfg.dt))
    i_on = int(np.argmax(held))
    starts = [i_on] + [b for _, b in contacts if b < len(tr.t) and held[b]]
    windows = recovery_windows(tr, starts, [a for a, _ in contacts], cfg, k1, k2)
    lim = np.zeros_like(lim)
    for a, b in contacts:  # a contact includes the short gaps of a joint chattering on its limit
        lim[a:b] = True
    recovering = np.zeros_like(lim)
    for i0, i1, *_ in windows:
        recovering[i0:i1] = True
    recovering &= ~lim & held
    excused = lim | recovering
    free = held & ~excused
    habs = np.abs(tr.h)
    pos, rot = slice(0, 3), slice(3, 6)
    joint_names = sorted(
        {
            robot.joint_names[j]
            for j in np.flatnonzero(at_limit_mask(robot, tr.theta)[held].any(axis=0))
        }
    )
    pr, pl = hand_positions(robot, tr.theta)
    mid = 0.5 * (pr + pl)
    after = tr.t >= cfg.t_off + 2.0
    # the tangent space: rank J at the snapshot; velocities away from limits lie in null(J)
    J = ctrl.constraint.with_params(ctrl.constraint_params).jacobian(tr.theta[i_on])
    sv_J = np.linalg.svd(J, compute_uv=False)
    w_own, w_op, rel_v = tangent_work(ctrl, tr, free, cfg.dt)
    n_held = max(int(held.sum()), 1)

    def peak(mask, rows=slice(None)):
        return float(habs[mask][:, rows].max()) if mask.any() else None

    # after the release: growth of the distance between the hands (rotation-invariant: a
    # rigidly held object that turns changes the world-frame difference, not the distance)
    rel_change = intended = None
    if after.any():
        dist = np.linalg.norm(pl - pr, axis=1)
        rel_change = float(np.mean(dist[after]) - dist[i_on])
        if op is not None:
            want = np.linalg.norm(intended_separation(op, tr.t[after]), axis=1)
            want0 = float(np.linalg.norm(intended_separation(op, tr.t[i_on : i_on + 1])[0]))
            intended = float(np.mean(want) - want0)
    recov_rel = max((e / max(sc, cfg.h_tol) for *_, e, sc in windows), default=0.0)
    metrics = {
        "held_window_s": [cfg.t_on, cfg.t_off],
        "max_abs_h_away_from_limits": peak(free),
        "max_abs_h_position_away_from_limits_m": peak(free, pos),
        "max_abs_h_orientation_away_from_limits_rad": peak(free, rot),
        "rms_h_away_from_limits": float(np.sqrt(np.mean(habs[free] ** 2))) if free.any() else None,
        "max_abs_h_with_limit_contact": peak(lim) or 0.0,
        "rms_h_with_limit_contact": float(np.sqrt(np.mean(habs[lim] ** 2))) if lim.any() else 0.0,
        "max_abs_h_while_recovering": peak(recovering) or 0.0,
        "max_abs_h_whole_window": float(habs[held].max()),
        "limit_contacts_s": [[float(tr.t[a]), float(tr.t[b - 1])] for a, b in contacts],
        "limit_contact_joints": _contact_joints(robot, tr.theta, contacts),
        "joints_at_limit": joint_names,
        "recovery_windows_s": [
            [float(tr.t[a]), float(tr.t[min(b, len(tr.t) - 1)])] for a, b, *_ in windows
        ],
        "recovery_max_error_vs_closed_form": max((e for *_, e, _ in windows), default=0.0),
        "recovery_max_relative_error_vs_closed_form": recov_rel,
        "fraction_of_window_excused": float(excused[held].mean()),
        "fraction_of_window_at_limits": float(lim[held].sum() / n_held),
        "fraction_of_window_recovering": float(recovering[held].sum() / n_held),
        "right_hand_travel_m": path_length(pr[held]),
        "left_hand_travel_m": path_length(pl[held]),
        "object_travel_m": path_length(mid[held]),
        "object_max_displacement_m": float(np.max(np.linalg.norm(mid[held] - mid[i_on], axis=1))),
        "tangent_space_dimension": int(14 - np.sum(sv_J > 1e-9 * sv_J[0])),
        "max_relative_transversal_velocity_away_from_limits": rel_v,
        "hand_distance_growth_after_release_m": rel_change,
        "intended_hand_distance_growth_after_release_m": intended,
        "correction_work_held_window_J": correction_work(_slice(tr, held), cfg.dt),
        "operator_tangent_work_J": w_op,
        "tangent_work_dynamic_J": w_own if ctrl.inverse == "dynamic" else None,
        "tangent_work_moore_penrose_J": w_own if ctrl.inverse == "moore-penrose" else None,
        "max_abs_h_other_inverse_away_from_limits": None,
        "transversal_operator_force_rms": float(
            np.sqrt(np.mean(np.sum(tr.transversal_force[held] ** 2, axis=1)))
        ),
    }
    if mp is not None:
        lim_mp = at_limit_mask(robot, mp.theta).any(axis=1)
        # after the switch transient (2 s, or 40 % of a shorter window)
        settled = mp.t > cfg.t_on + min(2.0, 0.4 * (cfg.t_off - cfg.t_on))
        w_other, w_op_other, _ = tangent_work(mp_ctrl, mp, ~lim_mp & settled, cfg.dt)
        key = (
            "tangent_work_moore_penrose_J"
            if mp_ctrl.inverse == "moore-penrose"
            else "tangent_work_dynamic_J"
        )
        metrics[key] = w_other
        metrics["operator_tangent_work_other_inverse_J"] = w_op_other
        away = ~lim_mp & settled
        metrics["max_abs_h_other_inverse_away_from_limits"] = (
            float(np.abs(mp.h[away]).max()) if away.any() else None
        )
    return metrics


def evaluate(
    cfg: BimanualConfig, robot: Robot, ctrl, tr: Trace, mp=None, mp_ctrl=None, op=None
) -> tuple[dict, list[Claim]]:
    """(metrics, claims) of given trial data — apart from running the trials, so the claims
    can be evaluated on any trial (the tests feed trials of deliberately broken controllers)."""
    metrics = analyse(cfg, robot, ctrl, tr, mp, mp_ctrl, op)
    return metrics, claims(cfg, metrics)


def _slice(tr: Trace, mask: np.ndarray) -> Trace:
    keys = [k for k in Trace.__dataclass_fields__ if not k.startswith("final_")]
    return Trace(**{k: getattr(tr, k)[mask] for k in keys})


# ----------------------------------------------------------------------------- figures
LABELS = ("x [mm]", "y [mm]", "z [mm]", "α₁ [deg]", "α₂ [deg]", "α₃ [deg]")
SCALE = np.array([1e3, 1e3, 1e3, *([np.degrees(1.0)] * 3)])


def relative_coordinates(con, snapshot, theta: np.ndarray) -> np.ndarray:
    """h of eq. (22) w.r.t. the snapshot at every row of θ (also while γ = 0)."""
    import casadi as ca

    th = ca.SX.sym("theta", con.n)
    f = ca.Function("h", [th], [con.expression(th, ca.DM(snapshot))]).map(theta.shape[0])
    return np.array(f(theta.T)).T


def shade(ax, cfg: BimanualConfig, t_end: float, contacts_s=()):
    ax.axvspan(0, cfg.t_on, color="0.88", zorder=0)
    ax.axvspan(cfg.t_off, t_end, color="0.88", zorder=0)
    for a, b in contacts_s:
        ax.axvspan(a, b, color="#f4b6b6", zorder=0)


def figure7(cfg, tr: Trace, rel: np.ndarray, metrics: dict):
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for i, ax in enumerate(axes.T.ravel()):
        shade(ax, cfg, tr.t[-1], metrics["limit_contacts_s"])
        ax.plot(tr.t, rel[:, i] * SCALE[i], color="C0", lw=1.0, label="virtual state")
        ax.axhline(0.0, color="red", ls="--", lw=0.8, label="constraint (snapshot)")
        ax.set_ylabel(LABELS[i])
        tw = ax.twinx()
        tw.plot(tr.t, tr.transversal_force[:, i], color="orange", lw=0.5, alpha=0.7)
        tw.set_ylabel("N(x)τ [N·m]" if i >= 3 else "N(x)τ [N]", color="orange", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    handles, _ = axes[0, 0].get_legend_handles_labels()
    handles += [
        Line2D([], [], color="orange", lw=1, label="transversal operator force N(x)τ [N or N·m]"),
        Patch(color="0.88", label="γ = 0 (hands free)"),
        Patch(color="#f4b6b6", label="a virtual joint at its limit"),
    ]
    fig.suptitle("Relative pose of the hands w.r.t. the snapshot (cf. paper 000 Fig. 7)")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8)
    return fig


def figure8(cfg, robot: Robot, tr: Trace, rel: np.ndarray, metrics: dict):
    """Z and α₂ of the relative pose with every joint that reaches a limit while held, each
    contact band labelled with its joints (the title names the joints of all contacts)."""
    names = metrics.get("joints_at_limit") or [WRIST_FLEXION]
    fig, axes = plt.subplots(2 + len(names), 1, figsize=(9, 4.4 + 1.9 * len(names)), sharex=True)
    for ax in axes:
        shade(ax, cfg, tr.t[-1], metrics["limit_contacts_s"])
        ax.grid(alpha=0.3)
    axes[0].plot(tr.t, rel[:, 2] * 1e3, color="C0")
    axes[0].set_ylabel("z [mm]")
    axes[1].plot(tr.t, np.degrees(rel[:, 4]), color="C0")
    axes[1].set_ylabel("α₂ [deg]")
    lo_y, hi_y = axes[0].get_ylim()
    for k, ((a, b), js) in enumerate(
        zip(metrics["limit_contacts_s"], metrics.get("limit_contact_joints", []), strict=False)
    ):
        y = hi_y - (0.08 + 0.14 * (k % 3)) * (hi_y - lo_y)  # staggered: contacts can be close
        axes[0].annotate(
            " / ".join(_short(j) for j in js),
            (0.5 * (a + b), y),
            ha="center",
            va="center",
            fontsize=6,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "#d88", "alpha": 0.9},
        )
    lo, hi = robot.joint_ranges[:, 0], robot.joint_ranges[:, 1]
    for ax, name in zip(axes[2:], names, strict=True):
        j = robot.joint_names.index(name)
        ax.plot(tr.t, np.degrees(tr.theta[:, j]), color="green", label=name)
        ax.axhline(np.degrees(lo[j]), color="k", ls="--", lw=0.8, label="joint limits")
        ax.axhline(np.degrees(hi[j]), color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"{_short(name)} [deg]")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    handles = [
        Patch(color="0.88", label="γ = 0"),
        Patch(color="#f4b6b6", label="a joint at its limit (labelled above)"),
    ]
    fig.suptitle(
        f"Deviations occur while a joint sits at its limit ({', '.join(names)}) "
        "(cf. paper 000 Fig. 8)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8)
    return fig


def _short(joint: str) -> str:
    """'right_wrist_Z' → 'right wrist Z'."""
    return joint.replace("_", " ")


def arm_points(robot: Robot, theta: np.ndarray) -> dict[str, np.ndarray]:
    d = mujoco.MjData(robot.model)
    d.qpos[:] = robot.qpos(theta)
    mujoco.mj_kinematics(robot.model, d)
    out = {}
    for side in ("right", "left"):
        pts = [d.body(f"{side}_{b}").xpos.copy() for b in ("upperarm", "lowerarm", "hand")]
        com = d.body(f"{side}_hand").xipos
        pts.append(pts[-1] + 2.0 * (com - pts[-1]))  # ≈ fingertips: twice the hand's COM offset
        out[side] = np.array(pts)
    return out


def figure6(cfg, robot: Robot, tr: Trace):
    times = [cfg.t_on - 0.5, cfg.t_on + 8.0, cfg.t_on + 17.0, cfg.t_off + 4.0]
    fig = plt.figure(figsize=(13, 3.8))
    for k, t in enumerate(times):
        i = min(int(np.searchsorted(tr.t, t)), len(tr.t) - 1)
        ax = fig.add_subplot(1, 4, k + 1, projection="3d")
        pts = arm_points(robot, tr.theta[i])
        for side, col in (("right", "C3"), ("left", "C0")):
            p = pts[side]
            ax.plot(p[:, 0], p[:, 1], p[:, 2], "-o", color=col, ms=3, lw=2)
        held = cfg.t_on <= tr.t[i] < cfg.t_off
        a, b = pts["right"][2], pts["left"][2]
        if held:
            ax.plot(*np.stack([a, b]).T, color="goldenrod", lw=6, alpha=0.6)
        shoulders = np.stack([pts["right"][0], pts["left"][0]])
        ax.plot(*shoulders.T, color="0.3", lw=3)
        ax.set_title(f"({k + 1}) t = {tr.t[i]:.1f} s, γ = {tr.gamma[i]:g}", fontsize=9)
        ax.set_xlim(-0.1, 0.7)
        ax.set_ylim(-0.45, 0.45)
        ax.set_zlim(0.8, 1.5)
        ax.view_init(elev=18, azim=-65)
        ax.set_box_aspect((0.8, 0.9, 0.7))
        ax.tick_params(labelsize=6)
        ax.set_xlabel("x [m]", fontsize=7)
        ax.set_ylabel("y [m]", fontsize=7)
        ax.set_zlabel("z [m]", fontsize=7)
    fig.suptitle(
        "Keyframes (cf. paper 000 Fig. 6): hands free (1), holding the virtual object "
        "(2–3, gold), released (4); red: right arm, blue: left arm"
    )
    return fig


def _add_object(scene, a: np.ndarray, b: np.ndarray, radius: float = 0.025) -> None:
    """A gold capsule from hand a to hand b, added to a MuJoCo scene (the virtual object is a
    constraint, not a body of the model, so it is drawn as a decoration)."""
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    rgba = np.array([0.85, 0.65, 0.13, 0.9], dtype=np.float32)
    mujoco.mjv_initGeom(
        g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
    )
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, np.asarray(a), np.asarray(b))
    scene.ngeom += 1


def render_keyframes(cfg, robot_visual: Robot, tr: Trace) -> tuple[object | None, str]:
    """MuJoCo offscreen renders of the keyframes, or (None, reason) where no GL is available."""
    times = [cfg.t_on - 0.5, cfg.t_on + 8.0, cfg.t_on + 17.0, cfg.t_off + 4.0]
    try:
        renderer = mujoco.Renderer(robot_visual.model, 360, 320)
    except Exception as exc:  # no OpenGL context (headless without EGL/OSMesa)
        return (
            None,
            f"MuJoCo offscreen rendering unavailable ({type(exc).__name__}: {exc}); set MUJOCO_GL=egl",
        )
    d = mujoco.MjData(robot_visual.model)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.3, 0.0, 1.15)
    cam.distance, cam.azimuth, cam.elevation = 1.5, 150.0, -20.0
    robot_visual.model.vis.headlight.ambient[:] = 0.45
    robot_visual.model.vis.headlight.diffuse[:] = 0.6
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.6))
    for ax, t in zip(axes, times, strict=True):
        i = min(int(np.searchsorted(tr.t, t)), len(tr.t) - 1)
        d.qpos[:] = robot_visual.qpos(tr.theta[i])
        mujoco.mj_forward(robot_visual.model, d)
        renderer.update_scene(d, camera=cam)
        if tr.gamma[i] > 0:  # held: draw the virtual object between the hands
            _add_object(renderer.scene, d.body("right_hand").xpos, d.body("left_hand").xpos)
        ax.imshow(renderer.render())
        ax.set_title(f"t = {tr.t[i]:.1f} s, γ = {tr.gamma[i]:g}", fontsize=9)
        ax.axis("off")
    renderer.close()
    fig.suptitle("MuJoCo renders of the keyframes; gold: the held virtual object")
    fig.tight_layout()
    return fig, ""


# ----------------------------------------------------------------------------- the experiment
def run(
    cfg: BimanualConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> ExperimentResult:
    """The virtual trial (perfect tracking), its claims, and the claims on ``cfg.seeds``
    seeds (one task per seed on ``executor``, default ``cfg.workers`` local processes;
    finished seeds kept in the folder ``checkpoint``). The trial itself is one run whose
    segments start where the previous one ended (no sweep): it runs in this process. The
    exoskeleton-in-the-loop variant is :func:`.vcac_bimanual_exo.run`."""
    cfg = cfg or BimanualConfig()
    if cfg.robot:
        raise ParameterError(
            "vcac_bimanual.run is the virtual variant; run the exoskeleton in the loop with "
            "rehabctl.experiments.vcac_bimanual_exo.run"
        )
    robot, con, ctrl, op = build(cfg)
    ctrl_mp = build(replace(cfg, inverse=_other(cfg.inverse)))[2]
    tr, snapshot, mp = run_virtual(
        cfg, robot, ctrl, con, op, inverse_ctrl=ctrl_mp, progress=progress
    )
    metrics, out_claims = evaluate(cfg, robot, ctrl, tr, mp, ctrl_mp, op)
    res = result(cfg, robot, con, op, tr, snapshot, metrics, out_claims, mode="virtual")
    res.seed_study, res.seed_note = seed_study(cfg, out_claims, progress, executor, checkpoint)
    return res


def result(
    cfg,
    robot,
    con,
    op,
    tr,
    snapshot,
    metrics,
    claims_: list[Claim],
    mode: str,
    extra_series=None,
    notes=(),
    declared: tuple[ClaimSpec, ...] | None = None,
) -> ExperimentResult:
    """The :class:`ExperimentResult` of one trial (figures, series, notes) with its claims,
    settled against ``declared`` (default :data:`CLAIMS`)."""
    rel = relative_coordinates(con, snapshot, tr.theta)
    figures = {
        "fig6_keyframes": figure6(cfg, robot, tr),
        "fig7_relative_pose": figure7(cfg, tr, rel, metrics),
        "fig8_joint_limit": figure8(cfg, robot, tr, rel, metrics),
    }
    captions = {
        "fig6_keyframes": "Stick figures of both arms at four keyframes; the held virtual object in gold.",
        "fig7_relative_pose": "The six coordinates of eq. (22) relative to the snapshot; gray: γ = 0; "
        "pale red: a virtual joint at its limit; orange: transversal operator force.",
        "fig8_joint_limit": "Z and α₂ of the relative pose and the right wrist flexion angle.",
    }
    render_notes = []
    visual = replace(human_arms(visual=True))
    render, why = render_keyframes(cfg, visual, tr)
    if render is not None:
        figures["fig6_render"] = render
        captions["fig6_render"] = "MuJoCo offscreen renders of the same keyframes."
    else:
        render_notes.append(why)
    series_cols = tr.columns()
    for i, lab in enumerate(("x", "y", "z", "a1", "a2", "a3")):
        series_cols[f"rel_{lab}"] = rel[:, i]
    if extra_series:
        series_cols.update(extra_series)
    return ExperimentResult(
        name=NAME,
        title="VCAC bimanual virtual rigid object (paper 000, Fig. 6–8, Table I)"
        + (", exoskeleton in the loop" if mode == "exo" else ""),
        summary=(
            f"Two 7-joint arms (example-robot-data human model; right wrist flexion ≥ "
            f"{cfg.wrist_flexion_lower_deg:g}°), joint-space mass–dampers from Table I, the relative "
            f"wrist pose held by eq. (12) with the {cfg.chart} chart, inverse '{cfg.inverse}', "
            f"ωₙ = {cfg.omega_n} rad/s, {cfg.integrator} step at {1 / cfg.dt:g} Hz. γ = 0 until {cfg.t_on:g} s, 1 until {cfg.t_off:g} s, then "
            f"0; virtual joint bounds at the model's limits. Mode: {mode}."
        ),
        parameters={
            "config": asdict(cfg),
            "operator_model": op.describe(),
            "mode": mode,
            "robot": robot.summary(),
            "snapshot": np.asarray(snapshot).tolist(),
        },
        metrics=metrics,
        claims=list(claims_),
        figures=figures,
        captions=captions,
        series={"trial": series_cols},
        notes=[
            "The transversal gains are not printed in the paper; ωₙ = 10 rad/s, ζ = 1 on all six rows are ours.",
            "The tray's pitch amplitude (46°) is part of the task design: it exceeds what the right "
            "wrist's −30° flexion limit allows, reproducing the limit contacts of the paper's Fig. 8.",
            "Away from limits means: outside limit contacts and outside the recovery windows after the "
            "switch and after each contact, during which h must follow the closed-form decay of the "
            "linear error system (the error against it is reported).",
            *render_notes,
            *notes,
        ],
        declared=declared or CLAIMS,
    )


#: the recovery after a contact must follow eq. (17)'s closed form to this fraction of the
#: deviation it starts from: the midpoint step's global error is O((ωₙΔt)²) = 1e-4 of it
RECOVERY_REL_TOL = 1e-3
#: ‖Jθ̇‖/(‖J‖‖θ̇‖) away from limits: the share of the joint motion that leaves the manifold
TRANSVERSAL_VELOCITY_TOL = 1e-4
#: the hands must travel this far while held for the rigid-object claim to mean anything [m]
MIN_TRAVEL_M = 0.1
#: after the release the relative hand position must change by this share of the intent's
RELEASE_SHARE = 0.5
#: own check: |work of the constraint forces along Ω| with the dynamic inverse [J] …
WORKLESS_J = 1e-3
#: … and, with Moore–Penrose, at least this share of the operator's work along Ω
MP_WORK_SHARE = 0.01


#: the experiment's claims, declared up front: every report lists each of them, evaluated or
#: "not evaluated (why)"
CLAIMS = (
    ClaimSpec(
        "object_rigid",
        Source.paper("000", "§IV-B, Fig. 7"),
        "γ = 1 holds the virtual object rigid while it moves (away from joint-limit contacts)",
        "m or rad",
    ),
    ClaimSpec(
        "deviations_at_limits",
        Source.paper("000", "§IV-B, Fig. 7–8 (spikes at the wrist limit)"),
        "deviations occur at joint-limit contacts and only there",
    ),
    ClaimSpec(
        "motion_on_manifold",
        Source.paper("000", "§IV-B (the 14 − 6 dimensional constraint manifold), Fig. 6"),
        "the held motion stays in the tangent space of the constraint manifold",
    ),
    ClaimSpec(
        "released_hands_independent",
        Source.paper("000", "§IV-B, Fig. 6 (4), Fig. 7 (right grey region)"),
        "after γ returns to 0 the hands move independently",
    ),
    ClaimSpec(
        "dynamic_inverse_workless",
        Source.own("the inverse of eq. (12) (docs: Math, dynamic vs Moore–Penrose)"),
        "the dynamically consistent inverse does no work on motion along Ω; Moore–Penrose does",
        "J",
    ),
)


def claims(cfg: BimanualConfig, m: dict) -> list[Claim]:
    """The claims of paper 000 §IV-B (Fig. 6–8) and our own checks, from :func:`analyse`:
    one per entry of :data:`CLAIMS`, "not evaluated (why)" where the trial lacks what a claim
    speaks of."""
    out = []
    spec = {s.key: s for s in CLAIMS}
    no_free = (
        "no sample of the held window away from joint-limit contacts and their recovery windows"
    )
    tol = cfg.h_tol
    away = m["max_abs_h_away_from_limits"]
    travel = min(m["right_hand_travel_m"], m["left_hand_travel_m"])
    excl = (
        f"{m['fraction_of_window_excused']:.0%} of the window left out: "
        f"{m['fraction_of_window_at_limits']:.0%} at joint limits, "
        f"{m['fraction_of_window_recovering']:.0%} in the decay after a contact or the switch "
        f"as eq. (17) predicts it, down to {RECOVERY_END * tol:g} (tested in the next claim)"
    )
    out.append(
        Claim(
            "object_rigid",
            f"γ = 1 holds the virtual object rigid while it moves: away from joint-limit contacts "
            f"every coordinate of h stays within {tol:g} (m, rad) of the snapshot, both hands "
            f"travelling ≥ {MIN_TRAVEL_M:g} m ({excl})",
            away is not None and away <= tol and travel >= MIN_TRAVEL_M,
            f"max |h| position {m['max_abs_h_position_away_from_limits_m'] * 1e3:.2e} mm, "
            f"orientation {np.degrees(m['max_abs_h_orientation_away_from_limits_rad']):.2e}°; "
            f"hand travel {m['right_hand_travel_m']:.2f} m / {m['left_hand_travel_m']:.2f} m; "
            f"object travel {m['object_travel_m']:.2f} m",
            Source.paper("000", "§IV-B, Fig. 7"),
            away,
            "m or rad",
            f"≤ {tol:g}",
        )
        if away is not None
        else spec["object_rigid"].not_evaluated(no_free)
    )
    contacts = m["limit_contacts_s"]
    rec = m["recovery_max_relative_error_vs_closed_form"]
    joints = [", ".join(j) or "—" for j in m.get("limit_contact_joints", [[]] * len(contacts))]
    why_limits = (
        no_free
        if away is None
        else "no joint-limit contact in the held window: no deviation to attribute to one"
        if not contacts
        else ""
    )
    out.append(
        Claim(
            "deviations_at_limits",
            f"deviations occur at joint-limit contacts and only there: |h| > {tol:g} only during "
            "a contact or the recovery after it, which follows the linear error decay of eq. "
            f"(17) (error ≤ {RECOVERY_REL_TOL:g} of the deviation it starts from)",
            bool(contacts)
            and m["max_abs_h_with_limit_contact"] > tol
            and away is not None
            and away <= tol
            and rec <= RECOVERY_REL_TOL,
            f"{len(contacts)} contacts ("
            + "; ".join(
                f"{a:.1f}–{b:.1f} s: {j}" for (a, b), j in zip(contacts, joints, strict=True)
            )
            + f"); max |h| with contact {m['max_abs_h_with_limit_contact']:.3f}; recovery vs "
            f"closed form {m['recovery_max_error_vs_closed_form']:.1e} absolute, {rec:.1e} "
            "relative",
            Source.paper("000", "§IV-B, Fig. 7–8 (spikes at the wrist limit)"),
            rec,
            "",
            f"recovery error ≤ {RECOVERY_REL_TOL:g} of the deviation; contacts with |h| > {tol:g}",
            why_limits,
        )
    )
    rv = m["max_relative_transversal_velocity_away_from_limits"]
    out.append(
        Claim(
            "motion_on_manifold",
            f"the held motion stays in the {m['tangent_space_dimension']}-dimensional tangent "
            f"space (14 joints − 6 constraints): ‖Jθ̇‖/(‖J‖‖θ̇‖) ≤ {TRANSVERSAL_VELOCITY_TOL:g} "
            "away from limits",
            m["tangent_space_dimension"] == 8 and rv <= TRANSVERSAL_VELOCITY_TOL,
            f"dim null(J) = {m['tangent_space_dimension']}; max ‖Jθ̇‖/(‖J‖‖θ̇‖) = {rv:.1e}",
            Source.paper("000", "§IV-B (the 14 − 6 dimensional constraint manifold), Fig. 6"),
            rv,
            "",
            f"≤ {TRANSVERSAL_VELOCITY_TOL:g}",
            no_free if away is None else "",
        )
    )
    change, want = (
        m["hand_distance_growth_after_release_m"],
        m["intended_hand_distance_growth_after_release_m"],
    )
    if change is None:
        out.append(
            spec["released_hands_independent"].not_evaluated(
                f"no sample from 2 s after the release (t = {cfg.t_off:g} s) on: the trial "
                f"ends at {cfg.duration:g} s"
            )
        )
    elif not want:
        out.append(
            spec["released_hands_independent"].not_evaluated(
                "the operator's intents ask for no change of the hands' distance (or no "
                "operator model was given)"
            )
        )
    else:
        share = change / want
        out.append(
            Claim(
                "released_hands_independent",
                "after γ returns to 0 the hands move independently: from 2 s after the release "
                f"the distance between them grows by ≥ {RELEASE_SHARE:.0%} of what the "
                "operator's two intents ask for (mean over the time left)",
                share >= RELEASE_SHARE,
                f"hand distance grew by {change * 1e3:.0f} mm on average; the intents' by "
                f"{want * 1e3:.0f} mm (each intent moves {cfg.task.release_out * 1e3:g} mm "
                "outwards)",
                Source.paper("000", "§IV-B, Fig. 6 (4), Fig. 7 (right grey region)"),
                share,
                "",
                f"≥ {RELEASE_SHARE:g}",
            )
        )
    wd, wm = m["tangent_work_dynamic_J"], m["tangent_work_moore_penrose_J"]
    if wd is None or wm is None:
        out.append(
            spec["dynamic_inverse_workless"].not_evaluated(
                "the held segment was not re-run with the other inverse"
            )
        )
    else:
        op_work = m.get("operator_tangent_work_other_inverse_J") or m["operator_tangent_work_J"]
        share = abs(wm) / max(abs(op_work), 1e-300)
        out.append(
            Claim(
                "dynamic_inverse_workless",
                f"the dynamically consistent inverse does no work on motion along Ω (|W| ≤ "
                f"{WORKLESS_J * 1e3:g} mJ); Moore–Penrose (as printed) with Table I's anisotropic "
                f"inertias does (|W| ≥ {MP_WORK_SHARE:.0%} of the operator's work along Ω)",
                abs(wd) <= WORKLESS_J and share >= MP_WORK_SHARE,
                f"∫(u−τ)ᵀPθ̇ dt away from limits: dynamic {wd:.1e} J, Moore–Penrose {wm:.2e} J "
                f"({share:.0%} of the operator's {op_work:.2f} J)",
                Source.own("the inverse of eq. (12) (docs: Math, dynamic vs Moore–Penrose)"),
                abs(wd),
                "J",
                f"≤ {WORKLESS_J:g} J and MP share ≥ {MP_WORK_SHARE:g}",
            )
        )
    return settle(CLAIMS, out)


@functools.lru_cache(maxsize=2)
def _virtual_setup(cfg: BimanualConfig):
    """(robot, constraint, controller, operator, other-inverse controller, their two loops) of
    a configuration, built once per process (the seed only selects the noise: call with
    ``seed = 0``)."""
    robot, con, ctrl, op = build(cfg)
    ctrl_mp = build(replace(cfg, inverse=_other(cfg.inverse)))[2]
    loops = (VirtualLoop(ctrl, op, cfg.dt), VirtualLoop(ctrl_mp, op, cfg.dt))
    return robot, con, ctrl, op, ctrl_mp, loops


def seed_claims(cfg: BimanualConfig, seed: int) -> list[Claim]:
    """The claims of one seed on the virtual trial (with the Moore–Penrose re-run) — a
    top-level function of (configuration, seed) for worker processes."""
    robot, con, ctrl, op, ctrl_mp, loops = _virtual_setup(replace(cfg, seed=0, robot=False))
    cfg = replace(cfg, seed=seed, robot=False)
    tr, _, mp = run_virtual(cfg, robot, ctrl, con, op, inverse_ctrl=ctrl_mp, loops=loops)
    return evaluate(cfg, robot, ctrl, tr, mp, ctrl_mp, op)[1]


def _other(inverse: str) -> str:
    return "moore-penrose" if inverse == "dynamic" else "dynamic"


def seed_study(
    cfg: BimanualConfig,
    main_claims: list[Claim],
    progress=None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> tuple[dict[str, ClaimOverSeeds], str]:
    """The claims on seeds cfg.seed … cfg.seed + cfg.seeds − 1, each on the virtual trial (the
    main run's claims are reused for cfg.seed when it is virtual): one task per seed (key
    ``seed-<s>``, the same virtual task for both variants) on ``executor`` (default
    ``cfg.workers`` local processes), ticking ``progress`` once per seed."""
    seeds = list(range(cfg.seed, cfg.seed + max(cfg.seeds, 1)))
    todo = seeds if cfg.robot else seeds[1:]
    per = run_seeds(
        seed_claims,
        cfg,
        todo,
        cfg.workers,
        executor,
        progress=progress,
        checkpoint=checkpoint,
        label=" (virtual)",
    )
    if not cfg.robot:
        per[cfg.seed] = main_claims
    note = (
        f"every claim on {len(seeds)} operator-noise seeds ({seeds[0]}–{seeds[-1]}) on the "
        f"virtual trial ({cfg.duration:g} s, plus the Moore–Penrose re-run of the held segment)"
        + (
            f"; the exoskeleton in the loop runs for seed {cfg.seed} only (its 'holds' column), "
            "since one exoskeleton trial costs as much as the ten virtual ones together."
            if cfg.robot
            else "."
        )
    )
    # the virtual trial's claims (the exoskeleton's safety check is not run per seed)
    return over_seeds(per, "virtual", [s.key for s in CLAIMS]), note

"""The vcac-bimanual measures: joint-limit intervals, the closed-form deviation, recovery, work and the hands' motion."""

from __future__ import annotations

import math

import numpy as np

from ...robots.models import Robot
from ...sim.bimanual import BimanualOperator
from ...sim.virtual import Trace
from .config import BimanualConfig
from .trials import wrist_fk


def at_limit_mask(robot: Robot, theta: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """True where a virtual joint sits on its bound.

    Args:
        robot: The two arms (their joint ranges [rad]).
        theta: Joint positions θ [rad], shape (steps, 14).
        tol: Distance to a bound that counts as on it [rad].

    Returns:
        A boolean mask, shape (steps, 14).
    """
    lo, hi = robot.joint_ranges[:, 0], robot.joint_ranges[:, 1]
    return (np.abs(theta - lo) <= tol) | (np.abs(theta - hi) <= tol)


def intervals(mask: np.ndarray, merge_gap: int = 0) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True in ``mask``; runs separated by at most
    ``merge_gap`` samples are merged (a joint chattering on its limit is one contact).

    Args:
        mask: A boolean series, shape (steps,).
        merge_gap: Largest gap [samples] between two runs that are merged.

    Returns:
        The runs, ``stop`` exclusive.
    """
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
    """Solution of ë = −k₁e − k₂ė per row, from (e0, de0) at t = 0 (critically damped or not).

    Args:
        e0: The initial error e(0), shape (k,).
        de0: The initial rate ė(0), shape (k,).
        k1: k₁ [1/s²].
        k2: k₂ [1/s].
        t: Times from the start [s], shape (T,).

    Returns:
        e(t), shape (T, k).
    """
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
    must decay as the linear error system predicts (eq. 17–19).

    A window lasts until that prediction stays below :data:`RECOVERY_END` × ``h_tol`` for good
    (the integrator's level, so the boundary does not decide the rigid-object claim); the
    comparison with the prediction runs until the window ends or the next limit contact starts
    (``stops``).

    Args:
        tr: The trial's trace (h and ḣ per step).
        starts: Step indices of the events a window starts at.
        stops: Step indices at which limit contacts start (they cut the comparison short).
        cfg: The configuration (dt and ``h_tol``).
        k1: k₁ of the error system [1/s²] (ωₙ = √k₁).
        k2: k₂ of the error system [1/s].

    Returns:
        [(i0, i1, max |h − prediction|, scale)] per start: the window's steps, the largest
        difference from the prediction, and scale = max_i max(|e0_i|, |ė0_i|/ωₙ), the size of
        the deviation the window starts from.
    """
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
    motion along Ω, sampled every ``stride`` steps (×stride in the sum).

    Args:
        ctrl: The controller (its constraint at its current parameters).
        tr: The trial's trace.
        mask: The steps to integrate over, shape (steps,).
        dt: The step [s].
        stride: Use every ``stride``-th step of ``mask``.

    Returns:
        The constraint forces' work [J], the operator's work [J], and the largest relative
        transversal velocity (0 where nothing moves); all 0 for an empty mask.
    """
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
    """∫ θ̇ᵀ(u − τ) dt: the energy the constraint forces put into the virtual system.

    Args:
        tr: The trial's trace.
        dt: The step [s].

    Returns:
        The energy [J].
    """
    return float(np.sum(np.einsum("ij,ij->i", tr.dtheta, tr.u - tr.tau)) * dt)


def hand_positions(robot: Robot, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The wrists' positions along a trial, from the two arms' forward kinematics.

    Args:
        robot: The two arms.
        theta: Joint positions θ [rad], shape (steps, 14) (right arm first).

    Returns:
        The right and the left wrist positions [m], shape (steps, 3) each.
    """
    fr, fl = wrist_fk(robot, "right"), wrist_fk(robot, "left")
    fr_map, fl_map = fr.map(theta.shape[0]), fl.map(theta.shape[0])
    pr = np.array(fr_map(theta[:, :7].T)[0]).T
    pl = np.array(fl_map(theta[:, 7:].T)[0]).T
    return pr, pl


def intended_separation(op: BimanualOperator, t: np.ndarray) -> np.ndarray:
    """p*_l(t) − p*_r(t): the operator's intended left-minus-right hand position.

    Args:
        op: The bimanual operator (its intent).
        t: Times [s], shape (T,).

    Returns:
        The separation [m], shape (T, 3).
    """
    import casadi as ca

    ts = ca.SX.sym("t")
    f = ca.Function("sep", [ts], [op.intent(ts, "left")[0] - op.intent(ts, "right")[0]])
    return np.array(f.map(len(t))(np.asarray(t, dtype=float)[None, :])).T


def path_length(p: np.ndarray) -> float:
    """Length of the polyline through ``p``.

    Args:
        p: Points [m], shape (N, 3).

    Returns:
        Σ ‖p_{i+1} − p_i‖ [m].
    """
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
    (for the release claim).

    Args:
        cfg: The configuration.
        robot: The two arms.
        ctrl: The controller.
        tr: The trial's trace.
        mp: The held segment re-run with the other inverse, if any.
        mp_ctrl: The controller of that re-run.
        op: The operator, if given.

    Returns:
        The trial's metrics (the keys the claims read).
    """
    held, i_on, contacts, windows, lim, recovering = _held_windows(cfg, robot, ctrl, tr)
    excused = lim | recovering
    free = held & ~excused
    n_held = max(int(held.sum()), 1)
    pr, pl = hand_positions(robot, tr.theta)
    w_own, w_op, rel_v = tangent_work(ctrl, tr, free, cfg.dt)
    rel_change, intended = _release_growth(op, tr, pr, pl, tr.t >= cfg.t_off + 2.0, i_on)
    metrics = {
        "held_window_s": [cfg.t_on, cfg.t_off],
        **_deviation_metrics(np.abs(tr.h), held, free, lim, recovering),
        **_contact_metrics(cfg, robot, tr, held, contacts, windows),
        "fraction_of_window_excused": float(excused[held].mean()),
        "fraction_of_window_at_limits": float(lim[held].sum() / n_held),
        "fraction_of_window_recovering": float(recovering[held].sum() / n_held),
        **_travel_metrics(pr, pl, held, i_on),
        "tangent_space_dimension": _tangent_space_dimension(ctrl, tr.theta[i_on]),
        "max_relative_transversal_velocity_away_from_limits": rel_v,
        "hand_distance_growth_after_release_m": rel_change,
        "intended_hand_distance_growth_after_release_m": intended,
        **_work_metrics(cfg, ctrl, tr, held, w_own, w_op),
    }
    if mp is not None:
        metrics.update(_other_inverse(cfg, robot, mp, mp_ctrl))
    return metrics


def _deviation_metrics(habs, held, free, lim, recovering) -> dict:
    """|h| away from limits (None where there is no such sample), at a limit contact, while
    recovering and over the whole held window; ``habs`` = |h| per cycle and row."""
    pos, rot = slice(0, 3), slice(3, 6)

    def peak(mask, rows=slice(None)):
        return float(habs[mask][:, rows].max()) if mask.any() else None

    return {
        "max_abs_h_away_from_limits": peak(free),
        "max_abs_h_position_away_from_limits_m": peak(free, pos),
        "max_abs_h_orientation_away_from_limits_rad": peak(free, rot),
        "rms_h_away_from_limits": float(np.sqrt(np.mean(habs[free] ** 2))) if free.any() else None,
        "max_abs_h_with_limit_contact": peak(lim) or 0.0,
        "rms_h_with_limit_contact": float(np.sqrt(np.mean(habs[lim] ** 2))) if lim.any() else 0.0,
        "max_abs_h_while_recovering": peak(recovering) or 0.0,
        "max_abs_h_whole_window": float(habs[held].max()),
    }


def _contact_metrics(cfg: BimanualConfig, robot: Robot, tr: Trace, held, contacts, windows):
    """The joint-limit contacts (times, joints), the joints at a limit in the held window and
    the recovery windows with their error against the closed form."""
    joint_names = sorted(
        {
            robot.joint_names[j]
            for j in np.flatnonzero(at_limit_mask(robot, tr.theta)[held].any(axis=0))
        }
    )
    recov_rel = max((e / max(sc, cfg.h_tol) for *_, e, sc in windows), default=0.0)
    return {
        "limit_contacts_s": [[float(tr.t[a]), float(tr.t[b - 1])] for a, b in contacts],
        "limit_contact_joints": _contact_joints(robot, tr.theta, contacts),
        "joints_at_limit": joint_names,
        "recovery_windows_s": [
            [float(tr.t[a]), float(tr.t[min(b, len(tr.t) - 1)])] for a, b, *_ in windows
        ],
        "recovery_max_error_vs_closed_form": max((e for *_, e, _ in windows), default=0.0),
        "recovery_max_relative_error_vs_closed_form": recov_rel,
    }


def _travel_metrics(pr: np.ndarray, pl: np.ndarray, held, i_on: int) -> dict:
    """How far the hands and the object between them (their midpoint) moved while held."""
    mid = 0.5 * (pr + pl)
    return {
        "right_hand_travel_m": path_length(pr[held]),
        "left_hand_travel_m": path_length(pl[held]),
        "object_travel_m": path_length(mid[held]),
        "object_max_displacement_m": float(np.max(np.linalg.norm(mid[held] - mid[i_on], axis=1))),
    }


def _tangent_space_dimension(ctrl, theta: np.ndarray) -> int:
    """14 − rank J at the snapshot ``theta``: velocities away from limits lie in null(J)."""
    J = ctrl.constraint.with_params(ctrl.constraint_params).jacobian(theta)
    sv_J = np.linalg.svd(J, compute_uv=False)
    return int(14 - np.sum(sv_J > 1e-9 * sv_J[0]))


def _work_metrics(cfg: BimanualConfig, ctrl, tr: Trace, held, w_own, w_op) -> dict:
    """The correction's and the operator's work, the tangent work under this controller's
    inverse, the other inverse's placeholder (:func:`_other_inverse` fills it) and the
    operator's transversal force."""
    return {
        "correction_work_held_window_J": correction_work(_slice(tr, held), cfg.dt),
        "operator_tangent_work_J": w_op,
        "tangent_work_dynamic_J": w_own if ctrl.inverse == "dynamic" else None,
        "tangent_work_moore_penrose_J": w_own if ctrl.inverse == "moore-penrose" else None,
        "max_abs_h_other_inverse_away_from_limits": None,
        "transversal_operator_force_rms": float(
            np.sqrt(np.mean(np.sum(tr.transversal_force[held] ** 2, axis=1)))
        ),
    }


def _held_windows(cfg: BimanualConfig, robot: Robot, ctrl, tr: Trace):
    """The held window's masks: (held, index of the grasp, joint-limit contacts, recovery
    windows, at a contact, recovering after one or the switch)."""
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
    return held, i_on, contacts, windows, lim, recovering


def _release_growth(op, tr: Trace, pr, pl, after, i_on: int):
    """After the release: growth of the distance between the hands (rotation-invariant: a
    rigidly held object that turns changes the world-frame difference, not the distance),
    and the growth the operator's intents ask for (None without samples or operator)."""
    rel_change = intended = None
    if after.any():
        dist = np.linalg.norm(pl - pr, axis=1)
        rel_change = float(np.mean(dist[after]) - dist[i_on])
        if op is not None:
            want = np.linalg.norm(intended_separation(op, tr.t[after]), axis=1)
            want0 = float(np.linalg.norm(intended_separation(op, tr.t[i_on : i_on + 1])[0]))
            intended = float(np.mean(want) - want0)
    return rel_change, intended


def _other_inverse(cfg: BimanualConfig, robot: Robot, mp: Trace, mp_ctrl) -> dict:
    """The held segment re-run with the other inverse: its tangent work, the operator's, and
    its deviation away from limits."""
    lim_mp = at_limit_mask(robot, mp.theta).any(axis=1)
    # after the switch transient (2 s, or 40 % of a shorter window)
    settled = mp.t > cfg.t_on + min(2.0, 0.4 * (cfg.t_off - cfg.t_on))
    w_other, w_op_other, _ = tangent_work(mp_ctrl, mp, ~lim_mp & settled, cfg.dt)
    key = (
        "tangent_work_moore_penrose_J"
        if mp_ctrl.inverse == "moore-penrose"
        else "tangent_work_dynamic_J"
    )
    away = ~lim_mp & settled
    return {
        key: w_other,
        "operator_tangent_work_other_inverse_J": w_op_other,
        "max_abs_h_other_inverse_away_from_limits": (
            float(np.abs(mp.h[away]).max()) if away.any() else None
        ),
    }


def _slice(tr: Trace, mask: np.ndarray) -> Trace:
    keys = [k for k in Trace.__dataclass_fields__ if not k.startswith("final_")]
    return Trace(**{k: getattr(tr, k)[mask] for k in keys})

"""Symbolic forward kinematics (CasADi SX) built from a MuJoCo model's kinematic tree.

For a frame F (a site or a body) and a chosen list of hinge/slide joints q ∈ Rⁿ, the world pose
of F is the product along the body chain world → … → body(F), exactly as ``mj_kinematics``:

    T_world,F = ∏_bodies [ Trans(body_pos) Rot(body_quat) ∏_joints J_j ] · Trans(site_pos) Rot(site_quat)

with, for a joint with anchor r (``jnt_pos``), unit axis a (``jnt_axis``, body frame) and
qpos0 = ``model.qpos0`` (the joint's ``ref``):

* hinge  J = Trans(r) Rot(a, q − qpos0) Trans(−r)
* slide  J = Trans(a (q − qpos0))
* ball   J = Trans(r) Rot(quat(qpos)) Trans(−r)   (fixed, from the configuration)
* free   the body's world pose is (qpos[0:3], quat(qpos[3:7]))   (fixed)

Joints not in the chosen list are held at a configuration ``qpos`` (default ``model.qpos0``);
only hinge and slide joints can be variables. Mocap bodies are taken at their model pose.

Compactness (the result is differentiated twice and compiled to C). Every variable joint is
rewritten as Q Rz(q) Qᵀ (hinge) or Q Tz(q) Qᵀ (slide), where Q is a rotation taking e_z to the
axis — a signed permutation when the axis is a coordinate axis — and the offset qpos0 is folded in
as Rz(−qpos0). All constant factors between two variable joints (body offsets, quaternions,
anchors, Q's) are multiplied numerically into one rigid transform (R_c, p_c), whose entries
within ``zero_tol`` of 0 or ±1 are snapped to 0 or ±1. The symbolic evaluation then multiplies
only by the structural non-zeros (products with 0 are skipped, with ±1 become copies/signs): per
revolute joint one ``cos``, one ``sin`` and 12 products for the rotation, plus the translation and
the constant rotation between joints (free when it is a signed permutation).

Frames and units: positions in metres in the world frame; R is the 3×3 rotation matrix whose
columns are the frame's axes in world coordinates (MuJoCo's ``site_xmat``/``xmat`` reshaped
row-major to 3×3); the geometric Jacobian J = [Jv; Jω] (6×n) maps q̇ to the linear velocity of the
frame origin and the angular velocity, both in world coordinates (MuJoCo's ``mj_jacSite``
``jacp``/``jacr``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import scalar, vector
from ..errors import ParameterError
from ._sparse_sx import Num, _add, _cross, _lincomb, _sum3, _to_sx

FrameType = Literal["site", "body"]
_FREE, _BALL, _SLIDE, _HINGE = (
    int(mujoco.mjtJoint.mjJNT_FREE),
    int(mujoco.mjtJoint.mjJNT_BALL),
    int(mujoco.mjtJoint.mjJNT_SLIDE),
    int(mujoco.mjtJoint.mjJNT_HINGE),
)
_JOINT_TYPE_NAMES = {_FREE: "free", _BALL: "ball", _SLIDE: "slide", _HINGE: "hinge"}


# ----------------------------------------------------------------------------- numeric helpers
def _quat2mat(quat: ArrayLike) -> NDArray:
    q = np.array(quat, dtype=np.float64)
    n = np.linalg.norm(q)
    if not n > 0.0:
        raise ParameterError(f"zero quaternion in the model or configuration: {q}")
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q / n)
    return mat.reshape(3, 3)


def _axis_angle(axis: NDArray, angle: float) -> NDArray:
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.asarray(axis, dtype=np.float64), float(angle))
    return _quat2mat(quat)


def _rz(angle: float) -> NDArray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _align_z(axis: NDArray, tol: float) -> NDArray:
    """A rotation Q with Q e_z = axis (a signed permutation when the axis is ±e_k)."""
    a = axis / np.linalg.norm(axis)
    k = int(np.argmax(np.abs(a)))
    if abs(abs(a[k]) - 1.0) <= tol:
        sgn = 1.0 if a[k] > 0 else -1.0
        # columns (Q e_x, Q e_y, Q e_z) = a cyclic permutation of the basis; flip two for −e_k
        cols = {0: (1, 2, 0), 1: (2, 0, 1), 2: (0, 1, 2)}[k]
        Q = np.zeros((3, 3))
        Q[cols[0], 0] = sgn
        Q[cols[1], 1] = 1.0
        Q[cols[2], 2] = sgn
        return Q
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    x = np.cross(helper, a)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(a, x), a])


def _snap(x: NDArray, tol: float) -> NDArray:
    y = np.array(x, dtype=np.float64)
    y[np.abs(y) <= tol] = 0.0
    near_one = np.abs(np.abs(y) - 1.0) <= tol
    y[near_one] = np.sign(y[near_one])
    return y


@dataclass(frozen=True)
class _Const:
    """A rigid transform x ↦ R x + p (numeric)."""

    R: NDArray
    p: NDArray

    def then(self, other: _Const) -> _Const:
        return _Const(self.R @ other.R, self.p + self.R @ other.p)


_IDENTITY = _Const(np.eye(3), np.zeros(3))


@dataclass(frozen=True)
class _Var:
    """Rz(q_k) (hinge) or Tz(q_k) (slide) for entry k of the joint vector."""

    kind: int
    index: int


# ----------------------------------------------------------------------------- the chain
class KinematicChain:
    """The kinematic chain of one frame of a MuJoCo model, as alternating constants/variables.

    Args:
        model: The compiled MuJoCo model (read once; later changes to it are not seen).
        frame: Name of a site or body.
        joints: The joint vector q — MuJoCo joint ids or names, each a hinge or slide joint, in
            the order of q. It may contain joints that do not move ``frame`` (their columns of
            J are zero), so the same q can drive several frames (e.g. both wrists of
            ``human_arms``).
        qpos: The full configuration (length ``model.nq``) at which all other joints are held;
            default ``model.qpos0``.
        frame_type: ``"site"`` or ``"body"``; needed only when a site and a body share the name.
        zero_tol: Constant entries within this of 0 or ±1 are snapped (see the module notes).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        frame: str,
        joints: Sequence[int | str],
        *,
        qpos: ArrayLike | None = None,
        frame_type: FrameType | None = None,
        zero_tol: float = 1e-15,
    ) -> None:
        if not isinstance(model, mujoco.MjModel):
            raise ParameterError(f"'model' must be a mujoco.MjModel, got {type(model).__name__}")
        self.zero_tol = scalar("zero_tol", zero_tol, low=0.0, high=1e-3)
        self.frame = frame
        self.frame_type, body, tail = _resolve_frame(model, frame, frame_type)
        self.joint_ids = _resolve_joints(model, joints)
        q_full = (
            np.array(model.qpos0, dtype=np.float64)
            if qpos is None
            else vector("qpos", qpos, model.nq)
        )
        self.n = len(self.joint_ids)
        position = {j: k for k, j in enumerate(self.joint_ids)}
        ops: list[_Const | _Var] = []
        path: list[int] = []
        b = body
        while b != 0:
            path.append(b)
            b = int(model.body_parentid[b])
        for b in reversed(path):
            ops.append(_Const(_quat2mat(model.body_quat[b]), np.array(model.body_pos[b])))
            for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
                ops = self._joint_ops(model, j, position.get(j), q_full, ops)
        ops.append(tail)
        self._ops = self._fold(ops)
        #: joint ids (of ``joints``) that actually move the frame
        self.moving = tuple(self.joint_ids[op.index] for op in self._ops if isinstance(op, _Var))

    def _joint_ops(
        self,
        model: mujoco.MjModel,
        j: int,
        k: int | None,
        q_full: NDArray,
        ops: list[_Const | _Var],
    ) -> list[_Const | _Var]:
        jtype = int(model.jnt_type[j])
        adr = int(model.jnt_qposadr[j])
        r = np.array(model.jnt_pos[j])
        a = np.array(model.jnt_axis[j])
        if jtype == _FREE:  # world pose straight from qpos, whatever came before
            return [_Const(_quat2mat(q_full[adr + 3 : adr + 7]), q_full[adr : adr + 3].copy())]
        if jtype == _BALL:
            rot = _quat2mat(q_full[adr : adr + 4])
            return [*ops, _Const(np.eye(3), r), _Const(rot, np.zeros(3)), _Const(np.eye(3), -r)]
        q0 = float(model.qpos0[adr])
        if jtype == _HINGE:
            if k is None:
                rot = _axis_angle(a, q_full[adr] - q0)
                return [*ops, _Const(np.eye(3), r), _Const(rot, np.zeros(3)), _Const(np.eye(3), -r)]
            Q = _align_z(a, self.zero_tol)
            return [
                *ops,
                _Const(Q, r),
                _Const(_rz(-q0), np.zeros(3)),
                _Var(_HINGE, k),
                _Const(Q.T, np.zeros(3)),
                _Const(np.eye(3), -r),
            ]
        # slide
        if k is None:
            return [*ops, _Const(np.eye(3), a * (q_full[adr] - q0))]
        Q = _align_z(a, self.zero_tol)
        return [
            *ops,
            _Const(Q, np.zeros(3)),
            _Const(np.eye(3), np.array([0.0, 0.0, -q0])),
            _Var(_SLIDE, k),
            _Const(Q.T, np.zeros(3)),
        ]

    def _fold(self, ops: list[_Const | _Var]) -> list[_Const | _Var]:
        out: list[_Const | _Var] = []
        acc = _IDENTITY
        for op in ops:
            if isinstance(op, _Const):
                acc = acc.then(op)
            else:
                out.append(_Const(_snap(acc.R, self.zero_tol), _snap(acc.p, self.zero_tol)))
                out.append(op)
                acc = _IDENTITY
        out.append(_Const(_snap(acc.R, self.zero_tol), _snap(acc.p, self.zero_tol)))
        return out

    # ------------------------------------------------------------------------- symbolic
    def expressions(self, q: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(p, R, J) of the frame as SX expressions of the vector ``q``.

        Args:
            q: Symbolic joint positions [rad or m], shape (n, 1).

        Returns:
            p [m] (3, 1) and R (3, 3) in the world frame, and the geometric Jacobian J (6, n)
            (linear rows first).
        """
        p, R, J, _, _ = self._recurse(q, None)
        return p, R, J

    def motion(self, q: ca.SX, dq: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
        """(p, R, J, J q̇, J̇ q̇) of the frame as SX expressions of ``q`` and ``dq``.

        J q̇ = (v, ω) is the frame's twist and J̇ q̇ = (a, α) its classical acceleration at q̈ = 0
        (linear acceleration of the frame origin and angular acceleration, world frame) — the
        velocity-product term of p̈ = J q̈ + J̇ q̇. Both come from one forward recursion over the
        chain (O(n), no differentiation): with d the world offset of a rigid segment, ω and α
        the running angular velocity and acceleration,

        * rigid segment: v ← v + ω × d,  a ← a + α × d + ω × (ω × d)
        * hinge about z (z̊ = ω × z):  ω ← ω + z q̇,  α ← α + (ω × z) q̇
        * slide along z by q:  v ← v + z q̇,  a ← a + 2 (ω × z) q̇ (after the segment z q)

        This is what a constraint needs for its drift (∂(Jθ̇)/∂θ)θ̇ without differentiating
        the chain twice (see :class:`rehabctl.constraints.RelativePose`).

        Args:
            q: Symbolic joint positions [rad or m], shape (n, 1).
            dq: Symbolic joint velocities [rad/s or m/s], shape (n, 1).

        Returns:
            p [m] (3, 1), R (3, 3), J (6, n), the twist J q̇ (6, 1) and the bias J̇ q̇ (6, 1),
            world frame, linear parts first.
        """
        dq = ca.SX(dq)
        if dq.shape != (self.n, 1):
            raise ParameterError(f"'dq' must be a ({self.n}, 1) SX vector, got shape {dq.shape}")
        p, R, J, twist, bias = self._recurse(q, dq)
        return p, R, J, twist, bias

    def _recurse(self, q: ca.SX, dq: ca.SX | None):
        q = ca.SX(q)
        if q.shape != (self.n, 1):
            raise ParameterError(f"'q' must be a ({self.n}, 1) SX vector, got shape {q.shape}")
        R: list[list[Num]] = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
        p: list[Num] = [0.0, 0.0, 0.0]
        zero = [0.0, 0.0, 0.0]
        w, v, dw, a = list(zero), list(zero), list(zero), list(zero)  # ω, v, α, a (world)
        moving = dq is not None
        joints: list[tuple[_Var, list[Num], list[Num]]] = []
        for op in self._ops:
            if isinstance(op, _Const):
                d = [_lincomb([(R[i][k], float(op.p[k])) for k in range(3)]) for i in range(3)]
                p = [_add(p[i], d[i]) for i in range(3)]
                if moving:
                    wd = _cross(w, d)
                    v = [_add(v[i], wd[i]) for i in range(3)]
                    a = _sum3(a, _cross(dw, d), _cross(w, wd))
                R = [
                    [_lincomb([(R[i][k], float(op.R[k, j])) for k in range(3)]) for j in range(3)]
                    for i in range(3)
                ]
                continue
            z = [R[i][2] for i in range(3)]
            joints.append((op, z, list(p)))
            x = q[op.index]
            if moving:
                rate = dq[op.index]
                wz = _cross(w, z)
                if op.kind == _HINGE:
                    dw = [_add(dw[i], _lincomb([(wz[i], rate)])) for i in range(3)]
                    w = [_add(w[i], _lincomb([(z[i], rate)])) for i in range(3)]
                else:
                    # the segment z·q moves with ω (rigid-segment rule) and slides at q̇
                    seg = [_lincomb([(z[i], x)]) for i in range(3)]
                    ws = _cross(w, seg)
                    v = _sum3(v, ws, [_lincomb([(z[i], rate)]) for i in range(3)])
                    a = _sum3(
                        a,
                        _cross(dw, seg),
                        _cross(w, ws),
                        [_lincomb([(wz[i], 2.0 * rate)]) for i in range(3)],
                    )
            if op.kind == _HINGE:
                c, s = ca.cos(x), ca.sin(x)
                R = [
                    [
                        _lincomb([(R[i][0], c), (R[i][1], s)]),
                        _lincomb([(R[i][1], c)], [(R[i][0], s)]),
                        R[i][2],
                    ]
                    for i in range(3)
                ]
            else:
                p = [_add(p[i], _lincomb([(R[i][2], x)])) for i in range(3)]
        J: list[list[Num]] = [[0.0] * self.n for _ in range(6)]
        for op, z, o in joints:
            if op.kind == _HINGE:
                d = [_lincomb([(p[i], 1.0)], [(o[i], 1.0)]) for i in range(3)]
                col = _cross(z, d)
                for i in range(3):
                    J[i][op.index] = col[i]
                    J[3 + i][op.index] = z[i]
            else:
                for i in range(3):
                    J[i][op.index] = z[i]
        p_sx = _to_sx(p)
        R_sx = ca.reshape(_to_sx([R[i][j] for j in range(3) for i in range(3)]), 3, 3)
        J_sx = ca.reshape(_to_sx([J[i][k] for k in range(self.n) for i in range(6)]), 6, self.n)
        if not moving:
            return p_sx, R_sx, J_sx, None, None
        return p_sx, R_sx, J_sx, _to_sx(v + w), _to_sx(a + dw)


def _resolve_frame(
    model: mujoco.MjModel, frame: str, frame_type: FrameType | None
) -> tuple[FrameType, int, _Const]:
    """(kind, body id, constant transform body → frame) of a named site or body."""
    if not isinstance(frame, str):
        raise ParameterError(f"'frame' must be a site or body name (str), got {frame!r}")
    if frame_type not in (None, "site", "body"):
        raise ParameterError(f"'frame_type' must be 'site', 'body' or None, got {frame_type!r}")
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, frame)
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, frame)
    if frame_type is None:
        if sid >= 0 and bid >= 0:
            raise ParameterError(
                f"'frame' {frame!r} names both a site and a body; pass frame_type='site' or 'body'"
            )
        frame_type = "site" if sid >= 0 else "body" if bid >= 0 else None
    if frame_type == "site" and sid >= 0:
        tail = _Const(_quat2mat(model.site_quat[sid]), np.array(model.site_pos[sid]))
        return "site", int(model.site_bodyid[sid]), tail
    if frame_type == "body" and bid >= 0:
        return "body", bid, _IDENTITY
    kinds = ("site", "body") if frame_type is None else (frame_type,)
    listing = "; ".join(f"{k}s: {_names(model, k)}" for k in kinds)
    raise ParameterError(
        f"'frame' {frame!r} is not a {' or '.join(kinds)} of the model ({listing})"
    )


def _names(model: mujoco.MjModel, kind: str, limit: int = 40) -> str:
    count, obj = {
        "site": (model.nsite, mujoco.mjtObj.mjOBJ_SITE),
        "body": (model.nbody, mujoco.mjtObj.mjOBJ_BODY),
        "joint": (model.njnt, mujoco.mjtObj.mjOBJ_JOINT),
    }[kind]
    names = [mujoco.mj_id2name(model, obj, i) or f"#{i}" for i in range(count)]
    more = f", … ({len(names) - limit} more)" if len(names) > limit else ""
    return "[" + ", ".join(names[:limit]) + more + "]"


def _resolve_joints(model: mujoco.MjModel, joints: Sequence[int | str]) -> tuple[int, ...]:
    if isinstance(joints, str | bytes) or not isinstance(joints, Sequence | np.ndarray):
        raise ParameterError(f"'joints' must be a sequence of joint ids or names, got {joints!r}")
    ids: list[int] = []
    for item in joints:
        if isinstance(item, str):
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, item)
            if j < 0:
                raise ParameterError(
                    f"'joints': {item!r} is not a joint of the model; joints: "
                    f"{_names(model, 'joint')}"
                )
        elif isinstance(item, int | np.integer) and not isinstance(item, bool):
            j = int(item)
            if not 0 <= j < model.njnt:
                raise ParameterError(
                    f"'joints': id {j} is out of range; the model has {model.njnt} joints"
                )
        else:
            raise ParameterError(f"'joints' entries must be ids (int) or names (str), got {item!r}")
        jtype = int(model.jnt_type[j])
        if jtype not in (_HINGE, _SLIDE):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            raise ParameterError(
                f"'joints': joint {name!r} is a {_JOINT_TYPE_NAMES[jtype]} joint; only hinge and "
                "slide joints can be variables (hold the others through 'qpos')"
            )
        if j in ids:
            raise ParameterError(f"'joints': joint {item!r} appears twice")
        ids.append(j)
    return tuple(ids)


# ----------------------------------------------------------------------------- public functions
def forward_kinematics(
    model: mujoco.MjModel,
    frame: str,
    joints: Sequence[int | str],
    *,
    qpos: ArrayLike | None = None,
    frame_type: FrameType | None = None,
    zero_tol: float = 1e-15,
    jacobian: bool = False,
    name: str | None = None,
) -> ca.Function:
    """``f(q) -> (p, R)``: world position [m] and rotation matrix of a site or body frame.

    ``p`` is 3×1 in the world frame, ``R`` the 3×3 rotation matrix from the frame to the world
    (columns = frame axes), equal to MuJoCo's ``data.site_xpos``/``site_xmat`` (or
    ``xpos``/``xmat`` for a body) after ``mj_kinematics``.

    Args:
        model, frame, joints, qpos, frame_type, zero_tol: The frame and its joint vector q, as
            in :class:`KinematicChain`.
        jacobian: Also return the geometric Jacobian ``J`` (6×n) of
            :func:`geometric_jacobian`, sharing subexpressions.
        name: The function's name; default ``fk_<frame>``.

    Returns:
        A ``casadi.Function`` of ``q`` (n×1, the positions [rad or m] of ``joints`` in the given
        order) with outputs ``p``, ``R`` (and ``J`` with ``jacobian=True``).

    Raises:
        ParameterError: unknown frame or joint names (the message lists the available ones),
            a ball/free joint in ``joints``, a joint listed twice, a wrong-length ``qpos``.
    """
    chain = KinematicChain(
        model, frame, joints, qpos=qpos, frame_type=frame_type, zero_tol=zero_tol
    )
    q = ca.SX.sym("q", chain.n)
    p, R, J = chain.expressions(q)
    fname = name or f"fk_{_c_name(frame)}"
    if jacobian:
        return ca.Function(fname, [q], [p, R, J], ["q"], ["p", "R", "J"])
    return ca.Function(fname, [q], [p, R], ["q"], ["p", "R"])


def frame_motion(
    model: mujoco.MjModel,
    frame: str,
    joints: Sequence[int | str],
    *,
    qpos: ArrayLike | None = None,
    frame_type: FrameType | None = None,
    zero_tol: float = 1e-15,
    name: str | None = None,
) -> ca.Function:
    """``f(q, dq) -> (p, R, J, twist, bias)``: a frame's pose and its first- and second-order
    motion, for constraints that need ḣ and ḧ (e.g. :class:`rehabctl.constraints.RelativePose`).

    ``p``, ``R``, ``J`` as in :func:`forward_kinematics` / :func:`geometric_jacobian`;
    ``twist`` = J q̇ = (v [m/s], ω [rad/s]) and ``bias`` = J̇ q̇ = (a [m/s²], α [rad/s²]): the
    classical acceleration of the frame origin and the angular acceleration at q̈ = 0, world
    frame, from one O(n) recursion (see :meth:`KinematicChain.motion`). Differentiating the
    FK twice by AD gives the same numbers at several times the instructions.

    Args:
        model, frame, joints, qpos, frame_type, zero_tol: The frame and its joint vector q, as
            in :class:`KinematicChain`.
        name: The function's name; default ``motion_<frame>``.

    Returns:
        A ``casadi.Function`` of ``q``, ``dq`` (n×1 each) with outputs ``p`` (3×1), ``R`` (3×3),
        ``J`` (6×n), ``twist`` and ``bias`` (6×1).
    """
    chain = KinematicChain(
        model, frame, joints, qpos=qpos, frame_type=frame_type, zero_tol=zero_tol
    )
    q, dq = ca.SX.sym("q", chain.n), ca.SX.sym("dq", chain.n)
    outs = chain.motion(q, dq)
    return ca.Function(
        name or f"motion_{_c_name(frame)}",
        [q, dq],
        list(outs),
        ["q", "dq"],
        ["p", "R", "J", "twist", "bias"],
    )


def geometric_jacobian(
    model: mujoco.MjModel,
    frame: str,
    joints: Sequence[int | str],
    *,
    qpos: ArrayLike | None = None,
    frame_type: FrameType | None = None,
    zero_tol: float = 1e-15,
    name: str | None = None,
) -> ca.Function:
    """``f(q) -> J``: the 6×n geometric Jacobian [Jv; Jω] of a site or body frame, world frame.

    Column k for a hinge with world axis z_k through the point o_k is [z_k × (p − o_k); z_k], for a
    slide [z_k; 0], for a joint that does not move the frame 0 — the same as MuJoCo's
    ``mj_jacSite`` (``jacp`` over ``jacr``) restricted to the columns of ``joints``.

    Args:
        model, frame, joints, qpos, frame_type, zero_tol: The frame and its joint vector q, as
            in :class:`KinematicChain`.
        name: The function's name; default ``jac_<frame>``.

    Returns:
        A ``casadi.Function`` of ``q`` (n×1) with the output ``J`` (6×n).
    """
    chain = KinematicChain(
        model, frame, joints, qpos=qpos, frame_type=frame_type, zero_tol=zero_tol
    )
    q = ca.SX.sym("q", chain.n)
    _, _, J = chain.expressions(q)
    return ca.Function(name or f"jac_{_c_name(frame)}", [q], [J], ["q"], ["J"])


def _c_name(frame: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in frame)

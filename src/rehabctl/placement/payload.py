"""The payload index P_z (paper 002 eq. 3) and the manipulability index m(q) = √det(JJᵀ).

Derivation (paper 002 eq. 2 in statics). With q̇ = q̈ = 0, eq. (2) gives the actuator torques
that hold the arm at q while the patient applies the wrench F_h at the grip point:

    τ = g(q) − Jᵀ(q) F_h,

J the 6×n geometric Jacobian of the grip point (world frame, [linear; angular] rows) and g(q)
the gravity torques (MuJoCo's bias force at zero velocity). The patient's arm weight pushes the
handle *down*: F_h = (0, 0, −F_z, 0, 0, 0) with F_z ≥ 0 (the robot supports the arm by pushing
up with F_z). Then

    τ_i = g_i(q) + J_{3,i}(q) F_z,         J_{3,i} = ∂z/∂q_i of the grip point,

and the limits |τ_i| ≤ τ_max,i read −τ_max,i − g_i ≤ J_{3,i} F_z ≤ τ_max,i − g_i. Per joint:

* |g_i| > τ_max,i: the arm cannot even hold itself there (F_z = 0 violates the limit) →
  :attr:`Status.OVERLOAD`, no number.
* |J_{3,i}| ≤ ε (e.g. joint 1 of a robot on a level floor, or a wrist axis that is vertical): the
  joint imposes no bound, b_i = +∞.
* otherwise, for F_z ≥ 0 only the upper side binds (the lower side is ≤ 0):
  b_i = (τ_max,i − sgn(J_{3,i}) g_i) / |J_{3,i}|  ≥ 0.

so the largest downward load the robot can support is

    F_z,max = min_i b_i                                       (``fz_down``, the default index)

and if every b_i is +∞ (the vertical direction is not in the range of J₃ᵀ's joints: a singular
posture where the structure carries the load) the index is unbounded → :attr:`Status.UNBOUNDED`.

Eq. (3) as printed, b_i⁽³⁾ = (τ_max,i − |g_i|)/|J_{3,i}|, is this bound with the worst sign of
g_i: it is the largest |F_z| that can be held in *both* directions (push down or pull up), since
|τ_i| ≤ |g_i| + |J_{3,i}||F_z|. It equals the downward bound at every joint where the load adds
to gravity (sgn(J_{3,i}) g_i ≥ 0) and is smaller where the load relieves the joint. Both are
computed (``fz_down`` and ``fz_eq3``, with ``fz_eq3 ≤ fz_down`` always).

Manipulability (the authors' earlier index, §II): m(q) = √det(J Jᵀ) with the full 6×n
geometric Jacobian of the grip point (linear rows in m/rad, angular rows in rad/rad, as printed;
0 for an arm with n < 6).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import scalar, vector
from ..errors import ParameterError
from .arm import Arm, as_arm

#: |J_{3,i}| at or below this [m/rad] counts as zero (a lever arm under 1 nm binds only at
#: forces above τ_max/1e-9 ≈ 1e10 N).
J3_ZERO_TOL = 1e-9


class Status(IntEnum):
    """Why a workspace point has (or has no) payload value."""

    OK = 0  #: reached inside the joint limits; the index is defined
    AT_LIMIT = 1  #: reached only with a joint within the limit tolerance; value kept, flagged
    UNREACHABLE = 2  #: the IK did not reach the pose (from any seed) within tolerance
    BEYOND_REACH = 3  #: provably out of reach (the arm's reach bound); IK not attempted
    OVERLOAD = 4  #: reached, but |g_i| > τ_max,i: the arm cannot hold itself
    UNBOUNDED = 5  #: reached, every |J_{3,i}| ≤ ε: no joint limits F_z (singular posture)


def has_value(status: ArrayLike, include_at_limit: bool = True) -> NDArray:
    """Where :class:`Status` codes ``status`` have a value: OK, and AT_LIMIT unless
    ``include_at_limit`` is False.

    Args:
        status: :class:`Status` codes, any shape.
        include_at_limit: Count AT_LIMIT points as having a value.

    Returns:
        A boolean array of ``status``'s shape.
    """
    s = np.asarray(status)
    ok = s == Status.OK
    return ok | (s == Status.AT_LIMIT) if include_at_limit else ok


@dataclass(frozen=True)
class VerticalForceBound:
    """Result of :func:`vertical_force_bound` (forces in N, index of the binding joint)."""

    fz_down: float  #: F_z,max for a downward load (module doc); NaN unless status has a value
    fz_eq3: float  #: eq. (3) as printed (bidirectional); NaN unless status has a value
    binding_joint: int  #: argmin_i b_i (−1 if none)
    status: Status  #: OK, OVERLOAD or UNBOUNDED
    per_joint: NDArray  #: b_i (inf where J_{3,i} ≈ 0)


def vertical_force_bound(
    gravity: ArrayLike,
    j3: ArrayLike,
    torque_limits: ArrayLike,
    *,
    zero_tol: float = J3_ZERO_TOL,
) -> VerticalForceBound:
    """F_z,max from g(q), the third Jacobian row J₃ and τ_max (module doc for the derivation).

    Args:
        gravity: g(q) [N·m], shape (n,).
        j3: J_{3,·}(q) [m/rad], shape (n,).
        torque_limits: τ_max [N·m], shape (n,), > 0.
        zero_tol: |J_{3,i}| ≤ zero_tol counts as 0 [m/rad].

    Returns:
        The :class:`VerticalForceBound` (forces [N], the binding joint, the status, and b_i
        per joint).
    """
    g = vector("gravity", gravity)
    j = vector("j3", j3, g.size)
    tau = vector("torque_limits", torque_limits, g.size)
    if np.any(tau <= 0.0):
        raise ParameterError(f"'torque_limits' must be > 0, got {tau}")
    eps = scalar("zero_tol", zero_tol, low=0.0)
    return _bound(g, j, tau, eps)


def _bound(g: NDArray, j: NDArray, tau: NDArray, eps: float) -> VerticalForceBound:
    nan = float("nan")
    if np.any(np.abs(g) > tau):
        return VerticalForceBound(nan, nan, -1, Status.OVERLOAD, np.full(g.size, nan))
    aj = np.abs(j)
    active = aj > eps
    if not np.any(active):
        return VerticalForceBound(nan, nan, -1, Status.UNBOUNDED, np.full(g.size, np.inf))
    per = np.full(g.size, np.inf)
    per[active] = (tau[active] - np.sign(j[active]) * g[active]) / aj[active]
    eq3 = np.full(g.size, np.inf)
    eq3[active] = (tau[active] - np.abs(g[active])) / aj[active]
    k = int(np.argmin(per))
    return VerticalForceBound(float(per[k]), float(np.min(eq3)), k, Status.OK, per)


@dataclass(frozen=True)
class PayloadPoint:
    """The indices at one configuration q (SI units)."""

    q: NDArray  #: arm configuration [rad]
    position: NDArray  #: grip point [m]
    rotation: NDArray  #: grip frame (3×3)
    fz_down: float  #: F_z,max, downward load [N] (NaN unless :func:`has_value`)
    fz_eq3: float  #: eq. (3) as printed [N] (NaN unless :func:`has_value`)
    binding_joint: int  #: the joint whose limit sets F_z,max (−1 if none)
    manipulability: float  #: √det(J Jᵀ)
    gravity: NDArray  #: g(q) [N·m]
    jacobian: NDArray  #: 6×n geometric Jacobian of the grip point
    status: Status


class PayloadIndex:
    """P_z and m(q) of an arm at given configurations, from the MuJoCo model.

    g(q) is ``mj_rne`` with ``flg_acc = 0`` at zero velocity (the bias force C(q, 0)q̇ + g = g);
    J is ``mj_jacSite`` at the arm's force site; τ_max are the arm's torque limits.
    """

    def __init__(self, robot, *, site: str | None = None, zero_tol: float = J3_ZERO_TOL) -> None:
        self.arm: Arm = as_arm(robot, site)
        self.zero_tol = scalar("zero_tol", zero_tol, low=0.0)
        self._data = mujoco.MjData(self.arm.model)
        self._data.qpos[:] = self.arm.qpos0
        self._sid = self.arm.site_id
        nv = self.arm.model.nv
        self._jacp = np.zeros((3, nv))
        self._jacr = np.zeros((3, nv))
        self._bias = np.zeros(nv)

    def at(self, q: ArrayLike) -> PayloadPoint:
        """The indices at arm configuration ``q`` (limits are not checked here).

        Args:
            q: Arm joint positions [rad], shape (n,); the arm is at rest.

        Returns:
            The :class:`PayloadPoint`.
        """
        d = self._data
        d.qpos[self.arm.qpos_ids] = vector("q", q, self.arm.n)
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(self.arm.model, d)
        mujoco.mj_comPos(self.arm.model, d)
        return self.from_data(d)

    def from_data(self, d: mujoco.MjData) -> PayloadPoint:
        """The indices at the configuration held in ``d``.

        Args:
            d: ``MjData`` of the arm's model after ``mj_kinematics`` and ``mj_comPos``, with
                ``d.qvel`` zero.

        Returns:
            The :class:`PayloadPoint`.
        """
        m, arm = self.arm.model, self.arm
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self._sid)
        mujoco.mj_rne(m, d, 0, self._bias)
        dof = arm.dof_ids
        J = np.vstack([self._jacp[:, dof], self._jacr[:, dof]])
        g = self._bias[dof].copy()
        b = _bound(g, J[2], arm.torque_limits, self.zero_tol)
        return PayloadPoint(
            q=d.qpos[arm.qpos_ids].copy(),
            position=d.site_xpos[self._sid].copy(),
            rotation=d.site_xmat[self._sid].reshape(3, 3).copy(),
            fz_down=b.fz_down,
            fz_eq3=b.fz_eq3,
            binding_joint=b.binding_joint,
            manipulability=manipulability(J),
            gravity=g,
            jacobian=J,
            status=b.status,
        )


def manipulability(jacobian: ArrayLike) -> float:
    """m = √det(J Jᵀ) (Yoshikawa), 0 when J Jᵀ is singular (rank-deficient J).

    Args:
        jacobian: J, shape (k, n) with k ≤ n (here the 6×n geometric Jacobian).

    Returns:
        m ≥ 0.
    """
    J = np.asarray(jacobian, dtype=np.float64)
    det = float(np.linalg.det(J @ J.T))
    return float(np.sqrt(det)) if det > 0.0 else 0.0

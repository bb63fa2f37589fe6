"""The facts about a serial arm that the placement tools need, in a form worker processes can take.

:class:`Arm` holds the compiled ``mujoco.MjModel`` (picklable, unlike ``MjSpec``), the site
where the patient's force acts, the arm joints' qpos/dof addresses, position limits, torque
limits and a home pose. :meth:`Arm.from_robot` takes them from a :class:`rehabctl.robots.Robot`
(torque limits are the URDF ``effort`` values, ranges the URDF limits).

Reach bound (used to skip IK where it is provably useless). For a chain of hinge joints let
``a_k`` be a point on the axis of joint k (MuJoCo's ``xanchor``). ``a_k`` and ``a_{k+1}`` are both
fixed in the frame of body k (an anchor lies on its own axis, so the joint's rotation does not
move it), hence ``ℓ_k = ‖a_{k+1} − a_k‖`` is the same in every configuration and, by the triangle
inequality, ``‖a_n − a_1‖ ≤ Σ_k ℓ_k =: r``. The last anchor ``a_n`` is rigidly attached to the
end-effector site, so for a target pose (p, R) of the site it is ``a_n = p + R c`` with a
constant ``c`` (read once from the model). The first anchor is fixed in the world when the
first joint's body hangs from a fixed body. So a pose with ``‖p + R c − a_1‖ > r`` cannot be
reached with any joint values — limits or not. The bound is loose (it ignores joint limits and
the angles between links) but never wrong.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import vector
from ..errors import ParameterError
from ..robots.models import _readonly

_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)


@dataclass(frozen=True, eq=False)
class Arm:
    """A serial arm for workspace analysis: model, force site, joints, limits (SI units).

    Attributes:
        name: a label for reports.
        model: the compiled MuJoCo model (gravity from ``model.opt.gravity``).
        site: name of the site where the patient's force acts (the grip point).
        joint_ids, qpos_ids, dof_ids: the arm joints (all hinges) and their addresses.
        lower, upper: joint position limits [rad], shape (n,).
        torque_limits: τ_max [N·m], shape (n,).
        home: a configuration inside the limits [rad], the default IK seed.
        qpos0: full configuration the other joints (if any) are held at.
    """

    name: str
    model: mujoco.MjModel
    site: str
    joint_ids: NDArray
    qpos_ids: NDArray
    dof_ids: NDArray
    lower: NDArray
    upper: NDArray
    torque_limits: NDArray
    home: NDArray
    qpos0: NDArray

    def __post_init__(self) -> None:
        n = len(self.joint_ids)
        for attr in ("qpos_ids", "dof_ids", "lower", "upper", "torque_limits", "home"):
            if np.shape(getattr(self, attr)) != (n,):
                raise ParameterError(f"{attr!r} must have shape ({n},)")
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, self.site) < 0:
            raise ParameterError(f"'site' {self.site!r} is not a site of the model")
        if np.any(self.lower >= self.upper):
            raise ParameterError("'lower' must be < 'upper' for every joint")
        if np.any(self.torque_limits <= 0.0):
            raise ParameterError(f"'torque_limits' must be > 0, got {self.torque_limits}")
        if np.any(self.home < self.lower) or np.any(self.home > self.upper):
            raise ParameterError(f"'home' {self.home} is outside the joint limits")
        kinds = self.model.jnt_type[self.joint_ids]
        if np.any(kinds != _HINGE):
            raise ParameterError("every arm joint must be a hinge")

    @classmethod
    def from_robot(cls, robot, site: str | None = None) -> Arm:
        """From a :class:`rehabctl.robots.Robot`.

        Args:
            robot: The robot; its joint ranges, URDF torque limits, home pose and current ``qpos``
                (as :attr:`qpos0`) are copied read-only.
            site: The force site; default ``robot.ee_site``.

        Returns:
            The :class:`Arm`.
        """
        lim = np.asarray(robot.joint_ranges, dtype=np.float64)
        return cls(
            name=robot.name,
            model=robot.model,
            site=site or robot.ee_site,
            joint_ids=_readonly(robot.joint_ids, np.int64),
            qpos_ids=_readonly(robot.qpos_ids, np.int64),
            dof_ids=_readonly(robot.dof_ids, np.int64),
            lower=_readonly(lim[:, 0]),
            upper=_readonly(lim[:, 1]),
            torque_limits=_readonly(robot.torque_limits),
            home=_readonly(robot.home),
            qpos0=_readonly(robot.qpos()),
        )

    @property
    def n(self) -> int:
        """Number of arm joints."""
        return len(self.joint_ids)

    @property
    def site_id(self) -> int:
        return int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, self.site))

    def make_data(self, q: ArrayLike | None = None) -> mujoco.MjData:
        """A fresh ``MjData`` at rest, arm at ``q``, after ``mj_kinematics`` and ``mj_comPos``.

        Args:
            q: Arm joint positions [rad], shape (n,); default :attr:`home`. The other joints are at
                :attr:`qpos0`.

        Returns:
            The new ``mujoco.MjData``.
        """
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.qpos0
        data.qpos[self.qpos_ids] = self.home if q is None else vector("q", q, self.n)
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)
        return data

    def site_pose(self, q: ArrayLike) -> tuple[NDArray, NDArray]:
        """(p, R) of the force site at arm configuration ``q`` (world frame).

        Args:
            q: Arm joint positions [rad], shape (n,).

        Returns:
            The site position [m], shape (3,), and rotation matrix (site to world), shape (3, 3).
        """
        d = self.make_data(q)
        sid = self.site_id
        return d.site_xpos[sid].copy(), d.site_xmat[sid].reshape(3, 3).copy()

    def reach_bound(self) -> tuple[NDArray, float, NDArray]:
        """(a_1, r, c) of the module's reach bound: ‖p + R c − a_1‖ ≤ r for every reachable site pose
        (p, R).

        Returns:
            a_1, the first joint's anchor in the world [m], shape (3,); r = Σ_k ℓ_k [m]; c, the
            last joint's anchor in the site frame [m], shape (3,).

        Raises:
            ParameterError: the first arm joint's parent body is not fixed in the world.
        """
        m = self.model
        parent = int(m.body_parentid[m.jnt_bodyid[self.joint_ids[0]]])
        if m.body_dofnum[parent] != 0 or not _is_fixed(m, parent):
            raise ParameterError("the first arm joint's parent body must be fixed in the world")
        d = self.make_data()
        anchors = d.xanchor[self.joint_ids]
        r = float(np.sum(np.linalg.norm(np.diff(anchors, axis=0), axis=1)))
        sid = self.site_id
        R = d.site_xmat[sid].reshape(3, 3)
        c = R.T @ (anchors[-1] - d.site_xpos[sid])
        return anchors[0].copy(), r, c


def _is_fixed(m: mujoco.MjModel, body: int) -> bool:
    """No joint between ``body`` and the world."""
    while body != 0:
        if m.body_jntnum[body] > 0:
            return False
        body = int(m.body_parentid[body])
    return True


def as_arm(robot_or_arm, site: str | None = None) -> Arm:
    """An :class:`Arm` from an Arm (returned as is unless ``site`` differs) or a Robot.

    Args:
        robot_or_arm: A :class:`rehabctl.robots.Robot` or an :class:`Arm`.
        site: The force site; default the Arm's own site, or the Robot's ``ee_site``.

    Returns:
        The :class:`Arm` (a copy with the other site when ``site`` differs).
    """
    if isinstance(robot_or_arm, Arm):
        if site is None or site == robot_or_arm.site:
            return robot_or_arm
        from dataclasses import replace

        return replace(robot_or_arm, site=site)
    if hasattr(robot_or_arm, "joint_ranges") and hasattr(robot_or_arm, "model"):
        return Arm.from_robot(robot_or_arm, site)
    raise ParameterError(
        f"'robot' must be a rehabctl.robots.Robot or a placement.Arm, got {type(robot_or_arm)}"
    )

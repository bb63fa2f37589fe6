"""M(q) and b(q, q̇) = C + G from a controller's *own* copy of a MuJoCo model.

A controller must not read the simulator's internal state: it owns a model of the robot and
evaluates it at the measured q, q̇ — as a real controller evaluates its dynamic model.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..robots.models import Robot


class ModelDynamics:
    """M(q) and b(q, q̇) of the robot's actuated joints, from a private ``MjData``.

    :meth:`update` runs only the passes M and b need (no collision detection); the returned
    arrays are views overwritten by the next call (no allocation per call).
    """

    def __init__(self, robot: Robot) -> None:
        self.model = robot.model
        self._d = mujoco.MjData(self.model)
        self._q = np.asarray(robot.qpos_ids)
        self._v = np.asarray(robot.dof_ids)
        nv = self.model.nv
        self._M = np.zeros((nv, nv))
        self._b = np.zeros(nv)
        self._full = robot.n == nv and np.array_equal(self._v, np.arange(nv))
        self.M = self._M if self._full else np.zeros((robot.n, robot.n))
        self.bias = self._b if self._full else np.zeros(robot.n)
        # the actuated rows/columns gathered with np.take into M and bias (fancy indexing made
        # a new array per call; mode="clip": np.take's "raise" copies through a buffer)
        self._M_flat = self._M.reshape(-1)  # a view
        self._M_ix = self._v[:, None] * nv + self._v[None, :]

    def update(self, q: NDArray, dq: NDArray) -> tuple[NDArray, NDArray]:
        """(M, b) at (q, q̇), joint order of the robot.

        Args:
            q: Positions of the actuated joints [rad or m], robot joint order.
            dq: Their velocities [rad/s or m/s].

        Returns:
            (M [kg·m² or kg], b = C + G [N·m or N]): the arrays :attr:`M` and :attr:`bias`,
            overwritten by the next call.
        """
        m, d = self.model, self._d
        d.qpos[self._q] = q
        d.qvel[self._v] = dq
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._b)
        mujoco.mj_fullM(m, d, self._M)
        if not self._full:
            np.take(self._M_flat, self._M_ix, out=self.M, mode="clip")
            np.take(self._b, self._v, out=self.bias, mode="clip")
        return self.M, self.bias

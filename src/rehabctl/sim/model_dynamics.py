"""M(q) and b(q, q̇) = C + G from a controller's *own* copy of a MuJoCo model.

A controller must not read the simulator's internal state: it owns a model of the robot and
evaluates it at the measured q, q̇ — as a real controller evaluates its dynamic model.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray


class ModelDynamics:
    """Joint-space inertia and bias forces of the DoFs ``dofs`` of ``model`` (own MjData)."""

    def __init__(self, model: mujoco.MjModel, qpos_ids: NDArray, dofs: NDArray) -> None:
        self.model = model
        self._data = mujoco.MjData(model)
        self._q, self._v = np.asarray(qpos_ids), np.asarray(dofs)
        self._ix = np.ix_(self._v, self._v)
        self._M = np.zeros((model.nv, model.nv))
        self._bias = np.zeros(model.nv)

    def compute(self, q: NDArray, dq: NDArray) -> tuple[NDArray, NDArray]:
        """(M, b) at (q, q̇) — only the passes they need (no collision detection)."""
        m, d = self.model, self._data
        d.qpos[self._q], d.qvel[self._v] = q, dq
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)
        mujoco.mj_fullM(m, d, self._M)
        return self._M[self._ix], self._bias[self._v]

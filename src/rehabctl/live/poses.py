"""The displayed bodies' world poses from the joint positions, with the controller's own
robot model (the same on a simulated device and on a robot: the loop needs no simulator's
ground truth to draw the arm)."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray


def display_bodies(model) -> NDArray:
    """The bodies with geometry, in model order (what the page draws).

    Args:
        model: a ``mujoco.MjModel``.

    Returns:
        Body ids, int64.
    """
    return np.array(sorted({int(b) for b in model.geom_bodyid if int(b) > 0}), dtype=np.int64)


class ModelPoses:
    """Forward kinematics of the displayed bodies at q (a private ``MjData``).

    Args:
        robot: the :class:`rehabctl.robots.Robot` the page draws.
    """

    def __init__(self, robot) -> None:
        self.model = robot.model
        self._d = mujoco.MjData(self.model)
        self._q = np.asarray(robot.qpos_ids)
        self.bodies = display_bodies(self.model)
        # the rows gathered into these (mode="clip": np.take's "raise" copies through a buffer)
        self._pos = np.zeros((len(self.bodies), 3))
        self._quat = np.zeros((len(self.bodies), 4))

    def update(self, q: NDArray, out: NDArray) -> NDArray:
        """Rows (x, y, z, qw, qx, qy, qz) of the displayed bodies at ``q`` into ``out``.

        Args:
            q: joint positions [rad or m].
            out: (n_bodies, 7) buffer.

        Returns:
            ``out``.
        """
        d = self._d
        d.qpos[self._q] = q
        mujoco.mj_kinematics(self.model, d)
        np.take(d.xpos, self.bodies, axis=0, out=self._pos, mode="clip")
        np.take(d.xquat, self.bodies, axis=0, out=self._quat, mode="clip")
        out[:, :3] = self._pos
        out[:, 3:] = self._quat
        return out

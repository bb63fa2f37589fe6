"""How the robot follows the controllers' command: Cartesian impedance at the grip point.

Both families of controllers of the live app end in a Cartesian command for the grip point —
the admittance (VCAC) in the command (x_c, ẋ_c, ẍ_c) itself, the guiding fixture in its proxy
reference — and the robot realises it with the Cartesian impedance of paper 002 (eq. 9–15):

    M_A x̃̈ + (K_D + C_A) x̃̇ + F_el(x̃) = F_h,     x̃ = x − x_c,

with F_el = K_t x̃ (a stiff tracking spring) for the admittance family and the fixture's band
spring for the guiding fixture. On the arms this is :class:`rehabctl.control.impedance.
CartesianImpedance` (the reproduction's controller, orientation held, null space used); the
point robot's Jacobian has no rotational rows, so :class:`PointImpedance` implements the same
law for J = I (then M_A = M, C_A = 0 and eq. 9–10 reduce to τ = M ẍ_c − K_D x̃̇ − F_el + b).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..control.impedance import CartesianImpedance, ImpedanceGains, SenseOutput
from ..robots.models import Robot


class PointImpedance:
    """Eq. (9)–(15) for a Cartesian robot (q = grip displacement, J = I); same API as the
    parts of :class:`CartesianImpedance` the live loop uses (:meth:`sense`, :meth:`torque`)."""

    def __init__(self, robot: Robot, damping: float) -> None:
        import mujoco

        m = robot.model
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        self.n = 3
        self._x0 = d.site_xpos[m.site(robot.ee_site).id] - d.qpos[robot.qpos_ids]
        hid = m.body(robot.handle_body).id
        self._weight = float(m.body_subtreemass[hid]) * np.asarray(m.opt.gravity)
        self._limits = np.asarray(robot.torque_limits, dtype=np.float64)
        self.K_D = float(damping)
        self._out = {k: np.zeros(3) for k in ("x", "x_dot", "force", "torque")}
        self.sensed = SenseOutput(self._out)
        self.tau = np.zeros(3)
        self._a = np.zeros(3)
        self.saturated_steps = 0

    def reset(self) -> None:
        self.saturated_steps = 0

    def sense(self, q: NDArray, dq: NDArray, wrench: NDArray) -> SenseOutput:
        """Grip position/velocity and operator force from q, q̇ and the handle's wrench.

        Args:
            q: the grip's displacement [m].
            dq: the grip's velocity [m/s].
            wrench: the F/T reading (force then torque) [N, N·m]; the operator's wrench is its
                negative, the handle's weight removed from the force.

        Returns:
            :attr:`sensed` (views, overwritten by the next call).
        """
        o = self._out
        np.add(self._x0, q, out=o["x"])
        o["x_dot"][:] = dq
        np.negative(wrench[:3], out=o["force"])
        o["force"] -= self._weight
        np.negative(wrench[3:], out=o["torque"])
        return self.sensed

    def torque(
        self,
        q: NDArray,
        dq: NDArray,
        mass_matrix: NDArray,
        bias: NDArray,
        xd_dot: NDArray,
        xd_ddot: NDArray,
        elastic_force: NDArray,
        dt: float,
    ) -> NDArray:
        """Joint forces τ = M ẍ_d − K_D (q̇ − ẋ_d) − F_el + b, saturated at the torque limits.

        Args:
            q: the grip's displacement [m] (unused: J = I).
            dq: the grip's velocity [m/s].
            mass_matrix: M, (3, 3) [kg].
            bias: the bias forces b [N].
            xd_dot: the reference velocity [m/s].
            xd_ddot: the reference acceleration [m/s²].
            elastic_force: F_el [N].
            dt: control period [s] (unused).

        Returns:
            :attr:`tau` [N] (overwritten by the next call); a saturated step is counted in
            :attr:`saturated_steps`.
        """
        a = self._a
        np.dot(mass_matrix, xd_ddot, out=self.tau)
        np.subtract(dq, xd_dot, out=a)
        a *= -self.K_D
        self.tau += a
        self.tau -= elastic_force
        self.tau += bias
        lim = self._limits
        if np.any(np.abs(self.tau) > lim):
            self.saturated_steps += 1
            np.clip(self.tau, -lim, lim, out=self.tau)
        return self.tau


def make_impedance(
    robot: Robot, gains: ImpedanceGains, orientation: NDArray | None = None
) -> CartesianImpedance | PointImpedance:
    """The Cartesian impedance of the robot (module doc): K_D from ``gains.damping``.

    Args:
        robot: the robot.
        gains: the impedance gains (for the point robot, the mean of the damping's diagonal).
        orientation: the grip orientation held (3×3), or None for the grip's initial one.

    Returns:
        :class:`PointImpedance` for the point robot, else :class:`CartesianImpedance`.
    """
    if robot.name == "point":
        return PointImpedance(robot, float(np.mean(np.diag(np.atleast_2d(gains.damping)))))
    return CartesianImpedance.from_robot(robot, orientation, gains)

"""The fixed flange orientations of the payload maps (paper 002 Fig. 2: down, horizontal, up).

The orientation is that of the handle frame (the grip site; its z axis is the handle's axis,
pointing out of the flange). The paper prints no matrices, so they are defined here:

* ``down``: handle axis z_s = −e_z (the flange faces the floor). The rotation about that axis is
  taken from the arm's home pose (its x_s projected onto the horizontal plane); for the Panda at
  its "ready" pose that is exactly the home orientation.
* ``horizontal``: R_y(−π/2)·R_down, so z_s = +e_x: the handle points forward, away from the
  base, towards a patient seated in front of the robot (the fixed world direction +x is used
  everywhere on the map, as the paper's "constant orientation γ̄").
* ``up``: R_y(π)·R_down, so z_s = +e_z.

Any other rotation can be used through :class:`FlangeOrientation` directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError
from .arm import Arm, as_arm

NAMES = ("down", "horizontal", "up")


@dataclass(frozen=True, eq=False)
class FlangeOrientation:
    """A named constant rotation of the handle frame (3×3, columns = handle axes in world)."""

    name: str
    rotation: NDArray

    def __post_init__(self) -> None:
        R = np.array(self.rotation, dtype=np.float64)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ParameterError(f"'rotation' of {self.name!r} must be a finite 3×3 matrix")
        if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-9 or np.linalg.det(R) < 0.0:
            raise ParameterError(f"'rotation' of {self.name!r} must be a rotation matrix")
        R.setflags(write=False)
        object.__setattr__(self, "rotation", R)

    @property
    def axis(self) -> NDArray:
        """The handle axis z_s in the world frame."""
        return self.rotation[:, 2].copy()


def _ry(a: float) -> NDArray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def flange_down(arm: Arm) -> NDArray:
    """R_down of the module doc for ``arm``.

    Args:
        arm: The arm; its home pose gives the rotation about the vertical handle axis.

    Returns:
        R_down, the handle-frame rotation (3, 3) with z_s = −e_z and x_s the home pose's x_s
        projected onto the horizontal plane (y_s if that is vertical).
    """
    _, R = arm.site_pose(arm.home)
    x = R[:, 0] - R[2, 0] * np.array([0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-6:  # home x axis vertical: use y instead
        x = R[:, 1] - R[2, 1] * np.array([0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def orientation(robot, name: str | ArrayLike) -> FlangeOrientation:
    """``"down"``, ``"horizontal"`` or ``"up"`` for ``robot`` (module doc), or a 3×3 matrix.

    Args:
        robot: A :class:`rehabctl.robots.Robot` or :class:`~rehabctl.placement.arm.Arm`
            (only used for a named orientation).
        name: One of :data:`NAMES`, or a 3×3 rotation matrix (named ``"custom"``).

    Returns:
        The :class:`FlangeOrientation`.
    """
    if not isinstance(name, str):
        return FlangeOrientation("custom", np.asarray(name, dtype=np.float64))
    if name not in NAMES:
        raise ParameterError(f"'orientation' must be one of {NAMES} or a 3×3 matrix, got {name!r}")
    R = flange_down(as_arm(robot))
    turn = {"down": 0.0, "horizontal": -np.pi / 2, "up": np.pi}[name]
    return FlangeOrientation(name, _ry(turn) @ R)


def orientations(robot, names: tuple[str, ...] = NAMES) -> dict[str, FlangeOrientation]:
    """Several :func:`orientation` at once, keyed by name.

    Args:
        robot: A :class:`rehabctl.robots.Robot` or :class:`~rehabctl.placement.arm.Arm`.
        names: The orientation names.

    Returns:
        Name → :class:`FlangeOrientation`.
    """
    return {n: orientation(robot, n) for n in names}

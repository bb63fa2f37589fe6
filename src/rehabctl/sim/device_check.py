"""The check the simulation loops make of the device they are given (``sim`` ranks below
``devices``, so it cannot import :class:`rehabctl.devices.SimulatedDevice` to test against)."""

from __future__ import annotations

from ..errors import ParameterError
from ..robots.models import Robot

_SEAM = ("read", "write", "apply_hand_force", "grip")


def require_simulated_device(device: object) -> None:
    """Refuse anything but a simulated device (a Robot with a hint to wrap it).

    Args:
        device: What the loop was given.

    Raises:
        ParameterError: ``device`` is a Robot, or lacks the seam and the hand port.
    """
    if isinstance(device, Robot):
        raise ParameterError(
            "'device' must be a simulated device, e.g. "
            f"rehabctl.devices.mujoco_device.MujocoDevice({device.name}()), got a Robot"
        )
    if not all(hasattr(type(device), a) for a in _SEAM):
        raise ParameterError(f"'device' must be a SimulatedDevice, got {device!r}")

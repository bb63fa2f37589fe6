"""The device seam (see :mod:`rehabctl.devices.base`): one small interface between a control
loop and a robot, simulated or real, named by URL.

* :class:`Device`, :class:`SimulatedDevice`, :class:`Reading`, :class:`DeviceState`,
  :class:`Fault`, :class:`WrenchSource` — the interface (docs/devices.md says what an adapter
  must do);
* :func:`open_device` — a device by URL: ``sim:panda``, ``sim:ur10``, ``sim:point`` (MuJoCo,
  :class:`MujocoDevice`) or ``franka://HOST`` (a Franka arm through libfranka,
  :class:`rehabctl.devices.franka.FrankaDevice`); :func:`make_device` — the ``sim:`` devices by
  bare name, as before;
* wrench sources: :mod:`rehabctl.devices.wrench` (the robot's estimate, a simulated hand) and
  :mod:`rehabctl.devices.ati` (an ATI Net F/T sensor over UDP).

Importing this package imports neither MuJoCo nor :mod:`rehabctl.sim`: the simulated devices
load on first use (``MujocoDevice``, ``point_robot``, ``make_device``), so a process that drives
a real robot never loads a simulator.
"""

from __future__ import annotations

from typing import Any

from ..errors import ParameterError
from .base import Device, DeviceState, Fault, Reading, SimulatedDevice, WrenchSource

ROBOTS = ("panda", "ur10", "point")
#: the URL forms :func:`open_device` accepts (HOST: an address or a host name)
DEVICE_URLS = ("sim:panda", "sim:ur10", "sim:point", "franka://HOST")

_LAZY = {"MujocoDevice": ".mujoco_device", "point_robot": ".point"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_robot(name: str):
    """The :class:`rehabctl.robots.Robot` of a simulated device name (``ROBOTS``).

    Args:
        name: ``"panda"``, ``"ur10"`` or ``"point"``.

    Returns:
        A new robot model.

    Raises:
        ParameterError: ``name`` is not one of ``ROBOTS``.
    """
    from ..robots import panda, ur10
    from .point import point_robot

    makers = {"panda": panda, "ur10": ur10, "point": point_robot}
    if name not in makers:
        raise ParameterError(f"'robot' must be one of {', '.join(ROBOTS)}, got {name!r}")
    return makers[name]()


def make_device(name: str, **options):
    """A simulated device by name (``"panda"``, ``"ur10"``, ``"point"``): ``sim:NAME``.

    Args:
        name: one of ``ROBOTS``.
        **options: passed to :class:`MujocoDevice` (e.g. ``paced=True``).

    Returns:
        A :class:`MujocoDevice`.
    """
    from .mujoco_device import MujocoDevice

    return MujocoDevice(make_robot(name), **options)


def parse_device_url(url: str) -> tuple[str, str]:
    """(scheme, target) of a device URL: ``("sim", "panda")`` or ``("franka", "HOST")``.

    Args:
        url: one of :data:`DEVICE_URLS`.

    Returns:
        The scheme and what it names; a :class:`ParameterError` naming ``url`` otherwise.
    """
    if not isinstance(url, str):
        raise ParameterError(f"'url' must be a device URL ({', '.join(DEVICE_URLS)}), got {url!r}")
    if url.startswith("sim:"):
        name = url[4:]
        if name in ROBOTS:
            return "sim", name
    elif url.startswith("franka://"):
        host = url[len("franka://") :].rstrip("/")
        if host and "/" not in host and ":" not in host and " " not in host:
            return "franka", host
        raise ParameterError(
            f"'url' {url!r}: franka:// takes a host only (libfranka's port 1337 is fixed)"
        )
    raise ParameterError(f"'url' must be one of {', '.join(DEVICE_URLS)}, got {url!r}")


def open_device(url: str, *, wrench: WrenchSource | None = None, **options) -> Device:
    """The device a URL names (module doc); not yet started (call ``reset()``).

    Args:
        url: ``sim:panda``, ``sim:ur10``, ``sim:point`` or ``franka://HOST``.
        wrench: the wrench source of a ``franka://`` device (default: the robot's estimate);
            simulated devices measure the wrench with their simulated F/T sensor.
        **options: passed to the device class (:class:`MujocoDevice`:
            ``paced``; :class:`~rehabctl.devices.franka.FrankaDevice`: ``late_limit``,
            ``realtime``, …).

    Returns:
        A :class:`Device`.
    """
    scheme, target = parse_device_url(url)
    if scheme == "sim":
        if wrench is not None:
            raise ParameterError(
                "'wrench': a sim: device measures the handle with its simulated F/T sensor "
                "(drive its hand port instead)"
            )
        return make_device(target, **options)
    from .franka import FrankaDevice

    return FrankaDevice(target, wrench=wrench, **options)


__all__ = [
    "DEVICE_URLS",
    "ROBOTS",
    "Device",
    "DeviceState",
    "Fault",
    "MujocoDevice",
    "Reading",
    "SimulatedDevice",
    "WrenchSource",
    "make_device",
    "make_robot",
    "open_device",
    "parse_device_url",
    "point_robot",
]

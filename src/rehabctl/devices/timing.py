"""Timing and holding through the device seam: ``rehabctl device check`` and
``rehabctl bench --device URL``.

* :func:`hold` — hold the arm still where it stands for a while (a joint-space PD about the
  starting pose with the gains of libfranka's joint-impedance example, K = (600, 600, 600, 600,
  250, 150, 50) N·m/rad, D = (50, 50, 50, 50, 30, 25, 15) N·m·s/rad; the robot compensates
  gravity itself, a simulated device gets g(q) from the controller's model) and report the drift,
  the periods of the robot's clock, the faults and libfranka's success rate.
* :func:`bench` — the cycle compute of paper 002's controller, state in → torque out: each cycle
  reads the device, takes M(q) and C q̇ from the robot's model (libfranka's ``mass`` and
  ``coriolis``; the MuJoCo controller model for ``sim:``), runs the Cartesian impedance
  (:class:`rehabctl.control.impedance.CartesianImpedance`, ``sense`` then ``torque``) holding the
  starting grip pose with a 500 N/m spring, and writes the torque. ``compute`` is the wall time
  from :meth:`Device.read` returning to :meth:`Device.write` being called; ``write`` the time
  inside :meth:`Device.write` (filter, rate limiter, ``writeOnce``); ``period`` the robot's clock
  between consecutive reads; the real-time factor is the robot's time over the wall time (1 on a
  real robot; franka-sim's own pace).
"""

from __future__ import annotations

import time

import numpy as np

from .._validate import positive
from .base import Device, DeviceState, Fault

HOLD_STIFFNESS = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
HOLD_DAMPING = (50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0)
#: the spring that holds the grip position in :func:`bench` [N/m]
BENCH_STIFFNESS = 500.0


def hold_torque(q_ref, q, dq, K, D, out, tmp):
    """The joint-space PD of a hold, τ = K (q_ref − q) − D q̇, into ``out`` (nothing allocated).

    Args:
        q_ref: the joint positions held [rad].
        q: the measured joint positions [rad].
        dq: the measured joint velocities [rad/s].
        K: the stiffness per joint [N·m/rad].
        D: the damping per joint [N·m·s/rad].
        out: the torque buffer.
        tmp: scratch of the same shape.

    Returns:
        ``out``.
    """
    np.subtract(q_ref, q, out=out)
    out *= K
    out -= np.multiply(D, dq, out=tmp)
    return out


def _gravity_fn(dev: Device):
    """τ_g(q, q̇) the device needs on top of the controller's torque (0 on a Franka)."""
    if hasattr(dev, "robot") and hasattr(dev, "sim"):  # a MujocoDevice
        from ..sim.model_dynamics import ModelDynamics

        md = ModelDynamics(dev.robot)
        return lambda q, dq: md.update(q, dq)[1]
    zero = np.zeros(dev.n)
    return lambda q, dq: zero


def _stats(values, scale: float = 1e3) -> dict:
    a = np.asarray(values, dtype=np.float64) * scale
    if a.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
        "n": int(a.size),
    }


def _device_report(dev: Device, periods, wall: float, robot_time: float) -> dict:
    out = {
        "state": dev.state.name,
        "faults": str(dev.faults) if dev.faults else "NONE",
        "error": getattr(dev, "last_error", None),
        "period_ms": _stats(periods),
        "realtime_factor": robot_time / wall if wall > 0 else float("nan"),
    }
    keys = ("success_rate", "min_success_rate", "mean_success_rate", "late_cycles",
            "rate_limited_cycles")  # fmt: skip
    for key in keys:
        if hasattr(dev, key):
            out[key] = getattr(dev, key)
    out.update(wait_times_ms(dev))
    return out


#: a robot device's record of its longest wait between two states (FrankaDevice)
WAIT_KEYS = ("longest_wait", "longest_wait_cpu", "longest_wait_thread_cpu")


def wait_times_ms(dev: Device) -> dict[str, float]:
    """Whose time a lost cycle was: the device's longest wall time between two states, this
    process's CPU time in it and the driving thread's, as ``<key>_ms`` (empty for a device that
    does not record them, e.g. ``sim:``).

    Args:
        dev: the device.

    Returns:
        ``{"longest_wait_ms": …, "longest_wait_cpu_ms": …, "longest_wait_thread_cpu_ms": …}``.
    """
    return {f"{k}_ms": float(getattr(dev, k)) * 1e3 for k in WAIT_KEYS if hasattr(dev, k)}


def hold(dev: Device, seconds: float = 2.0) -> dict:
    """Hold the arm still where it stands for ``seconds`` (module doc).

    Args:
        dev: a device, reset (RUNNING).
        seconds: how long, in the robot's time [s].

    Returns:
        ``max_drift_rad``, ``period_ms`` (p50/p99/max), ``realtime_factor``, ``state``,
        ``faults`` and, for a Franka, libfranka's ``success_rate`` (last) and
        ``min_success_rate``.
    """
    positive("seconds", seconds)
    K, D = np.asarray(HOLD_STIFFNESS[: dev.n]), np.asarray(HOLD_DAMPING[: dev.n])
    if dev.n != 7:
        K, D = np.full(dev.n, 600.0), np.full(dev.n, 50.0)
    g = _gravity_fn(dev)
    r = dev.read()
    q0, t0, w0 = r.q.copy(), r.t, time.perf_counter()
    drift, periods, t_last = 0.0, [], r.t
    tau, tmp = np.zeros(dev.n), np.zeros(dev.n)
    while r.t - t0 < seconds and dev.state == DeviceState.RUNNING:
        hold_torque(q0, r.q, r.dq, K, D, tau, tmp)
        tau += g(r.q, r.dq)
        dev.write(tau)
        r = dev.read()
        periods.append(r.t - t_last)
        t_last = r.t
        drift = max(drift, float(np.abs(np.subtract(r.q, q0, out=tmp), out=tmp).max()))
    out = _device_report(dev, periods, time.perf_counter() - w0, r.t - t0)
    out["max_drift_rad"] = drift
    out["seconds"] = r.t - t0
    return out


def controller_for(dev: Device, q: np.ndarray):
    """Paper 002's Cartesian impedance on the Panda model (the FR3's kinematics are the Panda's),
    holding the grip orientation it has at q; compiled here, before the robot is commanded.

    Args:
        dev: the device (a simulated device brings its own robot model).
        q: the joint configuration the hold starts from [rad].

    Returns:
        (robot model, :class:`~rehabctl.control.impedance.CartesianImpedance`).
    """
    from ..control.impedance import CartesianImpedance
    from ..robots import panda

    robot = dev.robot if hasattr(dev, "sim") else panda()
    R = np.array(robot.fk(jacobian=True)(q)[1])
    return robot, CartesianImpedance.from_robot(robot, R)


def bench(dev: Device, seconds: float = 60.0, controller=None) -> dict:
    """Time paper 002's controller through the device (module doc).

    Args:
        dev: a reset (RUNNING) device: a Franka (through libfranka) or a paced simulated one.
        seconds: how long, in the robot's time [s].
        controller: (robot, impedance) from :func:`controller_for`, built before the device
            was reset (building it compiles kernels: seconds without a command would end a
            Franka's motion); None builds it here.

    Returns:
        ``compute_ms`` and ``write_ms`` (p50/p99/max/n), ``period_ms``, ``realtime_factor``,
        ``state``, ``faults``, ``max_position_error_m`` and, for a Franka, libfranka's success
        rates.
    """
    positive("seconds", seconds)
    r = dev.read()
    robot, imp = controller_for(dev, r.q) if controller is None else controller
    franka = hasattr(dev, "mass_matrix")
    if franka:
        model = None
    else:
        from ..sim.model_dynamics import ModelDynamics

        model = ModelDynamics(robot)
    sensed = imp.sense(r.q, r.dq, r.wrench)
    x_d = sensed.x.copy()
    zero3 = np.zeros(3)
    f_el = np.zeros(3)
    compute, writes, periods = [], [], []
    t0, t_last, w0 = r.t, r.t, time.perf_counter()
    err = 0.0
    dt = dev.dt
    while r.t - t0 < seconds and dev.state == DeviceState.RUNNING:
        a = time.perf_counter()
        if franka:
            M, b = dev.mass_matrix(), dev.coriolis()  # the robot adds g(q) itself
        else:
            M, b = model.update(r.q, r.dq)
        s = imp.sense(r.q, r.dq, r.wrench)
        np.subtract(s.x, x_d, out=f_el)
        err = max(err, float(np.linalg.norm(f_el)))
        f_el *= BENCH_STIFFNESS
        tau = imp.torque(r.q, r.dq, M, b, zero3, zero3, f_el, dt)
        w = time.perf_counter()
        dev.write(tau)
        e = time.perf_counter()
        compute.append(w - a)
        writes.append(e - w)
        r = dev.read()
        periods.append(r.t - t_last)
        t_last = r.t
    out = _device_report(dev, periods, time.perf_counter() - w0, r.t - t0)
    out["compute_ms"] = _stats(compute)
    out["write_ms"] = _stats(writes)
    out["max_position_error_m"] = err
    out["seconds"] = r.t - t0
    out["controller"] = f"CartesianImpedance ({imp.backend}), 500 N/m hold"
    return out


def run(url: str, seconds: float = 60.0, *, beside: str | None = "sim:panda") -> list[dict]:
    """``rehabctl bench --device URL``: :func:`bench` on the device, then on ``beside``.

    Args:
        url: a device URL (``franka://HOST`` or ``sim:…``).
        seconds: the run's length in the robot's time [s].
        beside: a second device to time the same way (None: only ``url``).

    Returns:
        One result per device, each with its ``device`` URL.
    """
    from . import open_device

    results = []
    for u in [url] if beside in (None, url) else [url, beside]:
        sim = u.startswith("sim:")
        dev = open_device(u, **({"paced": True} if sim else {}))
        try:
            q = dev.home if sim else np.asarray(dev.info()["q"])
            ctl = controller_for(dev, q)
            dev.reset()
            res = bench(dev, seconds, ctl)
        finally:
            dev.close()
        res["device"] = u
        results.append(res)
    return results


__all__ = ["Fault", "bench", "controller_for", "hold", "hold_torque", "run"]

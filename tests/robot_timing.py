"""Whose time a lost command was: the tests that drive franka-sim at 1 kHz on a shared machine.

The robot aborts a motion when 20 commands in a row miss their 1 ms cycle
(``communication_constraints_violation``). On a real set-up the robot has a computer of its own
and the controller a real-time kernel; here franka-sim, the controller and the test run share
two cores of a virtual machine, whose hypervisor can take a core away for tens of
milliseconds. Such a fault says nothing about rehabctl, and a test that failed on it would fail
for the machine. A fault that *is* rehabctl's — the loop busy for 20 ms (a garbage-collector
pause, a slow kernel) — must still fail the test. :class:`rehabctl.devices.franka.FrankaDevice`
records the longest wall time between two states it read and this process's CPU time (every
thread) within it, and :func:`host_stall` tells the two apart from them.
"""

from __future__ import annotations

#: the robot's bound: 20 lost cycles of 1 ms
ROBOT_WINDOW_MS = 20.0
#: a wait spent less than this share on the CPU was not the process working
CPU_SHARE = 0.5
#: how many times a test may run a robot motion that the host stalled
ATTEMPTS = 3


def host_stall(info: dict) -> str | None:
    """Why a device fault was the host's, or None when it may be the process's (or a reflex).

    Args:
        info: a session's fault record (``DeviceFaulted.info``): ``error``, ``longest_wait_ms``,
            ``longest_wait_cpu_ms`` and ``late_cycles`` (states read more than 1.5 ms apart in
            the robot's clock).

    Returns:
        A one-line reason when the fault is a lost-command abort in which this process either
        answered every state within the robot's window (the server missed commands that were
        sent) or waited mostly off the CPU (it was not running), or a torque discontinuity
        after the robot's clock skipped a cycle; else None.
    """
    error = str(info.get("error"))
    late = info.get("late_cycles") or 0
    if "controller_torque_discontinuity" in error and late > 0:
        # every command rehabctl sent was within 1 N·m of the tau_J_d of the state it answered
        # (its rate limiter, against the state as libfranka's is); the robot found a larger
        # step against its own record of the commands, and after a skipped cycle that record
        # and the states are out of step (franka-sim applies a command that answered late
        # but does not record it). Where exactly the two parted is not visible from here
        return f"a torque discontinuity after the robot's clock skipped {late} cycle(s)"
    if "communication_constraints_violation" not in error:
        return None
    wait, cpu = info.get("longest_wait_ms"), info.get("longest_wait_cpu_ms")
    if wait is None or cpu is None:
        return None
    if wait < ROBOT_WINDOW_MS:
        return f"lost commands, yet the loop answered every state within {wait:.1f} ms"
    if cpu < CPU_SHARE * wait:
        return f"lost commands while the process waited {wait:.1f} ms, {cpu:.1f} ms on the CPU"
    return None


def without_host_stalls(sim, attempt):
    """Run ``attempt(k)`` (k = 0, 1, …) until a run the host did not stall, at most
    :data:`ATTEMPTS` times, each repeat on a fresh franka-sim (an aborted motion may leave the
    arm moving: a repeat of a torque-step session once began its approach on a spinning joint 7
    and tripped the velocity reflex).

    Args:
        sim: the :class:`rehabctl.devices.franka_sim.FrankaSim` the runs use.
        attempt: ``k → (result, fault record or None)``; None for a run without a fault.

    Returns:
        The result of the first run the host did not stall (which may still have failed:
        the caller asserts on it).
    """
    for k in range(ATTEMPTS):
        result, info = attempt(k)
        why = None if info is None else host_stall(info)
        if why is None:
            return result
        print(f"attempt {k + 1}: the host stalled the robot's loop ({why}); again")
        sim.stop()
        sim.start()
    raise AssertionError(f"the host stalled all {ATTEMPTS} attempts; the last: {result!r}")

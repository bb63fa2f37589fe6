"""franka-sim, the test partner of ``franka://``: a simulator of the libfranka network protocol.

`franka-sim <https://pypi.org/project/franka-sim/>`_ (PyPI, 1.1.7) serves the Franka Control
Interface's protocol — TCP commands on port 1337, UDP robot states at 1 kHz — on a MuJoCo model
of the FR3, so pylibfranka (and therefore :class:`rehabctl.devices.franka.FrankaDevice`) talks to
it exactly as to a real arm. It pins ``numpy==1.26.4`` and ``mujoco<3.3``, so it runs as what it
stands for, another machine: a separate process in its own virtual environment, never in
rehabctl's. This module

* creates and caches that environment (:func:`ensure_venv`: ``python3 -m venv``, then
  ``pip install franka-sim==1.1.7`` from PyPI, the only download; cached under
  :func:`cache_dir`, outside the repository);
* writes the checked local arm model (:func:`write_model`): franka-sim would download the
  Menagerie FR3 through ``robot_descriptions``, so ``$FR3_MJCF`` points at a model compiled from
  the ``fr3.urdf`` franka-sim ships, its mesh geoms removed (kinematics, inertias, joint limits
  and the URDF's joint friction 0.2 N·m kept) and the joint armature and viscous damping of the
  MuJoCo Menagerie ``franka_fr3`` model added (class ``fr3``: ``armature="0.1" damping="1"``) —
  without them the bare URDF arm drifts under a zero command (docs/devices.md has the numbers);
* starts and stops the server (:class:`FrankaSim`) on 127.0.0.1 with communication constraints
  and motion limits enforced, waiting for readiness by polling the command port.

The FCI port is fixed (libfranka connects to 1337), so one simulated robot serves a host at a
time, as one real robot would.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..errors import ParameterError, RehabctlError

FRANKA_SIM_VERSION = "1.1.7"
#: libfranka's command port (fixed in libfranka: research_interface::robot::kCommandPort)
FCI_PORT = 1337
#: joint armature [kg·m²] and viscous damping [N·m·s/rad] of the MuJoCo Menagerie franka_fr3
#: model (fr3.xml, default class "fr3"), added to the mesh-less URDF arm
MENAGERIE_ARMATURE = 0.1
MENAGERIE_DAMPING = 1.0
#: link 7 → flange along z [m] (the Panda/FR3 kinematics, d_F)
FLANGE_OFFSET = 0.107

_MODEL_SCRIPT = r"""
import re, sys
from pathlib import Path
import mujoco, franka_sim
out, armature, damping = Path(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
text = (Path(franka_sim.__file__).parent / "models" / "fr3.urdf").read_text()
text = re.sub(r"<visual\b.*?</visual>", "", text, flags=re.S)
text = re.sub(r"<collision\b.*?</collision>", "", text, flags=re.S)
spec = mujoco.MjSpec.from_string(text)
for j in spec.joints:
    j.armature = armature
    j.damping = damping
spec.compile()
out.write_text(spec.to_xml())
print(len(spec.joints))
"""


class FrankaSimError(RehabctlError):
    """franka-sim could not be installed, modelled or started (the message says which)."""


def cache_dir() -> Path:
    """Where the franka-sim environment and model live: ``$REHABCTL_CACHE`` or the user cache.

    Returns:
        ``<cache>/franka-sim-<version>`` (not created here).
    """
    base = os.environ.get("REHABCTL_CACHE")
    if not base:
        import platformdirs

        base = platformdirs.user_cache_dir("rehabctl")
    return Path(base) / f"franka-sim-{FRANKA_SIM_VERSION}"


def _venv_python(root: Path) -> Path:
    return root / "venv" / "bin" / "python"


@contextlib.contextmanager
def _locked(root: Path):
    import fcntl

    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def ensure_venv(root: Path | None = None, *, quiet: bool = True) -> Path:
    """Create (once) the virtual environment with ``franka-sim==1.1.7``; its python.

    Args:
        root: the cache folder (default :func:`cache_dir`).
        quiet: hide pip's output.

    Returns:
        The environment's python interpreter.
    """
    root = cache_dir() if root is None else Path(root)
    py = _venv_python(root)
    marker = root / "venv" / ".rehabctl-ready"
    if marker.exists() and py.exists():
        return py
    with _locked(root):
        if marker.exists() and py.exists():
            return py
        venv = str(root / "venv")
        pkg = f"franka-sim=={FRANKA_SIM_VERSION}"
        pip = ["--disable-pip-version-check", "-q", "install", pkg]
        made = _run([sys.executable, "-m", "venv", "--clear", venv], quiet)
        if made.returncode:  # Debian without python3-venv (no ensurepip): this pip installs
            _check(_run([sys.executable, "-m", "venv", "--clear", "--without-pip", venv], quiet))
            _check(_run([sys.executable, "-m", "pip", "--python", str(py), *pip], quiet))
        else:
            _check(_run([str(py), "-m", "pip", *pip], quiet))
        marker.write_text(FRANKA_SIM_VERSION)
    return py


def _run(cmd: list[str], quiet: bool) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, capture_output=quiet, text=True, check=False)
    r.args = cmd
    return r


def _check(r: subprocess.CompletedProcess) -> None:
    if r.returncode:
        tail = (r.stderr or r.stdout or "")[-2000:]
        raise FrankaSimError(f"{' '.join(r.args[:5])} … failed ({r.returncode}): {tail}")


def write_model(
    root: Path | None = None,
    *,
    armature: float = MENAGERIE_ARMATURE,
    damping: float = MENAGERIE_DAMPING,
) -> Path:
    """Write the local FR3 MJCF (module doc) for ``$FR3_MJCF``; its path.

    Args:
        root: the cache folder (default :func:`cache_dir`).
        armature: joint armature [kg·m²] (0 gives the bare URDF arm).
        damping: joint viscous damping [N·m·s/rad] (the URDF's 0.003 is replaced).

    Returns:
        The MJCF file (rewritten only when missing).
    """
    for name, value in (("armature", armature), ("damping", damping)):
        if not (value >= 0.0 and value < float("inf")):
            raise ParameterError(f"'{name}' must be a finite number ≥ 0, got {value!r}")
    root = cache_dir() if root is None else Path(root)
    py = ensure_venv(root)
    out = root / f"fr3_armature{armature:g}_damping{damping:g}.xml"
    if out.exists():
        return out
    with _locked(root):
        tmp = out.with_suffix(".tmp")
        r = subprocess.run(
            [str(py), "-c", _MODEL_SCRIPT, str(tmp), repr(armature), repr(damping)],
            capture_output=True,
            text=True,
            check=False,
        )
        if r.returncode or r.stdout.strip() != "7":
            raise FrankaSimError(f"building the FR3 model failed: {r.stderr[-2000:]}")
        tmp.replace(out)
    return out


def port_open(host: str, port: int = FCI_PORT, timeout: float = 0.2) -> bool:
    """Whether a TCP connection to (host, port) is accepted right now.

    Args:
        host: The address.
        port: The TCP port (default the FCI command port 1337).
        timeout: How long to wait for the connection [s].

    Returns:
        True if the connection was accepted.
    """
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


def _child_setup(priority: int | None):
    """What the child runs before franka-sim starts (:class:`subprocess.Popen`'s
    ``preexec_fn``).

    * SIGINT back to its default, so that franka-sim's Python installs its Ctrl+C handler (a
      process started in the background inherits SIGINT ignored, and then
      :meth:`FrankaSim.stop`'s SIGINT would wait out its grace period);
    * SCHED_FIFO ``priority`` where permitted (every thread franka-sim starts inherits it).

    Args:
        priority: the real-time priority, or None for normal scheduling.

    Returns:
        The function to run in the child.
    """

    def setup() -> None:
        import signal

        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if priority is not None and hasattr(os, "sched_setscheduler"):
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            except OSError:  # not permitted: normal scheduling (FrankaSim.scheduler says so)
                pass

    return setup


class FrankaSim:
    """One franka-sim server process on 127.0.0.1:1337 (module doc).

    Args:
        enforce_comm_constraints: abort a motion after 20 lost command cycles, as the FCI does.
        enforce_motion_limits: abort a motion on a joint position, velocity, acceleration, jerk
            or torque-rate limit violation (the robot's reflexes).
        model: the MJCF for ``$FR3_MJCF`` (default :func:`write_model`'s checked model).
        root: the cache folder (default :func:`cache_dir`).
        host: the address to bind (loopback by default).
        priority: SCHED_FIFO priority of the server where permitted, None for normal
            scheduling. A robot has a computer of its own; franka-sim shares this one. At
            normal priority a browser loading the live page on 2 cores starved the server's
            threads: it received our commands after the cycles they answered and aborted the
            motion (``communication_constraints_violation``) although the loop had answered
            every state in time. 40 is below the control loop's 50
            (:func:`rehabctl.live.rt.make_realtime`), which must win. franka-sim sleeps
            between its cycles (~0.3 of a core), so it leaves the other processes their share.

    Use as a context manager, or :meth:`start` / :meth:`stop`. :attr:`log_path` holds the
    server's output (its "x real time" lines among it).
    """

    def __init__(
        self,
        *,
        enforce_comm_constraints: bool = True,
        enforce_motion_limits: bool = True,
        model: Path | None = None,
        root: Path | None = None,
        host: str = "127.0.0.1",
        priority: int | None = 40,
    ) -> None:
        if priority is not None and not (isinstance(priority, int) and 1 <= priority <= 99):
            raise ParameterError(f"'priority' must be an int in [1, 99] or None, got {priority!r}")
        self.priority = priority
        self.enforce_comm_constraints = bool(enforce_comm_constraints)
        self.enforce_motion_limits = bool(enforce_motion_limits)
        self.root = cache_dir() if root is None else Path(root)
        self.model = model
        self.host = host
        self.process: subprocess.Popen | None = None
        self.log_path: Path | None = None

    @property
    def scheduler(self) -> str:
        """The running server's scheduling: ``SCHED_FIFO 40``, ``normal`` or ``not running``."""
        if self.process is None or self.process.poll() is not None:
            return "not running"
        try:
            if os.sched_getscheduler(self.process.pid) == os.SCHED_FIFO:
                return f"SCHED_FIFO {os.sched_getparam(self.process.pid).sched_priority}"
        except OSError:
            return "not running"
        return "normal"

    @property
    def url(self) -> str:
        """The device URL of this robot (``franka://127.0.0.1``)."""
        return f"franka://{self.host}"

    def command(self) -> list[str]:
        """The server's command line (the environment's python, ``franka_sim.run_server``).

        Returns:
            The argument list for :class:`subprocess.Popen`.
        """
        cmd = [str(_venv_python(self.root)), "-m", "franka_sim.run_server", "--no-gripper"]
        cmd += ["--port", str(FCI_PORT)]
        cmd.append("--enforce-comm-constraints" if self.enforce_comm_constraints else
                   "--no-enforce-comm-constraints")  # fmt: skip
        cmd.append("--enforce-motion-limits" if self.enforce_motion_limits else
                   "--no-enforce-motion-limits")  # fmt: skip
        return cmd

    def start(self, timeout: float = 120.0) -> FrankaSim:
        """Start the server and wait until its command port accepts connections.

        Args:
            timeout: how long to wait for readiness [s].

        Returns:
            self.
        """
        if self.process is not None and self.process.poll() is None:
            return self
        if port_open(self.host):
            raise FrankaSimError(
                f"something already listens on {self.host}:{FCI_PORT} (another robot or "
                "franka-sim); stop it first"
            )
        ensure_venv(self.root)
        model = self.model if self.model is not None else write_model(self.root)
        env = dict(os.environ, FR3_MJCF=str(model), PYTHONUNBUFFERED="1")
        fd, name = tempfile.mkstemp(prefix="franka-sim-", suffix=".log")
        self.log_path = Path(name)
        with os.fdopen(fd, "w") as log:
            self.process = subprocess.Popen(
                self.command(),
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,  # its own process group: a Ctrl+C aimed at us stays ours
                preexec_fn=_child_setup(self.priority),  # SIGINT default, the priority
            )
        deadline = time.monotonic() + timeout
        while not port_open(self.host):
            if self.process.poll() is not None:
                raise FrankaSimError(
                    f"franka-sim exited ({self.process.returncode}) before it was ready:\n"
                    + self.log_tail()
                )
            if time.monotonic() > deadline:
                self.stop()
                raise FrankaSimError(
                    f"franka-sim not ready after {timeout:g} s:\n" + self.log_tail()
                )
            time.sleep(0.05)
        return self

    @staticmethod
    def device_options() -> dict:
        """Options of :class:`~rehabctl.devices.franka.FrankaDevice` for this simulator:
        franka-sim 1.1.7 publishes ``O_T_EE`` at link 7's origin, 0.107 m (the flange offset)
        before the flange, where libfranka's model and a real robot put it.

        Returns:
            ``{"ee_offset": FLANGE_OFFSET}`` [m].
        """
        return {"ee_offset": FLANGE_OFFSET}

    def alive(self) -> bool:
        """Whether the server process runs.

        Returns:
            True while the process has been started and not exited.
        """
        return self.process is not None and self.process.poll() is None

    def kill(self) -> None:
        """Kill the server at once (SIGKILL): the robot vanishes mid-run."""
        if self.alive():
            self.process.kill()
            self.process.wait(10)

    def stop(self, grace: float = 20.0) -> None:
        """Stop the server (SIGINT, then SIGKILL after ``grace`` seconds), and wait up to 10 s
        for its port to close. Nothing happens if it does not run.

        Args:
            grace: How long to wait after SIGINT before SIGKILL [s].
        """
        p = self.process
        if p is None or p.poll() is not None:
            return
        import signal

        p.send_signal(signal.SIGINT)
        try:
            p.wait(grace)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(10)
        deadline = time.monotonic() + 10.0
        while port_open(self.host) and time.monotonic() < deadline:
            time.sleep(0.05)

    def log_tail(self, chars: int = 4000) -> str:
        """The end of the server's output.

        Args:
            chars: How many characters to return at most.

        Returns:
            The last ``chars`` characters of the log ("" before :meth:`start`).
        """
        if self.log_path is None or not self.log_path.exists():
            return ""
        return self.log_path.read_text(errors="replace")[-chars:]

    def realtime_factors(self) -> list[float]:
        """The real-time factors the server logged ("simulation running at 0.80x real time").

        Returns:
            Every factor in the log, in order ([] before :meth:`start`).
        """
        import re

        text = self.log_path.read_text(errors="replace") if self.log_path else ""
        return [float(x) for x in re.findall(r"running at ([0-9.]+)x real time", text)]

    def __enter__(self) -> FrankaSim:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


#: the pose franka-sim starts the FR3 in [rad]
SIM_HOME = (0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785)


def zero_torque_drift(
    seconds: float = 2.0,
    *,
    armature: float = MENAGERIE_ARMATURE,
    damping: float = MENAGERIE_DAMPING,
    root: Path | None = None,
) -> dict:
    """Check an arm model: start franka-sim on it (motion limits off, so that nothing aborts),
    command zero torque through pylibfranka for ``seconds`` and measure how far the joints move.

    Args:
        seconds: the hold, in the robot's time [s].
        armature: joint armature of the model [kg·m²] (see :func:`write_model`).
        damping: joint viscous damping of the model [N·m·s/rad].
        root: the cache folder (default :func:`cache_dir`).

    Returns:
        ``start_offset`` (|q − SIM_HOME| per joint at the start, rad: how far the idle hold let
        the arm wander), ``drift`` (|q(T) − q(0)| per joint, rad) and libfranka's
        ``success_rate``.
    """
    import numpy as np
    import pylibfranka as pf

    model = write_model(root, armature=armature, damping=damping)
    with FrankaSim(model=model, root=root, enforce_motion_limits=False):
        robot = pf.Robot("127.0.0.1", pf.RealtimeConfig.kIgnore)
        ctl = robot.start_torque_control()
        s, _ = ctl.readOnce()
        q0, t0 = np.array(s.q), s.time.to_sec()
        while s.time.to_sec() - t0 < seconds:
            ctl.writeOnce(pf.Torques([0.0] * 7))
            s, _ = ctl.readOnce()
        done = pf.Torques([0.0] * 7)
        done.motion_finished = True
        ctl.writeOnce(done)
        return {
            "start_offset": np.abs(q0 - np.array(SIM_HOME)).tolist(),
            "drift": np.abs(np.array(s.q) - q0).tolist(),
            "success_rate": float(s.control_command_success_rate),
        }


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - a convenience
    """``python -m rehabctl.devices.franka_sim``: run franka-sim in the foreground.

    Args:
        argv: The command-line arguments (default ``sys.argv[1:]``).

    Returns:
        The exit status, 0.
    """
    import argparse

    ap = argparse.ArgumentParser(description="run franka-sim on 127.0.0.1:1337 (Ctrl+C stops)")
    ap.add_argument("--no-enforce-comm-constraints", action="store_true")
    ap.add_argument("--no-enforce-motion-limits", action="store_true")
    a = ap.parse_args(argv)
    # SIGTERM (kill, a process manager) and SIGINT (also when started in the background, where
    # the shell ignores it) both end the wait below, so that the server is stopped with us:
    # killed alone, this process left franka-sim holding port 1337
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sim = FrankaSim(
        enforce_comm_constraints=not a.no_enforce_comm_constraints,
        enforce_motion_limits=not a.no_enforce_motion_limits,
    ).start()
    try:  # from here on a signal stops the server (the ready line included)
        print(
            f"franka-sim ready: {sim.url} (pid {sim.process.pid}, {sim.scheduler}, log "
            f"{sim.log_path}); Ctrl+C stops",
            flush=True,
        )
        sim.process.wait()
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

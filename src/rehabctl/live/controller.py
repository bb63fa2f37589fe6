"""One 1 kHz cycle of the live app: device → safety layer → control mode → robot.

The controller depends on a :class:`rehabctl.devices.Device` and nothing else. The person
acts from outside it: the simulated hand (the virtual coupling to the gizmo, or a simulated
patient) is the simulated side's (:mod:`.environment`); on a robot, the F/T sensor or the
robot's estimate measures the real person. Per cycle (:meth:`LiveController.tick`):

1. the device's sample (q, q̇, F/T wrench) — ``read()`` blocks until the robot's next sample on
   a robot (and on a paced simulated device);
2. the controller's own estimate of the grip state and the operator force from q, q̇ and the
   wrench, with its own model of the robot (built from the device's name: ``robots.panda()``
   for ``sim:panda`` and ``franka://``; the impedance's ``sense``: handle weight compensated);
3. the safety layer's input guard (:class:`rehabctl.safety.SafetyFilter`, task space, n = 3:
   NaN/range/slew/stale checks, stop requests, soft start) — as in the reproductions;
4. the mode's proposal (:mod:`.modes`): free or VCAC admittance (eq. 12), or the guiding
   fixture on the taught or built-in path (eq. 5–8, 24–27);
5. the safety layer's output limiter (velocity, acceleration, jerk, workspace; controlled stop);
6. the Cartesian impedance that makes the robot follow the limited command (:mod:`.tracking`)
   → joint torques → the device. A robot that compensates gravity itself (a Franka) gets the
   torque without g(q).

On a robot, a switch to an exercise path also moves the arm to the path's start: the path point
nearest the handle, reached in a configuration that keeps the joints away from their limits
(w(q) of the impedance's null space made small, as a session's start is chosen), on a slow
minimum-jerk joint move (:class:`rehabctl.devices.motion.JointMove`); the mouse hand lets go
meanwhile. At the arm's start pose the null-space term pulled the joints towards mid-range
with up to ~1 N·m from the first cycle, the elbow's self-motion reached 0.9 rad/s and the robot
aborted the motion (``controller_torque_discontinuity``); at the chosen start it has nothing to
pull. The built-in figure-eight on a robot is where the sessions put it (centre
(0.5, 0, 0.3) m, :class:`rehabctl.paths.demo.DemoConfig`): relative to franka-sim's start pose
its far end was 0.82 m from the shoulder, at the edge of the reach. During the move the
fixture does not act yet, and the metrics say how far the move still has to go: the deviation
is the grip point's distance from the path's start, the normal and tangential forces split the
hand's sensed force along the path's tangent there. (They kept the previous mode's values
until the first fixture cycle: the last cycle of the move, already in the exercise mode and
running, showed and recorded the free mode's deviation from its constraint.)

Mode and constraint switches go through a controlled stop: the command is braked to rest
(within the filter's ``stop_cycles``), the new mode is put in place and the filter is
restarted from rest (the ``reset`` input) with its soft start. γ, gains, χ, δ, m, b and the
assist force change live, without a stop. Every parameter is validated here (the UI validates
first; a rejected value changes nothing) — :data:`PARAMETERS` lists names and ranges.

A device fault (:class:`rehabctl.devices.Fault`) stops the controller too (the device has
already stopped commanding); only :meth:`LiveController.recover`, an explicit user action,
clears it.
"""

from __future__ import annotations

import contextlib
import math
import time
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..control.impedance import ImpedanceGains
from ..devices import Device, DeviceState, Fault, SimulatedDevice
from ..devices.motion import APPROACH_SPEED, JointMove
from ..errors import ParameterError, RehabctlError
from ..paths import Path
from ..safety import Mode as SafetyMode
from ..safety import SafetyFilter
from .config import MODES, PARAMETERS, LiveConfig, LiveMode, check_parameter, safety_config
from .environment import HANDS, Hand, HandPort
from .modes import CONSTRAINTS, AdmittanceFamily, FixtureMode, FreeMode, VcacMode
from .tracking import make_impedance

#: robots that add g(q) themselves: the controller sends the torque without it
GRAVITY_COMPENSATED = ("franka",)


def controller_robot(name: str):
    """The controller's model of the robot a device names (``device.name``): the simulated
    robots by name, the Panda model for a Franka (the FR3's kinematics are the Panda's).

    Args:
        name: ``panda``, ``ur10``, ``point`` or ``franka``.

    Returns:
        A :class:`rehabctl.robots.Robot`.
    """
    from ..devices import make_robot

    return make_robot("panda" if name == "franka" else name)


def builtin_path(center: NDArray) -> Path:
    """The cobot reproduction's figure-eight (0.30 m × 0.15 m, horizontal, taught by a
    simulated therapist and fitted as there, :func:`rehabctl.paths.demo.build_path`), centred
    at ``center``.

    Args:
        center: the figure's centre, shape (3,) [m], base frame.

    Returns:
        The fitted :class:`rehabctl.paths.Path`.
    """
    from ..paths.demo import DemoConfig, build_path

    return build_path(DemoConfig(center=tuple(float(v) for v in center)))


def _dynamics(name: str, robot):
    """M(q) and b(q, q̇) from the controller's model (``update(q, q̇) → (M, b)``), without g(q)
    for a robot that adds it.

    Args:
        name: the device's name (``device.name``).
        robot: the controller's model of it (:func:`controller_robot`).

    Returns:
        A :class:`rehabctl.sim.model_dynamics.ModelDynamics`.
    """
    from ..sim.model_dynamics import ModelDynamics

    if name in GRAVITY_COMPENSATED:
        robot = controller_robot(name)  # a private model, gravity off
        robot.model.opt.gravity[:] = 0.0
    return ModelDynamics(robot)


class ExerciseStart(NamedTuple):
    """Where a robot starts an exercise (:func:`exercise_start`)."""

    q: NDArray  #: the joint configuration [rad]
    s: float  #: the start's arc length on the path [m]
    x: NDArray  #: the start point [m, base frame]


def exercise_start(robot, path: Path, x: NDArray, R: NDArray, q_start=None) -> ExerciseStart:
    """Where a robot starts an exercise on ``path`` (module doc): the path point nearest the
    grip point ``x``, reached with the grip's rotation ``R`` and w(q) made small.

    Args:
        robot: the controller's model.
        path: the exercise path.
        x: the grip point now [m, base frame].
        R: the grip's rotation to keep, (3, 3).
        q_start: the first IK iterate [rad] (None: the robot's home).

    Returns:
        The configuration, the start's arc length and the start point.

    Raises:
        NumericalError: the point is out of reach with that rotation.
    """
    from ..sim.panda import inverse_kinematics

    s = path.closest_arc_length(x)
    target = path.position(s)
    return ExerciseStart(inverse_kinematics(robot, target, R, q_start=q_start), s, target)


class LiveController:
    """The cycle of the module doc over one device.

    Args:
        device: the robot. A simulated device without a hand gets the simulated hand here
            (:class:`.environment.HandPort`).
        cfg: fixed choices.
        path: the exercise path (default: :func:`builtin_path` at the centre).
        hand: the simulated hand acting on ``device`` (None: none, or the one made here).
        start: start the device at the end (False: the caller calls :meth:`reset` right
            before its first cycle — a robot expects a command every cycle once started).
    """

    def __init__(
        self,
        device: Device,
        cfg: LiveConfig | None = None,
        path: Path | None = None,
        hand: Hand | None = None,
        start: bool = True,
    ) -> None:
        self.cfg = cfg = cfg or LiveConfig()
        if isinstance(device, SimulatedDevice):
            hand = hand or Hand()
            device = HandPort(device, hand)
        elif isinstance(device, HandPort):
            hand = device.hand
        self.device, self.hand_model = device, hand
        self.dt = device.dt
        self.robot = robot = controller_robot(device.name)
        q0 = self._start_pose()
        R0 = None if robot.name == "point" else np.array(robot.fk(jacobian=True)(q0)[1])
        self.R0 = R0
        #: a robot (not a simulation): the exercise's start is approached (module doc)
        self.on_robot = not isinstance(device, HandPort)
        self.tracker = make_impedance(robot, ImpedanceGains(damping=cfg.tracking_damping), R0)
        self.fixture_impedance = make_impedance(robot, cfg.fixture_gains, R0)
        self.home_grip = self.tracker.sense(q0, np.zeros_like(q0), np.zeros(6)).x.copy()
        self.center = self.home_grip + np.array([cfg.ellipse_axes[0], 0.0, 0.0])
        self.safety_config = safety_config(self.center, cfg, self.dt)
        self.filter = SafetyFilter(self.safety_config)
        self.dynamics = _dynamics(device.name, robot)
        self.values = {k: v[2] for k, v in PARAMETERS.items()}
        self.family = AdmittanceFamily(self.center, cfg)
        self.modes = {LiveMode.FREE: FreeMode(self.family), LiveMode.VCAC: VcacMode(self.family)}
        if path is None:  # on a robot where the sessions put it (module doc)
            from ..paths.demo import DemoConfig

            path = builtin_path(np.array(DemoConfig().center) if self.on_robot else self.center)
        self.path = path
        self.modes[LiveMode.EXERCISE] = FixtureMode(self.path, self.values, cfg)
        self._init_state()
        if start:
            self.reset()

    def _start_pose(self) -> NDArray:
        """q where the robot starts: a simulated device at its home, a robot where it stands
        (its state read without starting a motion, ``info()``; torque control starts at
        :meth:`reset`, right before the first cycle)."""
        dev = self.device
        info = getattr(dev, "info", None)
        if not isinstance(dev, HandPort) and callable(info):
            # a robot's state without starting a motion: a motion that only read and then
            # ended right before the loop's own start was followed, on franka-sim, by faults in
            # the loop's first milliseconds
            return np.asarray(info()["q"], dtype=np.float64)
        dev.reset()
        q0 = dev.read().q.copy()
        dev.close()
        return q0

    def _init_state(self) -> None:
        self.mode = LiveMode.FREE
        self.constraint = "ellipse"
        self.user_stopped = self.watchdog_tripped = False
        self.device_fault = 0  # latched device faults (Fault bits) until recover()
        self.device_error: str | None = None  # why, when the controller latched it itself
        self.tau_idle = np.zeros(self.device.n)
        self._pending: tuple | None = None
        self._reset_next = False
        self.approach: JointMove | None = None  # a robot moving to the exercise's start
        #: the start the move goes to (set at the switch), and the path's unit tangent there
        self._start: ExerciseStart | None = None
        self._start_t = np.zeros(3)
        self._gap = np.zeros(3)
        #: why the last switch was refused ("" if it was not), and how many were (the page
        #: asks for the text when the count in the snapshot grows)
        self.refused = ""
        self.refusals = 0
        self.hand_force = self.hand_model.force if self.hand_model else np.zeros(3)
        if self.hand_model is not None:
            self.hand_model.setpoint[:] = self.home_grip
        self.f_el = np.zeros(3)
        self.x_sensed = np.zeros(3)
        self.xd_sensed = np.zeros(3)
        self.f_sensed = np.zeros(3)
        self.tau_guard = np.zeros(3)
        self.command = (self.home_grip.copy(), np.zeros(3))  # buffers: the modes write into them
        self.accel = np.zeros(3)
        self.metrics = np.zeros(3)  # deviation [m], normal force [N], tangential force [N]
        self.proxy = np.zeros(2)
        self.reference = self.home_grip.copy()
        self._setpoint = np.zeros(3)
        self.q = np.zeros(self.device.n)  # the last reading's q (the device's buffer)

    # ------------------------------------------------------------------ set-up
    @property
    def fixture(self):
        """The guiding fixture of the exercise mode."""
        return self.modes[LiveMode.EXERCISE].fixture

    @property
    def vcac(self) -> dict:
        return self.family.vcac

    @property
    def setpoint(self) -> NDArray:
        """The gizmo's position the mouse coupling pulls towards [m] (a buffer: assign into)."""
        return self.hand_model.setpoint if self.hand_model is not None else self._setpoint

    @property
    def hand(self) -> str:
        return self.hand_model.kind if self.hand_model is not None else "mouse"

    @property
    def patient_done(self) -> bool:
        return bool(self.hand_model is not None and self.hand_model.patient_done)

    def reset(self) -> None:
        """Device started (a simulated one at home), command at rest at the grip, free mode,
        filter running, no pending switch or stop (a set-up call, not for the running loop)."""
        if self.hand_model is not None:
            self.hand_model.set("mouse")
        self.device.reset()
        self._anchor(keep_events=False)
        self.mode = LiveMode.FREE
        self._pending = None
        self._reset_next = False
        self.user_stopped = self.watchdog_tripped = False
        self._ticks = 0
        self._stop_t0: int | None = None
        #: cycles from the last stop request (button, watchdog, switch) to rest, −1: none yet
        self.last_stop_cycles = -1

    def _anchor(self, r=None, keep_events: bool = True) -> None:
        """The command at rest where the robot stands (this reading, or the next); the run's
        safety events are kept (a restart within the run), except at set-up."""
        r = self.device.read() if r is None else r
        x = self.tracker.sense(r.q, r.dq, r.wrench).x.copy()
        self.filter.reset(x, keep_events=keep_events)
        self.filter.read_command(out=self.command)
        self.setpoint[:] = x
        self.tracker.reset()
        self.fixture_impedance.reset()

    def recover(self) -> None:
        """Clear a device fault (an explicit user action): the device's own recovery, then the
        command at rest where the robot stands; the filter stays stopped until :meth:`start`."""
        self.device.recover()
        self.device_fault = 0
        self.device_error = None
        self._anchor()  # at rest where the robot stands (no command was sent meanwhile)
        self.user_stopped = True  # held: Start restarts

    # ------------------------------------------------------------------ commands (UI)
    def set_parameter(self, name: str, value: object) -> float:
        """Validate and apply one parameter live (no stop).

        Args:
            name: a key of :data:`PARAMETERS`.
            value: the value, in the parameter's unit.

        Returns:
            The value applied, as a float (:func:`rehabctl.live.config.check_parameter`).
        """
        v = check_parameter(name, value)
        self.values[name] = v
        if name in ("omega_n", "zeta"):
            self.family.set_field(self.values["omega_n"], self.values["zeta"])
            return v
        fx = self.fixture
        attr = {"chi": "chi", "delta": "delta", "proxy_mass": "mass",
                "proxy_damping": "damping", "assist": "f_assist"}  # fmt: skip
        if name in attr:
            setattr(fx, attr[name], v)
        elif name.startswith("coupling_") and self.hand_model is not None:
            setattr(self.hand_model.coupling, name[len("coupling_") :], v)
        return v

    def request_mode(self, mode: str, constraint: str | None = None) -> None:
        """Switch mode (``free``, ``vcac``, ``exercise``) and constraint, through a stop.

        Args:
            mode: one of :data:`MODES`.
            constraint: one of :data:`CONSTRAINTS`, or None to keep the current one.
        """
        if mode not in MODES:
            raise ParameterError(f"'mode' must be one of {', '.join(MODES)}, got {mode!r}")
        con = self.constraint if constraint is None else constraint
        if con not in CONSTRAINTS:
            raise ParameterError(
                f"'constraint' must be one of {', '.join(CONSTRAINTS)}, got {constraint!r}"
            )
        self._pending = ("mode", MODES[mode], con)

    def request_path(self, path: Path) -> None:
        """Use ``path`` for the exercise mode (switches to it, through a stop). Building the
        fixture's kernels takes a while the first time (the UI process builds them first, so
        here they load from the kernel cache).

        Args:
            path: the exercise's :class:`rehabctl.paths.Path`.
        """
        if not isinstance(path, Path):
            raise ParameterError(f"'path' must be a rehabctl.paths.Path, got {path!r}")
        self._pending = ("path", path)

    def set_hand(self, hand: str, drive: NDArray | None = None) -> None:
        """``mouse`` or ``patient`` with its drive signal (:meth:`.environment.Hand.set`).

        Args:
            hand: one of :data:`HANDS`.
            drive: the patient's drive, shape (steps, 3) [N] per cycle (``patient`` only).
        """
        if self.hand_model is None:
            raise ParameterError("'hand': this device has no simulated hand (a person acts)")
        if hand not in HANDS:
            raise ParameterError(f"'hand' must be one of {', '.join(HANDS)}, got {hand!r}")
        self.hand_model.set(hand, drive)

    def stop(self) -> None:
        """Controlled stop (latched until :meth:`start`)."""
        self.user_stopped = True

    def start(self) -> None:
        """Restart after a stop (honoured once at rest, and never while a device fault is
        latched: :meth:`recover` first)."""
        self.user_stopped = False
        self.watchdog_tripped = False
        self._reset_next = True

    def trip_watchdog(self) -> None:
        self.watchdog_tripped = True

    @property
    def switching(self) -> int:
        """0: no switch; 1: a switch waits for rest; 2: a robot moves to the exercise's start."""
        return 2 if self.approach is not None else int(self._pending is not None)

    @property
    def stopping(self) -> bool:
        return (
            self.user_stopped
            or self.watchdog_tripped
            or bool(self.device_fault)
            or self._pending is not None
        )

    @property
    def safety_mode(self) -> SafetyMode:
        return self.filter.mode

    # ------------------------------------------------------------------ the cycle
    def tick(self) -> NDArray:
        """One cycle (module doc).

        Returns:
            The joint torques sent to the device, shape (n,) [N·m] (zeros, not sent, while the
            device is idle).
        """
        dev, filt = self.device, self.filter
        if filt.mode == SafetyMode.STOPPED and self._pending is not None:
            self._apply_pending()  # at rest; before the read (a robot may be released meanwhile)
        if dev.state == DeviceState.IDLE:  # a released robot that did not start again
            time.sleep(self.dt)
            return self.tau_idle
        r = dev.read()
        self.q = r.q
        if dev.state == DeviceState.FAULT and not self.device_fault:
            self.device_fault = int(dev.faults) or 1  # latched: a controlled stop follows
        if self.approach is not None:
            return self._approach_tick(r)
        mode = self.modes[self.mode]
        imp = self.fixture_impedance if mode.exercise else self.tracker
        sensed = imp.sense(r.q, r.dq, r.wrench)
        self.x_sensed[:] = sensed.x
        self.xd_sensed[:] = sensed.x_dot
        self.f_sensed[:] = sensed.force
        # guard (stop requests; restart once at rest)
        stopped = filt.mode == SafetyMode.STOPPED
        if self.stopping and self._stop_t0 is None and filt.mode == SafetyMode.RUN:
            self._stop_t0 = self._ticks  # a stop was asked for in this cycle
        reset = stopped and self._reset_next and not self.stopping
        filt.guard(
            self.f_sensed,
            float(r.sample_id),
            self.x_sensed,
            self.xd_sensed,
            stop=self.stopping,
            reset=reset,
            out=self.tau_guard,
        )
        if reset and filt.mode == SafetyMode.RUN:  # honoured (the filter was at rest)
            self._reset_next = False
            mode.reset(filt)
        # proposal and limiter (the command into self.command's buffers)
        _, vc = mode.step(self, filt, self.dt)
        filt.read_acceleration(out=self.accel)
        if self._stop_t0 is not None and filt.mode == SafetyMode.STOPPED:
            self.last_stop_cycles = self._ticks - self._stop_t0 + 1
            self._stop_t0 = None
        # track
        M, b = self.dynamics.update(r.q, r.dq)
        tau_j = imp.torque(r.q, r.dq, M, b, vc, self.accel, self.f_el, self.dt)
        dev.write(tau_j)
        if self.hand_model is not None:  # read by the next cycle's hand (a patient waits)
            self.hand_model.waiting = filt.mode != SafetyMode.RUN
        self._ticks += 1
        return tau_j

    def _approach_tick(self, r) -> NDArray:
        """A cycle of the move to the exercise's start (module doc): the joint move's torque;
        the mouse hand follows the handle (no force), a patient waits; at the end the command
        is at rest where the arm stands and the exercise starts as after any switch."""
        mv, dev = self.approach, self.device
        sensed = self.fixture_impedance.sense(r.q, r.dq, r.wrench)
        x = self.x_sensed
        x[:] = sensed.x
        self.xd_sensed[:] = sensed.x_dot
        f = self.f_sensed
        f[:] = sensed.force
        self._move_metrics()
        if self.hand_model is not None:
            self.hand_model.waiting = True
            if self.hand_model.kind == "mouse":
                self.setpoint[:] = x
        if self.device_fault or dev.state != DeviceState.RUNNING:
            self.approach = None  # the fault's controlled stop; Recover starts from rest
            return self.tau_idle
        tau = mv.torque(r)
        dev.write(tau)
        self._ticks += 1
        if mv.done or self.user_stopped or self.watchdog_tripped:  # a stop ends the move too
            self.approach = None
            self._anchor(r)  # the filter started at rest where the arm is
            self.modes[self.mode].reset(self.filter)  # the proxy at the nearest path point
            self._reset_next = False
        return tau

    def _move_metrics(self) -> None:
        """The metrics of a cycle of the move to the start (module doc), allocation-free."""
        start = self._start
        np.subtract(self.x_sensed, start.x, out=self._gap)
        m, f = self.metrics, self.f_sensed
        m[0] = math.sqrt(float(self._gap @ self._gap))
        ft = float(f @ self._start_t)
        m[1] = math.sqrt(max(float(f @ f) - ft * ft, 0.0))
        m[2] = abs(ft)
        self.proxy[0], self.proxy[1] = start.s, 0.0
        self.reference[:] = start.x
        self.f_el[:] = 0.0

    def _apply_pending(self) -> None:
        p, self._pending = self._pending, None
        if p[0] == "path":
            q_start, self.refused = None, ""
            with self._released():
                mode = FixtureMode(p[1], self.values, self.cfg)
                if self.on_robot:
                    try:
                        # set-up work (~0.1 s), while the robot is released
                        self._start = start = exercise_start(
                            self.robot, p[1], self.x_sensed, self.R0, self.q.copy()
                        )
                        q_start = start.q
                        tangent = p[1].tangent(start.s)
                        self._start_t[:] = tangent / np.linalg.norm(tangent)
                    except RehabctlError as exc:
                        self.refused = f"the path's start is out of the arm's reach ({exc})"
                        self.refusals += 1
            if not self.refused:
                self.path = p[1]
                self.modes[LiveMode.EXERCISE] = mode
                self.mode = LiveMode.EXERCISE
                if q_start is not None and self.device.state == DeviceState.RUNNING:
                    self.approach = JointMove(q_start, speed=APPROACH_SPEED)
        else:
            self.mode, self.constraint = p[1], p[2]
        self.tracker.reset()
        self.fixture_impedance.reset()
        if not (self.user_stopped or self.watchdog_tripped):
            self._reset_next = True

    @contextlib.contextmanager
    def _released(self):
        """Around work that outlasts a cycle (a new path's fixture: ~0.1 s of symbolic graph
        and kernel loading). A robot wants a command every millisecond and aborts the motion
        after 20 missed ones, so a robot is released first — its motion ended at rest (the stop
        before the switch), the arm held by the robot's own controller — and started again
        afterwards where it stands. A simulated device waits for the loop. A robot that does
        not start again is a device fault (CONNECTION_LOST): Recover retries."""
        dev = self.device
        if isinstance(dev, HandPort):
            yield
            return
        dev.close()
        try:
            yield
        finally:
            try:
                dev.reset()
            except RehabctlError as exc:
                self.device_fault = int(Fault.CONNECTION_LOST)
                self.device_error = str(exc)

    # ------------------------------------------------------------------ reporting
    @property
    def gamma_applied(self) -> float:
        return self.vcac[self.constraint].strength if self.mode != LiveMode.EXERCISE else 0.0

    def describe(self) -> dict:
        """Everything fixed about this session, for metrics.json.

        Returns:
            The robot, device, config, centre and home grip [m], safety limits, path, coupling
            law and hand, as JSON-ready values.
        """
        from dataclasses import asdict

        return {
            "robot": self.robot.summary(),
            "device": self.device.name,
            "config": asdict(self.cfg),
            "center_m": self.center.tolist(),
            "home_grip_m": self.home_grip.tolist(),
            "safety": self.safety_config.describe(),
            "path": {"length_m": self.path.length, "closed": self.path.closed},
            "coupling": "F = sat_Fmax(K_c (p_g - x) - B_c xdot) at the grip (rehabctl.live.coupling)",
            "hand": "simulated (rehabctl.live.environment)" if self.hand_model else "a person",
        }


__all__ = [
    "CONSTRAINTS",
    "HANDS",
    "MODES",
    "PARAMETERS",
    "ExerciseStart",
    "LiveConfig",
    "LiveController",
    "LiveMode",
    "builtin_path",
    "check_parameter",
    "controller_robot",
    "exercise_start",
    "safety_config",
]

"""The live page's teaching, paths, the simulated patient and a study's hold (a part of
:class:`rehabctl.live.app.LiveApp`): record a demonstration and fit a path, save and load path
files, exercise on a path, the patient's drive signal, and the parameters a study holds."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import RehabctlError
from ..paths import Path as ExercisePath
from ..paths import path_from_demonstration
from .config import check_parameter
from .recording import drop_pauses, one_loop

TEACH_RATE = 100  # Hz of the taught samples


class TeachingMixin:
    """Teach, paths, patient and hold (module doc); mixed into ``LiveApp``."""

    def _on_hand(self, event) -> None:
        if not self._allowed(event):
            return
        if self.hand.value == "mouse":
            self._reply(event, self.loop.send("hand", "mouse"))
            return
        try:
            drive = self._patient_drive()
        except RehabctlError as exc:
            self._reject(event, str(exc))
            return
        from .shm import _Block

        blk = _Block(drive.size, None, create=True)
        blk.buf[:] = drive.ravel()
        old, self._drive_block = self._drive_block, blk
        if self._reply(event, self.loop.send("hand", "patient", blk.name, len(drive))):
            self._say("a simulated patient drives (rehabctl.sim.patient), 5 min")
        if old is not None:
            old.close()

    def _patient_drive(self, duration: float = 300.0) -> np.ndarray:
        """The patient's drive signal: along the exercise path (exercise mode) or round the
        target ellipse of the VCAC reproduction, centred on the constraints (other modes)."""
        import casadi as ca

        from ..sim.operator import EllipseIntent, ImpedanceOperator
        from ..sim.patient import PatientModel

        dt, lp = 1e-3, self.loop
        snap = lp.snapshot()
        x = snap["x"] if snap else lp.home_grip
        if self.mode.value == "exercise":
            path = self.exercise_path
            plan = PatientModel().plan(path, path.closest_arc_length(x), duration, dt, seed=0)
            return plan.drive
        a, b = lp.cfg.ellipse_axes
        op = ImpedanceOperator(
            EllipseIntent(lp.center[:2], (b, a), period=20.0, height=float(lp.center[2]))
        )
        steps = round(duration / dt)
        t = ca.SX.sym("t")
        p, v = op.intent.expression(t)
        f = ca.Function("intent", [t], [p, v]).map(steps)
        P, V = (np.array(m).T for m in f(np.arange(steps) * dt))
        return op.stiffness * P + op.damping * V + op.noise_sequence(steps, dt, 0)

    def _on_teach(self, event) -> None:
        if not self._allowed(event) or self._refuse_held(event, "teaching"):
            return
        if not self.teaching:
            if self.mode.value != "teach":
                self.mode.value = "teach"
                self._applied_mode = ("teach", self.constraint.value)
                self._reply(event, self.loop.send("mode", "free", self.constraint.value))
            self.teach_samples = []
            self.teaching = True
            self.teach_btn.label = "Stop recording and fit"
            self._say("recording the demonstration: drag the handle along the exercise")
            return
        self.teaching = False
        self.teach_btn.label = "Record demonstration"
        pts = np.array(self.teach_samples) if self.teach_samples else np.zeros((0, 3))
        closed = bool(self.closed.value)
        pts = drop_pauses(pts)
        if closed:
            pts = one_loop(pts)
        try:
            # ‖φ′‖ = 1 to 1e-4 (the default 1e-6 multiplies the segments of a hand-drawn
            # path; the fixture's tangent is then unit to 1e-4, far below other errors)
            path = path_from_demonstration(
                pts, 1.0 / TEACH_RATE, cutoff=2.0, closed=closed, tolerance=1e-4
            )
        except (RehabctlError, ValueError) as exc:
            self._reject(event, f"cannot fit the demonstration ({len(pts)} samples): {exc}")
            return
        self.taught = path
        self._geometry_key = None
        self._draw_task("teach", self.constraint.value)
        self._say(
            f"taught path: {path.length:.3f} m, {len(pts)} samples ({'closed' if path.closed else 'open'})"
        )

    def _on_save(self, event) -> None:
        if not self._allowed(event):
            return
        if self.taught is None:
            self._reject(event, "teach a path first")
            return
        f = Path(self.file.value)
        if f.suffix.lower() != ".json":
            self._reject(event, f"'Path file' must end in .json, got {str(f)!r}")
            return
        try:
            f.parent.mkdir(parents=True, exist_ok=True)
            # written beside and renamed: a reader (or a crash) never sees half a file
            tmp = f.with_name(f".{f.name}.partial")
            self.taught.save(tmp)
            os.replace(tmp, f)
        except OSError as exc:
            self._reject(event, f"cannot write {str(f)!r}: {exc}")
            return
        self._say(f"saved {f} (rehabctl placement optimise reads it)")

    def _on_load(self, event) -> None:
        if not self._allowed(event):
            return
        try:
            self.taught = ExercisePath.load(self.file.value)
        except (OSError, RehabctlError) as exc:
            self._reject(event, f"cannot load {self.file.value!r}: {exc}")
            return
        self._geometry_key = None
        self._say(f"loaded {self.file.value} ({self.taught.length:.3f} m)")

    def _use_path(self, event, path: ExercisePath | None) -> None:
        if not self._allowed(event) or self._refuse_held(event, "the exercise path"):
            return
        if path is None:
            self._reject(event, "teach or load a path first")
            return
        from ..control.fixture import GuidingFixture

        self._say("building the fixture's kernels for this path…")
        p = self.params
        GuidingFixture(
            path,
            p["proxy_mass"].value,
            p["proxy_damping"].value,
            p["chi"].value,
            p["delta"].value,
            self.loop.cfg.kappa,
        )
        if self._reply(event, self.loop.send("path", path.to_dict(), timeout=20.0)):
            self.exercise_path = path
            self.mode.value = "exercise"
            self._applied_mode = ("exercise", self.constraint.value)
            self._geometry_key = None
            self._say(f"exercise on a {path.length:.3f} m path: controlled stop, then restart")

    # ------------------------------------------------------------------ held by a study
    def _refuse_held(self, event, what: str) -> bool:
        if not self.held_by:
            return False
        self._reject(event, f"{what} is fixed by {self.held_by}")
        return True

    def _held_controls(self) -> list:
        return [self.mode, self.constraint, self.teach_btn, self.use_btn, self.builtin_btn]

    def hold(self, values: dict[str, float], by: str) -> None:
        """Apply ``values`` (names of :data:`PARAMETERS`) through the loop and hold them: their
        sliders are disabled and any change from the page (slider, typed value) is refused
        naming ``by``, as are mode, constraint, teaching and path changes, until
        :meth:`release`.

        Args:
            values: parameter values by name, in the units of :data:`PARAMETERS`.
            by: who holds them (e.g. a study), named when a change is refused.

        Raises:
            RehabctlError: the loop refused a value (the values before it stay applied).
        """
        checked = {name: check_parameter(name, v) for name, v in values.items()}
        with self.lock:
            self.held_by = str(by) or "a study"
            for name, v in checked.items():
                reply = self.loop.send("set", name, v)
                if reply[0] != "ok":
                    raise RehabctlError(f"the loop refused {name} = {v:g}: {reply[1]}")
                self.applied[name] = v
                self.held[name] = v
                self.params[name].value = v
                if name == "delta":
                    self._geometry_key = None
            for name, h in self.params.items():
                h.disabled = name in self.held
            for h in self._held_controls():
                h.disabled = True

    def release(self) -> None:
        """End :meth:`hold`: every control acts again."""
        with self.lock:
            self.held, self.held_by = {}, ""
            for h in [*self.params.values(), *self._held_controls()]:
                h.disabled = False

    def _check_reach(self, path: ExercisePath) -> None:
        """On a robot, which moves to the exercise's start (the path point nearest the handle,
        :mod:`rehabctl.live.controller`): that start must be in the arm's reach with the
        handle held as now.

        Raises:
            RehabctlError: it is not.
        """
        R = self.loop.info.get("grip_rotation")
        snap = self.loop.snapshot()
        if R is None or snap is None:
            return
        from .controller import exercise_start

        x = np.asarray(snap["x"], dtype=float)
        try:
            exercise_start(self.loop.robot, path, x, np.asarray(R))
        except RehabctlError as exc:
            start = np.round(path.position(path.closest_arc_length(x)), 3).tolist()
            raise RehabctlError(
                f"the path's start {start} m is out of the arm's reach: {exc}"
            ) from exc

    def exercise_on(self, path: ExercisePath, timeout: float = 60.0) -> None:
        """Switch the robot to the exercise on ``path`` (through a controlled stop), with the
        parameters applied now; the fixture's kernels are built here first.

        Args:
            path: the exercise path.
            timeout: how long to wait for the loop's reply [s].

        Raises:
            RehabctlError: the loop refused the path.
        """
        from ..control.fixture import GuidingFixture

        a = self.applied
        GuidingFixture(
            path, a["proxy_mass"], a["proxy_damping"], a["chi"], a["delta"], self.loop.cfg.kappa
        )
        self._check_reach(path)
        reply = self.loop.send("path", path.to_dict(), timeout=timeout)
        if reply[0] != "ok":
            raise RehabctlError(f"the loop refused the exercise path: {reply[1]}")
        with self.lock:
            self.exercise_path = path
            self.mode.value = "exercise"
            self._applied_mode = ("exercise", self.constraint.value)
            self._geometry_key = None

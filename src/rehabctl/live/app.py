"""The browser app (viser): scene, controls, plots; one tab drives, the others watch.

The UI process never runs the control loop: it writes the hand set-point and the heartbeat,
sends validated commands, and reads the loop's snapshot (30 Hz for the scene, 10 Hz for the
plots) and records (every 0.1 s, for the plots, the teach recording and the Parquet file) —
see :mod:`rehabctl.live.loop`.

Driving: the first tab to connect drives (its gizmo and controls act on the robot); later tabs
watch — they see everything, and their inputs are rejected with a notice until they press
"Take control" while no tab drives. When the driving tab goes away the loop's watchdog stops
the robot (controlled stop); Start restarts it.

Safety events on the page count from the end of the start-up: the loop starts before any tab
is connected, so its watchdog stops it in its first cycle (the filter logs that stop — braking,
stop triggered (REQUESTED: the stop input), stopped — after its soft start: 4 events). Those
belong to starting the app, not to anything a user did; the app takes the count at the
start-up rest as its baseline and shows the events since (the records and metrics.json keep
the loop's own cumulative count). The initial camera looks at the robot and the workspace from
the least distance at which all of it is in view for the tab's aspect ratio
(:func:`.scene.frame_view`), again when the window is resized before the camera was moved.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import viser
import viser.uplot

from ..errors import ParameterError, RehabctlError
from ..paths import Path as ExercisePath
from ..paths import path_from_demonstration
from .controller import CONSTRAINTS, PARAMETERS, check_parameter
from .loop import RECORD, RECORD_COLUMNS, LoopProcess
from .recording import MultiRecorder, ResultsRecorder, drop_pauses, one_loop, run_metrics
from .scene import (
    NO_SHADOW,
    add_robot,
    body_points,
    configure_rendering,
    constraint_geometry,
    frame_view,
    path_points,
    polyline,
    tube,
    world_points,
)

MODE_NAMES = ("free", "vcac", "exercise")
SAFETY_NAMES = ("running", "stopping", "stopped")
PLOT_SECONDS = 10.0
PLOT_RATE = 25  # Hz of the plotted samples (250 points per series: light for the browser)
TEACH_RATE = 100  # Hz of the taught samples
ARROW_M_PER_N = 0.004
VIEW_DIRECTION = np.array([0.3, -0.6, 0.35])  # from the workspace towards the initial camera
STOPPED = SAFETY_NAMES.index("stopped")
FAULT_STATE = 2  # rehabctl.devices.DeviceState.FAULT


def _scales(lo: float, hi: float) -> dict:
    """uPlot scales: x auto; y auto but spanning at least [lo, hi] (uPlot's soft range,
    mode 2), so a trace that is flat near 0 — the deviation at γ = 1 is ~1e-6 mm — is drawn
    on a readable axis instead of one zoomed into rounding noise with every tick labelled 0."""
    soft = lambda v: {"pad": 0.1, "soft": v, "mode": 2}  # noqa: E731
    return {
        "x": {"time": False, "auto": True},
        "y": {"auto": True, "range": {"min": soft(lo), "max": soft(hi)}},
    }


class LiveApp:
    """The app over a running :class:`LoopProcess` (module doc).

    Args:
        loop: the loop process.
        host, port: where viser serves the page.
        out: results folder of this run (``series/live.parquet``, ``metrics.json``, taught
            paths under ``paths/``).
    """

    def __init__(
        self,
        loop: LoopProcess,
        host: str,
        port: int,
        out: Path,
        recorders: tuple = (),
        key: str | None = None,
    ) -> None:
        from .secret import KEY_PARAM, guarded_server, new_key

        self.loop = loop
        self.out = Path(out)
        #: the run's secret: the page and its websocket answer only requests that carry it
        self.key = key or new_key()
        self.server = guarded_server(host, port, self.key, verbose=False)
        self.base_url = f"http://{host}:{self.server.get_port()}"
        self.url = f"{self.base_url}/?{KEY_PARAM}={self.key}"
        self.driver: int | None = None
        self.lock = threading.RLock()
        self.messages: list[str] = []
        self.teaching = False
        self.teach_samples: list[np.ndarray] = []
        self.taught: ExercisePath | None = None
        self.exercise_path = ExercisePath.from_dict(loop.info["path"])
        self._drive_block = None
        #: parameters held by a study's condition (name → value; see :meth:`hold`)
        self.held: dict[str, float] = {}
        self.held_by = ""
        n_plot = int(PLOT_SECONDS * PLOT_RATE)
        self.plot_buf = np.full((n_plot, 6), np.nan)  # t, deviation mm, F_n, F_t, γ/χ, period err
        #: callables given every block of new records (the app is the ring's only consumer)
        self.row_taps: list = []
        self.drag_log: list[tuple[int, float]] = []  # (set-point id, receive time [epoch s])
        #: per scene update: (snapshot read, update sent) [perf_counter s] and the handle
        #: position shown (the latency benchmark splits the display delay with it)
        self.scene_log: deque[tuple[float, float, np.ndarray]] = deque(maxlen=4096)
        self.results = ResultsRecorder(self.out, RECORD_COLUMNS)
        self.recorder = MultiRecorder(self.results, *recorders)
        self.recorder.begin(
            {
                "robot": loop.robot_name,
                "device": loop.url,
                "session": loop.info["describe"],
                "scheduler": loop.info["scheduler"],
            }
        )
        self._stop = threading.Event()
        self._events_base = self._startup_events()
        #: client → (aspect, camera position) of the app's framing, and whether the tab shows it
        self._framed: dict[int, tuple[float, np.ndarray, bool]] = {}
        self._build_scene()
        self._build_gui()
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._threads = [
            threading.Thread(target=self._scene_loop, name="live-scene", daemon=True),
            threading.Thread(target=self._data_loop, name="live-data", daemon=True),
        ]
        for t in self._threads:
            t.start()
        import gc

        gc.freeze()  # long-lived objects: later collections skip them (short GC pauses)

    # ------------------------------------------------------------------ scene
    def _build_scene(self) -> None:
        sc, lp = self.server.scene, self.loop
        c = lp.center
        sc.set_up_direction("+z")
        configure_rendering(self.server)
        self._grid = sc.add_grid(
            "/ground",
            width=2.0,
            height=2.0,
            cell_size=0.1,
            position=(c[0], c[1], 0.0),
            shadow_opacity=0.0,
        )
        m = lp.robot.model
        self.frames = add_robot(sc, m, lp.display_bodies, m.body(lp.robot.handle_body).id)
        self._body_points = body_points(m, lp.display_bodies)
        self.gizmo = sc.add_transform_controls(
            "/hand",
            scale=0.12,
            disable_rotations=True,
            depth_test=False,
            position=tuple(lp.home_grip),
        )
        self._hand_target = np.array(lp.home_grip)
        self.gizmo.on_update(self._on_gizmo)
        sc.add_icosphere("/hand/ball", radius=0.012, color=(220, 60, 60), **NO_SHADOW)
        self.grip_marker = sc.add_icosphere("/grip", radius=0.008, color=(40, 40, 40), **NO_SHADOW)
        self.ref_marker = sc.add_icosphere(
            "/reference", radius=0.007, color=(40, 160, 60), **NO_SHADOW
        )
        x = lp.home_grip
        seg = np.array([[x, x]])
        # force arrows: the hand's force (red) and the controller's estimate from the F/T
        # sensor (orange), 4 mm per newton
        self.arrow_hand = sc.add_line_segments("/force/hand", seg, (220, 40, 40), thickness=0.006)
        self.arrow_sensed = sc.add_line_segments(
            "/force/sensed", seg, (240, 160, 20), thickness=0.004
        )
        self._geometry_key = None

    def _draw_task(self, mode: str, constraint: str) -> None:
        """The constraint (VCAC) or the path and its channel (exercise)."""
        key = (mode, constraint, id(self.exercise_path), self._delta())
        if key == self._geometry_key:
            return
        self._geometry_key = key
        sc, lp, cfg = self.server.scene, self.loop, self.loop.cfg
        for name in ("/task/curve", "/task/surface", "/task/channel"):
            try:
                sc.remove_by_name(name)  # type: ignore[attr-defined]
            except Exception:
                pass
        c = lp.center
        if mode == "exercise":
            pts, tan = path_points(self.exercise_path)
            sc.add_line_segments("/task/curve", polyline(pts), (30, 110, 220), thickness=0.004)
            v, f = tube(pts, tan, self._delta())
            sc.add_mesh_simple(
                "/task/channel",
                v,
                f,
                color=(60, 140, 255),
                opacity=0.18,
                side="double",
                **NO_SHADOW,
            )
        elif mode == "vcac":
            pts = constraint_geometry(constraint, c, cfg.ellipse_axes, cfg.radius)
            if pts is not None:
                sc.add_line_segments(
                    "/task/curve", polyline(pts, True), (220, 50, 50), thickness=0.004
                )
            elif constraint == "sphere":
                sc.add_icosphere(
                    "/task/surface",
                    radius=cfg.radius,
                    color=(220, 80, 80),
                    opacity=0.2,
                    position=tuple(c),
                    **NO_SHADOW,
                )
            else:
                sc.add_box(
                    "/task/surface",
                    color=(220, 80, 80),
                    dimensions=(0.5, 0.5, 0.002),
                    opacity=0.25,
                    position=tuple(c),
                    **NO_SHADOW,
                )
        if self.taught is not None and mode != "exercise":
            pts, _ = path_points(self.taught)
            sc.add_line_segments("/task/curve", polyline(pts), (30, 110, 220), thickness=0.004)

    def _delta(self) -> float:
        return float(self.params["delta"].value) if hasattr(self, "params") else 0.03

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Run"):
            self.start_btn = gui.add_button("Start", color="green")
            self.stop_btn = gui.add_button("Stop", color="red")
            self.recover_btn = gui.add_button("Recover", color="orange", visible=False)
            self.start_btn.on_click(lambda e: self._command(e, "start"))
            self.stop_btn.on_click(lambda e: self._command(e, "stop"))
            self.recover_btn.on_click(lambda e: self._command(e, "recover"))
            self.mode = gui.add_dropdown(
                "Mode", ("free", "vcac", "teach", "exercise"), initial_value="free"
            )
            self.constraint = gui.add_dropdown("Constraint", CONSTRAINTS, initial_value="ellipse")
            self.hand = gui.add_dropdown("Hand", ("mouse", "patient"), initial_value="mouse")
            self.mode.on_update(self._on_mode)
            self.constraint.on_update(self._on_mode)
            self.hand.on_update(self._on_hand)
        self.take = gui.add_button("Take control", visible=False)
        self.take.on_click(self._on_take)
        self.status = gui.add_markdown("**rehabctl live** — connecting…")
        self.readout = gui.add_markdown("handle (x, y, z) = —")
        empty = np.zeros(1)
        self.plot_dev = gui.add_uplot(
            (empty, empty),
            (
                viser.uplot.Series(label="t [s]"),
                viser.uplot.Series(label="deviation [mm]", stroke="red"),
            ),
            title="Deviation from Ω / the path",
            aspect=2.0,
            scales=_scales(0.0, 1.0),  # mm
        )
        self.plot_force = gui.add_uplot(
            (empty, empty, empty),
            (
                viser.uplot.Series(label="t [s]"),
                viser.uplot.Series(label="normal [N]", stroke="orange"),
                viser.uplot.Series(label="tangential [N]", stroke="blue"),
            ),
            title="Measured hand force",
            aspect=2.0,
            scales=_scales(-1.0, 1.0),  # N
        )
        self.plot_gamma = gui.add_uplot(
            (empty, empty),
            (
                viser.uplot.Series(label="t [s]"),
                viser.uplot.Series(label="γ / χ·10⁻³", stroke="green"),
            ),
            title="γ (VCAC) or χ [kN/m] (exercise)",
            aspect=2.5,
            scales=_scales(0.0, 1.0),
        )
        self.fault_md = gui.add_markdown("")
        self.timing_md = gui.add_markdown("loop timing: —")
        self.events_md = gui.add_markdown("safety events: —")
        self.message_md = gui.add_markdown("")
        self.params = {}
        self.applied = {k: v[2] for k, v in PARAMETERS.items()}  # what the loop uses
        self._applied_mode = ("free", "ellipse")
        groups = {
            "VCAC": ("gamma", "omega_n", "zeta"),
            "Exercise (guiding fixture)": ("chi", "delta", "proxy_mass", "proxy_damping", "assist"),
            "Hand coupling": ("coupling_stiffness", "coupling_damping", "coupling_max_force"),
        }
        steps = {"gamma": 0.01, "delta": 0.001, "zeta": 0.05, "omega_n": 0.5}
        for folder, names in groups.items():
            with gui.add_folder(folder, expand_by_default=folder == "VCAC"):
                for name in names:
                    lo, hi, default, unit, what = PARAMETERS[name]
                    label = f"{name} [{unit}]" if unit else name
                    h = gui.add_slider(
                        label, lo, hi, steps.get(name, (hi - lo) / 200), default, hint=what
                    )
                    h.on_update(lambda e, name=name: self._on_param(e, name))
                    self.params[name] = h
        with gui.add_folder("Type a value"):
            self.typed = gui.add_text("name = value", initial_value="gamma = 0.5")
            self.apply_typed = gui.add_button("Apply")
            self.apply_typed.on_click(self._on_typed)
        with gui.add_folder("Teach and paths"):
            self.teach_btn = gui.add_button("Record demonstration")
            self.teach_btn.on_click(self._on_teach)
            self.closed = gui.add_checkbox("Closed path", True)
            self.file = gui.add_text(
                "Path file", initial_value=str(self.out / "paths" / "taught.json")
            )
            self.save_btn = gui.add_button("Save taught path")
            self.load_btn = gui.add_button("Load path file")
            self.use_btn = gui.add_button("Exercise on taught path")
            self.builtin_btn = gui.add_button("Exercise on built-in figure-eight")
            self.save_btn.on_click(self._on_save)
            self.load_btn.on_click(self._on_load)
            self.use_btn.on_click(lambda e: self._use_path(e, self.taught))
            self.builtin_btn.on_click(
                lambda e: self._use_path(e, ExercisePath.from_dict(self.loop.info["path"]))
            )

    # ------------------------------------------------------------------ driving
    def _startup_events(self, timeout: float = 10.0) -> int:
        """The loop's event count at its start-up rest (module doc): the baseline of the
        count on the page. The loop stops itself in its first cycle (no tab yet); if it is
        not at rest within ``timeout`` s, the count then."""
        t_end = time.monotonic() + timeout
        s = self.loop.snapshot()
        while (s is None or int(s["safety_mode"][0]) != STOPPED) and time.monotonic() < t_end:
            time.sleep(0.005)
            s = self.loop.snapshot()
        return int(s["events"][0]) if s is not None else 0

    def view_points(self) -> np.ndarray:
        """World points the initial camera keeps in view: the robot's geometry at its current
        pose, the hand, and the workspace (the constraints' extent round the centre)."""
        s = self.loop.snapshot()
        c, cfg = self.loop.center, self.loop.cfg
        ext = max(*cfg.ellipse_axes, cfg.radius)
        box = c + ext * np.array([[sx, sy, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        pts = [box, np.asarray(self._hand_target)[None]]
        if s is not None:
            pts.append(world_points(self._body_points, s["poses"]))
        return np.vstack(pts)

    def frame_camera(self, client: viser.ClientHandle) -> None:
        """Point the tab's camera at the robot and workspace, all of it in view for the tab's
        aspect ratio (:func:`.scene.frame_view`)."""
        cam = client.camera
        aspect = float(cam.aspect) if cam.image_height > 0 else 1.0
        pos, look = frame_view(self.view_points(), VIEW_DIRECTION, float(cam.fov), aspect)
        cam.position = tuple(pos)
        cam.look_at = tuple(look)
        self._framed[client.client_id] = (aspect, pos, False)

    def _on_camera(self, cam) -> None:
        """A resized tab whose camera the user has not moved yet is framed again."""
        cid = cam.client.client_id
        framed = self._framed.get(cid)
        if framed is None or cam.image_height <= 0:
            return
        aspect, pos, applied = framed
        at_ours = np.linalg.norm(np.asarray(cam.position) - pos) < 1e-3
        if not applied:  # messages sent before the tab applied the framing: wait for it
            if not at_ours:
                return
            self._framed[cid] = (aspect, pos, True)
        elif not at_ours:
            self._framed.pop(cid, None)  # moved by the user: the camera is theirs now
            return
        if abs(cam.aspect / aspect - 1.0) > 0.02:
            self.frame_camera(cam.client)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        self.frame_camera(client)
        client.camera.on_update(self._on_camera)
        with self.lock:
            if self.driver is None:
                self.driver = client.client_id
                self.loop.set_connected(True)
                self._say(f"tab {client.client_id} drives")
            else:
                client.add_notification(
                    "Watching", "Another tab drives the robot.", auto_close_seconds=5.0
                )

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self._framed.pop(client.client_id, None)
        if self._stop.is_set():  # closing: the loop (and its shared memory) is gone
            return
        with self.lock:
            if client.client_id == self.driver:
                self.driver = None
                self.loop.set_connected(False)  # the loop's watchdog stops the robot
                self._say(f"driving tab {client.client_id} left: controlled stop")

    def _on_take(self, event) -> None:
        with self.lock:
            if self.driver is None and event.client_id is not None:
                self.driver = event.client_id
                self.loop.set_connected(True)
                self._say(f"tab {event.client_id} drives (press Start)")

    def _allowed(self, event) -> bool:
        """Only the driving tab acts; programmatic updates (client None) are ignored."""
        if event.client_id is None:
            return False
        if event.client_id != self.driver:
            if event.client is not None:
                event.client.add_notification(
                    "Watching", "This tab watches; another tab drives.", auto_close_seconds=4.0
                )
            return False
        return True

    def _say(self, text: str) -> None:
        self.messages = ([*self.messages, text])[-4:]
        self.message_md.content = "  \n".join(f"• {m}" for m in self.messages)

    def _reject(self, event, msg: str) -> None:
        self._say(f"rejected: {msg}")
        if event is not None and event.client is not None:
            event.client.add_notification("Rejected", msg, color="red", auto_close_seconds=6.0)

    def _reply(self, event, reply: tuple) -> bool:
        if reply[0] != "ok":
            self._reject(event, str(reply[1]))
            return False
        return True

    # ------------------------------------------------------------------ callbacks
    async def _on_gizmo(self, event) -> None:
        # async: viser then runs the callbacks in the order of the drag's updates
        if event.client_id is None:
            return
        if event.client_id != self.driver:  # a watcher's drag does not move the hand
            self.gizmo.position = tuple(self._hand_target)
            return
        target = np.array(event.target.position, dtype=float)
        self._hand_target = target
        pid = self.loop.set_hand_target(target)
        self.drag_log.append((pid, time.time()))  # for the latency benchmark

    def _command(self, event, what: str) -> None:
        if self._allowed(event):
            if self._reply(event, self.loop.send(what)):
                self._say(f"{what}")

    def _on_mode(self, event) -> None:
        if not self._allowed(event) or self._refuse_held(event, "the mode"):
            if event.client_id is not None:  # a watcher's choice: show the applied one again
                self.mode.value, self.constraint.value = self._applied_mode
            return
        mode = self.mode.value
        loop_mode = "free" if mode == "teach" else mode
        if self._reply(event, self.loop.send("mode", loop_mode, self.constraint.value)):
            self._applied_mode = (mode, self.constraint.value)
            self._say(f"mode {mode} ({self.constraint.value}): controlled stop, then restart")
        else:
            self.mode.value, self.constraint.value = self._applied_mode

    def _on_param(self, event, name: str) -> None:
        if not self._allowed(event):
            if event.client_id is not None:  # a watcher moved it: show the applied value again
                self.params[name].value = self.applied[name]
            return
        self._set_param(event, name, self.params[name].value)

    def _set_param(self, event, name: str, value) -> None:
        if name in self.held:
            self._reject(event, f"{name!r} is fixed at {self.held[name]:g} by {self.held_by}")
            self.params[name].value = self.applied[name]
            return
        try:
            v = check_parameter(name, value)
        except ParameterError as exc:
            self._reject(event, str(exc))
            return
        if not self._reply(event, self.loop.send("set", name, v)):
            self.params[name].value = self.applied[name]
            return
        self.applied[name] = v
        if name == "delta":
            self._geometry_key = None

    def _on_typed(self, event) -> None:
        if not self._allowed(event):
            return
        text = self.typed.value
        name, sep, value = text.partition("=")
        name = name.strip()
        if not sep or name not in PARAMETERS:
            self._reject(
                event, f"type 'name = value' with a name in {', '.join(PARAMETERS)}, got {text!r}"
            )
            return
        if name in self.held:
            self._reject(event, f"{name!r} is fixed at {self.held[name]:g} by {self.held_by}")
            return
        try:
            v = check_parameter(name, value.strip())
        except ParameterError as exc:
            self._reject(event, str(exc))
            return
        if self._reply(event, self.loop.send("set", name, v)):
            self.applied[name] = v
            self.params[name].value = v
            self._say(f"{name} = {v:g}")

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
        :meth:`release`. Raises :class:`~rehabctl.errors.RehabctlError` if the loop refuses a
        value (the values before it stay applied)."""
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

    def exercise_on(self, path: ExercisePath, timeout: float = 60.0) -> None:
        """Switch the robot to the exercise on ``path`` (through a controlled stop), with the
        parameters applied now; the fixture's kernels are built here first. Raises
        :class:`~rehabctl.errors.RehabctlError` if the loop refuses."""
        from ..control.fixture import GuidingFixture

        a = self.applied
        GuidingFixture(
            path, a["proxy_mass"], a["proxy_damping"], a["chi"], a["delta"], self.loop.cfg.kappa
        )
        reply = self.loop.send("path", path.to_dict(), timeout=timeout)
        if reply[0] != "ok":
            raise RehabctlError(f"the loop refused the exercise path: {reply[1]}")
        with self.lock:
            self.exercise_path = path
            self.mode.value = "exercise"
            self._applied_mode = ("exercise", self.constraint.value)
            self._geometry_key = None

    # ------------------------------------------------------------------ update threads
    def _scene_loop(self) -> None:
        """30 Hz: robot pose, markers, arrows, status."""
        last_status = 0.0
        while not self._stop.wait(1.0 / 30.0):
            s = self.loop.snapshot()
            if s is None:
                continue
            t_read = time.perf_counter()
            poses = s["poses"].reshape(-1, 7)
            with self.server.atomic():
                for fr, p in zip(self.frames, poses, strict=True):
                    fr.position = p[:3]
                    fr.wxyz = p[3:]
                self.grip_marker.position = s["x"]
                self.ref_marker.position = s["reference"]
                x = s["x"]
                self.arrow_hand.points = np.array([[x, x + ARROW_M_PER_N * s["hand_force"]]])
                self.arrow_sensed.points = np.array([[x, x + ARROW_M_PER_N * s["force_sensed"]]])
                # the handle's position in the same update as the meshes (the latency
                # benchmark times the browser's display of this line)
                self.readout.content = (
                    f"handle (x, y, z) = ({x[0] * 1e3:.1f}, {x[1] * 1e3:.1f}, {x[2] * 1e3:.1f}) mm"
                )
            self.scene_log.append((t_read, time.perf_counter(), x))
            mode = MODE_NAMES[int(s["mode"][0])]
            self._draw_task(mode, CONSTRAINTS[int(s["constraint"][0])])
            now = time.monotonic()
            if now - last_status > 0.2:
                last_status = now
                self._update_status(s)

    def _update_status(self, s) -> None:
        safety = SAFETY_NAMES[int(s["safety_mode"][0])]
        self.fault_md.content = self.fault_text(s)
        self.recover_btn.visible = int(s["device_state"][0]) == FAULT_STATE
        why = []
        if s["user_stopped"][0]:
            why.append("stop button")
        if s["watchdog"][0]:
            why.append("watchdog: no driving tab / stale input")
        if s["pending"][0]:
            why.append("switching")
        if safety == "stopped" and not s["pending"][0]:
            why.append("press Start")
        mode = MODE_NAMES[int(s["mode"][0])]
        who = "none (press Take control)" if self.driver is None else f"tab {self.driver}"
        self.take.visible = self.driver is None
        x = s["x"]
        self.status.content = (
            f"**{self.loop.robot_name}** · mode **{mode}** · robot **{safety}**"
            + (f" ({', '.join(why)})" if why else "")
            + f"  \ndriver: {who} · γ = {s['gamma'][0]:.2f} · hand "
            + ("patient" if s["hand"][0] else "mouse")
            + f"  \nhandle x = ({x[0]:.3f}, {x[1]:.3f}, {x[2]:.3f}) m"
            + f" · t = {s['t_sim'][0]:.1f} s"
        )
        t = self.loop.timing()
        if t.get("periods"):
            self.timing_md.content = (
                f"**loop** {t['periods']} cycles · period error p50 {t['p50_ms']:.3f} ms, "
                f"p99 {t['p99_ms']:.3f} ms, max {t.get('max_ms', 0):.2f} ms · > 0.2 ms: "
                f"{t['over_0.2ms']}, > 2 ms: {t['over_2ms']} · missed {t.get('missed', 0)}"
            )
        self.events_md.content = self.events_text(s)

    def fault_text(self, s) -> str:
        """The page's device line for snapshot ``s``: a fault (controlled stop, the run is
        aborted, Recover), a recovered one, or nothing."""
        from ..devices import Fault

        bits = int(s["faults"][0])
        if int(s["device_state"][0]) == FAULT_STATE:
            names = "|".join(f.name for f in Fault if f and f & bits) or "FAULT"
            return (
                f"**robot fault: {names}** · controlled stop · this run is recorded as "
                "aborted · press **Recover** (then Start) to go on"
            )
        if s["aborted"][0]:
            return "run aborted by a robot fault (recovered; the recording goes on)"
        return ""

    def events_text(self, s) -> str:
        """The page's safety line for snapshot ``s``: events since the start-up (module doc),
        device faults, and the reason of a stop that followed the start-up."""
        n = int(s["events"][0]) - self._events_base
        text = f"**safety events** {n} · device faults {int(s['faults'][0])}"
        bits = int(s["stop_reason"][0])
        if bits and n > 0:  # a stop after the start-up's (Start clears the reason)
            text += f" · last stop: {self._stop_reason(bits, s)}"
        return text

    @staticmethod
    def _stop_reason(bits: int, s=None) -> str:
        """The filter's stop reasons; for REQUESTED (its stop input), who asked (the flags of
        snapshot ``s``, latched until Start)."""
        from ..safety import StopReason

        names = [r.name for r in StopReason if r & bits]
        if s is not None and StopReason.REQUESTED & bits:
            who = [w for w, k in (("stop button", "user_stopped"), ("watchdog", "watchdog"))
                   if s[k][0]]  # fmt: skip
            if who:
                names[names.index("REQUESTED")] = f"REQUESTED ({', '.join(who)})"
        return "|".join(names) or "—"

    def _data_loop(self) -> None:
        """10 Hz: drain records → Parquet, teach samples, plots."""
        R = RECORD.slices
        decim = 1000 // PLOT_RATE
        while not self._stop.wait(0.1):
            rows = self.loop.drain()
            if len(rows) == 0:
                continue
            self.recorder.append(rows)
            for tap in self.row_taps:
                tap(rows)
            if self.teaching:
                step = 1000 // TEACH_RATE
                self.teach_samples.extend(rows[::step, R["x"]])
            sub = rows[::decim]
            k = len(sub)
            buf = self.plot_buf
            buf[:-k] = buf[k:] if k < len(buf) else buf[:0]
            chi = self.params["chi"].value * 1e-3
            ex = sub[:, R["mode"]][:, 0] == 2
            new = np.column_stack(
                [
                    sub[:, R["t"]][:, 0],
                    sub[:, R["deviation"]][:, 0] * 1e3,
                    sub[:, R["force_normal"]][:, 0],
                    sub[:, R["force_tangential"]][:, 0],
                    np.where(ex, chi, sub[:, R["gamma"]][:, 0]),
                    sub[:, R["period_error_ms"]][:, 0],
                ]
            )[-len(buf) :]
            buf[-len(new) :] = new
            ok = np.isfinite(buf[:, 0])
            d = buf[ok]
            self.plot_dev.data = (d[:, 0], d[:, 1])
            self.plot_force.data = (d[:, 0], d[:, 2], d[:, 3])
            self.plot_gamma.data = (d[:, 0], d[:, 4])

    # ------------------------------------------------------------------ end
    def questionnaire(self, timeout: float | None = None, cancel=None):
        """A study questionnaire on this page (:class:`rehabctl.study.page.PageRespondent`):
        asked on the driving tab, or on every tab when none drives; ``cancel``: an event that
        stops the wait (the live study's *Stop study*)."""
        from ..study.page import PageRespondent

        page = self.server.get_clients().get(self.driver) if self.driver is not None else None
        return PageRespondent(page or self.server, timeout, cancel)

    def close(self) -> Path | None:
        """Controlled stop, recordings closed, server stopped; returns metrics.json's path."""
        self._stop.set()
        for t in self._threads:
            t.join(2.0)
        timing = self.loop.timing()
        bye = self.loop.close()  # controlled stop; the last rows are kept in final_rows
        self.recorder.append(self.loop.final_rows)
        last = self.loop.final_snapshot or {}
        aborted = bool((bye or {}).get("aborted")) or bool(last and last["aborted"][0])
        metrics = {
            "timing": timing,
            "aborted": aborted,
            "loop_exit": bye,
            "lost_rows": self.loop.ring.lost,
            "rows": self.results.rows,
        }
        table = self.results.close_series()
        if table is not None:
            metrics["per_mode"] = run_metrics(table)
        path = self.recorder.finish(
            metrics,
            [
                "A live run: the hand is the mouse through the virtual coupling or a simulated "
                "patient; every cycle's record is in series/live.parquet.",
            ],
        )
        if self._drive_block is not None:
            self._drive_block.close()
        self.server.stop()
        return path


def default_out(robot: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("results") / "live" / f"{stamp}-{robot}"


__all__ = ["LiveApp", "default_out", "math"]

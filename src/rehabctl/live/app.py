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
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import viser
import viser.uplot

from ..errors import ParameterError
from ..paths import Path as ExercisePath
from .app_scene import SceneMixin
from .app_teach import TeachingMixin
from .app_updates import UpdatesMixin
from .controller import CONSTRAINTS, PARAMETERS, check_parameter
from .loop import RECORD_COLUMNS, LoopProcess
from .recording import MultiRecorder, ResultsRecorder, run_metrics
from .scene import (
    frame_view,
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


def _time_plot(gui, title: str, lines: list[tuple[str, str]], aspect: float, scales: dict):
    """A uPlot of traces over t [s], empty until the first update.

    Args:
        gui: the server's GUI.
        title: the plot's title.
        lines: (label, colour) of each trace.
        aspect: width / height.
        scales: :func:`_scales`.

    Returns:
        The plot handle.
    """
    empty = np.zeros(1)
    return gui.add_uplot(
        (empty,) * (len(lines) + 1),
        (
            viser.uplot.Series(label="t [s]"),
            *(viser.uplot.Series(label=label, stroke=colour) for label, colour in lines),
        ),
        title=title,
        aspect=aspect,
        scales=scales,
    )


class LiveApp(SceneMixin, TeachingMixin, UpdatesMixin):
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
        self._build_plots()
        self._build_controls()

    def _build_plots(self) -> None:
        """The read-out, the three plots and the status lines."""
        gui = self.server.gui
        self.readout = gui.add_markdown("handle (x, y, z) = —")
        self.plot_dev = _time_plot(
            gui,
            "Deviation from Ω / the path",
            [("deviation [mm]", "red")],
            aspect=2.0,
            scales=_scales(0.0, 1.0),  # mm
        )
        self.plot_force = _time_plot(
            gui,
            "Measured hand force",
            [("normal [N]", "orange"), ("tangential [N]", "blue")],
            aspect=2.0,
            scales=_scales(-1.0, 1.0),  # N
        )
        self.plot_gamma = _time_plot(
            gui,
            "γ (VCAC) or χ [kN/m] (exercise)",
            [("γ / χ·10⁻³", "green")],
            aspect=2.5,
            scales=_scales(0.0, 1.0),
        )
        self.fault_md = gui.add_markdown("")
        self.timing_md = gui.add_markdown("loop timing: —")
        self.events_md = gui.add_markdown("safety events: —")
        self.message_md = gui.add_markdown("")

    def _build_controls(self) -> None:
        """The parameter sliders, the typed value, teaching and paths."""
        gui = self.server.gui
        self.params = {}
        self.applied = {k: v[2] for k, v in PARAMETERS.items()}  # what the loop uses
        self._applied_mode = ("free", "ellipse")
        self._refusals_seen = 0  # the loop's refused switches shown so far (_update_status)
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
        pose, the hand, and the workspace (the constraints' extent round the centre).

        Returns:
            The points [m], shape (n, 3).
        """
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
        aspect ratio (:func:`.scene.frame_view`).

        Args:
            client: the browser tab.
        """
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

    # ------------------------------------------------------------------ end
    def questionnaire(self, timeout: float | None = None, cancel=None):
        """A study's questionnaire on this page, asked on the driving tab, or on every tab
        when none drives; ``cancel``: an event that stops the wait (the live study's *Stop
        study*). The respondent is the one a study registered (:mod:`.hooks`): the live app
        never imports the study layer above it.

        Args:
            timeout: how long to wait for the answers [s] (None: no limit).
            cancel: an event that ends the wait.

        Returns:
            The registered factory's respondent.
        """
        from ..errors import RehabctlError
        from .hooks import respondent_factory

        factory = respondent_factory()
        if factory is None:
            raise RehabctlError(
                "no questionnaire respondent is registered (rehabctl.study registers one "
                "when it is imported)"
            )
        page = self.server.get_clients().get(self.driver) if self.driver is not None else None
        return factory(page or self.server, timeout, cancel)

    def close(self) -> Path | None:
        """Controlled stop, recordings closed, server stopped.

        Returns:
            The path of the results folder's metrics.json.
        """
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
    """The default results folder of a live run.

    Args:
        robot: the robot's name (``panda``, ``ur10``, ``point`` or ``franka``).

    Returns:
        ``results/live/<YYYYmmdd-HHMMSS>-<robot>``, relative to the working directory.
    """
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("results") / "live" / f"{stamp}-{robot}"


__all__ = ["LiveApp", "default_out", "math"]

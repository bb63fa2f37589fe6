"""The live page's update threads (a part of :class:`rehabctl.live.app.LiveApp`): the scene at
30 Hz (robot pose, markers, force arrows, status, the device's fault line) and the data at
10 Hz (records → recordings, teach samples, plots)."""

from __future__ import annotations

import time

import numpy as np

from .config import PARAMETERS  # noqa: F401 - the page's parameter table
from .layouts import RECORD
from .modes import CONSTRAINTS

MODE_NAMES = ("free", "vcac", "exercise")
SAFETY_NAMES = ("running", "stopping", "stopped")
PLOT_RATE = 25  # Hz of the plotted samples (250 points per series: light for the browser)
TEACH_RATE = 100  # Hz of the taught samples
ARROW_M_PER_N = 0.004
FAULT_STATE = 2  # rehabctl.devices.DeviceState.FAULT


class UpdatesMixin:
    """The scene and data threads (module doc); mixed into ``LiveApp``."""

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
        if int(s["refusals"][0]) > self._refusals_seen:
            self._show_refusal(s)
        safety = SAFETY_NAMES[int(s["safety_mode"][0])]
        self.fault_md.content = self.fault_text(s)
        self.recover_btn.visible = int(s["device_state"][0]) == FAULT_STATE
        why = []
        if s["user_stopped"][0]:
            why.append("stop button")
        if s["watchdog"][0]:
            why.append("watchdog: no driving tab / stale input")
        if s["pending"][0]:
            why.append("moving to the exercise's start" if s["pending"][0] > 1.5 else "switching")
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

    def _show_refusal(self, s) -> None:
        """The loop refused a switch it had accepted (a robot's exercise whose start it cannot
        reach from where the arm stands at the switch; the page checked the reach first, at
        the request): say why, on the page and to the driving tab, and show the mode the loop
        kept instead of the one asked for.

        Args:
            s: the snapshot whose refusal count grew.
        """
        self._refusals_seen = int(s["refusals"][0])
        reply = self.loop.send("refused")
        why = reply[2] if reply[0] == "ok" else str(reply[1])
        kept = MODE_NAMES[int(s["mode"][0])]
        with self.lock:
            self.mode.value = kept
            self._applied_mode = (kept, self.constraint.value)
        text = f"the exercise was refused: {why}; the robot stays in {kept} mode"
        self._say(text)
        client = self.server.get_clients().get(self.driver) if self.driver is not None else None
        if client is not None:
            client.add_notification("Refused", text, color="red", auto_close_seconds=10.0)

    def fault_text(self, s) -> str:
        """The page's device line for snapshot ``s``: a fault (controlled stop, the run is
        aborted, Recover), a recovered one, or nothing.

        Args:
            s: a snapshot of the loop (:func:`rehabctl.live.layouts.snapshot_layout`).

        Returns:
            The line (Markdown), or ``""``.
        """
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
        device faults, and the reason of a stop that followed the start-up.

        Args:
            s: a snapshot of the loop (:func:`rehabctl.live.layouts.snapshot_layout`).

        Returns:
            The line (Markdown).
        """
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

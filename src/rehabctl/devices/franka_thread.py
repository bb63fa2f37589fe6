"""How :class:`rehabctl.devices.franka.FrankaDevice` keeps its driving thread on time: the
caller's scheduling around libfranka's calls, SCHED_FIFO and no cyclic-collector pauses while
the robot is driven (the device's ``priority`` argument), all given back at ``close``."""

from __future__ import annotations

import contextlib
import gc


class _DrivingThread:
    """The scheduling steps of :class:`~rehabctl.devices.franka.FrankaDevice` (its class doc,
    ``priority``); it provides ``realtime``, ``priority``, ``_saved_sched`` and ``_paused_gc``."""

    def _keep_scheduling(self):
        """libfranka raises the calling thread to SCHED_FIFO 99 when it can, even with
        ``RealtimeConfig.kIgnore``; unless ``realtime=True`` was asked for, the caller's policy
        is put back (a FIFO-99 thread starves every other process on a small machine)."""
        import os

        @contextlib.contextmanager
        def keep():
            if self.realtime or not hasattr(os, "sched_getscheduler"):
                yield
                return
            policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
            try:
                yield
            finally:
                with contextlib.suppress(OSError):
                    os.sched_setscheduler(0, policy, param)

        return keep()

    def _drive_realtime(self) -> None:
        """The driving thread to SCHED_FIFO :attr:`priority` for the control session (class
        doc), the caller's scheduling saved for :meth:`close`."""
        import os

        if self.priority is None or not hasattr(os, "sched_setscheduler"):
            return
        if os.sched_getscheduler(0) in (os.SCHED_FIFO, os.SCHED_RR):
            return  # already real-time (e.g. the live loop's process): keep its own
        if self._saved_sched is None:
            self._saved_sched = (os.sched_getscheduler(0), os.sched_getparam(0))
        with contextlib.suppress(OSError):  # not permitted: normal scheduling, as asked before
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))

    def _pause_collector(self) -> None:
        """No cyclic-collector pauses while we drive (class doc, ``priority``): the collector
        is off until :meth:`close`. A caller that disabled it already (the live loop's
        process) keeps its own setting."""
        if gc.isenabled():
            gc.disable()
            self._paused_gc = True

    def _restore_scheduling(self) -> None:
        """Give the caller back the scheduling it had before :meth:`reset` raised it, and
        the garbage collector as it was."""
        import os

        if self._paused_gc:
            gc.enable()
            self._paused_gc = False

        if self._saved_sched is not None:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, *self._saved_sched)
            self._saved_sched = None

"""What every safety filter whose state lives in one flat vector shares: reading that vector by
name, the mode and the stop reason in it, and taking a kernel call's result."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..kernels.codegen import Kernel, KernelLibraryOwner
from .events import EventLog, Mode, StopReason
from .layout import Layout


def copy_into(src: NDArray, out: NDArray | None) -> NDArray:
    """``src`` written into ``out`` (returned), or into a new array when ``out`` is ``None``.

    The ``out=`` convention of the safety layer's per-cycle calls: with ``out`` (float64 arrays
    of the result's shape, owned by the caller) nothing is allocated; without it the caller
    gets a new array, as before.

    Args:
        src: The result (a kernel output or a view of the state).
        out: The caller's buffer, or ``None``.

    Returns:
        ``out``, or a copy of ``src``.
    """
    if out is None:
        return src.copy()
    np.copyto(out, src)
    return out


class KernelState(KernelLibraryOwner):
    """State accessors of a filter run by compiled kernels.

    :meth:`_init_state` makes ``_state`` (the flat state vector; each cycle's result is
    written into it, it is not rebound) and ``state_layout`` (where each quantity lives in
    it); a subclass keeps ``events`` and ``cycle`` and says what a failed kernel call does
    (``_kernel_fault``). :meth:`_get` hands out views of ``_state`` made once, so reading a
    quantity (and copying it into a caller's ``out=`` buffer) allocates nothing.
    """

    _state: NDArray
    state_layout: Layout
    events: EventLog
    cycle: int

    def _init_state(
        self, config, state_layout: Layout, param_layout: Layout, capacity: int
    ) -> None:
        """Set up a filter not started yet: its configuration, layouts, an empty event log and
        a zero state.

        Args:
            config: The filter's configuration (with ``n`` and ``cycle_time``).
            state_layout: Where each quantity lives in the state vector.
            param_layout: Where each parameter lives in the parameter vector.
            capacity: Events kept in the log (counts are always exact).
        """
        self.config = config
        self.n = config.n
        self.state_layout = state_layout
        self.param_layout = param_layout
        self.events = EventLog(config.cycle_time, capacity)
        self.cycle = 0
        self._state = np.zeros(state_layout.size)
        self._views: dict[str, NDArray] = {}
        self._views_of: NDArray | None = None  # the buffer _views look into
        self._started = False

    def _get(self, name: str) -> NDArray:
        """A view of quantity ``name`` in the state (live: it follows every cycle).

        The views are made once per state buffer (again only if ``_state`` was rebound).
        """
        if self._views_of is not self._state:
            self._make_views()  # not inlined: a comprehension here would make a cell per call
        return self._views[name]

    def _make_views(self) -> None:
        self._views = {k: self._state[sl] for k, sl in self.state_layout.slices.items()}
        self._views_of = self._state

    @property
    def state(self) -> NDArray:
        """The filter's state vector (a copy; layout :attr:`state_layout`)."""
        return self._state.copy()

    @property
    def params(self) -> NDArray:
        """The kernels' parameter vector (a copy)."""
        return self._lib.params.copy()

    @property
    def mode(self) -> Mode:
        """The filter's mode (run, stopping, stopped, …)."""
        return Mode(int(self._get("mode")[0]))

    @property
    def stop_reason(self) -> StopReason:
        """Why the filter stops (none while running)."""
        return StopReason(int(self._get("reason")[0]))

    def _commit(self, kernel: Kernel, status: int) -> bool:
        """Take a kernel call's result: its output state and events, or on a failed call
        (``status`` ≠ 0) :meth:`_kernel_fault`.

        Args:
            kernel: The kernel just called.
            status: Its return code (0: success).

        Returns:
            Whether the call succeeded.
        """
        if status:
            self._kernel_fault(status)
            return False
        np.copyto(self._state, kernel.outputs["state"])
        self.events.record_flags(kernel.outputs["flags"], self.cycle)
        return True

    def _export_kernels(self, directory: str, prefix: str, intro: str, tail: str = "") -> tuple:
        """Write the filter's kernels as a C99 ``prefix.c``/``prefix.h`` pair, the header noting
        ``intro``, the state and parameter layouts, then ``tail``.

        Args:
            directory: The folder to write into.
            prefix: The C symbols' and the files' prefix.
            intro: The note's first line(s): what the filter is and how to call it.
            tail: Text after the layouts (may be empty).

        Returns:
            The paths of the .c and the .h file.
        """
        lay, play = self.state_layout, self.param_layout
        note = (
            intro
            + "State layout: "
            + ", ".join(f"{k} [{s.start}:{s.stop})" for k, s in lay.slices.items())
            + "\nParameter layout: "
            + ", ".join(f"{k} [{s.start}:{s.stop})" for k, s in play.slices.items())
            + tail
        )
        return self._export_library(directory, prefix, note)

    def _kernel_fault(self, status: int) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

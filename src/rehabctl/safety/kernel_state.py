"""What every safety filter whose state lives in one flat vector shares: reading that vector by
name, the mode and the stop reason in it, and taking a kernel call's result."""

from __future__ import annotations

from numpy.typing import NDArray

from ..kernels.codegen import Kernel
from .events import EventLog, Mode, StopReason
from .layout import Layout


class KernelState:
    """State accessors of a filter run by compiled kernels.

    A subclass sets ``_state`` (the flat state vector), ``state_layout`` (where each quantity
    lives in it), ``events`` and ``cycle``, and says what a failed kernel call does
    (``_kernel_fault``).
    """

    _state: NDArray
    state_layout: Layout
    events: EventLog
    cycle: int

    def _get(self, name: str) -> NDArray:
        return self._state[self.state_layout.slices[name]]

    @property
    def state(self) -> NDArray:
        """The filter's state vector (a copy; layout :attr:`state_layout`)."""
        return self._state.copy()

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
        self._state = kernel.outputs["state"]
        self.events.record_flags(kernel.outputs["flags"], self.cycle)
        return True

    def _kernel_fault(self, status: int) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

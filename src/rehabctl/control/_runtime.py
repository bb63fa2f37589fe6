"""Small pieces every controller of this package shares: the argument check of a constraint
against its dynamics, handing a step's (θ, θ̇) back, the run-time face of a controller
compiled to a kernel library (its step, parameter vector and backend), and the constraint's
parameters in that vector."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import time_step, vector
from ..constraints.base import Constraint
from ..errors import ParameterError
from ..kernels import KernelLibraryOwner


def check_constraint(constraint: object, dynamics) -> Constraint:
    """``constraint`` if it is a :class:`~rehabctl.constraints.base.Constraint` on as many
    coordinates as ``dynamics``.

    Args:
        constraint: The constraint passed in.
        dynamics: The virtual dynamics (with ``n``).

    Returns:
        The constraint.

    Raises:
        ParameterError: Naming ``constraint`` when it is not one or its n differs.
    """
    if not isinstance(constraint, Constraint):
        raise ParameterError(f"'constraint' must be a Constraint, got {constraint!r}")
    if constraint.n != dynamics.n:
        raise ParameterError(
            f"'constraint' acts on n = {constraint.n} coordinates but 'dynamics' has "
            f"n = {dynamics.n}"
        )
    return constraint


def step_result(
    outputs: dict[str, NDArray], out: tuple[NDArray, NDArray] | None
) -> tuple[NDArray, NDArray]:
    """The new (θ, θ̇) of a step kernel's outputs.

    Args:
        outputs: The kernel's outputs (``theta``, ``dtheta``), overwritten by its next call.
        out: Arrays to fill in place, or None.

    Returns:
        New arrays, or ``out`` filled in place (no allocation).
    """
    if out is None:
        return outputs["theta"].copy(), outputs["dtheta"].copy()
    np.copyto(out[0], outputs["theta"])  # not out[0][:] = …, which makes a view per call
    np.copyto(out[1], outputs["dtheta"])
    return out


class KernelController(KernelLibraryOwner):
    """The run-time face of a controller compiled to a kernel library ``self._lib`` (parameter
    layout ``self._slices``) whose step kernel ``self._k_step`` advances (θ, θ̇): the step, the
    parameter vector and (:class:`~rehabctl.kernels.KernelLibraryOwner`) the backend. A
    subclass gives :meth:`_advance`, one call of the step kernel with its own further inputs
    and the bookkeeping after it."""

    @property
    def params(self) -> NDArray:
        """The whole kernel parameter vector (a copy); layout in :attr:`param_slices`."""
        return self._lib.params.copy()

    @property
    def param_slices(self) -> dict[str, slice]:
        return dict(self._slices)

    def step(
        self,
        theta: ArrayLike,
        dtheta: ArrayLike,
        tau: ArrayLike,
        dt: float,
        out: tuple[NDArray, NDArray] | None = None,
    ) -> tuple[NDArray, NDArray]:
        """Advance the virtual dynamics by ``dt`` [s] with τ held (by the controller's law);
        updates the controller's state.

        Args:
            theta: θ [n].
            dtheta: θ̇ [n].
            tau: The operator's wrench τ [n], held over the step.
            dt: The step [s].
            out: Arrays to fill in place with the new (θ, θ̇), or None.

        Returns:
            The new (θ, θ̇): new arrays, or ``out`` filled in place (no allocation).
        """
        self._advance(theta, dtheta, tau, time_step(dt))
        return step_result(self._k_step.outputs, out)

    def _advance(self, theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike, dt: float) -> None:
        """Call the step kernel once (``dt`` checked); raise on a bad status."""
        raise NotImplementedError


class ConstraintParams:
    """The constraint's parameters of a controller whose kernel parameter vector
    ``self._lib.params`` holds them at ``self._slices["con"]``: read, and changed at run time."""

    @property
    def constraint_params(self) -> NDArray:
        """The constraint's parameter vector in use (a copy)."""
        return self._lib.params[self._slices["con"]].copy()

    def set_constraint_params(self, params: ArrayLike) -> None:
        """Change the constraint's parameters at run time (e.g. a pose snapshot); no recompile.

        Args:
            params: The constraint's new parameter vector (its size unchanged).
        """
        sl = self._slices["con"]
        self._lib.params[sl] = vector("params", params, sl.stop - sl.start)

"""Virtual-only closed loop: operator ↔ constrained virtual dynamics, with perfect tracking.

This is the loop paper 000 analyses ("assuming satisfactory tracking performance, only the
virtual dynamics are considered"): the operator's force acts directly on the virtual point,
τ = F(t, θ, θ̇). A whole trial is one compiled rollout (state fed back in C), so a 30 s trial at
1 kHz takes milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, vector
from ..control.vcac import LAW_OUTPUTS, STEP_INFO, VirtualConstraintController
from ..errors import NumericalError, ParameterError
from ..kernels import KernelLibraryOwner, KernelSpec, Port, build
from .operator import ImpedanceOperator

_FLAGS = ("masked_rows", "saturated", "at_bound", "speed_limited", "escaping")


@dataclass
class Trace:
    """Per-step log of a virtual trial (rows: the state at the start of each step)."""

    t: NDArray
    gamma: NDArray
    theta: NDArray
    dtheta: NDArray
    tau: NDArray  # operator force
    u: NDArray  # command to the virtual dynamics
    h: NDArray
    hdot: NDArray
    restoring: NDArray
    removed: NDArray
    transversal_force: NDArray  # N τ
    masked_rows: NDArray
    saturated: NDArray
    at_bound: NDArray
    speed_limited: NDArray | None = None  # σ of the controller's speed rule (0: inactive)
    escaping: NDArray | None = None  # the escape from a critical point of h pushed
    final_theta: NDArray | None = None  # state after the last step
    final_dtheta: NDArray | None = None

    def columns(self) -> dict[str, NDArray]:
        """Flat named columns for a table (Parquet).

        Returns:
            Column name → 1-D array per step: ``t``, ``gamma``, ``<signal>_<i>`` for each
            vector signal (1-based), the flags, and ``speed_limited``/``escaping`` when logged.
        """
        out: dict[str, NDArray] = {"t": self.t, "gamma": self.gamma}
        for name in (
            "theta",
            "dtheta",
            "tau",
            "u",
            "h",
            "hdot",
            "restoring",
            "removed",
            "transversal_force",
        ):
            arr = getattr(self, name)
            for i in range(arr.shape[1]):
                out[f"{name}_{i + 1}"] = arr[:, i]
        out["masked_rows"] = self.masked_rows
        out["saturated"] = self.saturated
        out["at_bound"] = self.at_bound
        for name in ("speed_limited", "escaping"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        return out


class TraceRecorder:
    """A preallocated per-step log for loops stepped from Python (robot/exoskeleton in the
    loop): the controller's terms of eq. (12) at each step plus named extra signals."""

    _N = ("theta", "dtheta", "tau", "u", "restoring", "removed")
    _K = ("h", "hdot", "transversal_force")

    def __init__(self, steps: int, dt: float, n: int, k: int, extra: dict[str, int] | None = None):
        self.dt = dt
        self.t = np.arange(steps) * dt
        self.data = {key: np.zeros((steps, n)) for key in self._N}
        self.data.update({key: np.zeros((steps, k)) for key in self._K})
        self.flags = {
            key: np.zeros(steps)
            for key in (
                "gamma",
                "masked_rows",
                "saturated",
                "at_bound",
                "speed_limited",
                "escaping",
            )
        }
        self.extra = {key: np.zeros((steps, size)) for key, size in (extra or {}).items()}

    def record(self, i: int, gamma: float, theta, dtheta, tau, terms, **extra) -> None:
        """Row i: the state, the measured force and the law's terms (a :class:`LawTerms`).

        Args:
            i: The step's row.
            gamma: γ, the constraint strength used at this step.
            theta: θ, shape (n,).
            dtheta: θ̇, shape (n,).
            tau: The operator's force τ, shape (n,).
            terms: The law's terms at this step (:class:`rehabctl.control.vcac_graph.LawTerms`).
            **extra: Values of the extra signals named at construction.
        """
        d = self.data
        d["theta"][i], d["dtheta"][i], d["tau"][i] = theta, dtheta, tau
        d["u"][i], d["restoring"][i], d["removed"][i] = terms.u, terms.restoring, terms.removed
        d["h"][i], d["hdot"][i] = terms.h, terms.hdot
        d["transversal_force"][i] = terms.transversal_force
        f = self.flags
        f["gamma"][i], f["masked_rows"][i], f["saturated"][i] = (
            gamma,
            terms.masked_rows,
            terms.saturated,
        )
        f["speed_limited"][i], f["escaping"][i] = terms.speed_limited, terms.escaping
        for key, val in extra.items():
            self.extra[key][i] = val

    def mark_bound(self, i: int, at_bound: bool) -> None:
        """Flag row i as (not) at a workspace bound.

        Args:
            i: The step's row.
            at_bound: Whether the state was at a bound at this step.
        """
        self.flags["at_bound"][i] = at_bound

    def trace(self, final_theta=None, final_dtheta=None) -> Trace:
        """The recorded rows as a :class:`Trace`.

        Args:
            final_theta: θ after the last step, or None.
            final_dtheta: θ̇ after the last step, or None.

        Returns:
            A trace over the recorder's arrays (not copied).
        """
        return Trace(
            t=self.t, **self.flags, **self.data, final_theta=final_theta, final_dtheta=final_dtheta
        )


class VirtualLoop(KernelLibraryOwner):
    """Operator force on the virtual point, eq. (12), integration — as one rollout kernel.

    The operator acts in the controller's coordinates (``operator.dim == n``): any object with
    ``expression(t, θ, θ̇, noise) -> τ`` (CasADi), ``noise_dim`` and
    ``noise_sequence(steps, dt, seed)`` — a task-space :class:`ImpedanceOperator`, or a
    joint-space operator that maps hand forces through Jacobians.
    """

    def __init__(
        self, controller: VirtualConstraintController, operator: ImpedanceOperator, dt: float
    ):
        if operator.dim != controller.n:
            raise ParameterError(
                f"the operator acts in {operator.dim}-D but the controller has n = {controller.n}"
            )
        self.controller, self.operator = controller, operator
        self.dt = positive("dt", dt)
        n, k = controller.n, controller.k
        step_f, law_f = controller.function("step"), controller.function("law")
        n_p = step_f.numel_in(5)
        nn = int(getattr(operator, "noise_dim", operator.dim))
        x = ca.SX.sym("x", 2 * n)
        w = ca.SX.sym("w", 2 + nn)  # (t, γ, noise)
        p = ca.SX.sym("p", n_p)
        th, dth = x[:n], x[n:]
        t, gamma, noise = w[0], w[1], w[2:]
        tau = operator.expression(t, th, dth, noise)
        th1, dth1, _, info = step_f(th, dth, tau, gamma, self.dt, p)
        law = dict(zip(LAW_OUTPUTS, law_f(th, dth, tau, gamma, p), strict=True))
        flags = [info[STEP_INFO.index(key)] for key in _FLAGS]
        y = ca.vertcat(
            th, dth, tau, *[law[key] for key in ("u", "h", "hdot", "restoring", "removed")]
        )
        y = ca.vertcat(y, law["ntau"], *flags)
        self._sizes = [
            ("theta", n),
            ("dtheta", n),
            ("tau", n),
            ("u", n),
            ("h", k),
            ("hdot", k),
            ("restoring", n),
            ("removed", n),
            ("transversal_force", k),
            *[(key, 1) for key in _FLAGS],
        ]
        spec = KernelSpec(
            "loop",
            ca.Function("loop", [x, w, p], [ca.vertcat(th1, dth1), y]),
            (Port("x", 2 * n), Port("w", 2 + nn)),
            (Port("x", 2 * n), Port("y", int(y.shape[0]))),
            n_p,
            doc="virtual closed loop: operator + eq. (12) + integration",
            rollout=True,
        )
        self._lib = build([spec], controller.params, controller.backend)
        self._kernel = self._lib["loop"]

    def run(
        self,
        theta0: ArrayLike,
        duration: float,
        gamma: float | ArrayLike,
        seed: int,
        dtheta0: ArrayLike | None = None,
        t0: float = 0.0,
        noise: NDArray | None = None,
    ) -> Trace:
        """Simulate ``duration`` seconds from ``theta0`` (at rest unless ``dtheta0``).

        Args:
            gamma: constant, or one value per step.
            seed: the operator's noise seed (ignored when ``noise`` is given).
            t0: time of the first step [s] (for trials run in segments, e.g. around a switch).
            noise: precomputed operator noise, shape (steps, noise_dim).

        Returns:
            The trial's :class:`Trace`, one row per step.
        """
        n = self.controller.n
        th0 = vector("theta0", theta0, n)
        dth0 = np.zeros(n) if dtheta0 is None else vector("dtheta0", dtheta0, n)
        steps = round(positive("duration", duration) / self.dt)
        t = t0 + np.arange(steps) * self.dt
        g = np.broadcast_to(np.asarray(gamma, dtype=float), (steps,)).copy()
        if np.any(~np.isfinite(g)) or np.any((g < 0) | (g > 1)):
            raise ParameterError("'gamma' must lie in [0, 1]")
        self._lib.params[:] = self.controller.params  # pick up run-time parameter changes
        if noise is None:
            noise = self.operator.noise_sequence(steps, self.dt, seed)
        if noise.shape[0] != steps:
            raise ParameterError(f"'noise' must have {steps} rows, got {noise.shape[0]}")
        w = np.column_stack([t, g, noise])
        y, status, x_end = self._kernel.rollout(np.concatenate([th0, dth0]), w)
        if status:
            raise NumericalError(f"virtual loop failed with status {status}")
        cols, off = {}, 0
        for name, size in self._sizes:
            cols[name] = y[:, off : off + size]
            off += size
        for name in _FLAGS:
            cols[name] = cols[name][:, 0]
        return Trace(t=t, gamma=g, **cols, final_theta=x_end[:n], final_dtheta=x_end[n:])

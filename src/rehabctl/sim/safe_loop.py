"""A virtual closed loop for any controller behind the safety filter, as one compiled rollout.

Each cycle, for a controller with the tick interface of
:mod:`rehabctl.control.baselines.adapter` (a baseline, or VCAC through ``VCACTick``):

    τ_op = operator(t, θ, θ̇, w_t)                 (the person; perfect tracking: the hand is
                                                    at the command)
    τ    = guard(τ_op, sample id, θ, θ̇)            (SafetyFilter's input guard)
    θ_p, θ̇_p, z⁺, u = controller(θ, θ̇, z, τ, Δt)  (the law and the virtual dynamics)
    θ, θ̇ = limit(θ_p, θ̇_p)                        (SafetyFilter's output limiter)

so every controller of the comparison sees the same operator, the same guarded force and the
same limits. The filter's two symbolic functions are the very ones
:class:`rehabctl.safety.SafetyFilter` compiles; its events are collected in an
:class:`rehabctl.safety.EventLog`. ``safety=None`` runs the controller alone (θ⁺ = θ_p).

Operators: anything with ``expression(t, θ, θ̇, w) -> τ`` (CasADi), ``noise_dim`` and
``noise_sequence(steps, dt, seed)`` giving the per-cycle data ``w`` —
:class:`~rehabctl.sim.operator.ImpedanceOperator`, :class:`~rehabctl.sim.bimanual.BimanualOperator`
or :class:`DriveOperator` (an impedance towards an intent sampled up front: the ellipse
operator, paper 002's patient, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, vector
from ..errors import NumericalError, ParameterError
from ..kernels import KernelSpec, Port, build
from ..safety import EventLog, SafetyConfig, SafetyFilter, initial_state, param_vector
from ..safety.events import N_KERNEL_KINDS
from ..safety.filter import state_layout
from .operator import saturate


@dataclass(frozen=True)
class DriveOperator:
    """The hand as a saturated impedance towards an intent given as per-cycle data:

        F = sat_{F_max}(d_t − K_h x − B_h ẋ),    d_t = K_h p*(t) + B_h v*(t) + n(t),

    the model of :class:`~rehabctl.sim.operator.ImpedanceOperator` and
    :class:`~rehabctl.sim.patient.PatientModel` with the intent and the noise sampled up front
    (:meth:`drive`, or a patient plan's ``drive``), so one compiled loop serves every intent.
    """

    stiffness: float = 300.0  # K_h [N/m]
    damping: float = 30.0  # B_h [N·s/m]
    max_force: float = 60.0  # F_max [N]
    dim: int = 3

    @property
    def noise_dim(self) -> int:
        return self.dim

    def expression(self, t: ca.SX, x: ca.SX, xdot: ca.SX, drive: ca.SX) -> ca.SX:
        """F = sat_{F_max}(d_t − K_h x − B_h ẋ) as a CasADi expression.

        Args:
            t: Time [s] (unused: the drive carries the time dependence).
            x: The hand's position, (dim,) [m].
            xdot: Its velocity, (dim,) [m/s].
            drive: d_t, (dim,) [N].

        Returns:
            The saturated force F, (dim,) [N].
        """
        return saturate(drive - self.stiffness * x - self.damping * xdot, self.max_force)

    def drive(self, intent: NDArray, intent_velocity: NDArray, noise: NDArray) -> NDArray:
        """d_t = K_h p* + B_h v* + n from the intent and the force noise.

        Args:
            intent: p*, shape (steps, dim) [m].
            intent_velocity: v*, shape (steps, dim) [m/s].
            noise: n, shape (steps, dim) [N].

        Returns:
            d_t, shape (steps, dim) [N].
        """
        return self.stiffness * intent + self.damping * intent_velocity + noise

    def describe(self) -> dict:
        """The model and its parameters, with units, for the outputs.

        Returns:
            A JSON-ready dict.
        """
        return {
            "model": "F = sat_Fmax(K_h (p* - x) + B_h (v* - xdot) + n)",
            "stiffness_N_per_m": self.stiffness,
            "damping_Ns_per_m": self.damping,
            "max_force_N": self.max_force,
        }


@dataclass
class LoopTrace:
    """Per-cycle log (rows: the state at the start of each cycle)."""

    t: NDArray
    theta: NDArray
    dtheta: NDArray
    tau_operator: NDArray  # the operator's force (before the guard)
    tau: NDArray  # the guarded force the controller saw
    u: NDArray  # command to the virtual dynamics
    z: NDArray  # the controller's internal state after the cycle
    info: dict[str, NDArray]  # the controller's diagnostics by name
    flags: NDArray | None  # safety flags per cycle (guard and limiter merged), (steps, 2K)
    events: dict | None = None  # EventLog.summary()
    final: dict[str, NDArray] = field(default_factory=dict)

    @property
    def force(self) -> NDArray:
        """F_c = u − τ: the controller's force on the virtual point."""
        return self.u - self.tau

    def columns(self, stride: int = 1) -> dict[str, NDArray]:
        """Flat named columns for a table (Parquet), every ``stride``-th cycle.

        Args:
            stride: Keep every ``stride``-th cycle.

        Returns:
            Column name → 1-D array: ``t``, ``theta_1`` … , ``dtheta_i``, ``tau_operator_i``,
            ``tau_i``, ``u_i``, ``z_i`` and ``info_<name>``.
        """
        out: dict[str, NDArray] = {"t": self.t[::stride]}
        for name in ("theta", "dtheta", "tau_operator", "tau", "u"):
            arr = getattr(self, name)[::stride]
            for i in range(arr.shape[1]):
                out[f"{name}_{i + 1}"] = arr[:, i]
        for i in range(self.z.shape[1]):
            out[f"z_{i + 1}"] = self.z[::stride, i]
        for name, col in self.info.items():
            out[f"info_{name}"] = col[::stride]
        return out


def drive_inputs(operator, noise: NDArray, steps: int, dt: float, t0: float):
    """The loops' per-cycle input rows w = (t, cycle index, operator data).

    Args:
        operator: The operator (its ``noise_dim`` is checked).
        noise: The operator's data for every cycle, shape (steps, noise_dim).
        steps: The number of cycles.
        dt: The cycle's time step [s].
        t0: The first cycle's time [s].

    Returns:
        ``(t, w)``: the cycle times, shape (steps,) [s], and the input rows, shape
        (steps, 2 + noise_dim).

    Raises:
        ParameterError: ``noise`` has the wrong shape.
    """
    noise = np.asarray(noise, dtype=float)
    if noise.ndim != 2 or noise.shape != (steps, int(operator.noise_dim)):
        raise ParameterError(
            f"'noise' must have shape ({steps}, {operator.noise_dim}), got {noise.shape}"
        )
    t = t0 + np.arange(steps) * dt
    return t, np.column_stack([t, np.arange(steps, dtype=float), noise])


def split_columns(y: NDArray, sizes, info_names) -> tuple[dict, dict]:
    """The loops' output rows cut into named column blocks, and the info block by name.

    Args:
        y: The output rows, shape (steps, Σ sizes).
        sizes: (name, width) pairs in column order; must include ``"info"``.
        info_names: The names of the info block's columns, in order.

    Returns:
        ``(cols, info)``: name → (steps, width) view of ``y``, and info name → (steps,) column.
    """
    cols, off = {}, 0
    for name, size in sizes:
        cols[name] = y[:, off : off + size]
        off += size
    return cols, {name: cols["info"][:, i] for i, name in enumerate(info_names)}


def merge_flags(guard_flags, limit_flags):
    """The cycle's event flags of the guard and the limiter as one vector: the first
    ``N_KERNEL_KINDS`` entries (kinds) by maximum, the rest (counts) summed.

    Args:
        guard_flags: The guard's flag output (CasADi).
        limit_flags: The limiter's flag output (CasADi).

    Returns:
        The merged flags (CasADi column).
    """
    k = N_KERNEL_KINDS
    return ca.vertcat(ca.fmax(guard_flags[:k], limit_flags[:k]), guard_flags[k:] + limit_flags[k:])


def trace_sizes(n: int, nz: int, n_info: int, n_flags: int) -> list[tuple[str, int]]:
    """The loops' leading output column blocks, in order (name, width).

    Args:
        n: The controller's dimension.
        nz: The controller's internal state size.
        n_info: The number of info columns.
        n_flags: The number of flag columns.

    Returns:
        ``theta``, ``dtheta``, ``tau_operator``, ``tau``, ``u``, ``z``, ``info``, ``flags``.
    """
    return [
        ("theta", n),
        ("dtheta", n),
        ("tau_operator", n),
        ("tau", n),
        ("u", n),
        ("z", nz),
        ("info", n_info),
        ("flags", n_flags),
    ]


def event_summary(flags: NDArray, dt: float) -> dict:
    """The safety events of a loop's per-cycle flags, summarised.

    Args:
        flags: The kernel's flag columns, one row a cycle.
        dt: The cycle time [s].

    Returns:
        :meth:`rehabctl.safety.EventLog.summary` of the flags ingested from cycle 0.
    """
    log = EventLog(dt, capacity=1000)
    log.ingest(flags, 0)
    return log.summary()


def trace_fields(t: NDArray, cols: dict, info: dict) -> dict:
    """The common fields of a :class:`LoopTrace` from the loops' split output columns.

    Args:
        t: The cycles' times [s].
        cols: The named column blocks of :func:`split_columns`.
        info: The controller's info columns by name.

    Returns:
        ``t``, ``theta``, ``dtheta``, ``tau_operator``, ``tau``, ``u``, ``z`` and ``info``.
    """
    names = ("theta", "dtheta", "tau_operator", "tau", "u", "z")
    return {"t": t, **{k: cols[k] for k in names}, "info": info}


class CompiledLoop:
    """What the compiled loops share: the kernel library's backend and the controller's
    run-time parameters at the front of its parameter vector."""

    @property
    def backend(self) -> str:
        return self._lib.backend

    def sync_params(self) -> None:
        """Pick up run-time changes of the controller's parameters (gains, snapshot, γ)."""
        self._lib.params[: self._n_ctrl] = self.controller.params


class SafeLoop(CompiledLoop):
    """Operator → safety guard → controller → safety limiter, one rollout kernel (module doc).

    Args:
        controller: a controller with the tick interface (``n``, ``nz``, ``params``,
            ``step_function()``, ``step_info_names``, ``initial_state``).
        operator: the simulated person (``operator.dim == controller.n``).
        dt: the cycle time [s] (``safety.cycle_time`` when a filter is given).
        safety: the filter's limits, or None for the controller alone.
        backend: see :func:`rehabctl.kernels.build`.
    """

    def __init__(
        self,
        controller,
        operator,
        dt: float,
        safety: SafetyConfig | None = None,
        backend: str = "auto",
    ) -> None:
        n = int(controller.n)
        if int(getattr(operator, "dim", n)) != n:
            raise ParameterError(
                f"the operator acts in {operator.dim}-D but the controller has n = {n}"
            )
        self.dt = positive("dt", dt)
        if safety is not None:
            if not isinstance(safety, SafetyConfig) or safety.n != n:
                raise ParameterError(f"'safety' must be a SafetyConfig with n = {n}")
            if abs(safety.cycle_time - self.dt) > 1e-15:
                raise ParameterError(
                    f"'dt' ({self.dt}) must equal the safety filter's cycle_time "
                    f"({safety.cycle_time})"
                )
        self.controller, self.operator, self.safety = controller, operator, safety
        self.n, self.nz = n, int(controller.nz)
        self.info_names = tuple(controller.step_info_names)
        step = controller.step_function()
        p_ctrl = np.asarray(controller.params, dtype=float)
        self._n_ctrl = len(p_ctrl)
        nn = int(operator.noise_dim)
        nz, ni = self.nz, len(self.info_names)
        w = ca.SX.sym("w", 2 + nn)  # (t, sample id, operator data)
        t, sid, wop = w[0], w[1], w[2:]
        if safety is None:
            ns = 2 * n
            params = p_ctrl
        else:
            filt = SafetyFilter(safety, backend=backend)
            guard_f, limit_f = filt.functions()
            lay = state_layout(n)
            ns = lay.size
            p_safe = param_vector(safety)
            params = np.concatenate([p_ctrl, p_safe])
            self._layout = lay
        xs = ca.SX.sym("x", ns + nz)
        p = ca.SX.sym("p", len(params))
        pc = p[: self._n_ctrl]
        z = xs[ns:]
        if safety is None:
            th, dth = xs[:n], xs[n : 2 * n]
            tau_op = operator.expression(t, th, dth, wop)
            tau = tau_op
            th1, dth1, z1, u, info = step(th, dth, z, tau, self.dt, pc)
            x_next = ca.vertcat(th1, dth1, z1)
            flags = ca.SX.zeros(0)
        else:
            ps = p[self._n_ctrl :]
            st = xs[:ns]
            th, dth = st[lay.slices["x"]], st[lay.slices["v"]]
            tau_op = operator.expression(t, th, dth, wop)
            st1, tau, fl1 = guard_f(st, tau_op, sid, th, dth, 0.0, 0.0, ps)
            th_p, dth_p, z1, u, info = step(th, dth, z, tau, self.dt, pc)
            st2, _, _, fl2 = limit_f(st1, th_p, dth_p, ps)
            flags = merge_flags(fl1, fl2)
            x_next = ca.vertcat(st2, z1)
        y = ca.vertcat(th, dth, tau_op, tau, u, z1, info, flags)
        self._ns = ns
        self._sizes = trace_sizes(n, nz, ni, int(flags.shape[0]))
        spec = KernelSpec(
            "loop",
            ca.Function("loop", [xs, w, p], [x_next, y]),
            (Port("x", ns + nz), Port("w", 2 + nn)),
            (Port("x", ns + nz), Port("y", int(y.shape[0]))),
            len(params),
            doc="operator + safety guard + controller + safety limiter",
            rollout=True,
        )
        self._lib = build([spec], params, backend)
        self._kernel = self._lib["loop"]

    def run(
        self,
        theta0: ArrayLike,
        duration: float,
        seed: int,
        *,
        dtheta0: ArrayLike | None = None,
        z0: ArrayLike | None = None,
        t0: float = 0.0,
        noise: NDArray | None = None,
    ) -> LoopTrace:
        """Simulate ``duration`` seconds from θ₀ (at rest unless ``dtheta0``).

        Args:
            seed: the operator's seed (ignored when ``noise`` is given).
            dtheta0: the initial velocity (default 0).
            z0: the controller's internal state (default ``controller.initial_state(θ₀)``).
            t0: time of the first cycle [s].
            noise: precomputed operator data, shape (steps, noise_dim).

        Returns:
            The trial's :class:`LoopTrace`, one row per cycle (the state at its start);
            ``events`` and ``flags`` None without a filter.
        """
        n = self.n
        th0 = vector("theta0", theta0, n)
        steps = round(positive("duration", duration) / self.dt)
        z = self.controller.initial_state(th0) if z0 is None else vector("z0", z0, self.nz)
        self.sync_params()
        if noise is None:
            if not hasattr(self.operator, "noise_sequence"):
                raise ParameterError("this operator needs its per-cycle data as 'noise'")
            noise = self.operator.noise_sequence(steps, self.dt, seed)
        t, w = drive_inputs(self.operator, noise, steps, self.dt, t0)
        dth0 = np.zeros(n) if dtheta0 is None else vector("dtheta0", dtheta0, n)
        if self.safety is None:
            x0 = np.concatenate([th0, dth0, z])
        else:
            st = initial_state(self.safety, th0)
            st[self._layout.slices["v"]] = dth0
            x0 = np.concatenate([st, z])
        y, status, x_end = self._kernel.rollout(x0, w)
        if status:
            raise NumericalError(f"the loop failed with status {status}")
        cols, info = split_columns(y, self._sizes, self.info_names)
        flags = cols["flags"] if self.safety is not None else None
        events = None if flags is None else event_summary(flags, self.dt)
        final = {"state": x_end[: self._ns], "z": x_end[self._ns :]}
        return LoopTrace(**trace_fields(t, cols, info), flags=flags, events=events, final=final)

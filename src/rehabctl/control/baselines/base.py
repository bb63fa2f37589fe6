"""What every comparison baseline shares: a force law on the virtual dynamics, compiled.

A baseline is a *correction force* F_c(θ, θ̇, z; τ) added to the operator's force on the same
virtual dynamics as VCAC (paper 000 eq. 2–3),

    M(θ) θ̈ + C(θ, θ̇) + G(θ) = u,      u = τ + F_c,

with an optional internal state z (a warm start σ of a nearest-point search, the proxy's
(s, ṡ) of paper 002). Each subclass states F_c as a CasADi graph (:meth:`Baseline._force`);
this class builds, like :class:`rehabctl.VirtualConstraintController`, the ``step`` kernel
(integration of the virtual dynamics) and the ``law`` kernel (F_c and its diagnostics at one
state), compiled through :mod:`rehabctl.kernels` and called on preallocated buffers.

Integrators (the same choices as VCAC's):

* ``"rk4"`` (default): τ held over the step, F_c re-evaluated at every stage from the same z
  (a warm start is the tick's, the proxy's reference is held): the law in the loop, as VCAC.
* ``"zoh"``: F_c evaluated once at the start of the tick and held with τ — the sampled-data
  implementation of a force field (exact for the mass–damper with a held input).
* ``"midpoint"``: two evaluations of F_c.

z⁺ is the internal state the tick-start evaluation leaves (the search's solution at θ_k is the
next tick's warm start; the proxy advances by its own exact step). ‖F_c‖ is saturated at
``max_correction`` (reported), so no finite input gives an unbounded force, and the kernels'
outputs are checked for NaN/inf (a non-finite result is an error, never an output).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._validate import Checked, runtime_vector, scalar, time_step
from ...dynamics.bounds import VirtualBounds
from ...dynamics.models import VirtualDynamics
from ...errors import ParameterError
from ...kernels import KernelLibrary, KernelSpec, Port, build, export_c
from .._runtime import KernelController

Integrator = Literal["rk4", "midpoint", "zoh"]
INTEGRATORS = ("rk4", "midpoint", "zoh")
_TINY = 1e-300


def clip_norm(f: ca.SX, limit: ca.SX) -> tuple[ca.SX, ca.SX]:
    """f scaled to ‖f‖ ≤ limit, and whether it was.

    The norm is taken of f/max|f_i| so that no finite f overflows it.

    Args:
        f: The vector (CasADi).
        limit: The bound on ‖f‖.

    Returns:
        (the clipped f, 1 where it was clipped else 0).
    """
    scale = ca.fmax(ca.mmax(ca.fabs(f)), _TINY)
    unit = f / scale
    norm = ca.norm_2(unit)
    longer = scale * norm > limit
    return ca.if_else(longer, (limit / ca.fmax(norm, _TINY)) * unit, f), longer


@dataclass(frozen=True)
class ForceLaw:
    """What a subclass's :meth:`Baseline._force` returns (CasADi expressions)."""

    force: ca.SX  # F_c, (n,) — before the saturation at max_correction
    z_next: ca.SX  # the internal state after the tick, (nz,)
    info: ca.SX  # diagnostics, (len(info_names),)


@dataclass(frozen=True)
class BaselineTerms:
    """F_c and its diagnostics at one state (numpy)."""

    u: NDArray  # command to the virtual dynamics, τ + F_c
    force: NDArray  # F_c as applied (saturated)
    z_next: NDArray  # internal state the evaluation would leave
    info: dict[str, float]
    saturated: bool


def require_task_space(dynamics: VirtualDynamics, law: str) -> None:
    """Check that ``dynamics`` is 3-D: the path and surface laws act in task space.

    Args:
        dynamics: The virtual dynamics.
        law: The law's name, for the message (e.g. ``"tunnel"``).

    Raises:
        ParameterError: Naming the law and ``n`` when ``n`` is not 3.
    """
    if dynamics.n != 3:
        raise ParameterError(f"the {law} acts in 3-D, got n = {dynamics.n}")


class Stateless:
    """For a controller that keeps no internal state: ``nz = 0`` and an empty z."""

    nz = 0
    n: int

    def initial_state(self, theta: ArrayLike) -> NDArray:
        """The internal state z for a start at θ (none: this law keeps no state).

        Args:
            theta: θ, shape (n,) (checked).

        Returns:
            z, an empty array.
        """
        runtime_vector("theta", theta, self.n)
        return np.zeros(0)


class Baseline(KernelController, ABC):
    """A correction-force law on virtual dynamics, with compiled ``step`` and ``law`` kernels.

    Subclasses set ``nz`` (internal state size), ``info_names`` and ``param_names`` (scalar
    parameters, validated by their own setters) before calling :meth:`_build`, and implement
    :meth:`_force` and :meth:`initial_state`.

    Args (common to every subclass):
        dynamics: the virtual dynamics (e.g. ``rehabctl.MassDamper([10] * 3, [15] * 3)``).
        integrator: ``"rk4"`` (default), ``"midpoint"`` or ``"zoh"`` (module docstring).
        max_correction: bound on ‖F_c‖ [N, or N·m in joint space]; ``inf`` for none.
        backend: ``"auto"``, ``"compiled"`` or ``"interpreted"``.
    """

    nz: int = 0
    info_names: tuple[str, ...] = ()
    param_names: tuple[str, ...] = ()
    label: str = "baseline"

    def _init_common(
        self,
        dynamics: VirtualDynamics,
        integrator: str,
        max_correction: float,
        n_path_params: int = 0,
    ) -> None:
        if not isinstance(dynamics, VirtualDynamics):
            raise ParameterError(f"'dynamics' must be a VirtualDynamics, got {dynamics!r}")
        if integrator not in INTEGRATORS:
            raise ParameterError(f"'integrator' must be one of {INTEGRATORS}, got {integrator!r}")
        self.dynamics = dynamics
        self.n = dynamics.n
        self.integrator: Integrator = integrator  # type: ignore[assignment]
        self._max_correction = scalar(
            "max_correction", max_correction, low=0.0, low_open=True, allow_inf=True
        )
        self._own = np.zeros(len(self.param_names))
        self._index = {name: i for i, name in enumerate(self.param_names)}

    # ------------------------------------------------------------------ to implement
    def _prepare(
        self, theta: ca.SX, dtheta: ca.SX, z: ca.SX, tau: ca.SX, p: dict[str, ca.SX]
    ) -> ca.SX:
        """Work done once per tick at the tick's start state, handed to every evaluation of
        :meth:`_force` in the tick as ``pre`` (default: nothing)."""
        return ca.SX.zeros(0)

    @abstractmethod
    def _force(
        self,
        theta: ca.SX,
        dtheta: ca.SX,
        z: ca.SX,
        tau: ca.SX,
        p: dict[str, ca.SX],
        pre: ca.SX,
    ) -> ForceLaw:
        """F_c at (θ, θ̇) with internal state z, the held operator force τ and ``pre`` (what
        :meth:`_prepare` computed at the tick's start).

        ``p`` maps each name of :attr:`param_names` to its symbol, ``"dyn"`` to the dynamics'
        parameters and ``"dt"`` to the time step (for internal states that advance)."""

    @abstractmethod
    def initial_state(self, theta: ArrayLike) -> NDArray:
        """The internal state z for a start at θ (e.g. a global closest-point search).

        Args:
            theta: θ [n].

        Returns:
            z (``nz`` entries).
        """

    # ------------------------------------------------------------------ graph
    def _layout(self) -> dict[str, slice]:
        parts = [
            ("dyn", len(self.dynamics.params)),
            ("own", len(self.param_names)),
            ("lower", self.n),
            ("upper", self.n),
            ("max_correction", 1),
        ]
        out, off = {}, 0
        for name, size in parts:
            out[name] = slice(off, off + size)
            off += size
        return out

    def _param_values(self) -> NDArray:
        b = self.dynamics.bounds
        return np.concatenate(
            [self.dynamics.params, self._own, b.lower, b.upper, [self._max_correction]]
        )

    def _symbols(self, pv: ca.SX) -> dict[str, ca.SX]:
        sl = self._slices
        own = pv[sl["own"]]
        p = {name: own[i] for i, name in enumerate(self.param_names)}
        p["dyn"] = pv[sl["dyn"]]
        p["lower"], p["upper"] = pv[sl["lower"]], pv[sl["upper"]]
        p["max_correction"] = pv[sl["max_correction"]][0]
        return p

    def _saturated_force(self, th, dth, z, tau, p, pre) -> tuple[ca.SX, ca.SX, ForceLaw]:
        law = self._force(th, dth, z, tau, p, pre)
        f, sat = clip_norm(law.force, p["max_correction"])
        return f, sat, law

    def step_function(self) -> ca.Function:
        """One tick as a CasADi function, for composing larger loops.

        (θ, θ̇, z, τ, dt, p) → (θ⁺, θ̇⁺, z⁺, u, info), ``info`` = :attr:`info_names` then
        ``saturated``, ``at_bound``.

        Returns:
            The CasADi function.
        """
        return self._lib["step"].spec.function

    def _step_graph(self, n_params: int) -> tuple[ca.Function, ca.Function]:
        n, nz = self.n, self.nz
        th, dth = ca.SX.sym("theta", n), ca.SX.sym("dtheta", n)
        z, tau = ca.SX.sym("z", nz), ca.SX.sym("tau", n)
        dt, pv = ca.SX.sym("dt"), ca.SX.sym("p", n_params)
        p = self._symbols(pv)
        p["dt"] = dt
        pre = ca.SX(self._prepare(th, dth, z, tau, p))
        pre_sym = ca.SX.sym("pre", pre.shape[0])
        f_sym, _, _ = self._saturated_force(th, dth, z, tau, p, pre_sym)
        # the law as a function of the state (AD in the laws needs symbolic arguments), inlined
        # at every stage with z, τ, p and the tick's prepared work held
        force_fn = ca.Function("force", [th, dth, z, tau, dt, pv, pre_sym], [f_sym])
        f0, sat0, law0 = self._saturated_force(th, dth, z, tau, p, pre)
        dyn = self.dynamics

        def accel(x, v, f=None):
            if f is None:
                f = force_fn(x, v, z, tau, dt, pv, pre)
            return dyn.terms(x, v, p["dyn"]).acceleration(tau + f)

        u0 = tau + f0
        if self.integrator == "zoh":
            th1, dth1 = dyn.zoh_step(th, dth, u0, dt, p["dyn"])
        elif self.integrator == "midpoint":
            b1 = accel(th, dth, f0)
            b2 = accel(th + 0.5 * dt * dth, dth + 0.5 * dt * b1)
            th1, dth1 = th + dt * (dth + 0.5 * dt * b1), dth + dt * b2
        else:
            a1, b1 = dth, accel(th, dth, f0)
            a2 = dth + 0.5 * dt * b1
            b2 = accel(th + 0.5 * dt * a1, a2)
            a3 = dth + 0.5 * dt * b2
            b3 = accel(th + 0.5 * dt * a2, a3)
            a4 = dth + dt * b3
            b4 = accel(th + dt * a3, a4)
            th1 = th + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
            dth1 = dth + dt / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
        thb, dthb = VirtualBounds.apply(th1, dth1, p["lower"], p["upper"])
        moved = ca.sum1(ca.fabs(thb - th1)) + ca.sum1(ca.fabs(dthb - dth1))
        info = ca.vertcat(law0.info, ca.if_else(sat0, 1.0, 0.0), ca.if_else(moved > 0, 1.0, 0.0))
        step = ca.Function("step", [th, dth, z, tau, dt, pv], [thb, dthb, law0.z_next, u0, info])
        law = ca.Function(
            "law",
            [th, dth, z, tau, dt, pv],
            [u0, f0, law0.z_next, ca.vertcat(law0.info, ca.if_else(sat0, 1.0, 0.0))],
        )
        return step, law

    def _build(self, backend: str) -> None:
        self._slices = self._layout()
        params = self._param_values()
        step, law = self._step_graph(len(params))
        n, nz = self.n, self.nz
        ni = len(self.info_names)
        st_in = (
            Port("theta", n),
            Port("dtheta", n),
            Port("z", nz),
            Port("tau", n),
            Port("dt", 1),
        )
        specs = [
            KernelSpec(
                "step",
                step,
                st_in,
                (
                    Port("theta", n),
                    Port("dtheta", n),
                    Port("z", nz),
                    Port("u", n),
                    Port("info", ni + 2),
                ),
                len(params),
                doc=f"one {self.integrator} step of the virtual dynamics under the {self.label} "
                "law; info = " + ", ".join((*self.info_names, "saturated", "at_bound")),
            ),
            KernelSpec(
                "law",
                law,
                st_in,
                (Port("u", n), Port("force", n), Port("z", nz), Port("info", ni + 1)),
                len(params),
                doc=f"the {self.label} correction force and its diagnostics",
            ),
        ]
        self._lib: KernelLibrary = build(specs, params, backend)
        self._own = self._lib.params[self._slices["own"]]  # a view: setters write the kernels'
        self._k_step, self._k_law = self._lib["step"], self._lib["law"]
        self._z = np.zeros(max(nz, 1))[:nz]

    # ------------------------------------------------------------------ parameters
    def _get(self, name: str) -> float:
        return float(self._own[self._index[name]])

    def _set(self, name: str, value: float) -> None:
        self._own[self._index[name]] = value

    @property
    def max_correction(self) -> float:
        """Bound on ‖F_c‖."""
        return self._max_correction

    @property
    def step_info_names(self) -> tuple[str, ...]:
        """Names of the step kernel's ``info`` entries."""
        return (*self.info_names, "saturated", "at_bound")

    @property
    def info_size(self) -> int:
        """Entries of the step kernel's ``info`` port (:attr:`info_names`, saturated, at bound)."""
        return len(self.info_names) + 2

    # ------------------------------------------------------------------ state
    @property
    def z(self) -> NDArray:
        """The internal state (a copy)."""
        return self._z.copy()

    def reset(self, theta: ArrayLike, z: ArrayLike | None = None) -> None:
        """Set the internal state for a start at θ (or to ``z``).

        Args:
            theta: θ [n].
            z: The internal state (default: :meth:`initial_state` at θ).
        """
        zz = self.initial_state(theta) if z is None else np.asarray(z, dtype=np.float64)
        if zz.shape != (self.nz,) or not np.all(np.isfinite(zz)):
            raise ParameterError(f"'z' must be {self.nz} finite numbers, got {z!r}")
        self._z = zz.copy()

    # ------------------------------------------------------------------ run time
    def _advance(self, theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike, dt: float) -> None:
        """:meth:`step`'s law: u = τ + F_c on the virtual dynamics; updates the internal state."""
        k = self._k_step
        status = k.call(theta, dtheta, self._z, tau, dt)
        if status:
            k.raise_for_status(status)
        np.copyto(self._z, k.outputs["z"])

    @property
    def last_step_info(self) -> dict[str, float]:
        """Of the last :meth:`step`: the command u and the diagnostics by name."""
        o = self._k_step.outputs
        names = (*self.info_names, "saturated", "at_bound")
        return {"u": o["u"].copy(), **{k: float(v) for k, v in zip(names, o["info"], strict=True)}}

    def evaluate(
        self,
        theta: ArrayLike,
        dtheta: ArrayLike,
        tau: ArrayLike,
        z: ArrayLike | None = None,
        dt: float = 1e-3,
    ) -> BaselineTerms:
        """F_c and its diagnostics at one state.

        Args:
            theta: θ [n].
            dtheta: θ̇ [n].
            tau: The operator's wrench τ [n].
            z: The internal state (default: the current one).
            dt: The step [s]; only matters for laws whose internal state advances (e.g. the
                proxy's).

        Returns:
            The command u = τ + F_c, F_c as applied, the internal state z⁺ the evaluation
            would leave, the diagnostics by name and whether F_c saturated.
        """
        k = self._k_law
        status = k.call(theta, dtheta, self._z if z is None else z, tau, time_step(dt))
        if status:
            k.raise_for_status(status)
        o = k.outputs
        info = {name: float(v) for name, v in zip(self.info_names, o["info"], strict=False)}
        return BaselineTerms(
            u=o["u"].copy(),
            force=o["force"].copy(),
            z_next=o["z"].copy(),
            info=info,
            saturated=bool(o["info"][-1]),
        )

    # ------------------------------------------------------------------ export
    def kernel(self, name: str = "step"):
        """The compiled :class:`rehabctl.kernels.Kernel`.

        Args:
            name: ``"step"`` or ``"law"``.

        Returns:
            The kernel.
        """
        return self._lib[name]

    def function(self, name: str = "step") -> ca.Function:
        """The symbolic CasADi function of a kernel.

        ``step`` (θ, θ̇, z, τ, dt, p) → (θ⁺, θ̇⁺, z⁺, u, info), ``law`` (θ, θ̇, z, τ, dt, p) →
        (u, F_c, z⁺, info).

        Args:
            name: ``"step"`` or ``"law"``.

        Returns:
            The CasADi function.
        """
        return self._lib[name].spec.function

    def export_c(self, directory: str, prefix: str = "baseline") -> tuple:
        """Write ``prefix.c``/``prefix.h``: the kernels as dependency-free C99.

        Args:
            directory: Where the two files go.
            prefix: Names the files and prefixes every exported C symbol.

        Returns:
            (.c path, .h path).
        """
        sl = self._slices
        note = (
            f"{self.label} (rehabctl.control.baselines), n = {self.n}, nz = {self.nz}, "
            f"integrator = {self.integrator}.\nParameter layout: "
            + ", ".join(f"{k} [{s.start}:{s.stop})" for k, s in sl.items())
            + "\nown parameters: "
            + ", ".join(self.param_names)
        )
        specs = [k.spec for k in self._lib.kernels.values()]
        return export_c(specs, directory, prefix, self._lib.params, note)

    def describe(self) -> dict:
        """The law's name, integrator and parameters (for reports).

        Returns:
            ``law``, ``integrator``, ``max_correction`` and every parameter by name.
        """
        return {
            "law": self.label,
            "integrator": self.integrator,
            "max_correction": self._max_correction,
            **{name: self._get(name) for name in self.param_names},
        }


def positive_param(name: str, value: float, *, allow_zero: bool = False, high=math.inf) -> float:
    """A validated non-negative (or positive) finite law parameter.

    Args:
        name: The parameter's name (in the error message).
        value: The value given.
        allow_zero: Whether 0 is allowed.
        high: The largest value allowed.

    Returns:
        The value as a float.

    Raises:
        ParameterError: Naming the parameter when the value is out of range.
    """
    return scalar(name, value, low=0.0, low_open=not allow_zero, high=high)


def law_param(name: str, *, allow_zero: bool = True, high: float = 1e9) -> Checked:
    """A law parameter as an attribute: read from and written to the kernels' parameter vector
    (the baseline's ``_get``/``_set``), checked as :func:`positive_param` checks it on every
    write. Its docstring is the attribute docstring under the assignment.

    Args:
        name: The parameter's name in ``param_names``.
        allow_zero: Whether 0 is allowed.
        high: The largest value allowed.

    Returns:
        The attribute (a ``rehabctl._validate.Checked``).
    """
    return Checked(name, low=0.0, low_open=not allow_zero, high=high)

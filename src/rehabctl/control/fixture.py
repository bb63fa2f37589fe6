"""The admittance-type guiding virtual fixture (paper 002 §III, eq. 5–8 and 17–27).

A proxy of mass m is constrained to the arc-length path φ(s) and pushed by the tangential
component of the measured human force (eq. 7–8), plus a virtual assist/resist force:

    m s̈ + b ṡ = F_∥ + F_a,      F_∥ = φ′(s)ᵀ F̂_h,                              (7, 8)

s ∈ [0, L] with the velocity zeroed at the ends of an open path (the paper is silent on ends;
its Fig. 7 path is closed), s modulo L on a closed path. The proxy gives the reference

    x_d = φ(s),   ẋ_d = φ′ ṡ,   ẍ_d = φ″ ṡ² + φ′ s̈                               (5)

that the robot tracks through the Cartesian impedance of eq. (15),
M_A x̃̈ + (K_D + C_A) x̃̇ + F_el(x̃) = F_h with x̃ = x − x_d. The elastic force (eq. 24–26) is

    F_el = F_el,∥ + F_el,⊥,   x̃_∥ = t̂ t̂ᵀ x̃,  x̃_⊥ = (I − t̂ t̂ᵀ) x̃,  t̂ = φ′(s),      (24)
    F_el,∥ = κ x̃_∥                                                              (25)
    F_el,⊥ = χ δ² / (δ² − ‖x̃_⊥‖²) · x̃_⊥    (a band / channel of radius δ)          (26)

with the potential U_el = ½ κ ‖x̃_∥‖² + (χ δ²/2) log(δ² / (δ² − ‖x̃_⊥‖²)), eq. (27), F_el = ∇U_el
(eq. 16). F_el points *along* x̃: the force the robot applies to the user is −F_el.

Saturation (docs/math.md, “the guiding fixture”). Eq. (26) is singular at ‖x̃_⊥‖ = δ and gives a negative
stiffness beyond it, and a sampled loop can reach or cross δ. The barrier's magnitude
f(z) = χ δ² z / (δ² − z²) is therefore used only up to the saturation radius z_s < δ where it
equals ``max_force`` F_max,

    z_s = 2 F_max δ / (χ δ + √(χ² δ² + 4 F_max²)),

and is F_max (same direction, positive stiffness F_max/z) beyond; ``barrier_saturated`` is
flagged for z ≥ z_s and ``breached`` for z ≥ δ. The tangential spring is likewise limited to
``max_tangential_force`` (default F_max). The potentials used (:meth:`GuidingFixture.potential`,
:meth:`GuidingFixture.storage`) are those of the saturated forces: eq. (27) for z ≤ z_s,
continued linearly with slope F_max beyond, so F_el = ∇U_el holds everywhere and U_el is finite.
A measured force whose norm exceeds ``force_range`` (a faulty reading: far beyond what a person
exerts on a handle) is scaled down to it and flagged ``force_clipped``. Every computation
is scaled so that no finite input produces NaN or inf.

Discrete time. :meth:`GuidingFixture.step` evaluates all outputs at the current proxy state
(s_k, ṡ_k) and the measurement (x_k, F̂_h,k) — the reference and the error refer to the same
instant — and then advances the proxy to t_k + dt. Integrators:

* ``"zoh"`` (default): F_∥ + F_a held over the step and the exact solution of the linear
  mass–damper, with α = b/m, E = e^{−α dt}, v = (F_∥ + F_a)/b:
  ṡ⁺ = v + E (ṡ − v),  s⁺ = s + v dt + (ṡ − v)(1 − E)/α  (expm1 for accuracy).
  Exact for a held tangential force, unconditionally stable for any m, b > 0 and dt (also in
  the admittance limit m → 0 of §III, where explicit schemes need dt < 2.8 m/b), and it
  dissipates exactly like the continuous damper. The tangent is frozen at s_k over the step;
  the path drift that makes ZOH unsuitable for the constraints of docs/math.md, “Discrete time decides invariance” does not
  exist here: x_d = φ(s) is on the path for every s by construction.
* ``"rk4"``: F̂_h held in Cartesian space and φ′(s) re-evaluated at every stage (four path
  look-ups; for a constant Cartesian force on a curved path; needs dt·b/m < 2.8).

Passivity (eq. 17–20). The storage function is
S = ½ m ṡ² + ½ x̃̇ᵀ M_A x̃̇ + U_el(x̃), x̃̇ = ẋ − φ′ṡ. Two terms the paper omits appear in Ṡ:
the virtual force (Ṡ gains F_a ṡ, so an assist force injects energy, as it must) and, because
the split of eq. (24) uses the tangent at the *current* s, ∂U_el/∂t̂ · ṫ with ṫ = φ″ṡ:

    Ṡ = −b ṡ² − x̃̇ᵀ K_D x̃̇ + ẋᵀ F_h + F_a ṡ + (f_∥ x̃_⊥ − x̃_∥ F_el,⊥)ᵀ φ″ ṡ,

(f_∥ = t̂ᵀF_el,∥, x̃_∥ = t̂ᵀx̃ as scalars). The last term (``curvature_power``) vanishes on a
straight path, at x̃_∥ = 0, or for an isotropic spring (κ = χδ²/(δ² − z²)); it is not sign
definite, so eq. (20) holds exactly only up to it. It is reported so experiments can log it.

Paper notes. Eq. (24) prints x̃_∥ = φ′ᵀx̃ (a scalar) but uses it as a vector in eq. (25); here
x̃_∥ = t̂ t̂ᵀ x̃. Eq. (24) writes φ′(s̄) (the equilibrium point); in the loop it is the proxy's s.
Eq. (10) prints +K′_D x̃̇ + F′_el + C′_A x̃̇, which with eq. (9) gives x̃̈ − (K′_D + C′_A) x̃̇ − F′_el
= M_A⁻¹F_h, the sign-reversed (unstable) version of eq. (11): the three terms must enter eq. (10)
with a minus sign (not implemented here: the impedance controller is another module).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import Checked, runtime_vector, scalar, time_step
from ..errors import ParameterError
from ..kernels import KernelLibrary, KernelSpec, build, export_c
from ..paths import Path
from .fixture_graph import (  # noqa: F401  (re-exported)
    _ERROR_RANGE,
    _KAPPA_FLOOR,
    _TINY,
    INFO,
    PARAMS,
    _clip_norm,
    elastic_terms,
    fixture_specs,
)
from .fixture_outputs import (  # noqa: F401
    _BREACH,
    _CLIP,
    _I,
    _LAPS,
    _OFF,
    _SAT,
    ElasticTerms,
    FixtureOutput,
    Storage,
)

Integrator = Literal["zoh", "rk4"]
INTEGRATORS = ("zoh", "rk4")
_FORCE_LIMIT = 1e6  # sanity bound on force parameters [N] (keeps every product finite)


def saturation_radius(chi: float, delta: float, max_force: float) -> float:
    """z_s: where χδ²z/(δ² − z²) = F_max, i.e. 2F_max δ/(χδ + √(χ²δ² + 4F_max²)) < δ.

    Args:
        chi: Barrier stiffness χ [N/m].
        delta: Band half-width δ [m].
        max_force: Saturation force F_max [N].

    Returns:
        z_s [m].
    """
    return (
        2.0 * max_force * delta / (chi * delta + math.sqrt((chi * delta) ** 2 + 4 * max_force**2))
    )


class GuidingFixture:
    """Proxy on a path (eq. 7–8), reference (eq. 5) and band-type elastic force (eq. 24–27).

    Args:
        path: the arc-length path (:class:`rehabctl.paths.Path`), open or closed.
        mass: proxy mass m > 0 [kg] (paper: 5, also 1).
        damping: proxy damping b > 0 [N·s/m] (paper: 15, also 3).
        chi: χ > 0, stiffness of the barrier for small deviations [N/m] (paper: 100–2500).
        delta: δ > 0, radius of the channel [m] (paper: 0.01–0.03).
        kappa: κ ≥ 0, tangential spring [N/m] (eq. 25; not printed in the paper).
        f_assist: F_a [N] along +φ′ (increasing s): > 0 assists motion in the recorded
            direction, < 0 resists it (paper: ±1 N); settable at run time.
        max_force: F_max, saturation of the barrier force [N] (default 50 N, below the
            quasi-static contact limits of ISO/TS 15066 for the hand and arm).
        max_tangential_force: saturation of κx̃_∥ [N] (default ``max_force``).
        force_range: largest credible ‖F̂_h‖ [N]; larger readings are scaled to it and flagged.
        integrator: ``"zoh"`` (default, exact for a held tangential force) or ``"rk4"``.
        s0, s_dot0: initial proxy state [m, m/s].
        backend: ``"auto"``, ``"compiled"`` or ``"interpreted"`` (:func:`rehabctl.kernels.build`).

    All parameters except ``path`` and ``integrator`` can be changed at run time through the
    properties of the same name (validated; no recompilation). Bad arguments raise
    :class:`~rehabctl.errors.ParameterError` and non-finite run-time inputs
    :class:`~rehabctl.errors.NonFiniteInputError`, both naming the argument, and change nothing.
    """

    def __init__(
        self,
        path: Path,
        mass: float,
        damping: float,
        chi: float,
        delta: float,
        kappa: float,
        f_assist: float = 0.0,
        max_force: float = 50.0,
        *,
        max_tangential_force: float | None = None,
        force_range: float = 1000.0,
        integrator: Integrator = "zoh",
        s0: float = 0.0,
        s_dot0: float = 0.0,
        backend: str = "auto",
    ) -> None:
        if not isinstance(path, Path):
            raise ParameterError(f"'path' must be a rehabctl.paths.Path, got {path!r}")
        if integrator not in INTEGRATORS:
            raise ParameterError(f"'integrator' must be one of {INTEGRATORS}, got {integrator!r}")
        self.path = path
        self.integrator: Integrator = integrator
        self._index = {name: i for i, name in enumerate(PARAMS)}
        self._params = np.zeros(len(PARAMS))  # validated by the setters below, before compiling
        self.force_range = force_range
        self.mass = mass
        self.damping = damping
        self.chi = chi
        self.delta = delta
        self.kappa = kappa
        self.max_force = max_force
        self.max_tangential_force = (
            max_force if max_tangential_force is None else max_tangential_force
        )
        self.f_assist = f_assist
        self._lib: KernelLibrary = build(self._specs(), self._params, backend)
        self._params = self._lib.params  # shared by every kernel; written by the setters
        self._k_step = self._lib["step"]
        self._k_elastic = self._lib["elastic"]
        self._k_storage = self._lib["storage"]
        self._k_path = self._lib["path"]
        self._state = np.zeros(2)
        self.laps = 0
        self.safety_events = 0
        self.reset(s0, s_dot0)

    # ------------------------------------------------------------------ symbolic graph
    def _specs(self) -> list[KernelSpec]:
        return fixture_specs(self.path, self.integrator)

    # ------------------------------------------------------------------ parameters
    def _get(self, name: str) -> float:
        return float(self._params[self._index[name]])

    def _set(self, name: str, value: float) -> None:
        self._params[self._index[name]] = value

    mass = Checked("mass", low=0.0, low_open=True)
    """m [kg]."""
    damping = Checked("damping", low=0.0, low_open=True)
    """b [N·s/m]."""
    chi = Checked("chi", low=0.0, low_open=True, high=1e9)
    """χ [N/m]."""
    delta = Checked("delta", low=0.0, low_open=True, high=1e3)
    """δ [m]."""
    kappa = Checked("kappa", low=0.0, high=1e9)
    """κ [N/m]."""
    max_force = Checked("max_force", low=0.0, low_open=True, high=_FORCE_LIMIT)
    """F_max, saturation of the barrier force [N]."""
    max_tangential_force = Checked(
        "max_tangential_force", low=0.0, low_open=True, high=_FORCE_LIMIT
    )
    """Saturation of the tangential spring force [N]."""

    @property
    def force_range(self) -> float:
        """Largest credible ‖F̂_h‖ [N]; larger readings are scaled to it and flagged."""
        return self._get("force_range")

    @force_range.setter
    def force_range(self, value: float) -> None:
        v = scalar("force_range", value, low=0.0, low_open=True, high=_FORCE_LIMIT)
        if abs(self._get("f_assist")) > v:
            raise ParameterError(f"'force_range' ({v} N) must be >= |f_assist|")
        self._set("force_range", v)

    @property
    def f_assist(self) -> float:
        """F_a [N] along +φ′: > 0 assists, < 0 resists motion in the recorded direction."""
        return self._get("f_assist")

    @f_assist.setter
    def f_assist(self, value: float) -> None:
        r = self.force_range
        self._set("f_assist", scalar("f_assist", value, low=-r, high=r))

    @property
    def saturation_radius(self) -> float:
        """z_s [m]: the barrier force reaches ``max_force`` at ‖x̃_⊥‖ = z_s < δ."""
        return saturation_radius(self.chi, self.delta, self.max_force)

    @property
    def params(self) -> dict[str, float]:
        """All kernel parameters by name (a copy)."""
        return {name: self._get(name) for name in PARAMS}

    @property
    def backend(self) -> str:
        return self._lib.backend

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> tuple[float, float]:
        """(s, ṡ) [m, m/s] of the proxy (after the last step)."""
        return float(self._state[0]), float(self._state[1])

    @property
    def s(self) -> float:
        return float(self._state[0])

    @property
    def s_dot(self) -> float:
        return float(self._state[1])

    def reset(self, s: float = 0.0, s_dot: float = 0.0) -> None:
        """Set the proxy state; resets ``laps``.

        s must lie in [0, L] on an open path (it is wrapped on a closed one); an outward velocity
        at an end of an open path is set to 0.

        Args:
            s: Arc length [m].
            s_dot: ṡ [m/s].
        """
        L = self.path.length
        sv = scalar("s", s)
        vv = scalar("s_dot", s_dot, low=-1e3, high=1e3)
        if self.path.closed:
            sv = float(np.mod(sv, L))
        else:
            if not 0.0 <= sv <= L:
                raise ParameterError(f"'s' must be in [0, {L}] m on this open path, got {sv}")
            if (sv >= L and vv > 0.0) or (sv <= 0.0 and vv < 0.0):
                vv = 0.0
        self._state[0], self._state[1] = sv, vv
        self.laps = 0

    # ------------------------------------------------------------------ run time
    def step(
        self, x: ArrayLike, force: ArrayLike, dt: float, out: FixtureOutput | None = None
    ) -> FixtureOutput:
        """Evaluate the fixture at the measured position and force, then advance the proxy.

        The new state is :attr:`state`.

        Args:
            x: The handle's position [m].
            force: The measured force F̂_h [N].
            dt: The step [s].
            out: An output to fill in place (no allocation), or None.

        Returns:
            The reference (eq. 5), the elastic force (eq. 24, saturated) and the flags, all at the
            state *before* the step (see :class:`FixtureOutput`); ``out`` when given.
        """
        h = time_step(dt)
        k = self._k_step
        status = k.call(self._state, x, force, h)
        if status:
            k.raise_for_status(status)
        res = FixtureOutput() if out is None else out
        buf = res._buf
        np.copyto(buf, k.out_buf)
        # .item and copyto from the kernel's own port: no numpy scalar or view per step
        res.s, res.s_dot = self._state.item(0), self._state.item(1)
        np.copyto(self._state, k.outputs["state"])
        laps = buf.item(_LAPS)
        if laps:
            self.laps += int(laps)
        if res.safety_event:
            self.safety_events += 1
        return res

    def elastic(self, x: ArrayLike, s: float | None = None) -> ElasticTerms:
        """Eq. (24)–(27) (saturated) at a position and an arc length.

        Args:
            x: The position [m].
            s: The arc length [m] (default: the proxy's).

        Returns:
            The force, potentials, deviations and flags.
        """
        k = self._k_elastic
        sv = self.s if s is None else scalar("s", s)
        status = k.call(sv, x)
        if status:
            k.raise_for_status(status)
        o = k.outputs
        u, info = o["potential"], o["info"]
        return ElasticTerms(
            force=o["force"].copy(),
            potential=float(u[0] + u[1]),
            potential_tangential=float(u[0]),
            potential_normal=float(u[1]),
            normal_deviation=float(info[0]),
            tangential_deviation=float(info[1]),
            barrier_saturated=bool(info[2]),
            breached=bool(info[3]),
            tangential_saturated=bool(info[4]),
        )

    def potential(self, x: ArrayLike, s: float | None = None) -> float:
        """U_el (eq. 27 with the tangential spring; continued linearly past saturation).

        Args:
            x: The position [m].
            s: The arc length [m] (default: the proxy's).

        Returns:
            U_el [J].
        """
        return self.elastic(x, s).potential

    def storage(
        self,
        x: ArrayLike,
        x_dot: ArrayLike,
        cartesian_inertia: ArrayLike,
        state: tuple[float, float] | None = None,
    ) -> Storage:
        """The storage function S of eq. (17) and its parts.

        Args:
            x: The robot position [m].
            x_dot: Its velocity [m/s].
            cartesian_inertia: The Cartesian inertia M_A (3×3) [kg].
            state: The proxy state (s, ṡ) (default: the current one).

        Returns:
            S and its parts [J], with the curvature power [W].
        """
        st = self.state if state is None else state
        sv = np.array([scalar("s", st[0]), scalar("s_dot", st[1])])
        M = np.asarray(cartesian_inertia, dtype=np.float64)
        if M.shape != (3, 3):
            raise ParameterError(f"'cartesian_inertia' must have shape (3, 3), got {M.shape}")
        x = runtime_vector("x", x, 3)
        x_dot = runtime_vector("x_dot", x_dot, 3)
        inertia = runtime_vector("cartesian_inertia", M.ravel(order="F"), 9)
        k = self._k_storage
        status = k.call(sv, x, x_dot, inertia)
        if status:
            k.raise_for_status(status)
        v = k.outputs["values"]
        return Storage(*(float(a) for a in v))

    def reference(self, s: float | None = None) -> tuple[NDArray, NDArray, NDArray]:
        """(φ, φ′, φ″) at s from the compiled path kernel.

        Args:
            s: The arc length [m] (default: the proxy's).

        Returns:
            φ(s) [m], φ′(s), φ″(s) [1/m].
        """
        k = self._k_path
        status = k.call(self.s if s is None else scalar("s", s))
        if status:
            k.raise_for_status(status)
        o = k.outputs
        return o["phi"].copy(), o["dphi"].copy(), o["ddphi"].copy()

    # ------------------------------------------------------------------ export
    def kernel(self, name: str = "step"):
        """The underlying :class:`rehabctl.kernels.Kernel`, for zero-copy loops.

        Args:
            name: ``"step"``, ``"elastic"``, ``"storage"`` or ``"path"``.

        Returns:
            The kernel.
        """
        return self._lib[name]

    def export_c(self, directory: str, prefix: str = "fixture") -> tuple:
        """Write ``prefix.c``/``prefix.h`` (dependency-free C99); the current parameters become
        ``prefix_params``, the path is compiled in.

        Args:
            directory: The folder to write into (created if missing).
            prefix: The prefix of the files and of every C symbol.

        Returns:
            The paths of the .c and the .h file.
        """
        note = (
            f"Guiding virtual fixture (paper 002 eq. 5-8, 24-27), integrator = "
            f"{self.integrator}; path: {self.path!r}.\n"
            "Parameter layout p[i]: " + ", ".join(f"{i}: {n}" for i, n in enumerate(PARAMS))
        )
        specs = [k.spec for k in self._lib.kernels.values()]
        return export_c(specs, directory, prefix, self._lib.params, note)

    def __repr__(self) -> str:
        p = self.params
        return (
            f"GuidingFixture({self.path!r}, m={p['mass']}, b={p['damping']}, chi={p['chi']}, "
            f"delta={p['delta']}, kappa={p['kappa']}, f_assist={p['f_assist']}, "
            f"max_force={p['max_force']}, integrator={self.integrator!r}, "
            f"backend={self.backend!r})"
        )

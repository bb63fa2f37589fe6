"""Tunnel (force-field) guidance around a path: position-dependent, continuous force profiles
inside and outside a tube — the family of Asl et al. [14] in paper 000's Table II ("Path",
"Continuous force profiles", "Sampling").

The path is sampled once, at N + 1 points q_j = φ(s_j) evenly spaced in arc length (the
polyline's chord error is κΔs²/8), and the closest point p* of the polyline to x is found
every evaluation by visiting all N segments (no iteration, a cost linear in N):

    λ_j = clip(t_jᵀ(x − q_j)/‖t_j‖², 0, 1),  p_j = q_j + λ_j t_j,  p* = p_{argmin ‖x − p_j‖}.

With the distance d = ‖x − p*‖, the unit normal n̂ = (x − p*)/d and the tube radius ρ, the
normal force follows the continuous piecewise-linear profile

    f(d) = K_in d                  for d ≤ ρ     (inside: the human-dominated region),
    f(d) = K_in ρ + K (d − ρ)      for d > ρ     (outside: the robot-dominated region),

so F_c = −f(d) n̂ − B (θ̇ − t̂t̂ᵀθ̇) with t̂ the closest segment's direction; f is continuous at
d = ρ but its slope switches from K_in to K there (the "switching" of Table II). An optional
tangential assistance F_t t̂ (0 by default) is the AAN scheme's forward field.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._validate import runtime_vector, scalar
from ...dynamics.models import VirtualDynamics
from ...errors import ParameterError
from ...paths import Path
from .base import Baseline, ForceLaw, law_param, require_task_space


class TunnelFixture(Baseline):
    """Force field in a tube around a sampled path (module doc).

    Args:
        dynamics: the virtual dynamics (n = 3).
        path: the arc-length path (:class:`rehabctl.paths.Path`).
        radius: ρ, the tube's radius [m].
        stiffness: K, the profile's slope outside the tube [N/m].
        damping: B on the normal velocity [N·s/m] (everywhere, so the force stays continuous).
        inner_stiffness: K_in, the slope inside the tube [N/m] (0: free inside).
        assist: F_t along the path's direction of increasing s [N].
        samples: N, segments of the sampled path.
        integrator, max_correction, backend: As in :class:`~.base.Baseline`.
    """

    param_names = ("radius", "stiffness", "damping", "inner_stiffness", "assist")
    info_names = ("distance", "s", "outside")
    nz = 0
    label = "tunnel (sampled path, continuous profiles)"

    def __init__(
        self,
        dynamics: VirtualDynamics,
        path: Path,
        radius: float,
        stiffness: float,
        damping: float,
        *,
        inner_stiffness: float = 0.0,
        assist: float = 0.0,
        samples: int = 256,
        integrator: str = "rk4",
        max_correction: float = 200.0,
        backend: str = "auto",
    ) -> None:
        if not isinstance(path, Path):
            raise ParameterError(f"'path' must be a rehabctl.paths.Path, got {path!r}")
        require_task_space(dynamics, "tunnel")
        if isinstance(samples, bool) or not isinstance(samples, int) or not 4 <= samples <= 4096:
            raise ParameterError(f"'samples' must be an integer in [4, 4096], got {samples!r}")
        self.path, self.samples = path, samples
        s = np.linspace(0.0, path.length, samples + 1)
        self._s = s
        self._q = path.position(s)
        self._init_common(dynamics, integrator, max_correction)
        self.radius = radius
        self.stiffness = stiffness
        self.damping = damping
        self.inner_stiffness = inner_stiffness
        self.assist = assist
        self._build(backend)

    # ------------------------------------------------------------------ parameters
    radius = law_param("radius", allow_zero=False)
    """ρ [m]."""
    stiffness = law_param("stiffness")
    """K outside the tube [N/m]."""
    damping = law_param("damping")
    """B on the normal velocity [N·s/m]."""
    inner_stiffness = law_param("inner_stiffness")
    """K_in inside the tube [N/m]."""

    @property
    def assist(self) -> float:
        """F_t [N] along increasing s."""
        return self._get("assist")

    @assist.setter
    def assist(self, value: float) -> None:
        self._set("assist", scalar("assist", value, low=-1e3, high=1e3))

    # ------------------------------------------------------------------ law
    def _search_function(self) -> ca.Function:
        """The sampling search as one compiled loop: a fold of the per-segment projection
        over the N segments (a loop in the generated C, not N unrolled copies), called as one
        node from the law's graph."""
        # x rides in the accumulator (no copy of it per segment); the table holds per segment
        # q_j, t_j = q_{j+1} − q_j, 1/‖t_j‖², t̂_j, s_j, s_{j+1} − s_j
        acc, seg = ca.SX.sym("acc", 11), ca.SX.sym("seg", 12)
        x = acc[8:11]
        a, t, itt, unit, s0, ds = seg[0:3], seg[3:6], seg[6], seg[7:10], seg[10], seg[11]
        l0 = ca.dot(t, x - a) * itt
        lam = ca.if_else(l0 < 0.0, 0.0, ca.if_else(l0 > 1.0, 1.0, l0))  # compare-select clip
        pj = a + lam * t
        d2 = ca.sumsqr(x - pj)
        best = ca.if_else(d2 < acc[0], ca.vertcat(d2, pj, unit, s0 + lam * ds), acc[0:8])
        fold = ca.Function("tunnel_segment", [acc, seg], [ca.vertcat(best, x)])
        fold = fold.fold(self.samples)
        q, s = self._q, self._s
        dq = np.diff(q, axis=0)
        tt = np.sum(dq * dq, axis=1)
        table = np.vstack(
            [q[:-1].T, dq.T, 1.0 / tt, (dq / np.sqrt(tt)[:, None]).T, s[:-1], np.diff(s)]
        )
        xm = ca.MX.sym("x", 3)
        start = ca.vertcat(ca.DM([np.inf, 0, 0, 0, 0, 0, 0, 0]), xm)
        out = fold(start, ca.DM(table))[0:8]
        return ca.Function("tunnel_search", [xm], [out], {"never_inline": True})

    def _search_fn(self) -> ca.Function:
        if not hasattr(self, "_search"):
            self._search = self._search_function()
        return self._search

    def closest(self, x: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """Sampling search over the polyline: (p*, unit direction t̂, s*, d²).

        Args:
            x: The point, (3,) [m].

        Returns:
            The closest point p* (3,) [m], the closest segment's unit direction t̂ (3,), its arc
            length s* [m] and the squared distance d² [m²], as CasADi expressions.
        """
        r = self._search_fn()(x)
        return r[1:4], r[4:7], r[7], r[0]

    def profile(self, d: ca.SX, p: dict[str, ca.SX]) -> ca.SX:
        """f(d) of the module doc (override to study other profiles).

        Args:
            d: The distance from the path [m].
            p: The law's parameters by name (``radius`` [m], ``inner_stiffness`` and
                ``stiffness`` [N/m]), CasADi scalars.

        Returns:
            The magnitude of the restoring force [N].
        """
        rho = p["radius"]
        inside = p["inner_stiffness"] * d
        outside = p["inner_stiffness"] * rho + p["stiffness"] * (d - rho)
        return ca.if_else(d <= rho, inside, outside)

    def _prepare(self, theta, dtheta, z, tau, p) -> ca.SX:
        """The sampling search, once per tick: (d², p*, t̂, s*) at the tick's start θ_k, and θ_k."""
        return ca.vertcat(self._search_fn()(theta), theta)

    def _force(self, theta, dtheta, z, tau, p, pre) -> ForceLaw:
        # within the tick the closest point slides along the tick's closest segment with the
        # motion (p* + t̂t̂ᵀ(x − θ_k)): exact at the tick's start, where RK4's stages begin
        p0, t, s0, x0 = pre[1:4], pre[4:7], pre[7], pre[8:11]
        lam = ca.dot(t, theta - x0)
        pstar = p0 + lam * t
        e = theta - pstar
        d = ca.norm_2(e)
        nhat = ca.if_else(d > 1e-12, e / ca.fmax(d, 1e-12), ca.SX.zeros(3))
        v_normal = dtheta - t * ca.dot(t, dtheta)
        force = -self.profile(d, p) * nhat - p["damping"] * v_normal + p["assist"] * t
        info = ca.vertcat(d, s0 + lam, ca.if_else(d > p["radius"], 1.0, 0.0))
        return ForceLaw(force, ca.SX.zeros(0), info)

    def initial_state(self, theta: ArrayLike) -> NDArray:
        """The internal state z for a start at θ (none: the search runs every tick).

        Args:
            theta: θ, shape (3,) [m] (checked).

        Returns:
            z, an empty array.
        """
        runtime_vector("theta", theta, 3)
        return np.zeros(0)

    def describe(self) -> dict:
        """The baseline's parameters, the polyline's sample count and chord [m].

        Returns:
            A JSON-ready dict.
        """
        return {
            **super().describe(),
            "samples": self.samples,
            "chord_m": float(self.path.length / self.samples),
        }
